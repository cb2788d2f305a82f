"""External pitch controllers (issue 23, section 1): the wire format, the reference peers flying
pitchlab's PID frame for frame, and every failure ending the run in bounded time."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import runpy
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pitchlab import api, cli
from pitchlab.analysis.analyse import analyse
from pitchlab.analysis.report import frequency_frame, summary_text, write_analysis_files
from pitchlab.campaign.analysis import COLUMNS, analysis_markdown, analysis_table
from pitchlab.controllers import controller_kind, wire
from pitchlab.controllers import peer as peer_module
from pitchlab.controllers.external import (
    MIN_PAGE_SPIN_TRIES,
    MIN_POLL_TRIES,
    PAGE_SPIN_TRIES,
    POLL_TRIES,
    ExternalController,
    ExternalKind,
    ExternalSpec,
)
from pitchlab.controllers.peer import PAGE_AVAILABLE, start_process
from pitchlab.controllers.pid import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.run import simulate
from pitchlab.flight.settings import RunSettings

ROOT = Path(__file__).resolve().parent.parent
PEER_C = ROOT / "examples" / "external" / "pid_peer.c"
PEER_PY = ROOT / "examples" / "external" / "pid_peer.py"
PY_PEER = f"exec:{sys.executable} {PEER_PY}"
AIRCRAFT_GAINS = PIDGains(kp=1.06, ki=2.25, kd=0.125, output_limit_v=0.548)
"""Gains of the aircraft's order (bench/loop_overhead.py's), given so no Ziegler-Nichols search runs."""
TOLERANCE_DEG = 1e-9
needs_page = pytest.mark.skipif(not PAGE_AVAILABLE, reason="the shared page is offered on Linux x86 only")


@contextlib.contextmanager
def deadline(seconds: float):
    """Fail (instead of hanging) if the block takes longer than ``seconds``."""
    def expired(signum, frame):
        raise TimeoutError(f"the test took more than {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="session")
def c_peer(tmp_path_factory) -> Path:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    exe = tmp_path_factory.mktemp("peer") / "pid_peer"
    subprocess.run([cc, "-O2", "-ffp-contract=off", "-o", str(exe), str(PEER_C)], check=True, timeout=60)
    return exe


@cache
def bench_case():
    return replace(load_scenario("thesis_12p5deg_bench"), end_s=1.5)


@cache
def aircraft_case():
    return replace(load_scenario("thesis_12p5deg_aircraft"), end_s=3.0)  # the step at 1.0 s, two seconds of it


@cache
def in_process(case: str):
    """The in-process PID's flight of ``case`` (the reference every peer must match)."""
    if case == "bench":
        return api.fly(bench_case(), controller="pid")
    return api.fly(aircraft_case(), controller="pid", gains=AIRCRAFT_GAINS)


def fly_external(case: str, target: str, **options):
    if case == "bench":
        return api.fly(bench_case(), controller=target, **options)
    return api.fly(aircraft_case(), controller=target, gains=ExternalSpec(target, AIRCRAFT_GAINS), **options)


def assert_same_history(reference, flown) -> None:
    assert flown.run.status == "ok", flown.run.message
    a, b = reference.run.history, flown.run.history
    assert len(a) == len(b) and len(a) > 100
    for column in ("theta_deg", "servo_angle_deg"):
        assert np.max(np.abs(a[column].to_numpy() - b[column].to_numpy())) <= TOLERANCE_DEG, column
    # the drive voltage, frame by frame, is the PID's to the last bit
    np.testing.assert_array_equal(a["controller_output_v"].to_numpy(), b["controller_output_v"].to_numpy())
    assert reference.run.history["theta_deg"].max() > 5.0  # the step was flown


