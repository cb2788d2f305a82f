"""FlightGear live view (JSBSim's own FLIGHTGEAR output) and replay (pitchlab's FGNetFDM packets),
decoded from loopback and checked against the run's history."""

from __future__ import annotations

import socket
import struct
from dataclasses import replace

import numpy as np
import pytest

from pitchlab import api
from pitchlab.cli import main
from pitchlab.controllers.pid import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.core.units import DEG
from pitchlab.flight.live import FlightGearTarget, LiveRun
from pitchlab.flight.run import simulate
from pitchlab.outputs.flightgear import PACKET_BYTES, decode_fdm, encode_fdm

GAINS = PIDGains(kp=1.0, ki=0.5, output_limit_v=0.548)
# FlightGear's net_fdm.hxx (version 24), read independently of pitchlab's table: the head of the packet
HEAD = struct.Struct(">II ddd f fff")  # version, padding, lon, lat, alt, agl, phi, theta, psi


def listener() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.3)
    return sock


def received(sock: socket.socket) -> list[bytes]:
    out = []
    try:
        while True:
            out.append(sock.recv(4096))
    except TimeoutError:
        return out


@pytest.fixture(scope="module")
def short_case():
    sc = api.load_scenario("thesis_12p5deg_aircraft")
    return replace(sc, end_s=1.5), api.resolve_settings(sc)


def test_the_live_view_is_jsbsims_own_packet_and_matches_the_history(short_case):
    sc, settings = short_case
    with listener() as sock:
        target = FlightGearTarget("127.0.0.1", sock.getsockname()[1], rate_hz=1.0 / sc.dt_s)  # one a frame
        run = simulate(sc, settings, GAINS, live=LiveRun(flightgear=target))
        packets = received(sock)
    history = run.history
    assert run.ok and run.meta["flightgear"]["address"] == target.as_dict()["address"]
    assert all(len(p) == PACKET_BYTES == 408 for p in packets)
    heads = [HEAD.unpack_from(p) for p in packets]
    assert all(h[0] == 24 for h in heads)
    # the packets after each JSBSim step are the history's rows after the first (a row is the
    # state a frame starts from); the first ones are the model's initial conditions, before the trim
    flown = heads[-(len(history) - 1):]
    assert len(packets) >= len(history) - 1
    theta = np.array([h[7] for h in flown]) / DEG
    phi = np.array([h[6] for h in flown]) / DEG
    altitude = np.array([h[4] for h in flown])
    np.testing.assert_allclose(theta, history["theta_deg"].to_numpy()[1:], atol=1e-4)  # float32 in the packet
    np.testing.assert_allclose(phi, history["phi_deg"].to_numpy()[1:], atol=1e-4)
    np.testing.assert_allclose(altitude, history["altitude_m"].to_numpy()[1:], atol=1e-6)
    # pitchlab's decoder reads JSBSim's packet as the independent head does
    d = decode_fdm(packets[-1])
    assert d["theta"] == pytest.approx(heads[-1][7]) and d["altitude"] == heads[-1][4]


def test_a_replay_sends_the_stored_history(tmp_path, short_case):
    sc, _ = short_case
    flight = api.fly(sc, gains=GAINS)
    history = flight.run.history
    folder = tmp_path / "run"
    folder.mkdir()
    history.to_csv(folder / "history.csv")
    with listener() as sock:
        port = sock.getsockname()[1]
        # every row (rate = frame rate at the speed), 30 times the wall clock: 50 ms
        sent = api.replay(folder, f"127.0.0.1:{port}", speed=30.0, rate_hz=30.0 / sc.dt_s,
                          latitude_deg=37.6, longitude_deg=-122.4)
        packets = received(sock)
    assert sent["packets"] == len(history) == len(packets) and sent["every"] == 1
    heads = np.array([HEAD.unpack_from(p) for p in packets])
    assert (heads[:, 0] == 24).all()
    np.testing.assert_allclose(heads[:, 7] / DEG, history["theta_deg"], atol=1e-4)
    np.testing.assert_allclose(heads[:, 6] / DEG, history["phi_deg"], atol=1e-4)
    np.testing.assert_allclose(heads[:, 4], history["altitude_m"], rtol=1e-12)
    np.testing.assert_allclose(heads[:, 3] / DEG, 37.6, rtol=1e-12)
    np.testing.assert_allclose(heads[:, 2] / DEG, -122.4, rtol=1e-12)


