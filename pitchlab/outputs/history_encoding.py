"""The campaign store's encoding of a time history: each column a decimal of a stated resolution.

A run's metrics and every table are computed by the worker from the flown float64 history
before it is stored (:func:`pitchlab.campaign.worker.execute`); the store keeps the history for
the overlays, the fault costs of the report and ``pitchlab export``. Float64's last ~30 bits
of each value are integration and rounding noise, which no compressor shrinks, so the store
keeps each column at a fixed resolution in its unit instead (docs/campaigns.md, "The history
store"):

- a column of :func:`resolutions` is a Parquet ``DECIMAL(18, places)`` (INT64 underneath,
  delta-encoded, then zstd): the value rounded to ``10**-places`` of its unit, and read by
  pandas, polars and DuckDB as that decimal, in the unit its name gives; the scale in the
  schema is the resolution;
- ``time_s`` is a ``DECIMAL(18, 9)`` too, and the file's metadata holds the frame grid
  (``start_s + frame_dt_s * frame``) that gives the flown float64 times back exactly;
- the columns of :data:`COPIES` are not stored: each is, by construction
  (:func:`pitchlab.flight.run._history_frame`), a copy of another column or all NaN, which the
  metadata names;
- integer columns (the fault switches) are kept as they are.

:func:`encode` turns a history into these columns and :func:`decode` gives float64 back: every
quantised value within half its resolution of the flown one (:func:`max_error`), the copies and
the times exact. Encoding what :func:`decode` returned gives the same columns again, so a
history read back and stored again is the same bytes.
"""

from __future__ import annotations

import json

import numpy as np
from pitchlab.plants import PLANTS, plant_kind

METADATA_KEY = b"pitchlab.history"
"""The Parquet key-value metadata entry of an encoded history (JSON: :func:`encode`'s ``meta``)."""
ENCODING = "decimal-1"
PRECISION = 18
"""Decimal digits of every quantised column: an INT64 underneath."""
TIME_PLACES = 9
"""``time_s``'s stored resolution, 1 ns (the frame grid restores the flown times exactly)."""
CHANNEL_PLACES = {
    "theta_cmd_deg": 5, "theta_deg": 5, "theta_meas_deg": 5,
    "q_dps": 4, "gyro_output_dps": 4,
    "gyro_temperature_K": 3,
    "error_v": 5, "controller_output_v": 5, "servo_voltage_v": 4, "servo_current_a": 5,
    "servo_angle_deg": 4, "servo_rate_dps": 4,
}
"""Decimal places kept of each channel column (resolution ``10**-places`` of its unit); a
plant's own columns come from its kind (``column_places``). Justified in docs/campaigns.md."""
COPIES = {
    "theta_ref_deg": ("theta_cmd_deg", "gyro_output_dps"),
    "gyro_input_dps": ("q_dps", "theta_cmd_deg"),
    "q_meas_dps": ("gyro_output_dps", None),
}
"""Columns not stored -> the columns each may be a copy of (None: all NaN), by placement."""
INTEGER_COLUMNS = ("fault_temperature", "fault_noise")
LIMIT = 2 ** 52
"""Largest quantised magnitude kept (|value| / resolution); beyond it, and for +-inf, null."""


def resolutions() -> dict[str, int]:
    """Decimal places of every quantised history column, the channel's and every plant's."""
    places = dict(CHANNEL_PLACES)
    for plant in PLANTS:
        places.update(plant_kind(plant).column_places)
    return places


def quantise(values: np.ndarray, places: int) -> tuple[np.ndarray, np.ndarray]:
    """(integers, valid) of ``values`` rounded to ``10**-places`` (half to even); NaN, +-inf and
    magnitudes past :data:`LIMIT` resolutions are not valid (stored as null)."""
    scaled = np.asarray(values, dtype=np.float64) * 10.0 ** places
    valid = np.isfinite(scaled) & (np.abs(scaled) < LIMIT)
    return np.where(valid, np.rint(np.where(valid, scaled, 0.0)), 0.0).astype(np.int64), valid


def dequantise(integers: np.ndarray, valid: np.ndarray, places: int) -> np.ndarray:
    """The float64 nearest each stored decimal (NaN where not valid)."""
    return np.where(valid, integers.astype(np.float64) / 10.0 ** places, np.nan)


