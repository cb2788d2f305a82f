"""``python -m pitchlab``: the same as the ``pitchlab`` command."""

import sys

from .cli import main

sys.exit(main())