def child_states() -> dict[int, str]:
    """This process's children, by process id: their state letter (``Z``: exited, not reaped)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == os.getpid():
                out[int(entry.name)] = fields[0]
    return out


_BEFORE: set[int] = set()
"""This process's children when the running test started (another test's processes)."""


@pytest.fixture(autouse=True)
def _children_before():
    _BEFORE.clear()
    _BEFORE.update(child_states())
    yield


def no_zombies() -> list[int]:
    """The children this test started that have exited and not been reaped (a child another
    test left, such as a process pool's worker its pool's thread has yet to join, is not this
    test's to judge)."""
    return [pid for pid, state in child_states().items() if state == "Z" and pid not in _BEFORE]


# -- the wire format ------------------------------------------------------------------------------

def test_request_matches_a_hand_packed_frame():
    values = (0.5, 1 / 120, 0.25, 0.2, 0.1, 0.01, 0.05, 51.4, 1200.0, 3084.0)
    buffer = bytearray(wire.REQUEST_SIZE)
    wire.pack_request(buffer, wire.FRAME, 7, values)
    expected = b"PLXC" + (1).to_bytes(2, "little") + (2).to_bytes(2, "little") + (7).to_bytes(4, "little")
    expected += b"".join(struct.pack("<d", v) for v in values)
    assert bytes(buffer) == expected and len(expected) == 92
    assert wire.unpack_request(expected) == (wire.FRAME, 7, values)


def test_the_reference_peers_lay_out_the_page_as_pitchlab_does():
    """The peers carry the page's layout as literals (neither imports pitchlab): the same numbers."""
    module = runpy.run_path(str(PEER_PY))
    for name in ("PAGE_SIZE", "PAGE_REQUEST", "PAGE_REPLY", "PAGE_PEER_WAITING", "PAGE_HOST_WAITING", "PAGE_TAKEN",
                 "PAGE_MAGIC"):
        assert module[name] == getattr(wire, name), name
    assert (module["REQUEST_WORD"], module["REPLY_WORD"]) == (wire.PAGE_REQUEST_WORD, wire.PAGE_REPLY_WORD)
    source = PEER_C.read_text()
    enum = source[source.index("enum { PAGE_SIZE"):].split("};", 1)[0]
    layout = dict(re.findall(r"(PAGE_[A-Z_]+) = (\d+)", enum))
    assert {k: int(v) for k, v in layout.items()} == {name: getattr(wire, name) for name in layout}
    assert len(layout) == 6 and "'P', 'L', 'X', 'P'" in source and wire.PAGE_MAGIC == b"PLXP"
    assert f'getenv("{wire.PAGE_FD_ENV}")' in source and f'"{wire.PAGE_FD_ENV}"' in PEER_PY.read_text()


def test_hello_carries_the_pid_gains():
    gains = PIDGains(kp=0.207, ki=2.067, kd=1.7e-3, derivative_filter_s=0.01, output_limit_v=1.5)
    buffer = bytearray(wire.REQUEST_SIZE)
    wire.pack_hello(buffer, 0.001, gains)
    kind, counter, values = wire.unpack_request(bytes(buffer))
    assert (kind, counter) == (wire.HELLO, 0)
    assert values == (0.001, 0.207, 2.067, 1.7e-3, 0.01, 1.5, 0.0, 0.0, 0.0, 0.0)


def test_reply_codec_and_its_refusals():
    reply = b"PLXC" + (1).to_bytes(2, "little") + (2).to_bytes(2, "little") + (9).to_bytes(4, "little")
    reply += struct.pack("<d", -0.75)
    assert wire.pack_reply(wire.FRAME, 9, -0.75) == reply
    assert wire.unpack_reply(reply, wire.FRAME, 9) == -0.75
    bad = {
        "a reply is 20 bytes": reply[:19],
        "magic": b"XXXX" + reply[4:],
        "version": reply[:4] + (2).to_bytes(2, "little") + reply[6:],
        "counter 9, expected type 2 counter 10": None,
        "not finite": reply[:12] + struct.pack("<d", math.nan),
    }
    for words, data in bad.items():
        with pytest.raises(wire.WireError, match=words):
            wire.unpack_reply(reply if data is None else data, wire.FRAME, 10 if data is None else 9)


# -- naming one -----------------------------------------------------------------------------------

def test_the_registry_resolves_external_references():
    kind = controller_kind("exec:./build/pid_peer --verbose")
    assert kind.name == "exec-pid_peer-317da5" and kind.reference == "exec:./build/pid_peer --verbose"
    assert controller_kind("exec:./build/pid_peer").name == "exec-pid_peer"
    # one program, two commands: two kinds (a campaign may fly both)
    a, b = controller_kind("exec:python a.py"), controller_kind("exec:python b.py")
    assert a.name.startswith("exec-python-") and b.name.startswith("exec-python-") and a.name != b.name
    assert controller_kind("tcp://127.0.0.1:5760").name == "tcp-127.0.0.1-5760"
    for bad, words in (("exec:", "give a command"), ("tcp://localhost", "HOST:PORT"), ("tcp://h:70000", "1-65535"),
                       ("exec:'unclosed", "does not split")):
        with pytest.raises(PitchlabError, match=words):
            controller_kind(bad)
    with pytest.raises(PitchlabError, match="controller_timeout_s"):
        RunSettings().with_text_values({"controller_timeout_s": "-1"}, "option")
    with pytest.raises(PitchlabError, match="controller_timeout_s = 1e19 s is more than a day; allowed up to 86400 s"):
        RunSettings().with_text_values({"controller_timeout_s": "1e19"}, "option")


def test_a_scenario_cannot_name_a_command(tmp_path):
    marker = tmp_path / "ran"
    text = (ROOT / "scenarios" / "thesis_12p5deg_bench.xml").read_text()
    scenario = tmp_path / "hostile.xml"
    scenario.write_text(text.replace('<pitchlab plant="bench"/>',
                                     f'<pitchlab plant="bench" controller="exec:touch {marker}"/>'))
    with pytest.raises(PitchlabError, match="would run a command; a scenario may not name one"):
        api.fly(str(scenario))
    assert not marker.exists()
    # a peer to connect to: the scenario's author would choose who flies the elevator
    scenario.write_text(text.replace('<pitchlab plant="bench"/>', '<pitchlab plant="bench" controller="tcp://127.0.0.1:9"/>'))
    with pytest.raises(PitchlabError, match="would hand the elevator to another process; a scenario may not name one"):
        api.fly(str(scenario))


# -- the reference peers fly pitchlab's PID -------------------------------------------------------

def test_c_peer_flies_the_in_process_pid_on_the_bench(c_peer):
    with deadline(60):
        assert_same_history(in_process("bench"), fly_external("bench", f"exec:{c_peer}"))


def test_c_peer_flies_the_in_process_pid_in_the_aircraft(c_peer):
    with deadline(120):
        flown = fly_external("aircraft", f"exec:{c_peer}")
        assert_same_history(in_process("aircraft"), flown)
        assert flown.run.meta["gains"]["target"] == f"exec:{c_peer}"


def test_python_peer_flies_the_in_process_pid_in_the_aircraft():
    with deadline(120):
        assert_same_history(in_process("aircraft"), fly_external("aircraft", PY_PEER))

def test_a_run_starts_its_peer_once_and_a_reset_after_frames_starts_a_fresh_one(c_peer, tmp_path):
    """The channel resets its blocks when built and again at the engagement: one peer a run.
    A block that has exchanged frames starts a new peer at its next reset."""
    starts = tmp_path / "starts"
    target = f"exec:sh -c 'echo started >> {starts}; exec {c_peer}'"
    with deadline(60):
        assert_same_history(in_process("bench"), fly_external("bench", target))
        assert starts.read_text().splitlines() == ["started"]
        block = ExternalSpec(target, AIRCRAFT_GAINS).build(timeout_s=5.0)
        try:
            block.reset()
            block.reset()  # nothing sent yet: the same peer
            first = [block.step(0.01, 0.1), block.step(0.01, 0.2)]
            assert starts.read_text().splitlines() == ["started"] * 2
            block.reset()  # frames exchanged: a fresh peer, its PID state fresh too
            again = [block.step(0.01, 0.1), block.step(0.01, 0.2)]
        finally:
            block.close()
    assert starts.read_text().splitlines() == ["started"] * 3
    assert again == first and first[1] != first[0]
    assert not no_zombies()



@contextlib.contextmanager
def listening_peer(command: list[str]):
    """A peer started with ``--listen 0``; yields its port."""
    process = subprocess.Popen(command + ["--listen", "0"], stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert line.startswith("pid_peer: listening on 127.0.0.1:"), line
        yield int(line.rsplit(":", 1)[1])
    finally:
        process.kill()
        process.wait()


def test_tcp_peers_fly_the_in_process_pid_on_the_bench(c_peer):
    with deadline(60):
        for command in ([str(c_peer)], [sys.executable, str(PEER_PY)]):
            with listening_peer(command) as port:
                flown = fly_external("bench", f"tcp://127.0.0.1:{port}")
                assert_same_history(in_process("bench"), flown)
                assert flown.run.meta["gains"]["target"] == f"tcp://127.0.0.1:{port}"


# -- failures end the run, never hang it ----------------------------------------------------------

@pytest.mark.parametrize("fault, words, page_words", [
    ("die@40", "the peer closed the connection (it exited with status 3)", None),
    ("garbage@40", "malformed reply to frame 40: magic", None),
    ("short@40", "a short reply to frame 40 (7 of 20 bytes) within 0.4 s", "no reply to frame 40 within 0.4 s"),
    ("stall@40", "no reply to frame 40 within 0.4 s", None),
    ("counter@40", "echoes type 2 counter 41, expected type 2 counter 40", None),
    ("nan@40", "the drive voltage nan is not finite", None),
])
@pytest.mark.parametrize("transport", ["socket", pytest.param("page", marks=needs_page)])
def test_a_misbehaving_peer_ends_the_run(fault, words, page_words, transport, monkeypatch):
    """Each failure, on the socket and on the shared page (where a reply cannot be short, only
    never posted): status error, one line, the history up to the failed frame, the peer reaped.
    (The files of such a run: the command-line and port-in-use tests below.)"""
    taken = spy_on_the_page(monkeypatch)
    start = time.monotonic()
    peer = PY_PEER + (" --no-page" if transport == "socket" else "")
    with deadline(20):
        flight = api.fly(bench_case(), controller=f"{peer} --fault {fault}", controller_timeout_s=0.4)
    assert time.monotonic() - start < 10
    run = flight.run
    expected = page_words if transport == "page" and page_words else words
    assert run.status == "error" and expected in run.message and "\n" not in run.message
    assert len(run.history) == 39  # the frames before the one that failed
    assert run.status_time_s == pytest.approx(39 * bench_case().dt_s)
    assert taken == [transport == "page"]
    assert not no_zombies()


def spy_on_the_page(monkeypatch) -> list[bool]:
    """A list that gets, for every hello of an external block, whether its peer took the page."""
    taken = []
    hello = ExternalController._hello

    def recording(self, dt_s):
        hello(self, dt_s)
        taken.append(self.connection.page_taken())

    monkeypatch.setattr(ExternalController, "_hello", recording)
    return taken


def wait_until(condition, seconds: float = 5.0) -> None:
    """Return once ``condition()`` holds (fail after ``seconds``)."""
    end = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < end, "the condition did not come true in time"
        time.sleep(0.001)


def in_process_steps(errors) -> list[float]:
    """The in-process PID's drive voltages for the error voltages ``errors`` at 0.01 s steps."""
    pid = AIRCRAFT_GAINS.build()
    pid.reset()
    return [pid.step(0.01, e) for e in errors]


ERRORS = (0.1, 0.2, -0.3, 0.5, 0.05)


@needs_page
def test_the_reference_peers_take_the_page_unless_told_not_to(c_peer):
    """Started by exec:, both reference peers take the shared page; with --no-page, neither does,
    and the frames go on the socket. Either way the drive voltages are the same to the bit."""
    with deadline(60):
        for target in (f"exec:{c_peer}", f"exec:{c_peer} --no-page", PY_PEER, f"{PY_PEER} --no-page"):
            block = ExternalSpec(target, AIRCRAFT_GAINS).build(timeout_s=5.0)
            try:
                block.reset()
                got = [block.step(0.01, e) for e in ERRORS]
                assert block.connection.page_taken() == ("--no-page" not in target), target
            finally:
                block.close()
            assert got == in_process_steps(ERRORS), target
    assert not no_zombies()


@needs_page
def test_a_sleeping_peer_is_rung_and_a_slow_one_rings_back(c_peer):
    """Between frames further apart than its look (300 us) a peer sleeps on the socket, and a
    posted frame must wake it (pitchlab rings as it posts, or as it waits); a peer rings after
    its reply when pitchlab sleeps; a reply later than pitchlab's look (``--fault slow@3``:
    50 ms) is waited for asleep, and the next frame looks half as long. The answers are the PID's."""
    reference = in_process_steps(ERRORS)
    with deadline(60):
        for target in (f"exec:{c_peer}", PY_PEER):
            block = ExternalSpec(target, AIRCRAFT_GAINS).build(timeout_s=5.0)
            try:
                block.reset()
                got = []
                page, words = None, None
                for e in ERRORS:
                    got.append(block.step(0.01, e))
                    page, words = block.connection.page, block.connection.page_words
                    wait_until(lambda: page[wire.PAGE_PEER_WAITING] == 1)  # asleep, not looking
                connection = block.connection
                while connection.poll(0):  # a late doorbell of the peer's, rung as pitchlab stopped waiting
                    connection.sock.recv(4096)
                counter = block._counter = len(ERRORS) + 1
                page[wire.PAGE_HOST_WAITING] = 1  # a frame posted by hand by a sleeping pitchlab
                wire.VALUES.pack_into(page, wire.PAGE_REQUEST + 12, 0.0, 0.01, 0.0, *[math.nan] * 7)
                words[wire.PAGE_REQUEST_WORD] = counter
                connection.ring()
                wait_until(lambda: words[wire.PAGE_REPLY_WORD] == counter)
                assert connection.poll(2000) and set(connection.sock.recv(64)) == {1}, target  # it rang back
            finally:
                block.close()
            assert got == reference, target
        block = ExternalSpec(f"{PY_PEER} --fault slow@3", AIRCRAFT_GAINS).build(timeout_s=5.0)
        try:
            block.reset()
            got, times, tries = [], [], []
            for e in ERRORS:
                tries.append(block._spin_tries)
                start = time.monotonic()
                got.append(block.step(0.01, e))
                times.append(time.monotonic() - start)
            tries.append(block._spin_tries)
        finally:
            block.close()
    assert got == reference
    assert 0.05 <= times[2] < 1.0  # the 50 ms; far from the 5 s timeout
    assert tries[3] == max(tries[2] // 2, MIN_PAGE_SPIN_TRIES) < PAGE_SPIN_TRIES  # it needed the sleep
    assert not no_zombies()


@needs_page
def test_a_busy_peer_that_never_sleeps_keeps_its_pace(monkeypatch):
    """Every reply 100 us late (``--fault busy@1``, work, not sleep): pitchlab waits asleep every
    frame while the peer never sleeps, so it never reads a doorbell; pitchlab must not ring
    into its socket until it is full (a blocked ring would cost a timeout a frame, some 280
    frames in). 1001 frames fly as the PID does, in ten timeouts in all."""
    taken = spy_on_the_page(monkeypatch)
    case = replace(load_scenario("thesis_12p5deg_bench"), end_s=1.0)
    start = time.monotonic()
    with deadline(60):
        flown = api.fly(case, controller=f"{PY_PEER} --fault busy@1", controller_timeout_s=0.3)
    elapsed_s = time.monotonic() - start
    reference = api.fly(case, controller="pid")
    assert flown.run.status == "ok", flown.run.message
    assert taken == [True] and len(flown.run.history) == 1001
    np.testing.assert_array_equal(flown.run.history["controller_output_v"].to_numpy(),
                                  reference.run.history["controller_output_v"].to_numpy())
    assert elapsed_s < 10 * 0.3  # about 0.2 s; ten blocked rings would exceed it


def test_the_counters_wrap_and_the_bye_follows_the_last_frame(c_peer, monkeypatch):
    """Across the 32-bit counter's wrap (2**32 - 1, then 0, 1) the frames are answered as the
    PID's, on the page and on the socket; the bye posted on the page carries the counter after
    the last frame's, also for a peer reset after one frame (an unchanged counter posts nothing)."""
    byes = []
    close = peer_module.Connection.close

    def recording(self, goodbye=None, grace_s=peer_module.REAP_S):
        if self.page_words is not None and self.page_taken():
            byes.append((wire.KIND_HEADER.unpack_from(self.page)[2], self.page_words[wire.PAGE_REQUEST_WORD]))
        close(self, goodbye, grace_s)

    monkeypatch.setattr(peer_module.Connection, "close", recording)
    reference = in_process_steps(ERRORS)
    targets = [f"exec:{c_peer}", f"exec:{c_peer} --no-page"] + ([PY_PEER] if PAGE_AVAILABLE else [])
    with deadline(60):
        for target in targets:
            block = ExternalSpec(target, AIRCRAFT_GAINS).build(timeout_s=5.0)
            try:
                block.reset()
                block.step(0.01, 0.3)
                block.reset()  # after one frame: a fresh peer, the old one sent its bye
                got = [block.step(0.01, ERRORS[0])]
                block._counter = 2**32 - 3
                got += [block.step(0.01, e) for e in ERRORS[1:]]  # counters 2**32 - 2, 2**32 - 1, 0, 1
            finally:
                block.close()
            assert got == reference, target
    page_targets = [t for t in targets if "--no-page" not in t] if PAGE_AVAILABLE else []
    assert byes == [(wire.BYE, 2), (wire.BYE, 2)] * len(page_targets)
    assert not no_zombies()


class CountingTransport:
    """A connection whose peer answers each request at once, correctly, but is polled ready only
    when ``ready`` says so (else the reply comes with the blocking read); counts the polls."""

    def __init__(self):
        self.ready = False
        self.polls = 0
        self.request = None

    def set_timeout(self, timeout_s):
        pass

    def page_taken(self):
        return False

    def send(self, data):
        self.request = bytes(data)
        return len(data)

    def poll(self, timeout_ms):
        self.polls += 1
        return [(3, 1)] if self.ready else []

    def recv_into(self, buffer):
        kind, counter, _ = wire.unpack_request(self.request)
        buffer[:] = wire.pack_reply(kind, counter, 0.25)
        return wire.REPLY_SIZE

    def close(self, goodbye=None, grace_s=0.0):
        pass


def test_a_reply_that_needed_the_blocking_read_halves_the_next_frames_polling():
    transport = CountingTransport()
    block = ExternalSpec("exec:unused", AIRCRAFT_GAINS).build()
    block.kind = ExternalKind("exec:unused", "exec-unused", lambda target, timeout_s: transport, "a test")
    block.reset()
    counts = []
    for ready in (False, False, False, False, False, True, False):
        transport.ready, transport.polls = ready, 0
        assert block.step(0.01, 0.1) == 0.25
        counts.append(transport.polls)
    # the hello and the first frame, missed (POLL_TRIES, then half); halved down to the floor;
    # one found at the first poll; all of POLL_TRIES again
    assert counts == [POLL_TRIES + POLL_TRIES // 2, POLL_TRIES // 4, MIN_POLL_TRIES, MIN_POLL_TRIES, MIN_POLL_TRIES,
                      1, POLL_TRIES]
    assert POLL_TRIES // 4 > MIN_POLL_TRIES


def test_closing_reaps_a_peer_that_exits_and_kills_one_that_does_not_within_the_grace(c_peer):
    with deadline(20):
        prompt = start_process(str(c_peer), "exec:pid_peer")  # exits at the end of its input
        process = prompt.process
        start = time.monotonic()
        prompt.close(grace_s=5.0)
        prompt_s = time.monotonic() - start
        stubborn = start_process("sleep 30", "exec:sleep 30")  # ignores its input
        pid = stubborn.process.pid
        start = time.monotonic()
        stubborn.close(grace_s=0.3)
        stubborn_s = time.monotonic() - start
    assert process.returncode == 0 and prompt_s < 2.5  # it exited by itself, not waited out and killed
    assert 0.3 <= stubborn_s < 5.0  # the grace, then the kill
    assert not Path(f"/proc/{pid}").exists() and not no_zombies()


def test_unreachable_peers_end_the_run_before_its_first_frame():
    with deadline(20):
        missing = api.fly(bench_case(), controller="exec:/nonexistent/pid_peer")
        holder = socket.socket()
        holder.bind(("127.0.0.1", 0))  # bound, not listening: connecting is refused
        try:
            refused = api.fly(bench_case(), controller=f"tcp://127.0.0.1:{holder.getsockname()[1]}")
        finally:
            holder.close()
    assert missing.run.status == "error" and "cannot start '/nonexistent/pid_peer'" in missing.run.message
    assert refused.run.status == "error" and "cannot connect" in refused.run.message
    assert len(missing.run.history) == 0 and len(refused.run.history) == 0


def test_a_port_in_use(c_peer, tmp_path):
    """A peer cannot listen on a port in use (one line, exit 2); pitchlab connected to a
    listener that is not a peer (it accepts and says nothing) ends the run on the timeout."""
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    port = holder.getsockname()[1]
    try:
        with deadline(30):
            for command in ([str(c_peer)], [sys.executable, str(PEER_PY)]):
                done = subprocess.run(command + ["--listen", str(port)], capture_output=True, text=True, timeout=20, check=False)
                assert done.returncode == 2
                assert done.stderr.strip().count("\n") == 0 and f"cannot listen on 127.0.0.1:{port}" in done.stderr
            written = api.fly_to_folder(bench_case(), out=tmp_path / "run", controller=f"tcp://127.0.0.1:{port}",
                                        controller_timeout_s=0.3)
    finally:
        holder.close()
    run = written.flight.run
    assert run.status == "error" and "no reply to the hello within 0.3 s" in run.message
    assert (tmp_path / "run" / "history.csv").is_file()


def test_the_command_line_reports_a_failed_peer_in_one_line(tmp_path, capsys, c_peer):
    with deadline(30):
        code = cli.main(["fly", "thesis_12p5deg_bench", "--controller", f"{PY_PEER} --fault die@5",
                         "--out", str(tmp_path / "run")])
        out = capsys.readouterr().out
        assert code == 1 and "ERROR at" in out and "exited with status 3" in out
        assert (tmp_path / "run" / "metrics.json").is_file()
        code = cli.main(["analyse", "thesis_12p5deg_bench", "--plant", "bench", "--controller", f"exec:{c_peer}",
                         "--linear-only", "--out", str(tmp_path / "analysis")])
        err = capsys.readouterr().err
    assert code == 2 and "it has no linear model, so a linear-only analysis" in err.strip().splitlines()[-1]
    assert "Traceback" not in err and not (tmp_path / "analysis").exists()
    with deadline(30):
        code = cli.main(["analyse", "thesis_12p5deg_bench", "--plant", "bench", "--controller",
                         f"{PY_PEER} --fault die@40", "--band", "1,20", "--out", str(tmp_path / "analysis")])
        err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert code == 2 and "identification flight" in last and "exited with status 3" in last
    assert "Traceback" not in err and not (tmp_path / "analysis").exists() and not no_zombies()


# -- analyse flies the identification flights with the peer --------------------------------------

IDENTIFICATION = {"band_rad_s": (1.0, 20.0)}
"""A short excitation (16 s periods) that still identifies coherent lines on both plants."""


def assert_same_identification(reference, external) -> None:
    """Same gains, same excitation, same flights: the same identified responses."""
    assert external.injection == reference.injection
    for ref, got in ((reference.loop_identified, external.loop_identified),
                     (reference.attitude_identified, external.attitude_identified)):
        np.testing.assert_array_equal(got.omega, ref.omega)
        assert np.max(np.abs(got.response - ref.response)) <= 1e-9 * np.max(np.abs(ref.response))
        np.testing.assert_allclose(got.coherence, ref.coherence, rtol=0, atol=1e-9)
        assert (ref.coherence >= 0.9).sum() >= 8  # lines that identify something
    assert external.identified_margins == reference.identified_margins


def test_analyse_flies_the_c_peer_in_the_identification_flights_on_the_bench(c_peer, tmp_path):
    """No linear model: the files hold what the flights measured, equal to the in-process PID's."""
    options = dict(injection_deg=1.0, **IDENTIFICATION)
    with deadline(90):
        ext = api.analyse_to_folder("thesis_12p5deg_bench", out=tmp_path / "ext", plant="bench",
                                    controller=f"exec:{c_peer}", **options)
        pid = analyse(bench_case(), "pid", "bench", **options)
    assert_same_identification(pid, ext.analysis)
    assert not no_zombies()
    assert sorted(p.name for p in ext.paths) == ["bode.png", "frequency_response.csv", "margins.json", "nichols.png"]
    margins = json.loads((tmp_path / "ext" / "margins.json").read_text())
    for key in ("broken_loop_servo_input", "closed_loop_bandwidth_rad_s", "controller_small_signal"):
        assert margins[key] == "no linear model"
    assert margins["identified"]["agreement_broken_loop"] == "no linear model"
    assert margins["identified"]["broken_loop_servo_input"]["phase_margin_deg"] == pytest.approx(
        pid.identified_margins.phase_margin_deg, abs=1e-9)
    assert margins["excitation_planned_from"]["controller"] == "pid"
    assert margins["excitation_planned_from"]["parameters"]["kp"] == pid.model.small_signal.kp
    frame = pd.read_csv(tmp_path / "ext" / "frequency_response.csv")
    reference = frequency_frame(pid)
    assert set(frame["source"]) == {"identified"} and "linear_gain_db" not in frame
    identified_rows = reference[reference["source"] == "identified"]
    np.testing.assert_allclose(frame["gain_db"], identified_rows["gain_db"], atol=1e-6)
    turns = (frame["phase_deg"].to_numpy() - identified_rows["phase_deg"].to_numpy()) / 360.0
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-8)  # the same phase, placed without a linear curve
    assert "no linear model" in ext.summary and "margins       GM" not in ext.summary


def test_analyse_flies_the_python_peer_in_the_identification_flights_in_the_aircraft(tmp_path):
    """The aircraft: the airframe's modes stay, the closed loop's (linear) short period and the
    Level do not; the identified responses are the in-process PID's."""
    sc = load_scenario("thesis_12p5deg_aircraft")
    with deadline(120):
        ext = analyse(sc, PY_PEER, "aircraft", gains=ExternalSpec(PY_PEER, AIRCRAFT_GAINS), doublet=False,
                      **IDENTIFICATION)
        pid = analyse(sc, "pid", "aircraft", gains=AIRCRAFT_GAINS, doublet=False, **IDENTIFICATION)
    assert_same_identification(pid, ext)
    assert ext.loop is None and ext.margins is None and ext.agreement == {}
    assert [m.source for m in ext.modes] == [m.source for m in pid.modes if m.source != "closed loop"]
    assert [m.natural_frequency_rad_s for m in ext.modes] == [m.natural_frequency_rad_s for m in pid.modes][:2]
    assert ext.handling["level"] is None and "cap_per_s2_g" not in ext.handling
    assert ext.handling["identified"] == pid.handling["identified"]
    names = sorted(p.name for p in write_analysis_files(ext, tmp_path))
    assert names == ["bode.png", "frequency_response.csv", "handling_qualities.png", "margins.json", "modes.csv",
                     "nichols.png"]
    assert set(pd.read_csv(tmp_path / "modes.csv")["source"]) == {"linearisation"}
    assert "no Level (no linear model" in summary_text(ext)


def test_compare_analyse_leaves_an_external_controllers_row_empty_and_analyses_the_rest():
    """compare --analyse's table: no linear model, so every value of the peer's row is empty;
    the in-process PID's row is its own analysis, as without the peer. Nothing is flown."""
    sc = bench_case()
    gains = PIDGains(kp=1.06, ki=2.25, kd=0.125, output_limit_v=0.548)
    kind = controller_kind(PY_PEER)
    specs = {("bench", sc.case, "pid"): gains, ("bench", sc.case, kind.name): ExternalSpec(PY_PEER, gains)}
    table = analysis_table([("bench", sc)], ["pid", PY_PEER], specs)
    alone = analysis_table([("bench", sc)], ["pid"], specs)
    assert tuple(table.columns) == COLUMNS and list(table["controller"]) == ["pid", kind.name]
    pd.testing.assert_frame_equal(table.iloc[:1], alone, check_dtype=False)  # the column is mixed now
    peer = table.iloc[1]
    assert peer[list(COLUMNS[4:])].drop(["bandwidth_level_a", "bandwidth_level_c", "cap_level_a",
                                         "damping_level_a", "level_a"]).isna().all()
    assert peer["level_a"] == "" and peer["small_signal_exact"] == ""
    assert f"| {kind.name} | - | - |" in analysis_markdown(table)
    assert not no_zombies()


def _children() -> set[int]:
    """This process's living children (any state but zombie)."""
    return {pid for pid, state in child_states().items() if state != "Z"}


def test_an_interrupted_run_reaps_its_peer(c_peer):
    """Ctrl-C in the middle of a run (here: from the progress callback) ends it, and the peer the
    run started is gone: no zombie and no orphan left running."""
    before = _children()
    calls = []

    def interrupt(fraction):
        calls.append(fraction)
        if len(calls) == 3:
            raise KeyboardInterrupt

    target = f"exec:{c_peer}"
    left = None
    with deadline(60):
        try:
            simulate(bench_case(), RunSettings(plant="bench", controller=target),
                     ExternalSpec(target, AIRCRAFT_GAINS), progress=interrupt)
        except KeyboardInterrupt:  # checked while the run's frames are still held by the traceback
            left = _children() - before
    assert len(calls) == 3 and left == set() and not no_zombies()


def test_an_exec_peers_files_are_in_its_identity(tmp_path):
    """The program and the files its command names are digested: a rebuilt or edited peer is
    another controller to a campaign's resume (its identity records ``controller_source``)."""
    script = tmp_path / "peer.py"
    script.write_text(PEER_PY.read_text())
    reference = f"exec:{sys.executable} {script}"
    first = controller_kind(reference).source.as_dict()["sha256"]
    assert first is not None and controller_kind(reference).source.sha256 == first
    script.write_text(PEER_PY.read_text() + "\n# edited\n")
    assert controller_kind(reference).source.sha256 not in (None, first)
    assert controller_kind(f"exec:{tmp_path / 'not-built'}").source.sha256 is None  # nothing to digest yet
