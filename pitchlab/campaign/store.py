"""A campaign's output folder: its identity, and one record per finished run.

::

    OUT/campaign.json             what the campaign is (its identity) and how it was asked for
    OUT/runs/RUN_ID.json          a finished run: status, message, metrics
    OUT/runs/RUN_ID.csv.gz        its time history (gzip CSV; pandas.read_csv reads it as is)

A run's history is written first and its JSON last, each atomically (a temporary file, then
``os.replace``): a run counts as finished when its JSON exists, so a campaign killed at any
instant leaves only whole runs, and rerunning the same command flies only the others.
A folder holding another campaign (another identity) is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import PitchlabError
from ..report import atomic_write, write_json

MANIFEST = "campaign.json"
RUNS = "runs"
FORMAT = "pitchlab-campaign-1"


class CampaignStore:
    """The files of one campaign in ``out``."""

    def __init__(self, out: Path, identity: dict):
        self.out = Path(out)
        self.identity = identity
        self.runs_dir = self.out / RUNS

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
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            if not manifest.exists():
                write_json(manifest, {"format": FORMAT, "identity": self.identity, "request": request})
        except OSError as exc:
            raise PitchlabError(f"--out {out} is not writable: {exc.strerror or exc}") from None

    def finished(self) -> dict[str, dict]:
        """Records of the runs already finished, by run id. A run whose worker died (status
        ``failed``) is not finished: a rerun flies it again, since its failure was the
        machine's, not the run's."""
        out = {}
        for path in sorted(self.runs_dir.glob("*.json")):
            try:
                record = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # not ours (atomic writes never leave half a record)
            if isinstance(record, dict) and record.get("run_id") == path.stem and record.get("status") != "failed":
                out[path.stem] = record
        return out

    def history_path(self, run_id: str) -> Path:
        return self.runs_dir / f"{run_id}.csv.gz"

    def save(self, record: dict) -> dict:
        """Write a run's history, then its record; returns the record as saved (no bytes)."""
        record = dict(record)
        data = record.pop("history_csv_gz", None)
        if data is not None:
            atomic_write(self.history_path(record["run_id"]), lambda tmp: tmp.write_bytes(data))
            record["history_file"] = f"{RUNS}/{record['run_id']}.csv.gz"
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
