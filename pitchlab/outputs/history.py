"""Time histories as Parquet, MATLAB .mat and CSV: the campaign store's encoding, ``fly
--history-format`` and ``pitchlab export``.

A campaign keeps each run's history as one Parquet file (:func:`history_parquet`) in
``OUT/runs/history/``: the run's key columns (:data:`KEY_COLUMNS`) then ``time_s`` and the
history's columns, every plant's (:func:`campaign_columns`, but the few that copy another;
a column the run's plant does not have is null), so every file of every campaign has one schema and the folder is one dataset:
``pandas.read_parquet(OUT / "runs" / "history")``, ``polars.read_parquet("OUT/runs/history/*.parquet")``
or DuckDB's ``read_parquet('OUT/runs/history/*.parquet')`` read the whole campaign.

The store keeps each column at a stated resolution in its unit, as a Parquet decimal
(:mod:`pitchlab.outputs.history_encoding`: DECIMAL(18, places), delta-encoded, zstd), which readers take
as it is, in the column's unit; :func:`read_history` gives float64 back (within half the
resolution, the times and copies exact). Every metric and table is computed from the flown
float64 history before it is stored. The bytes are reproducible: no time stamp, a fixed writer,
fixed encodings. ``fly``'s history.parquet (:func:`history_parquet` without keys) keeps float64
exact (floats byte-stream split, which is what lets zstd find the repeated exponent bytes).

``pitchlab export`` (:mod:`pitchlab.campaign.export`) writes a campaign's runs in these encodings.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from pitchlab.core.errors import PitchlabError
from pitchlab.plants import plant_kind
from pitchlab.flight.run import CHANNEL_COLUMNS
from pitchlab.flight.settings import PLANTS
from pitchlab.outputs import history_encoding as he
from pitchlab.outputs.history_encoding import PRECISION

KEY_COLUMNS = ("run_id", "plant", "case", "controller", "condition", "seed_index")
"""A campaign run's identity, as the first columns of its history file."""
PARQUET_COMPRESSION = "zstd"
PARQUET_LEVEL = 9
STORE_LEVEL = 15
"""zstd level of the campaign store's files (each is written once, read many times)."""
HISTORY_FORMATS = ("csv", "parquet", "mat")
"""``fly --history-format`` (history.csv is always written)."""
HISTORY_FILES = {"csv": "history.csv", "parquet": "history.parquet", "mat": "history.mat"}
"""``fly``'s history file of each format."""
MAT_HEADER = b"MATLAB 5.0 MAT-file, written by pitchlab".ljust(116)
"""The .mat header text (scipy's holds the time of writing; this one never changes)."""
MAT_RUN_FIELDS = {"run_id": "run_id", "plant": "plant", "case": "case_name", "controller": "controller",
                  "condition": "condition", "seed_index": "seed_index"}
"""The .mat ``run`` struct's field of each key (``case`` is a MATLAB keyword)."""
_INTEGER_COLUMNS = ("fault_temperature", "fault_noise")


def history_columns(plant: str) -> tuple[str, ...]:
    """The history columns of ``plant`` (time_s apart), as fly's history.csv has them."""
    return tuple(CHANNEL_COLUMNS[1:]) + tuple(plant_kind(plant).extra_columns)


def campaign_columns() -> tuple[str, ...]:
    """Every plant's history columns (time_s apart): the campaign store's schema."""
    columns: dict[str, None] = {}
    for plant in PLANTS:
        columns.update(dict.fromkeys(history_columns(plant)))
    return tuple(columns)


def history_table(history: pd.DataFrame, keys: dict | None = None, columns=None):
    """``history`` as a pyarrow Table: ``keys`` (a run's :data:`KEY_COLUMNS`; None: none), then
    ``time_s`` and ``columns`` (None: the history's own; one it lacks is null), float64 exact."""
    import pyarrow as pa

    n = len(history)
    names, arrays = [], []
    for key in KEY_COLUMNS if keys is not None else ():
        value = keys[key]
        kind = pa.int64() if key == "seed_index" else pa.string()
        names.append(key)
        arrays.append(pa.array([value] * n, type=kind))
    names.append("time_s")
    arrays.append(pa.array(np.asarray(history.index, dtype=np.float64), type=pa.float64()))
    for column in history.columns if columns is None else columns:
        names.append(column)
        if column in _INTEGER_COLUMNS:
            kind = pa.int64()
        else:
            kind = pa.float64()
        if column in history.columns:
            values = history[column].to_numpy(dtype=np.int64 if kind == pa.int64() else np.float64)
            arrays.append(pa.array(values, type=kind))
        else:
            arrays.append(pa.nulls(n, type=kind))
    return pa.Table.from_arrays(arrays, names=names)


