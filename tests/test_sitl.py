"""pitchlab as ArduPilot's JSON SITL backend, against a fake ArduPilot peer built from the
readme's packet format (ArduPilot libraries/SITL/examples/JSON/readme.md), over loopback UDP."""

from __future__ import annotations

import json
import math
import shutil
import socket
import struct
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from pitchlab import api
from pitchlab.cli import main
from pitchlab.core import jsbsim_properties as P
from pitchlab.core.errors import PitchlabError
from pitchlab.core.units import DEG
from pitchlab.flight.live import FlightGearTarget, LiveRun
from pitchlab.flight.sitl import SitlBackend, open_socket, serve
from pitchlab.gyro.presets import make_gyro
from pitchlab.plants.aircraft import AircraftPlant
from pitchlab.plants.base import TrimError
from pitchlab.plants.profiles import load_profile

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 50  # ArduPlane's loop rate: 60 s of lockstep is 3000 round trips
SERVO_FORMAT = "<HHI16H"  # the readme: uint16 magic = 18458, uint16 frame_rate, uint32 frame_count, uint16 pwm[16]


def servo_packet(count: int, pwm=(1500, 1500, 1500, 1500), rate: int = RATE_HZ, magic: int = 18458) -> bytes:
    values = [int(round(p)) for p in pwm] + [0] * (16 - len(pwm))
    return struct.pack(SERVO_FORMAT, magic, rate, count, *values)


class Peer:
    """The fake ArduPilot: sends servo packets, reads the newline-framed JSON replies."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(5.0)
        self.address = ("127.0.0.1", port)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.address)

    def exchange(self, data: bytes) -> tuple[bytes, dict]:
        self.send(data)
        raw = self.sock.recv(8192)
        assert raw.startswith(b"\n") and raw.endswith(b"\n")
        return raw, json.loads(raw)


@pytest.fixture(scope="module")
def server():
    """One backend on the 12.5 deg case's aircraft and condition, served in a thread."""
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    settings = api.resolve_settings(sc)
    lines: list[str] = []
    backend = SitlBackend(sc, settings, log=lines.append)
    sock = open_socket("127.0.0.1", 0)
    done = threading.Event()
    thread = threading.Thread(target=serve, args=(backend, sock), kwargs={"stop": done.is_set}, daemon=True)
    thread.start()
    yield backend, sock.getsockname()[1], lines
    done.set()
    thread.join(timeout=5)
    sock.close()


def fly_session(peer: Peer, frames: int, theta0: float, first: int = 1) -> list[dict]:
    """A crude autopilot in the fake peer (wings level on the ailerons, attitude hold on the
    elevator, from the reply's attitude and gyro): if a channel's sign were wrong it would diverge."""
    phi, theta, q = 0.0, theta0, 0.0
    replies = []
    for k in range(first, first + frames):
        aileron = max(-1.0, min(1.0, -1.0 * phi))
        elevator = max(-1.0, min(1.0, 2.0 * (theta - theta0) + 0.5 * q))
        _, state = peer.exchange(servo_packet(k, (1500 + 500 * aileron, 1500 + 500 * elevator, 1857, 1500)))
        phi, theta, _ = state["attitude"]
        q = state["imu"]["gyro"][1]
        replies.append(state)
    return replies


def test_lockstep_holds_for_60_s_and_survives_a_restart(server):
    backend, port, lines = server
    peer = Peer(port)
    theta0 = backend.plant.trim["theta_deg"] * DEG
    start = dict(backend.stats.as_dict())
    t0 = time.monotonic()
    replies = fly_session(peer, 60 * RATE_HZ, theta0)
    elapsed = time.monotonic() - t0
    stats = backend.stats.as_dict()
    # one step per frame: the physics time is the frame count over the rate, none lost or repeated
    for k, state in enumerate(replies, start=1):
        assert state["timestamp"] == pytest.approx(k / RATE_HZ, abs=1e-9)
    assert stats["frames"] - start["frames"] == 60 * RATE_HZ
    assert stats["lost"] == start["lost"] and stats["repeated"] == start["repeated"]
    last = replies[-1]
    # the aircraft is flown: level, at its trimmed speed, a specific force of about 1 g up
    assert abs(last["attitude"][0]) < 5 * DEG and abs(last["attitude"][1] - theta0) < 3 * DEG
    assert last["airspeed"] == pytest.approx(replies[0]["airspeed"], rel=0.05)
    assert math.hypot(*last["imu"]["accel_body"]) == pytest.approx(9.81, rel=0.05)
    assert last["position"][2] == pytest.approx(-3084.0, abs=60.0)  # down: minus the height above the ground
    speed = math.hypot(*last["velocity"])
    assert speed == pytest.approx(last["airspeed"], rel=0.05)  # no wind
    assert elapsed < 60.0  # bounded: far faster than real time

    # a repeated frame re-sends the last state, byte for byte, without a step
    _, state = peer.exchange(servo_packet(60 * RATE_HZ, (1500, 1500, 1857, 1500)))
    assert state == last and backend.stats.repeated == start["repeated"] + 1

    # SITL restarts: the counter goes back, the aircraft is trimmed again, time starts over,
    # and the new session's first frame is the first session's, to the byte
    restarts = backend.stats.restarts
    first_again = fly_session(peer, 3, theta0)
    assert backend.stats.restarts == restarts + 1
    assert first_again[0]["timestamp"] == pytest.approx(1.0 / RATE_HZ, abs=1e-12)
    assert first_again[:3] == replies[:3]
    assert any("SITL restarted" in line for line in lines)