def max_error(places: int) -> float:
    """The largest difference between a flown value and its stored one: half the resolution."""
    return 0.5 * 10.0 ** -places


def frame_grid(times: np.ndarray) -> tuple[float, float] | None:
    """(start_s, frame_dt_s) with ``times == start_s + frame_dt_s * arange(n)`` exactly (how a
    flight's times are made), or None for times on no such grid."""
    times = np.asarray(times, dtype=np.float64)
    n = len(times)
    if n < 2 or not np.all(np.isfinite(times)):
        return None
    start = float(times[0])
    frames = np.arange(n)
    guess = (float(times[-1]) - start) / (n - 1)
    for dt in _neighbours(guess) + _neighbours(float(times[1]) - start):
        if dt > 0 and np.array_equal(start + dt * frames, times):
            return start, dt
    return None


def _neighbours(x: float, ulps: int = 4) -> list[float]:
    out = [x]
    up = down = x
    for _ in range(ulps):
        up, down = float(np.nextafter(up, np.inf)), float(np.nextafter(down, -np.inf))
        out += [up, down]
    return out


def copy_sources(columns: dict[str, np.ndarray]) -> dict[str, str | None]:
    """The source of each of :data:`COPIES` in ``columns`` (None: all NaN); ValueError for one
    that is not a copy of any of its sources."""
    out = {}
    for name, sources in COPIES.items():
        if name not in columns:
            continue
        values = columns[name]
        for source in sources:
            if source is None and np.all(np.isnan(values)):
                out[name] = None
                break
            if source is not None and source in columns and np.array_equal(values, columns[source], equal_nan=True):
                out[name] = source
                break
        else:
            raise ValueError(f"history column {name} is not a copy of any of {sources}")
    return out


def encode(times: np.ndarray, columns: dict[str, np.ndarray], wanted) -> tuple[dict, dict]:
    """The stored columns of a history, and its metadata: ``columns`` (name -> values; those of
    ``wanted`` it lacks are null) as {name: ("int", values) | ("decimal", places, integers, valid)},
    ``time_s`` first, without :data:`COPIES`; ``meta`` (JSON-ready): the copies' sources and
    the frame grid."""
    places = resolutions()
    n = len(times)
    stored: dict = {"time_s": ("decimal", TIME_PLACES, *quantise(times, TIME_PLACES))}
    for name in wanted:
        if name in COPIES:
            continue
        if name in INTEGER_COLUMNS:
            stored[name] = ("int", None if name not in columns else np.asarray(columns[name], dtype=np.int64))
        elif name in columns:
            stored[name] = ("decimal", places[name], *quantise(columns[name], places[name]))
        else:
            stored[name] = ("decimal", places[name], np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool))
    meta: dict = {"encoding": ENCODING, "copies": copy_sources(columns)}
    grid = frame_grid(times)
    if grid is not None:
        meta["frame_grid"] = {"start_s": grid[0].hex(), "frame_dt_s": grid[1].hex()}
    return stored, meta


def decode_times(integers: np.ndarray, valid: np.ndarray, meta: dict) -> np.ndarray:
    """The flown times: from the frame grid when the file has one, else the stored decimals."""
    grid = meta.get("frame_grid")
    stored = dequantise(integers, valid, TIME_PLACES)
    if grid is None or not len(stored):
        return stored
    start, dt = float.fromhex(grid["start_s"]), float.fromhex(grid["frame_dt_s"])
    frames = np.rint((stored - start) / dt).astype(np.int64)
    return start + dt * frames


def restore_copies(columns: dict[str, np.ndarray], meta: dict, n: int) -> None:
    """Add the :data:`COPIES` the metadata names to ``columns``, in place."""
    for name, source in meta.get("copies", {}).items():
        columns[name] = np.full(n, np.nan) if source is None else columns[source].copy()


def metadata_bytes(meta: dict) -> bytes:
    return json.dumps(meta, sort_keys=True, separators=(",", ":")).encode()


def metadata_of(schema) -> dict | None:
    """The encoding metadata of a pyarrow schema, or None for a history stored exact (fly's)."""
    raw = (schema.metadata or {}).get(METADATA_KEY)
    return None if raw is None else json.loads(raw)
