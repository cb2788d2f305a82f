"""FlightGear's native-FDM packet (FGNetFDM, ``net_fdm.hxx`` version 24), and a stored run replayed in it.

A live flight is streamed by JSBSim's own FLIGHTGEAR output (``AircraftPlant.stream_flightgear``):
JSBSim fills the packet from its full state. A stored run has no JSBSim state, only its
history, so :func:`replay` writes the packet itself with :func:`encode_fdm`: the attitude,
altitude, airspeed, angle of attack and pitch rate from the history; latitude and longitude held
where the caller puts them (the history has no horizontal position) and the heading at 0.

The layout is FlightGear's ``FGNetFDM`` (``src/Network/net_fdm.hxx``, ``FG_NET_FDM_VERSION 24``),
big-endian (network order), 408 bytes: every field is listed in :data:`FIELDS`.
"""

from __future__ import annotations

import math
import socket
import struct
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from pitchlab.core.errors import PitchlabError
from pitchlab.core.units import DEG
from pitchlab.execution.pacing import Pacer

FDM_VERSION = 24

FIELDS = (
    ("version", "I"), ("padding", "I"),
    ("longitude", "d"), ("latitude", "d"), ("altitude", "d"),  # rad, rad, m
    ("agl", "f"), ("phi", "f"), ("theta", "f"), ("psi", "f"), ("alpha", "f"), ("beta", "f"),  # m, rad
    ("phidot", "f"), ("thetadot", "f"), ("psidot", "f"),  # rad/s
    ("vcas", "f"), ("climb_rate", "f"),  # kt, ft/s
    ("v_north", "f"), ("v_east", "f"), ("v_down", "f"),  # ft/s
    ("v_body_u", "f"), ("v_body_v", "f"), ("v_body_w", "f"),
    ("A_X_pilot", "f"), ("A_Y_pilot", "f"), ("A_Z_pilot", "f"),  # ft/s^2
    ("stall_warning", "f"), ("slip_deg", "f"),
    ("num_engines", "I"), ("eng_state", "4I"),
    ("rpm", "4f"), ("fuel_flow", "4f"), ("fuel_px", "4f"), ("egt", "4f"), ("cht", "4f"), ("mp_osi", "4f"),
    ("tit", "4f"), ("oil_temp", "4f"), ("oil_px", "4f"),
    ("num_tanks", "I"), ("fuel_quantity", "4f"),
    ("num_wheels", "I"), ("wow", "3I"), ("gear_pos", "3f"), ("gear_steer", "3f"), ("gear_compression", "3f"),
    ("cur_time", "I"), ("warp", "i"), ("visibility", "f"),
    ("elevator", "f"), ("elevator_trim_tab", "f"), ("left_flap", "f"), ("right_flap", "f"),
    ("left_aileron", "f"), ("right_aileron", "f"), ("rudder", "f"), ("nose_wheel", "f"),
    ("speedbrake", "f"), ("spoilers", "f"),
)
"""FGNetFDM's fields in order, with their struct codes."""

_STRUCT = struct.Struct(">" + "".join(code for _, code in FIELDS))
PACKET_BYTES = _STRUCT.size
_COUNTS = [int(code[:-1]) if len(code) > 1 else 1 for _, code in FIELDS]

REPLAY_COLUMNS = ("theta_deg", "phi_deg", "altitude_m", "cas_kts", "alpha_deg", "q_dps")
"""History columns a replay needs (an aircraft run's)."""
DEFAULT_RATE_HZ = 60.0
"""Replay packets a wall-clock second, at most."""
M_TO_FT = 1.0 / 0.3048


def encode_fdm(**values) -> bytes:
    """One FGNetFDM packet: the given fields (names of :data:`FIELDS`; arrays as sequences), the
    rest 0, the version 24."""
    values.setdefault("version", FDM_VERSION)
    flat = []
    for (name, code), count in zip(FIELDS, _COUNTS):
        value = values.pop(name, 0)
        if count == 1:
            flat.append(value)
        else:
            items = list(value) if value else []
            flat.extend(items + [0] * (count - len(items)))
    if values:
        raise PitchlabError(f"FGNetFDM has no field {sorted(values)[0]!r}")
    return _STRUCT.pack(*flat)


def decode_fdm(data: bytes) -> dict:
    """A packet as a dict of fields (arrays as tuples); PitchlabError for a wrong size or version."""
    if len(data) != PACKET_BYTES:
        raise PitchlabError(f"FGNetFDM packet of {len(data)} bytes; version {FDM_VERSION} is {PACKET_BYTES}")
    flat = _STRUCT.unpack(data)
    out, i = {}, 0
    for (name, _), count in zip(FIELDS, _COUNTS):
        out[name] = flat[i] if count == 1 else tuple(flat[i:i + count])
        i += count
    if out["version"] != FDM_VERSION:
        raise PitchlabError(f"FGNetFDM version {out['version']}; expected {FDM_VERSION}")
    return out


