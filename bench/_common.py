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
import time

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


def simulate_from_engage(scenario, settings, gains, models):
    """``pitchlab.flight.run.simulate``, timed from the end of the trim (the plant's engage) to
    the result: (seconds, result). The trim is timed on neither side of a comparison."""
    from pitchlab.flight.run import simulate  # here, not above: numpy loads only after the BLAS setting
    from pitchlab.plants.aircraft import AircraftPlant

    timings = {}
    original = AircraftPlant.engage

    def timed_engage(self, *args, **kwargs):  # engage(seed): passes through what simulate gives
        out = original(self, *args, **kwargs)
        timings["start"] = time.perf_counter()
        return out

    AircraftPlant.engage = timed_engage
    try:
        result = simulate(scenario, settings, gains, models=models)
    finally:
        AircraftPlant.engage = original
    assert result.ok, result.message
    return time.perf_counter() - timings["start"], result
