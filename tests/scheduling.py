"""How the suite is spread over the xdist workers (the hooks are tests/conftest.py's).

- Groups: the tests of one file sharing a module-scoped fixture of that file go to one worker
  together (``xdist_group``, ``--dist loadgroup`` in pyproject.toml), so the fixture is built
  once; every other test is a group of its own.
- Order: the groups longest first, by the times of a past run in :data:`DURATIONS`
  (``--no-loadscope-reorder`` keeps this order; xdist would otherwise put the groups with most
  tests first): each worker takes the next group as it finishes one, so the long tests start
  early and the short ones fill in at the end, and the workers finish together. A test not in
  the file counts :data:`UNTIMED_S`. The order changes when a test runs, never what it checks.
- ``--write-durations PATH``: each test's time in this run (setup, call and teardown,
  seconds) as that file's JSON, to refresh :data:`DURATIONS` (docs/testing.md).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import pytest

WIDE_SCOPES = ("module", "package", "session")
DURATIONS = Path(__file__).with_name("durations.json")
"""``{test id: seconds}`` of a past run, the tests of at least :data:`TIMED_FROM_S`."""
TIMED_FROM_S = 1.0
UNTIMED_S = 0.3
"""What a test missing from :data:`DURATIONS` is taken to cost (most of those take less)."""


def shared_fixtures(item) -> tuple[str, ...]:
    """The module-scoped fixtures of ``item``'s own file that ``item`` uses (directly or not)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return ()
    module = item.nodeid.split("::")[0]
    return tuple(sorted(name for name, defs in info.name2fixturedefs.items()
                        if defs and defs[-1].scope in WIDE_SCOPES and defs[-1].baseid == module))


def fixture_groups(items) -> dict[str, str]:
    """``{test id: group}`` for the tests sharing a file's module fixture: a group per file and
    set of tests linked by shared fixtures (two tests using a common one are in the same group)."""
    owner: dict[tuple[str, str], str] = {}  # (file, fixture) -> a group's first fixture, union-find

    def find(key):
        while owner[key] != key[1]:
            key = (key[0], owner[key])
        return key[1]

    used = {}
    for item in items:
        module, shared = item.nodeid.split("::")[0], shared_fixtures(item)
        used[item.nodeid] = (module, shared)
        for name in shared:
            owner.setdefault((module, name), name)
        roots = sorted({find((module, name)) for name in shared})
        for root in roots[1:]:
            owner[(module, root)] = roots[0]
    return {nodeid: f"{module}:{find((module, shared[0]))}" for nodeid, (module, shared) in used.items() if shared}


def past_durations(path: Path = DURATIONS) -> dict[str, float]:
    """:data:`DURATIONS` read, or nothing when the file is missing (every test then untimed)."""
    return json.loads(path.read_text()) if path.is_file() else {}


def longest_first(items, groups: dict[str, str], durations: dict[str, float]) -> list:
    """``items`` as whole groups, the group of most seconds first (ties in collection order),
    each group's tests in collection order."""
    members: dict[str, list] = defaultdict(list)
    for item in items:
        members[groups.get(item.nodeid, item.nodeid)].append(item)
    cost = {key: sum(durations.get(i.nodeid, UNTIMED_S) for i in group) for key, group in members.items()}
    order = sorted(members, key=lambda key: -cost[key])  # stable: ties keep their first test's place
    return [item for key in order for item in members[key]]


def pytest_addoption(parser):
    parser.addoption("--write-durations", metavar="PATH", default=None,
                     help="write each test's seconds in this run (setup, call, teardown) to PATH as JSON "
                          "(tests/durations.json orders the suite longest first)")


def pytest_collection_modifyitems(config, items):
    groups = fixture_groups(items)
    for item in items:
        if item.nodeid in groups:
            item.add_marker(pytest.mark.xdist_group(groups[item.nodeid]))
    items[:] = longest_first(items, groups, past_durations())


class DurationRecorder:
    """Adds up each test's phases as their reports arrive (on the xdist controller, or the one
    process), and writes those of at least :data:`TIMED_FROM_S` at the end."""

    def __init__(self, path: Path):
        self.path = path
        self.seconds: dict[str, float] = defaultdict(float)

    def pytest_runtest_logreport(self, report):
        self.seconds[report.nodeid] += report.duration

    def pytest_sessionfinish(self, session):
        kept = {k: round(v, 1) for k, v in sorted(self.seconds.items()) if v >= TIMED_FROM_S}
        self.path.write_text(json.dumps(kept, indent=0) + "\n")


def pytest_configure(config):
    path = config.getoption("--write-durations")
    if path and not hasattr(config, "workerinput"):  # the controller (or the one process) writes
        config.pluginmanager.register(DurationRecorder(Path(path)), "pitchlab-durations")
