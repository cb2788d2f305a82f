"""pitchlab's bundled artefacts: a package only so that the wheel carries this folder (setup.py)."""
