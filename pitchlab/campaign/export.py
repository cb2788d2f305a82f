"""``pitchlab export``: a campaign's stored runs, or those a filter selects (:func:`run_filter`),
written as one CSV per run (the columns of ``fly``'s history.csv), one Parquet file, or one
.mat per run (the encodings are :mod:`pitchlab.outputs.history`'s)."""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path
from pitchlab.campaign.store import FORMAT, LEGACY_FORMATS, MANIFEST, CampaignStore
from pitchlab.core.errors import PitchlabError
from pitchlab.core.files import atomic_write
from pitchlab.outputs.flight_report import write_history
from pitchlab.outputs.history import KEY_COLUMNS, campaign_columns, history_mat, history_table, parquet_bytes, read_history
from pitchlab.outputs.outdir import OutputFolder


EXPORT_FORMATS = ("csv", "parquet", "mat")


EXPORT_PARQUET_FILE = "history.parquet"


FILTER_KEYS = ("plant", "case", "controller", "condition", "seed_index", "status")
"""The keys ``--runs key=value`` may name."""


def run_filter(text: str | None):
    """``--runs FILTER`` as a predicate of a run's keys (a dict with ``run_id``, the
    :data:`FILTER_KEYS`): None or empty, every run; ``key=value[,key=value...]``, the runs
    whose every named key matches its value (a glob: ``controller=fuzzy-*``); else a glob on
    the run id (``aircraft--*--pi--*``). PitchlabError naming an unknown key."""
    if text is None or not text.strip():
        return lambda keys: True
    text = text.strip()
    if "=" not in text:
        return lambda keys: fnmatch.fnmatchcase(keys["run_id"], text)
    pairs = []
    for part in text.split(","):
        key, sep, value = part.strip().partition("=")
        key = key.strip()
        if not sep or key not in FILTER_KEYS:
            raise PitchlabError(f"--runs {text!r}: {part.strip()!r} is not key=value with a key of "
                                f"{', '.join(FILTER_KEYS)} (or give a glob on the run id)")
        pairs.append((key, value.strip()))
    return lambda keys: all(fnmatch.fnmatchcase(str(keys[k]), v) for k, v in pairs)


def campaign_runs(folder: Path) -> list[tuple[dict, Path]]:
    """(keys and status, history file) of every finished run with a history in the campaign
    ``folder``, by run id; PitchlabError for a folder that is not a campaign of this pitchlab,
    or one whose finished runs' histories are damaged."""
    import pyarrow.parquet as pq


    folder = Path(folder)
    manifest = folder / MANIFEST
    if folder.exists() and not folder.is_dir():
        raise PitchlabError(f"{folder} is a file, not a campaign folder; give a folder pitchlab compare --out wrote")
    if not folder.is_dir():
        raise PitchlabError(f"{folder}: no such campaign folder")
    try:
        held = json.loads(manifest.read_text())
    except FileNotFoundError:
        raise PitchlabError(f"{folder} is not a pitchlab campaign (no {MANIFEST}); give a folder "
                            "pitchlab compare --out wrote") from None
    except (OSError, ValueError) as exc:
        raise PitchlabError(f"{manifest}: not a campaign manifest ({exc})") from None
    fmt = held.get("format") if isinstance(held, dict) else None
    if fmt in LEGACY_FORMATS:
        raise PitchlabError(f"{folder} is a campaign of an older pitchlab (histories as runs/*.csv.gz, read them "
                            "with pandas.read_csv); rerun its command into a fresh --out to export it")
    if fmt != FORMAT:
        raise PitchlabError(f"{manifest}: not a pitchlab campaign (format {fmt!r}, expected {FORMAT!r})")
    store = CampaignStore(folder, held.get("identity"))
    records = store.finished()
    if store.damaged:
        run, why = store.damaged[0]
        more = f" and {len(store.damaged) - 1} more" if len(store.damaged) > 1 else ""
        raise PitchlabError(f"{folder}: run {run} ({why}){more}; rerun the campaign's own command to fly "
                            "them again, then export")
    out = []
    for run in sorted(records):
        record = records[run]
        if not record.get("history_file"):
            continue  # a run that failed before its first frame has no history
        path = store.history_path(run)
        table = pq.read_table(path, columns=list(KEY_COLUMNS))
        if not table.num_rows:
            continue
        keys = {k: table.column(k)[0].as_py() for k in KEY_COLUMNS}
        keys["status"] = record.get("status")
        out.append((keys, path))
    return out


def export_campaign(folder: Path, fmt: str, runs: str | None = None, out: Path | None = None,
                    force: bool = False) -> list[Path]:
    """Write the campaign ``folder``'s runs (those ``runs`` selects, :func:`run_filter`) in ``fmt``
    into ``out`` (default ``FOLDER/export-FMT``), as one set (:mod:`pitchlab.outputs.outdir`): ``csv``, a
    RUN_ID.csv per run (fly's history.csv columns); ``parquet``, one history.parquet (the store's
    schema, every run); ``mat``, a RUN_ID.mat per run (:func:`history_mat`). Returns the paths.

    PitchlabError, before anything is written: an unknown format, a folder that is not a
    campaign, a filter that is malformed or matches no run, an output folder holding results.
    """
    import pyarrow as pa

    if fmt not in EXPORT_FORMATS:
        raise PitchlabError(f"--format {fmt!r}; allowed: {', '.join(EXPORT_FORMATS)}")
    keep = run_filter(runs)
    every = campaign_runs(folder)
    chosen = [(keys, path) for keys, path in every if keep(keys)]
    if not chosen:
        what = f"--runs {runs!r} matches none of the {len(every)} runs" if runs else "no run has a history"
        raise PitchlabError(f"{what} in {folder}; filter on the run id (a glob) or on "
                            f"{', '.join(FILTER_KEYS)} (key=value, comma-separated)")
    out = Path(out) if out is not None else Path(folder) / f"export-{fmt}"
    if fmt == "parquet":
        names = [EXPORT_PARQUET_FILE]
    else:
        names = [f"{keys['run_id']}.{fmt}" for keys, _ in chosen]

    held = [name for name in names if (out / name).exists()]
    if held and not force:
        more = f" and {len(held) - 1} more" if len(held) > 1 else ""
        raise PitchlabError(f"output folder {out} already holds {held[0]}{more}; use --force to overwrite "
                            "or choose another --out")

    def write(stage: Path) -> None:

        if fmt == "parquet":
            table = pa.concat_tables([history_table(read_history(path, keys["plant"]),
                                                    {k: keys[k] for k in KEY_COLUMNS}, campaign_columns())
                                      for keys, path in chosen])
            data = parquet_bytes(table)  # physical float64 (the store's decimals, its copies restored)
            atomic_write(stage / EXPORT_PARQUET_FILE, lambda tmp: tmp.write_bytes(data))
            return
        for (keys, path), name in zip(chosen, names):
            history = read_history(path, keys["plant"])
            if fmt == "csv":
                write_history(stage / name, history)  # as fly writes its history.csv
            else:
                data = history_mat(history, keys)
                atomic_write(stage / name, lambda tmp: tmp.write_bytes(data))

    with OutputFolder(out, force, names) as target:
        return target.commit(write)
