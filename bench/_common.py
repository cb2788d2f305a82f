"""What every benchmark shares: single-threaded BLAS, and the ``--quick`` flag CI runs.

Imported first by each script (``python bench/NAME.py`` puts this folder on the path), so the
BLAS variables are set before numpy loads: BLAS runs single-threaded, as in pitchlab's
campaign and tuning workers and its CLI (pitchlab.core.blas). On a busy
machine a multithreaded OpenBLAS makes each small matrix operation (the servo's 3 x 3 matrix
exponential, for one) cost milliseconds instead of microseconds, which would measure the
machine's load, not pitchlab. Set the variables yourself to override.
"""

from __future__ import annotations

import argparse

from pitchlab.core.blas import default_single_threaded

default_single_threaded()


def quick_flag(doc: str, quick_help: str, argv: list[str] | None = None) -> bool:
    """Parse a benchmark's command line; True with ``--quick``.

    Parameters
    ----------
    doc : str
        The script's docstring (its first line describes the script in ``--help``).
    quick_help : str
        What ``--quick`` cuts down to.
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"a few seconds, for CI: {quick_help}")
    return parser.parse_args(argv).quick