@pytest.mark.parametrize("data, reason", [
    (servo_packet(5, magic=12345), "magic"),
    (servo_packet(5)[:10], "size"),
    (b"\x1a\x48", "short"),
    (servo_packet(5, rate=0), "frame_rate"),
    (servo_packet(5, rate=60000), "frame_rate"),
    (servo_packet(5)[:-2] + b"\x00\x00\x00\x00", "size"),
])
def test_bad_packets_are_refused_and_logged_and_the_lockstep_goes_on(server, data, reason):
    backend, port, lines = server
    peer = Peer(port)
    count = backend._last_count or 0
    refused = backend.stats.refused.get(reason, 0)
    n_lines = len(lines)
    peer.send(data)
    # the next good frame is answered: the refusal sent nothing and did not step
    frames = backend.stats.frames
    peer.exchange(servo_packet(count + 1, (1500, 1500, 1857, 1500)))
    assert backend.stats.frames == frames + 1
    assert backend.stats.refused[reason] == refused + 1
    assert any(line.startswith("refused: ") for line in lines[n_lines:])


def test_32_channel_packets_are_flown():
    backend = SitlBackend(api.load_scenario("thesis_12p5deg_aircraft"),
                          api.resolve_settings(api.load_scenario("thesis_12p5deg_aircraft")))
    packet = struct.pack("<HHI32H", 29569, RATE_HZ, 1, *([1500] * 32))
    reply = json.loads(backend.handle(packet))
    assert reply["timestamp"] == pytest.approx(1.0 / RATE_HZ)


def test_the_port_in_use_is_one_line():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        with pytest.raises(PitchlabError, match=rf"cannot listen on UDP 127\.0\.0\.1:{port}"):
            open_socket("127.0.0.1", port)


def test_the_bench_is_refused():
    with pytest.raises(PitchlabError, match="no aircraft for ArduPilot"):
        api.sitl("thesis_12p5deg_bench", port=0, max_frames=1)


def test_the_imu_pitch_rate_is_the_mems_gyro_with_the_scenarios_faults():
    """The reply's q is the thesis's gyro (preset and seed of the settings) fed JSBSim's q, its
    temperature fault on at 5 s and its noise at 7 s (the scenario's times); p and r are JSBSim's."""
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    settings = api.resolve_settings(sc)
    backend = SitlBackend(sc, settings)
    reference = make_gyro(settings.gyro_preset, seed=settings.seed)
    reference.reset(0.0)
    q_of = backend.plant.node(P.Q_RAD_S)[0]
    ambient_of = backend.plant.sample
    errors = []
    for k in range(1, 8 * RATE_HZ + 1):
        t = (k - 1) / RATE_HZ  # the frame's start: its faults as the scenario has them then
        reference.set_temperature(ambient_of().ambient_K if t >= 5.0 else reference.params.reference_temperature_K)
        reference.set_noise(t >= 7.0)
        state = json.loads(backend.handle(servo_packet(k, (1500, 1500, 1857, 1500))))
        expected = reference.step(1.0 / RATE_HZ, q_of())
        assert state["imu"]["gyro"][1] == pytest.approx(expected, rel=1e-12, abs=1e-15)
        errors.append(state["imu"]["gyro"][1] - q_of())
    # the faults show: the temperature's bias after 5 s, the noise after 7 s
    before, warm, noisy = errors[RATE_HZ:4 * RATE_HZ], errors[5 * RATE_HZ + 25:7 * RATE_HZ], errors[7 * RATE_HZ:]
    assert abs(sum(warm) / len(warm)) > 10 * abs(sum(before) / len(before))
    spread = lambda xs: max(xs) - min(xs)  # noqa: E731
    assert spread(noisy) > 3 * spread(warm)


