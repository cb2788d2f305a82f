"""The thesis's cases cut short for the tests whose assertions do not need their full length
(a campaign's bytes on two executors, a resume, a tuning's determinism): the same command
step and both faults, earlier, so each flight is a fraction of the shipped one's.

The cut case is a copy of the shipped file with its ``end`` and its fault times changed; with
``design`` its controllers are designed on the shipped case (``<pitchlab design=...>``), so
its Ziegler-Nichols gains are the shipped case's, found once in the session's design cache.
"""

from __future__ import annotations

import re
from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
CUTS = {  # case: (end, s; the temperature fault's and the noise fault's new times, s)
    "thesis_12p5deg_aircraft": ("6.0", "3.0", "4.5"),
    "thesis_33deg_aircraft": ("6.0", "3.0", "4.5"),
    "thesis_12p5deg_bench": ("1.2", "0.6", "0.9"),
    "thesis_33deg_bench": ("1.2", "0.6", "0.9"),
}
"""Each aircraft case keeps its command step at 1 s (the bench's at 0 s) and both faults on
for the last part of the run."""


def fault_times(text: str) -> tuple[str, str]:
    """The shipped case's temperature and noise fault times, as written."""
    times = [re.search(rf'<event name="{fault} fault on">\s*<condition> simulation/sim-time-sec ge ([0-9.]+) ',
                       text).group(1) for fault in ("temperature", "noise")]
    return times[0], times[1]


def short_case(name: str, folder: Path, design: bool = False) -> Path:
    """``name`` (a key of :data:`CUTS`) cut short, written into ``folder`` as ``short_NAME.xml``;
    ``design``: designed on the shipped case."""
    text = (SCENARIOS / f"{name}.xml").read_text()
    end, temperature, noise = CUTS[name]
    old_temperature, old_noise = fault_times(text)
    text = re.sub(r'end="[0-9.]+"', f'end="{end}"', text)
    text = text.replace(f"ge {old_temperature} ", f"ge {temperature} ").replace(f"ge {old_noise} ", f"ge {noise} ")
    if design:
        text = re.sub(r'<pitchlab ', f'<pitchlab design="{name}" ', text, count=1)
    path = Path(folder) / f"short_{name}.xml"
    path.write_text(text)
    return path
