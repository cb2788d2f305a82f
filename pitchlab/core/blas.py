"""The BLAS thread settings pitchlab runs with: one thread.

pitchlab's linear algebra is tiny (3 x 3 matrix exponentials, small least squares), where a
multithreaded OpenBLAS only costs: on a busy machine a small least-squares fit ran 20 times
slower (findings.md) and the servo's matrix exponential took 8 ms instead of tens of
microseconds (bench/loop_overhead.py under load). This module imports nothing heavy, so the CLI
can set the variables before numpy loads.
"""

from __future__ import annotations

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_blas() -> dict:
    """Set :data:`BLAS_THREAD_VARIABLES` to 1 for the processes started from now on; returns
    their previous values, for :func:`restore_environment`."""
    saved = {name: os.environ.get(name) for name in BLAS_THREAD_VARIABLES}
    for name in BLAS_THREAD_VARIABLES:
        os.environ[name] = "1"
    return saved


def restore_environment(saved: dict) -> None:
    """Put back the variables :func:`single_threaded_blas` changed."""
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


def default_single_threaded() -> None:
    """One BLAS thread in this process unless the user set the variables (call before numpy loads)."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
