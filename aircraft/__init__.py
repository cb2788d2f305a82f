"""pitchlab's bundled aircraft: a package only so that the wheel carries this folder (setup.py)."""