def read_replay_history(run_dir: Path) -> pd.DataFrame:
    """``RUN_DIR/history.csv`` (a ``pitchlab fly`` folder), checked to hold an aircraft's attitude
    and position columns; PitchlabError naming what is missing."""
    path = Path(run_dir) / "history.csv"
    if not path.is_file():
        raise PitchlabError(f"replay {run_dir}: no history.csv there (give a folder pitchlab fly wrote)")
    try:
        history = pd.read_csv(path, index_col="time_s")
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise PitchlabError(f"replay {path}: not a pitchlab history ({' '.join(str(exc).split())[:200]})") from None
    missing = [c for c in REPLAY_COLUMNS if c not in history.columns]
    if missing:
        raise PitchlabError(f"replay {path}: no column {missing[0]!r}; a replay needs an aircraft run's history "
                            f"({', '.join(REPLAY_COLUMNS)})")
    if len(history) < 2:
        raise PitchlabError(f"replay {path}: {len(history)} row(s); need at least 2")
    for name, values in (("time_s", history.index), *((c, history[c]) for c in REPLAY_COLUMNS)):
        raw = pd.Series(np.asarray(values))
        numbers = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(numbers))
        if bad.size:
            raise PitchlabError(f"replay {path}: column {name!r} row {bad[0] + 1} is {raw.iloc[bad[0]]!r}; every "
                                "value must be a finite number (a run that diverged cannot be replayed)")
    times = history.index.to_numpy(dtype=float)
    back = np.flatnonzero(np.diff(times) <= 0.0)
    if back.size or times[0] < 0.0 or times[-1] >= 2.0 ** 32:
        where = (f"row {back[0] + 2} goes from {times[back[0]]:g} to {times[back[0] + 1]:g} s" if back.size
                 else f"it runs from {times[0]:g} to {times[-1]:g} s")
        raise PitchlabError(f"replay {path}: time_s must increase from row to row, within 0 to 2^32 s; {where} "
                            "(a sitl session's history starts again at each SITL restart)")
    return history.astype({c: float for c in REPLAY_COLUMNS}).set_axis(pd.Index(times, name="time_s"))


def replay_packets(history: pd.DataFrame, latitude_deg: float = 0.0, longitude_deg: float = 0.0,
                   every: int = 1):
    """(time_s, packet) for every ``every``-th row of ``history``."""
    times = history.index.to_numpy(dtype=float)
    columns = {c: history[c].to_numpy(dtype=float) for c in REPLAY_COLUMNS}
    lat, lon = latitude_deg * DEG, longitude_deg * DEG
    for i in range(0, len(times), every):
        altitude = columns["altitude_m"][i]
        yield times[i], encode_fdm(
            longitude=lon, latitude=lat, altitude=altitude, agl=altitude,
            phi=columns["phi_deg"][i] * DEG, theta=columns["theta_deg"][i] * DEG,
            alpha=columns["alpha_deg"][i] * DEG, thetadot=columns["q_dps"][i] * DEG,
            vcas=columns["cas_kts"][i], cur_time=int(times[i]), visibility=10000.0)


def replay(history: pd.DataFrame, host: str, port: int, *, speed: float = 1.0, rate_hz: float = DEFAULT_RATE_HZ,
           latitude_deg: float = 0.0, longitude_deg: float = 0.0, bind: str = "127.0.0.1",
           pacer: Pacer | None = None, progress: Callable[[float], None] | None = None) -> dict:
    """Send ``history`` to FlightGear at ``host:port``, ``speed`` times the wall clock.

    At most ``rate_hz`` packets a wall-clock second (every n-th row); the sending socket binds
    ``bind`` (127.0.0.1 unless named). Returns what was sent: packets, rows, the pacing report.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise PitchlabError(f"replay rate {rate_hz!r} Hz: need a positive number")
    pacer = pacer or Pacer(speed)
    times = history.index.to_numpy(dtype=float)
    dt = float(times[1] - times[0])
    every = max(1, round(pacer.factor / (dt * rate_hz)))
    try:
        address = socket.gethostbyname(host)
    except (OSError, UnicodeError) as exc:
        raise PitchlabError(f"--flightgear {host}:{port}: cannot resolve {host!r}: {exc}") from None
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind((bind, 0))
        except OSError as exc:
            raise PitchlabError(f"replay: cannot bind {bind}: {exc.strerror or exc}") from None
        n = len(times)
        for t, packet in replay_packets(history, latitude_deg, longitude_deg, every):
            pacer.wait(t)
            try:
                sock.sendto(packet, (address, port))
            except ConnectionRefusedError:  # nothing listening yet is not an error for a viewer
                pass
            except OSError as exc:
                raise PitchlabError(f"replay: cannot send to {host}:{port} from {bind}: {exc.strerror or exc} "
                                    "(a FlightGear on another host needs --bind with an address that reaches it)"
                                    ) from None
            sent += 1
            if progress is not None and sent % 64 == 0:
                progress(min(1.0, sent * every / n))
    return {"packets": sent, "rows": len(times), "every": every, "realtime": pacer.report().as_dict()}
