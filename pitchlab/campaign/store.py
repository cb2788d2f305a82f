"""A campaign's output folder: its identity, and one record per finished run.

::

    OUT/campaign.json                    what the campaign is (its identity) and how it was asked for
    OUT/runs/RUN_ID.json                 a finished run: status, message, metrics of every metric set
    OUT/runs/history/RUN_ID.parquet      its time history (Parquet, zstd; :mod:`pitchlab.outputs.history`)

The ``runs/history`` folder is one Parquet dataset: every file has the run's key columns
(run_id, plant, case, controller, condition, seed_index), ``time_s`` and every plant's columns,
each a decimal of a stated resolution in its unit (:mod:`pitchlab.outputs.history_encoding`), so
``pandas.read_parquet(OUT / "runs" / "history")`` reads the whole campaign, and
:func:`pitchlab.outputs.history.read_history` reads a run as float64.

A run's history is written first and its JSON last, each atomically (a temporary file, then
``os.replace``): a run counts as finished when its JSON exists, so a campaign killed at any
instant leaves only whole runs, and rerunning the same command flies only the others.
A folder holding another campaign (another identity) is refused, and so is one of an older
pitchlab (:data:`LEGACY_FORMATS`: histories as gzip CSV), in one line saying to rerun it into
a fresh ``--out``.

A run's JSON records its history's size and SHA-256: a finished run whose history is missing,
truncated or altered (a disk that filled, a file deleted by hand) is not finished, and a rerun
flies it again and says so (:attr:`CampaignStore.damaged`). Temporary files a killed campaign
left behind (older than :data:`STALE_TEMPORARY_S`) are removed when the folder is opened.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.files import atomic_write, write_json

MANIFEST = "campaign.json"
RUNS = "runs"
HISTORY = "history"
"""The runs' history dataset, under :data:`RUNS`."""
FORMAT = "pitchlab-campaign-2"
LEGACY_FORMATS = ("pitchlab-campaign-1",)
"""Campaign folders of an older pitchlab (histories as ``runs/RUN_ID.csv.gz``): refused."""
STALE_TEMPORARY_S = 60.0
"""Age, s, past which a ``.*.tmp`` file in the folder is a leftover of a killed writer (an
atomic write takes milliseconds)."""


class CampaignStore:
    """The files of one campaign in ``out``."""

    def __init__(self, out: Path, identity: dict):
        self.out = Path(out)
        self.identity = identity
        self.runs_dir = self.out / RUNS
        self.history_dir = self.runs_dir / HISTORY
        self.damaged: list[tuple[str, str]] = []
        """(run id, what is wrong) of the finished runs :meth:`finished` found damaged."""

    def check(self) -> None:
        """Refuse a folder that cannot take this campaign, writing nothing; PitchlabError."""
        out = self.out
        if out.exists() and not out.is_dir():
            raise PitchlabError(f"--out {out} is a file")
        manifest = out / MANIFEST
        if manifest.exists():
            try:
                held = json.loads(manifest.read_text())
            except (OSError, ValueError) as exc:
                raise PitchlabError(f"{manifest}: not a campaign manifest ({exc}); choose another --out") from None
            if isinstance(held, dict) and held.get("format") in LEGACY_FORMATS:
                raise PitchlabError(f"--out {out} holds a campaign of an older pitchlab (histories as gzip CSV, "
                                    "runs/*.csv.gz), which this one does not resume; rerun into a fresh --out")
            if not isinstance(held, dict) or held.get("format") != FORMAT:
                raise PitchlabError(f"{manifest}: not a pitchlab campaign; choose another --out")
            if held.get("identity") != self.identity:
                what = _first_difference(held.get("identity") or {}, self.identity)
                raise PitchlabError(f"--out {out} holds a different campaign ({what}); choose another --out "
                                    "or rerun that campaign's own command to resume it")
        elif out.exists() and any(p.name != RUNS for p in out.iterdir()):
            raise PitchlabError(f"--out {out} is not empty and holds no campaign; choose another --out")

    def open(self, request: dict) -> None:
        """Create the folder, or check it holds this campaign; PitchlabError otherwise."""
        self.check()
        manifest = self.out / MANIFEST
        out = self.out
        try:
            self.history_dir.mkdir(parents=True, exist_ok=True)
            if not manifest.exists():
                write_json(manifest, {"format": FORMAT, "identity": self.identity, "request": request})
        except PermissionError as exc:
            raise PitchlabError(f"--out {out} is not writable: {exc.strerror or exc}") from None
        self._remove_stale_temporaries()

    def _remove_stale_temporaries(self) -> None:
        now = time.time()
        for folder in (self.out, self.runs_dir, self.history_dir, self.out / "plots"):
            for path in folder.glob(".*.tmp") if folder.is_dir() else ():
                try:
                    if now - path.stat().st_mtime > STALE_TEMPORARY_S:
                        path.unlink()
                except OSError:
                    pass

    def finished(self) -> dict[str, dict]:
        """Records of the runs already finished, by run id. A run whose worker died (status
        ``failed``) is not finished: a rerun flies it again, since its failure was the
        machine's, not the run's. Nor is a run whose history is missing or damaged
        (:meth:`history_problem`): it is listed in :attr:`damaged` and flown again."""
        out = {}
        self.damaged = []
        for path in sorted(self.runs_dir.glob("*.json")):
            try:
                record = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # not ours (atomic writes never leave half a record)
            if isinstance(record, dict) and record.get("run_id") == path.stem and record.get("status") != "failed":
                problem = self.history_problem(record)
                if problem:
                    self.damaged.append((path.stem, problem))
                    continue
                out[path.stem] = record
        return out

    def history_problem(self, record: dict) -> str:
        """What is wrong with a finished run's history file ("" if nothing): missing, or not
        the size and digest its record holds (a record without them: not framed as Parquet)."""
        if not record.get("history_file"):
            return ""
        path = self.history_path(record["run_id"])
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return "history missing"
        except OSError as exc:
            return f"history unreadable ({exc.strerror or exc})"
        if "history_sha256" in record:
            if len(data) != record.get("history_bytes") or hashlib.sha256(data).hexdigest() != record["history_sha256"]:
                return "history damaged"
            return ""
        if len(data) < 12 or data[:4] != b"PAR1" or data[-4:] != b"PAR1":
            return "history damaged"
        return ""

    def history_path(self, run_id: str) -> Path:
        return self.history_dir / f"{run_id}.parquet"

    def save(self, record: dict) -> dict:
        """Write a run's history (``history_parquet``, bytes), then its record; returns the
        record as saved (no bytes)."""
        record = dict(record)
        data = record.pop("history_parquet", None)
        record.pop("history_csv_gz", None)  # an executor's record of a dead worker: no history
        if data is not None:
            atomic_write(self.history_path(record["run_id"]), lambda tmp: tmp.write_bytes(data))
            record["history_file"] = f"{RUNS}/{HISTORY}/{record['run_id']}.parquet"
            record["history_bytes"] = len(data)
            record["history_sha256"] = hashlib.sha256(data).hexdigest()
        write_json(self.runs_dir / f"{record['run_id']}.json", record)
        return record

    def write_text(self, name: str, text: str) -> Path:
        path = self.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda tmp: tmp.write_text(text))
        return path

    def write_bytes(self, name: str, data: bytes) -> Path:
        path = self.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda tmp: tmp.write_bytes(data))
        return path


def _first_difference(a: dict, b: dict) -> str:
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            return f"{key} differs: held {_short(a.get(key))}, asked {_short(b.get(key))}"
    return "identity differs"


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."
