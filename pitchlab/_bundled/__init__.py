"""pitchlab's bundled data, as an installed package carries it: ``aircraft/``, ``scenarios/`` and
``artefacts/`` of the repository (setup.py maps them here). No code."""
