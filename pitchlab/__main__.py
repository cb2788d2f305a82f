"""``python -m pitchlab``: the same as the ``pitchlab`` command."""

import sys

from pitchlab.cli import main

if __name__ == "__main__":  # worker processes (spawn) import this module too
    sys.exit(main())