def test_the_channel_map_is_checked(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "aircraft", tmp_path / "aircraft")
    monkeypatch.setenv("PITCHLAB_ROOT", str(tmp_path))
    path = tmp_path / "aircraft" / "c172x" / "pitchlab.toml"
    text = path.read_text()
    path.write_text(text.replace("[sitl.channels.rudder]\npwm_channel = 4", "[sitl.channels.rudder]\npwm_channel = 2"))
    with pytest.raises(PitchlabError, match=r"field sitl\.channels\.rudder\.pwm_channel.*= 2 is elevator's too"):
        load_profile("c172x", tmp_path)
    path.write_text(text.replace("[sitl.channels.rudder]", "[sitl.channels.flaps]"))
    with pytest.raises(PitchlabError, match=r"sitl\.channels\.flaps.*allowed"):
        load_profile("c172x", tmp_path)
    mapped = [m for m in load_profile("c310").sitl_channels]  # no [sitl]: ArduPlane's outputs
    assert [(m.control, m.pwm_channel) for m in mapped] == [("aileron", 1), ("elevator", 2), ("throttle", 3),
                                                           ("rudder", 4)]
    assert mapped[1].normalised(1000) == -1.0 and mapped[1].normalised(1750) == 0.5


def test_the_cli_serves_until_its_frame_limit(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # a free port, for the CLI to bind
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    replies = []

    def peer():
        p = Peer(port)
        p.sock.settimeout(0.5)
        deadline = time.monotonic() + 60.0
        k = 1
        while k <= 5 and time.monotonic() < deadline:  # until the CLI listens, then five frames
            try:
                replies.append(p.exchange(servo_packet(k, (1500, 1500, 1857, 1500)))[1])
                k += 1
            except TimeoutError:
                continue

    thread = threading.Thread(target=peer, daemon=True)
    thread.start()
    code = main(["sitl", "--ardupilot", "--port", str(port), "--max-frames", "5", "--idle-timeout", "60"])
    thread.join(timeout=10)
    out, err = capsys.readouterr()
    assert code == 0 and len(replies) == 5
    summary = json.loads(out)
    assert summary["frames"] == 5 and summary["lost"] == 0 and summary["address"] == f"127.0.0.1:{port}"
    assert f"listening on UDP 127.0.0.1:{port}" in err


def test_a_non_finite_state_is_reported_not_sent():
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    lines: list[str] = []
    backend = SitlBackend(sc, api.resolve_settings(sc), log=lines.append)
    assert backend.handle(servo_packet(1)) is not None
    backend._read[P.V_NORTH_FPS] = lambda: math.nan  # as a diverged model reads
    assert backend.handle(servo_packet(2)) is None
    assert backend.stats.errors == 1 and "non-finite state" in lines[-1]


def test_a_sitl_flight_streams_to_flightgear():
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as viewer:
        viewer.bind(("127.0.0.1", 0))
        viewer.settimeout(0.3)
        target = FlightGearTarget("127.0.0.1", viewer.getsockname()[1], rate_hz=RATE_HZ)  # one a frame
        backend = SitlBackend(sc, api.resolve_settings(sc), live=LiveRun(flightgear=target))
        replies = [json.loads(backend.handle(servo_packet(k, (1500, 1600, 1857, 1500)))) for k in range(1, 51)]
        packets = []
        try:
            while True:
                packets.append(viewer.recv(4096))
        except TimeoutError:
            pass
    # FGNetFDM v24 (net_fdm.hxx, big-endian): phi, theta at bytes 36 and 40; the last 50 follow the frames
    theta = [struct.unpack_from(">f", p, 40)[0] for p in packets[-50:]]
    assert struct.unpack_from(">I", packets[-1])[0] == 24
    assert theta == pytest.approx([r["attitude"][1] for r in replies], abs=1e-6)


def _serve_in_thread(port: int, out: Path, frames: int, restart_after: int, replies: list) -> dict:
    """api.sitl with ``out``, against a fake peer that flies ``restart_after`` frames, restarts
    SITL (its counter back to 1) and flies the rest; the replies it got are appended to ``replies``."""
    def peer():
        p = Peer(port)
        p.sock.settimeout(0.5)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # until the backend listens
            try:
                replies.append(p.exchange(servo_packet(1, (1500, 1500, 1857, 1500)))[1])
                break
            except TimeoutError:
                continue
        theta0 = replies[0]["attitude"][1]
        replies.extend(fly_session(p, restart_after - 1, theta0, first=2))
        replies.extend(fly_session(p, frames - restart_after, theta0, first=1))

    thread = threading.Thread(target=peer, daemon=True)
    thread.start()
    summary = api.sitl("thesis_12p5deg_aircraft", port=port, max_frames=frames, idle_timeout_s=60, out=out)
    thread.join(timeout=10)
    return summary


def test_a_session_with_out_writes_what_ardupilot_was_told(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    out, replies = tmp_path / "session", []
    summary = _serve_in_thread(port, out, frames=60, restart_after=40, replies=replies)
    assert summary["frames"] == 60 and summary["restarts"] == 1 and len(replies) == 60
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "sitl.json"]
    assert json.loads((out / "sitl.json").read_text())["frames"] == 60
    history = pd.read_csv(out / "history.csv", index_col="time_s")
    # a row per reply, in order: its timestamp, pitch attitude and pitch rate as sent (CSV keeps 9 digits)
    assert len(history) == 60
    assert list(history["session"]) == [0] * 40 + [1] * 20
    assert list(history["frame_count"]) == list(range(1, 41)) + list(range(1, 21))
    sent = {"timestamp": [r["timestamp"] for r in replies], "theta": [r["attitude"][1] / DEG for r in replies],
            "q_meas": [r["imu"]["gyro"][1] / DEG for r in replies]}
    assert history.index.to_numpy() == pytest.approx(sent["timestamp"], rel=1e-8)
    assert history["theta_deg"].to_numpy() == pytest.approx(sent["theta"], rel=1e-8, abs=1e-12)
    assert history["q_meas_dps"].to_numpy() == pytest.approx(sent["q_meas"], rel=1e-8, abs=1e-12)
    # the elevator's PWM the peer sent, and the drive voltage the channel map makes of it (-1..1 of the limit)
    assert history["elevator_pwm_us"].iloc[0] == 1500 and history["drive_v"].iloc[0] == 0.0
    moved = history[history["elevator_pwm_us"] != 1500]
    assert len(moved) and (moved["drive_v"] * (moved["elevator_pwm_us"] - 1500) < 0).all()
    # an existing session is not overwritten without --force: one line, before the port opens
    before = (out / "history.csv").read_bytes()
    with pytest.raises(PitchlabError, match=str(out)):
        api.sitl("thesis_12p5deg_aircraft", port=port, max_frames=1, out=out)
    assert (out / "history.csv").read_bytes() == before


def test_a_trim_that_fails_is_one_line_at_start_and_refuses_frames_after_a_restart(monkeypatch):
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    settings = api.resolve_settings(sc)
    original = AircraftPlant._trim_model

    def failing(self):
        raise TrimError("aircraft c172x cannot trim at condition x: JSBSim: Trim Failed")

    monkeypatch.setattr(AircraftPlant, "_trim_model", failing)
    with pytest.raises(PitchlabError, match=r"^sitl thesis_12p5deg_aircraft: aircraft c172x cannot trim"):
        SitlBackend(sc, settings)
    monkeypatch.setattr(AircraftPlant, "_trim_model", original)
    lines: list[str] = []
    backend = SitlBackend(sc, settings, log=lines.append)
    assert backend.handle(servo_packet(1)) is not None and backend.handle(servo_packet(2)) is not None
    monkeypatch.setattr(AircraftPlant, "_trim_model", failing)
    assert backend.handle(servo_packet(1)) is None  # SITL restarted, the trim failed: refused, not flown
    assert backend.handle(servo_packet(2)) is None and backend.handle(servo_packet(2)) is None
    assert backend.stats.errors == 1 and backend.stats.frames == 2 and "refused until SITL restarts" in lines[-1]
    monkeypatch.setattr(AircraftPlant, "_trim_model", original)
    assert backend.handle(servo_packet(1)) is not None  # the next restart trims again and flies
    assert backend.stats.frames == 3 and backend.stats.restarts == 2


def test_a_frame_whose_state_was_not_sent_is_not_answered_when_repeated():
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    backend = SitlBackend(sc, api.resolve_settings(sc))
    assert backend.handle(servo_packet(1)) is not None
    backend._read[P.V_NORTH_FPS] = lambda: math.nan
    assert backend.handle(servo_packet(2)) is None
    assert backend.handle(servo_packet(2)) is None and backend.stats.repeated == 0


def test_the_out_folder_is_held_while_serving_and_a_flights_set_is_replaced_whole(tmp_path):
    out = tmp_path / "o"
    assert main(["fly", "thesis_12p5deg_bench", "--plant", "bench", "--out", str(out)]) == 0
    assert (out / "metrics.json").exists()
    with pytest.raises(PitchlabError, match="already holds results"):
        api.sitl("thesis_12p5deg_aircraft", port=0, max_frames=1, out=out)
    serving, done = threading.Event(), threading.Event()
    result = {}

    def run():
        result["summary"] = api.sitl("thesis_12p5deg_aircraft", port=0, out=out, force=True,
                                     ready=lambda address: serving.set(), stop=done.is_set)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert serving.wait(60)
    with pytest.raises(PitchlabError, match="in use by another pitchlab run"):  # the folder is the session's
        api.fly_to_folder("thesis_12p5deg_bench", plant="bench", out=out, force=True)
    done.set()
    thread.join(timeout=30)
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "sitl.json"]  # the flight's files went with --force
    assert result["summary"]["frames"] == 0 and len(pd.read_csv(out / "history.csv")) == 0