def test_a_packet_round_trips_and_a_wrong_one_is_refused():
    data = encode_fdm(theta=0.1, altitude=3084.0, rpm=[2400.0], num_engines=1)
    d = decode_fdm(data)
    assert d["version"] == 24 and d["rpm"][0] == 2400.0 and d["altitude"] == 3084.0
    with pytest.raises(PitchlabError, match="408"):
        decode_fdm(data[:-1])
    with pytest.raises(PitchlabError, match="no field"):
        encode_fdm(thetta=0.1)


def test_replay_and_flightgear_refusals_are_one_line(tmp_path, capsys):
    assert main(["replay", str(tmp_path), "--flightgear", "127.0.0.1:5550"]) == 2
    assert "no history.csv" in capsys.readouterr().err
    (tmp_path / "history.csv").write_text("time_s,theta_deg\n0,1\n0.1,1\n")
    assert main(["replay", str(tmp_path), "--flightgear", "127.0.0.1:5550"]) == 2
    assert "no column 'phi_deg'" in capsys.readouterr().err
    assert main(["replay", str(tmp_path), "--flightgear", "localhost"]) == 2
    assert "give HOST:PORT" in capsys.readouterr().err
    assert main(["fly", "thesis_12p5deg_bench", "--flightgear", "127.0.0.1:5550", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no aircraft to show" in err and not (tmp_path / "o").exists()


def test_a_replay_from_loopback_to_another_host_is_refused_in_one_line(tmp_path, capsys):
    (tmp_path / "history.csv").write_text("time_s,theta_deg,phi_deg,altitude_m,cas_kts,alpha_deg,q_dps\n"
                                          "0,1,0,3084,100,1,0\n0.1,1,0,3084,100,1,0\n")
    # 192.0.2.1 is TEST-NET-1 (RFC 5737): from a socket bound to 127.0.0.1 nothing can leave
    assert main(["replay", str(tmp_path), "--flightgear", "192.0.2.1:5550", "--speed", "100"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "from 127.0.0.1" in err and "--bind" in err


def test_an_unresolvable_flightgear_host_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["fly", "thesis_12p5deg_aircraft", "--flightgear", "no-such-host.invalid:5550", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot resolve 'no-such-host.invalid'" in err and not out.exists()


@pytest.mark.parametrize("rows, expected", [
    ("0,1,0,3084,100,1,0\n0,1,0,3084,100,1,0\n", "row 2 goes from 0 to 0 s"),
    ("0,1,0,3084,100,1,0\n0.1,1,0,3084,100,1,0\n0.05,1,0,3084,100,1,0\n", "row 3 goes from 0.1 to 0.05 s"),
    ("-1,1,0,3084,100,1,0\n0,1,0,3084,100,1,0\n", "runs from -1 to 0 s"),
    ("0,1,0,3084,100,1,0\nnan,1,0,3084,100,1,0\n", "column 'time_s' row 2"),
    ("0,1,0,3084,100,1,0\n0.1,x,0,3084,100,1,0\n", "column 'theta_deg' row 2 is 'x'"),
    ("0,1,0,3084,100,1,0\n0.1,1,0,,100,1,0\n", "column 'altitude_m' row 2"),
])
def test_a_history_that_cannot_be_replayed_is_one_line(tmp_path, capsys, rows, expected):
    """Time must run forwards (a sitl session's history restarts) and every value be finite."""
    (tmp_path / "history.csv").write_text("time_s,theta_deg,phi_deg,altitude_m,cas_kts,alpha_deg,q_dps\n" + rows)
    assert main(["replay", str(tmp_path), "--flightgear", "127.0.0.1:5550", "--speed", "100"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "Traceback" not in err
