"""pitchlab's bundled scenarios: a package only so that the wheel carries this folder (setup.py)."""