def parquet_bytes(table) -> bytes:
    """``table`` as Parquet, byte-reproducible: zstd, floats byte-stream split, dictionaries and
    statistics only on the key columns and ``time_s``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    strings = [f.name for f in table.schema if pa.types.is_string(f.type)]
    indexed = [name for name in table.column_names if name in KEY_COLUMNS or name == "time_s"]
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression=PARQUET_COMPRESSION, compression_level=PARQUET_LEVEL,
                   use_dictionary=strings or False, use_byte_stream_split=floats or False,
                   write_statistics=indexed or False, store_schema=True)
    return sink.getvalue().to_pybytes()


def store_table(history: pd.DataFrame, keys: dict):
    """A campaign run's history as its store Table (:mod:`pitchlab.outputs.history_encoding`): ``keys``,
    then ``time_s`` and every plant's columns but the copies, each quantised column a
    ``DECIMAL(18, places)``; the encoding's metadata in the schema."""
    import pyarrow as pa

    n = len(history)
    columns = {c: history[c].to_numpy() for c in history.columns}
    stored, meta = he.encode(np.asarray(history.index, dtype=np.float64), columns, campaign_columns())
    names, arrays = [], []
    for key in KEY_COLUMNS:
        names.append(key)
        arrays.append(pa.array([keys[key]] * n, type=pa.int64() if key == "seed_index" else pa.string()))
    for name, value in stored.items():
        names.append(name)
        if value[0] == "int":
            arrays.append(pa.nulls(n, type=pa.int64()) if value[1] is None else pa.array(value[1], type=pa.int64()))
        else:
            arrays.append(_decimal_array(*value[1:]))
    table = pa.Table.from_arrays(arrays, names=names)
    return table.replace_schema_metadata({he.METADATA_KEY: he.metadata_bytes(meta)})


def _decimal_array(places: int, integers: np.ndarray, valid: np.ndarray):
    """A pyarrow ``decimal128(18, places)`` array of ``integers`` (units of ``10**-places``)."""
    import pyarrow as pa

    n = len(integers)
    words = np.empty((n, 2), dtype="<i8")
    words[:, 0] = integers
    words[:, 1] = integers >> 63  # the sign, extended to 128 bits
    nulls = int(n - np.count_nonzero(valid))
    mask = pa.py_buffer(np.packbits(valid, bitorder="little")) if nulls else None
    return pa.Array.from_buffers(pa.decimal128(PRECISION, places), n, [mask, pa.py_buffer(words)], null_count=nulls)


def _decimal_values(column) -> tuple[np.ndarray, np.ndarray, int]:
    """(integers, valid, places) of a pyarrow decimal column (the inverse of :func:`_decimal_array`)."""
    import pyarrow as pa

    places = column.type.scale
    parts_i, parts_v = [], []
    for chunk in column.chunks if isinstance(column, pa.ChunkedArray) else [column]:
        words = np.frombuffer(chunk.buffers()[1], dtype="<i8").reshape(-1, 2)[chunk.offset:chunk.offset + len(chunk)]
        parts_i.append(words[:, 0].copy())
        parts_v.append(chunk.is_valid().to_numpy(zero_copy_only=False))
    if not parts_i:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool), places
    return np.concatenate(parts_i), np.concatenate(parts_v), places


