"""What a campaign worker does with one :class:`~.plan.RunTask`: fly it, measure it, pack it.

The worker keeps one :class:`~pitchlab.plants.jsbsim_model.ModelCache` per process (built by
:func:`initialise`, or on first use): JSBSim models are loaded once and reset between runs,
which is bit-identical to a fresh model. The result is a plain dict (picklable, JSON-ready
apart from the history, Parquet bytes: :func:`pitchlab.outputs.history.history_parquet`), so the process
that receives it, local or across a dask cluster, writes it without a shared file system. The
metrics are measured on the flown float64 history, before it is quantised for the store.
"""

from __future__ import annotations

import gzip
import math
import traceback
from pathlib import Path

from pitchlab.outputs.history import history_parquet
from pitchlab.flight.metrics import run_metric_sets
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.flight.run import simulate

HISTORY_FLOAT_FORMAT = "%.9g"
"""The precision of :func:`history_csv_gz` (the store keeps each column at a stated resolution,
in Parquet decimals: :mod:`pitchlab.outputs.history_encoding`)."""

_models: ModelCache | None = None
_root: Path | None = None


def initialise(root: Path | None = None) -> None:
    """Build this process's model cache (a pool initializer)."""
    global _models, _root
    _root = root
    _models = ModelCache(root)


def models(root: Path | None = None) -> ModelCache:
    """This process's model cache (for ``root``, if given: a dask worker learns it from its
    first task)."""
    if _models is None or (root is not None and root != _root):
        initialise(root if root is not None else _root)
    return _models


def history_csv_gz(history) -> bytes:
    """The time history as gzip-compressed CSV, byte-reproducible (no time stamp in the header):
    the store's encoding before Parquet, kept to compare with."""
    text = history.to_csv(float_format=HISTORY_FLOAT_FORMAT, lineterminator="\n")
    return gzip.compress(text.encode(), compresslevel=6, mtime=0)


def _clean(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def execute(task, root: Path | None = None) -> dict:
    """Fly ``task`` and return its record: status, message, ``metric_sets`` ({set name: metrics},
    :data:`pitchlab.flight.metrics.METRIC_SETS` in order) and the history (``history_parquet``: the
    Parquet file's bytes, with the run's keys, :data:`pitchlab.outputs.history.KEY_COLUMNS`).

    Exceptions become a record with status ``error`` (a deterministic failure is not retried:
    only a worker that dies is).
    """
    record = {"run_id": task.run_id, "status": "error", "message": "", "metric_sets": {}, "history_parquet": None}
    try:
        result = simulate(task.scenario, task.settings, task.spec, root=root if root is not None else _root,
                          models=models(root))
        record["status"] = result.status
        record["message"] = result.message
        record["status_time_s"] = _clean(result.status_time_s)
        if len(result.history):
            record["metric_sets"] = {name: {k: _clean(v) for k, v in m.items()}
                                     for name, m in run_metric_sets(result.history).items()}
        keys = {"run_id": task.run_id, "plant": task.plant, "case": task.case, "controller": task.controller,
                "condition": task.condition, "seed_index": task.seed_index}
        record["history_parquet"] = history_parquet(result.history, keys)
    except Exception as exc:  # noqa: BLE001 - a run's failure must not stop the campaign
        last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" ({Path(last.filename).name}:{last.lineno})" if last else ""
        record["message"] = f"{type(exc).__name__}: {exc}{where}"
    return record
