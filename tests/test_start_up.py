"""What pitchlab's processes import before their work, since each one pays it again: every
``pitchlab`` command (the suite starts hundreds), each spawned flight worker of a campaign and
each of its two drawing processes.

Checked by the modules a fresh interpreter has loaded, not by timing. Measured with
``python -X importtime`` (warm cache, 2 cores) before these modules were imported where they are
used: scipy.signal was 1.05 s of ``import pitchlab.cli``'s 1.96 s (it loads scipy.stats,
scipy.ndimage, scipy.interpolate and scipy.optimize with it), scipy.stats 0.39 s,
scipy.optimize 0.35 s, scipy.linalg 0.13 s of what was left.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

NEVER_AT_START = ("scipy", "matplotlib", "dask", "distributed", "skfuzzy")
"""Heavy packages no pitchlab process needs before its work starts (the module docstring's
seconds): none of scipy, whose parts are each imported by the function that uses them."""
NEVER_TO_FLY = ("scipy.signal", "scipy.stats", "scipy.ndimage", "matplotlib", "dask", "distributed")
"""Heavy modules a flight of the loop does not use (its gyro is the reduced physical model, which
filters without scipy.signal), so a flight worker never loads them."""

_REPORT = ("import json, sys; "
           "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib', 'dask', "
           "'distributed', 'skfuzzy'))), file=sys.__stderr__)")


def _loaded(code: str) -> set[str]:
    """The heavy-looking modules (scipy's, matplotlib's, dask's, skfuzzy's) a fresh interpreter
    has loaded after ``code``, which may end the process (the list is printed at exit)."""
    p = subprocess.run([sys.executable, "-c", f"import atexit\natexit.register(lambda: exec({_REPORT!r}))\n{code}"],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    last = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else ""
    assert last.startswith("["), p.stderr[-2000:]
    return set(json.loads(last))


def _heavy(loaded: set[str], names) -> list[str]:
    """Those of ``names`` that are loaded (a package, or any of its modules)."""
    return sorted(n for n in names if any(m == n or m.startswith(n + ".") for m in loaded))


def test_the_report_sees_a_loaded_module():
    loaded = _loaded("import scipy.signal")
    assert _heavy(loaded, ("scipy.stats", "matplotlib")) == ["scipy.stats"]  # scipy.signal loads scipy.stats


def test_import_pitchlab_cli_loads_none_of_the_heavy_modules():
    assert _heavy(_loaded("import pitchlab.cli"), NEVER_AT_START) == []


@pytest.mark.parametrize("argv", [["--help"], ["fly", "nosuchscenario"], ["compare", "--controllers", "pi,nosuch"]])
def test_a_trivial_command_loads_none_of_the_heavy_modules(argv):
    code = f"import runpy, sys\nsys.argv = ['pitchlab', *{argv!r}]\nrunpy.run_module('pitchlab', run_name='__main__')"
    assert _heavy(_loaded(code), NEVER_AT_START) == []


def test_a_flight_worker_loads_none_of_them_to_start_nor_to_fly():
    # a campaign's worker starts by unpickling its task, pitchlab.campaign.worker.execute
    assert _heavy(_loaded("import pitchlab.campaign.worker"), NEVER_AT_START) == []
    code = ("import pitchlab.campaign.worker\n"
            "from pitchlab.api import fly\n"
            "assert fly('thesis_12p5deg_bench', controller='pi', seed=3).status == 'ok'")
    assert _heavy(_loaded(code), NEVER_TO_FLY) == []


def test_a_drawing_process_loads_matplotlib_but_not_scipys_heavy_parts():
    # what a RenderPool process loads as it starts (pitchlab.campaign.figures._import_pyplot), and
    # the module of the tasks it is sent (pitchlab.campaign.report's case_overlay, case_rank_map)
    loaded = _loaded("import pitchlab.campaign.figures as f, pitchlab.campaign.report\nf._import_pyplot()")
    assert _heavy(loaded, ("matplotlib.pyplot",))
    assert _heavy(loaded, [n for n in NEVER_AT_START if n != "matplotlib"]) == []  # it steps no block