def store_parquet_bytes(table) -> bytes:
    """A store Table (:func:`store_table`) as Parquet, byte-reproducible: decimals as INT64,
    delta-encoded, then zstd; dictionaries on the key columns; no statistics and no Arrow
    schema (the Parquet schema says it all), which keeps the footer small."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    deltas = {f.name: "DELTA_BINARY_PACKED" for f in table.schema if pa.types.is_decimal(f.type)}
    metadata = table.schema.metadata or {}
    table = table.replace_schema_metadata(None)
    sink = pa.BufferOutputStream()
    with pq.ParquetWriter(sink, table.schema, compression=PARQUET_COMPRESSION, compression_level=STORE_LEVEL,
                          use_dictionary=list(KEY_COLUMNS), column_encoding=deltas, store_decimal_as_integer=True,
                          write_statistics=False, store_schema=False) as writer:
        writer.write_table(table)
        if metadata:
            writer.add_key_value_metadata(metadata)
    return sink.getvalue().to_pybytes()


def history_parquet(history: pd.DataFrame, keys: dict | None = None) -> bytes:
    """A run's history as its campaign-store file (``keys``: the run's :data:`KEY_COLUMNS`;
    :func:`store_table`, quantised), or, with no ``keys``, as ``fly``'s history.parquet (its own
    columns, float64 exact)."""
    if keys is None:
        return parquet_bytes(history_table(history))
    return store_parquet_bytes(store_table(history, keys))


def frame_of(table, plant: str | None = None, columns=None) -> pd.DataFrame:
    """A history Table (one run) as the flown DataFrame: indexed by ``time_s``, the columns of
    its plant (``plant``, else its ``plant`` key column; neither: every column but the keys), in
    float64 (the store's decimals as :func:`pitchlab.outputs.history_encoding.dequantise` gives them,
    its copies restored, its times exact on the frame grid); ``columns``: only these of them."""
    import pyarrow as pa

    names = table.column_names
    if plant is None and "plant" in names and table.num_rows:
        plant = table.column("plant")[0].as_py()
    meta = he.metadata_of(table.schema)
    copies = (meta or {}).get("copies", {})
    wanted = history_columns(plant) if plant is not None else [c for c in names if c not in KEY_COLUMNS
                                                               and c != "time_s"] + list(copies)
    if columns is not None:
        wanted = [c for c in wanted if c in columns]
    data = {}
    for column in names:
        if column in KEY_COLUMNS or column == "time_s":
            continue
        values = table.column(column)
        if pa.types.is_decimal(values.type):
            data[column] = he.dequantise(*_decimal_values(values))
        elif column in _INTEGER_COLUMNS:
            data[column] = values.to_numpy().astype(np.int64)
        else:
            data[column] = values.to_numpy().astype(np.float64)
    time = table.column("time_s")
    if meta is not None:
        he.restore_copies(data, {"copies": {c: src for c, src in copies.items() if c in wanted}}, table.num_rows)
        integers, valid, _ = _decimal_values(time)
        times = he.decode_times(integers, valid, meta)
    else:
        times = time.to_numpy().astype(np.float64)
    return pd.DataFrame({c: data[c] for c in wanted}, index=pd.Index(times, name="time_s"))


def read_history(path: Path, plant: str | None = None, columns=None) -> pd.DataFrame:
    """A history Parquet file (the campaign store's, or fly's history.parquet) as the flown
    DataFrame (:func:`frame_of`); ``columns``: only these are read and given (the same values)."""
    import pyarrow.parquet as pq

    if columns is None:
        return frame_of(pq.read_table(path), plant)
    schema = pq.read_schema(path)
    copies = (he.metadata_of(schema) or {}).get("copies", {})
    stored = set(schema.names)
    read = {"time_s", "plant"} | {c for c in columns if c in stored}
    read |= {copies[c] for c in columns if copies.get(c) is not None}
    return frame_of(pq.read_table(path, columns=[n for n in schema.names if n in read]), plant, columns)


def history_mat(history: pd.DataFrame, keys: dict | None = None) -> bytes:
    """A history as a MATLAB .mat (v5, compressed): struct ``history`` of columns (``time_s``
    first, each a column vector) and, for a campaign run, struct ``run`` of its keys
    (:data:`MAT_RUN_FIELDS`). Reproducible bytes (a fixed header, :data:`MAT_HEADER`)."""
    import scipy.io

    fields = {"time_s": np.asarray(history.index, dtype=np.float64)}
    for column in history.columns:
        fields[_matlab_name(column)] = history[column].to_numpy()
    variables = {"history": fields}
    if keys is not None:
        variables["run"] = {MAT_RUN_FIELDS[k]: (np.int64(keys[k]) if k == "seed_index" else str(keys[k]))
                            for k in KEY_COLUMNS}
    buf = io.BytesIO()
    scipy.io.savemat(buf, variables, do_compression=True, oned_as="column")
    data = buf.getvalue()
    return MAT_HEADER + data[len(MAT_HEADER):]


def _matlab_name(name: str) -> str:
    import keyword
    import re

    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,62}", name) or keyword.iskeyword(name):
        raise PitchlabError(f"history column {name!r} is not a valid MATLAB variable name")
    return name


# --- pitchlab export ---------------------------------------------------------------------------------


