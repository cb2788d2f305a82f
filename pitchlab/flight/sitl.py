"""pitchlab as ArduPilot's physics backend: the JSON SITL protocol, in lockstep.

ArduPilot SITL (``--model JSON:127.0.0.1``) sends, for every frame, a binary servo packet
(ArduPilot ``libraries/SITL/examples/JSON/readme.md``; little-endian, as SITL's packed struct on
x86 and ARM): ``uint16 magic`` (18458, or 29569 with 32 channels), ``uint16 frame_rate`` (Hz),
``uint32 frame_count``, ``uint16 pwm[16]`` (or ``[32]``), microseconds. The backend replies to
the sender with one JSON object, preceded and followed by a newline: ``timestamp`` (s, the
physics time), ``imu`` {``gyro`` (rad/s, body), ``accel_body`` (m/s^2, body specific force)},
``position`` (m, north-east-down), ``attitude`` (roll, pitch, yaw, rad), ``velocity``
(m/s, north-east-down), and ``airspeed`` (m/s, true).

Lockstep (:class:`SitlBackend`): a frame count one above the last is a new frame: the PWM
outputs are applied and JSBSim steps once, by ``1 / frame_rate``; the same count again re-sends
the last reply; a count below the last means SITL restarted: the aircraft is trimmed again
(a new session, time 0) and the frame flown. A gap (frames SITL sent that never arrived) is
counted as lost and flown as one step. A packet that is not a servo packet (wrong magic, short,
a frame rate outside :data:`MIN_RATE_HZ`-:data:`MAX_RATE_HZ`) is refused and logged; nothing is
sent back.

The aircraft profile's channel map (``[sitl.channels]``, :class:`pitchlab.plants.profiles.ChannelMap`)
says which output drives which control. The elevator goes through the thesis's channel with
ArduPilot in the controller's place: its normalised output (-1..1, positive trailing edge down,
ArduPilot's and JSBSim's sign) is the drive voltage U, -1 and 1 the plant's drive limit (the
voltage that saturates the servo amplifier), and the servo amplifier drives the DC servo, which
moves the elevator about its trim deflection against the hinge moment. The middle of the range
holds the trim; the deflection a PWM gives depends on dynamic pressure (the hinge moment
against the motor, as in the thesis's loop): ArduPilot's pitch loop closes around it. Aileron, rudder and throttle are written straight to JSBSim; the wing
leveler is off (ArduPilot flies the roll axis). The IMU's pitch rate is the thesis's MEMS gyro
sensing JSBSim's q, with the scenario's temperature and noise faults at their scenario times;
roll and yaw rates and the specific force are JSBSim's.

Position: north and east from the session's first latitude and longitude (a local flat
earth, radius :data:`EARTH_RADIUS_M`), down as minus the height above the ground under the
initial conditions, so ArduPilot's home is the ground below the trimmed aircraft.

A backend made with ``record=True`` keeps one row per frame it replied to (:data:`SITL_COLUMNS`
then the plant's columns, :meth:`SitlBackend.history`): what ArduPilot sent and what it was told,
for ``pitchlab sitl --out DIR``. A row holds about 21 floats (170 bytes): an hour at 400 Hz is
about 250 MB.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import time
from array import array
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd

from pitchlab.blocks.servo import DCServo
from pitchlab.blocks.transmitters import ServoAmplifier
from pitchlab.core import jsbsim_properties as P
from pitchlab.core.errors import PitchlabError
from pitchlab.core.units import FT, RAD_TO_DEG
from pitchlab.flight.live import LiveRun
from pitchlab.flight.run import _Transition, make_plant
from pitchlab.flight.scenarios import Scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.gyro.presets import make_gyro
from pitchlab.plants import plant_kind
from pitchlab.plants.base import TrimError
from pitchlab.plants.bench import BENCH, BenchParams

MAGIC_16 = 18458
MAGIC_32 = 29569
CHANNELS = {MAGIC_16: 16, MAGIC_32: 32}
_HEADER = struct.Struct("<HHI")
MIN_RATE_HZ = 20
"""Lowest frame rate flown: the longest step is 50 ms (ArduPlane's loop runs at 50 Hz, its
SITL frames faster: ``SIM_RATE_HZ``)."""
MAX_RATE_HZ = 10000
"""Highest frame rate flown: a step of 0.1 ms; above it a packet is refused as absurd."""
DEFAULT_PORT = 9002
EARTH_RADIUS_M = 6371008.8
"""Mean Earth radius (IUGG), m: the local flat earth of the reply's position."""
SITL_COLUMNS = ("session", "frame_count", "elevator_pwm_us", "drive_v", "servo_voltage_v", "servo_current_a",
                "servo_angle_deg", "servo_rate_dps", "theta_deg", "q_dps", "q_meas_dps", "gyro_temperature_K",
                "fault_temperature", "fault_noise")
"""A recorded session's columns before the plant's (docs/integration.md): the session (0, then one
more at each SITL restart), SITL's frame count, the elevator's PWM (us) and the drive voltage it
gives, the servo's voltage, current, angle and rate, the true attitude and pitch rate, the gyro's
reported rate (the reply's pitch rate) and temperature, and the two fault switches; indexed by
``time_s``, the reply's timestamp (each session starts again near 0)."""
_INTEGER_COLUMNS = ("session", "frame_count", "fault_temperature", "fault_noise")


class BadPacket(ValueError):
    """A packet that is not an ArduPilot servo packet; the message says why, ``reason`` in a
    word (``short``, ``magic``, ``size``, ``frame_rate``)."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class ServoPacket:
    """One decoded servo packet: frame rate (Hz), frame count, PWM outputs (us)."""

    frame_rate: int
    frame_count: int
    pwm: tuple


def decode_servo_packet(data: bytes) -> ServoPacket:
    """A servo packet; :class:`BadPacket` for a wrong magic, a wrong size or an absurd frame rate."""
    if len(data) < _HEADER.size:
        raise BadPacket("short", f"short packet: {len(data)} bytes, a servo packet has at least {_HEADER.size + 32}")
    magic, rate, count = _HEADER.unpack_from(data)
    n = CHANNELS.get(magic)
    if n is None:
        raise BadPacket("magic", f"wrong magic {magic}; allowed {MAGIC_16} (16 outputs) or {MAGIC_32} (32)")
    size = _HEADER.size + 2 * n
    if len(data) != size:
        raise BadPacket("size", f"packet of {len(data)} bytes; magic {magic} has {size}")
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise BadPacket("frame_rate", f"frame_rate {rate} Hz; allowed {MIN_RATE_HZ}-{MAX_RATE_HZ} Hz "
                        f"(steps of {1000 / MAX_RATE_HZ:g}-{1000 / MIN_RATE_HZ:g} ms)")
    return ServoPacket(rate, count, struct.unpack_from(f"<{n}H", data, _HEADER.size))


def encode_state(state: dict) -> bytes:
    """The reply: the JSON object between newlines (the same state, the same bytes)."""
    return ("\n" + json.dumps(state, separators=(",", ":"), allow_nan=False) + "\n").encode("ascii")


@dataclass
class SitlStats:
    """What the backend counted: frames flown, repeats answered, frames lost, restarts, refusals."""

    frames: int = 0
    repeated: int = 0
    lost: int = 0
    restarts: int = 0
    refused: dict = field(default_factory=dict)
    errors: int = 0

    def as_dict(self) -> dict:
        return {"frames": self.frames, "repeated": self.repeated, "lost": self.lost, "restarts": self.restarts,
                "refused": dict(self.refused), "errors": self.errors}


def check_sitl(scenario: Scenario, settings: RunSettings) -> None:
    """PitchlabError unless the plant has an aircraft (the bench has no JSBSim to fly)."""
    if not plant_kind(settings.plant).has_aircraft:
        raise PitchlabError(f"sitl: the {settings.plant} plant has no aircraft for ArduPilot to fly; use an "
                            "aircraft plant (--plant aircraft)")


class SitlBackend:
    """The aircraft, the elevator's servo channel and the gyro, stepped one frame per new servo packet.

    Parameters
    ----------
    scenario : Scenario
        Its aircraft, condition, gyro faults (initial values and events) are flown; its pitch
        command and duration are not (ArduPilot is the controller, SITL decides the length).
    settings : RunSettings
        Plant (an aircraft plant), gyro preset and seed.
    root : Path, optional
    bench : BenchParams
        The transmitters, amplifier and motor (the aircraft's servo is the bench's motor geared).
    log : callable, optional
        Given one line for every refusal, restart and lost frame.
    live : LiveRun, optional
        Its pacer holds frames to the wall clock (``--realtime``; a restart starts a new
        schedule); its FlightGear target is streamed by JSBSim (``--flightgear``).
    record : bool
        Keep a row for every frame replied to (:meth:`history`).
    """

    def __init__(self, scenario: Scenario, settings: RunSettings, root=None, bench: BenchParams = BENCH,
                 log: Callable[[str], None] | None = None, live: LiveRun | None = None, record: bool = False):
        check_sitl(scenario, settings)
        self.scenario, self.settings, self.bench = scenario, settings, bench
        self.log = log or (lambda line: None)
        self.live = live
        self.pacer = None if live is None else live.pacer
        self.root = root
        self.plant = make_plant(scenario, settings, root, None, bench)
        if live is not None:
            live.attach(self.plant)  # before the first trim, as a flight's
        self.profile = self.plant.profile
        self.stats = SitlStats()
        node = self.plant.node
        self._read = {name: node(name)[0] for name in (
            P.P_RAD_S, P.Q_RAD_S, P.R_RAD_S, P.PHI_RAD, P.THETA_RAD, P.PSI_RAD, P.LATITUDE_RAD, P.LONGITUDE_RAD,
            P.H_AGL_FT, P.V_NORTH_FPS, P.V_EAST_FPS, P.V_DOWN_FPS, P.VTRUE_FPS, *P.PILOT_ACCEL_FPS2)}
        self._direct = []
        self._servo_map = None
        for m in self.profile.sitl_channels:
            if m.control == P.SITL_SERVO_CONTROL:
                self._servo_map = m
            else:
                prop, low, high = P.SITL_DIRECT_CONTROLS[m.control]
                self._direct.append((m, node(prop)[1], low, high))
        self._faults = {name: node(name) for name in (P.FAULT_TEMPERATURE_ON, P.FAULT_TEMPERATURE_OFFSET_K,
                                                      P.FAULT_NOISE_ON, P.FAULT_NOISE_SCALE)}
        self._last_count = None
        self._last_reply = None
        self._dt = None
        self._rows = array("d") if record else None
        self._frame = ()  # what the last step applied: (elevator PWM, drive voltage, fault switches)
        self._untrimmed = None  # why the last trim failed: frames are refused until one succeeds
        try:
            self.retrim()
        except (TrimError, *self.plant.FAILURES) as exc:
            raise PitchlabError(f"sitl {scenario.name}: {_trim_failure(exc)}") from None

    # -- sessions -----------------------------------------------------------------------------
    def retrim(self) -> None:
        """Trim the aircraft again and start a new session at time 0 (SITL started or restarted)."""
        plant, settings, sc = self.plant, self.settings, self.scenario
        plant.engage(settings.seed)
        plant.node(self.profile.roll_engage_property)[1](0.0)  # ArduPilot flies the roll axis
        for name, value in sc.initial.items():
            plant.node(name)[1](value)
        self._events = [(ev.time_s, [(plant.node(s.prop), s) for s in ev.sets]) for ev in sc.events]
        self._events.append((math.inf, []))
        self._next_event = 0
        self._transitions = []
        servo_params, load = plant_kind(plant.name).servo_and_load(plant, self.bench)
        self.servo = DCServo(servo_params, load)
        self.amplifier = ServoAmplifier(self.bench.amplifier)
        self.gyro = make_gyro(settings.gyro_preset, seed=settings.seed)
        self.gyro.reset(0.0)
        self.gyro_q = self.gyro.output
        self.drive_limit_v = plant_kind(plant.name).drive_output_limit_v(sc, self.root, self.bench)
        self.time_s = 0.0
        self._origin = (self._read[P.LATITUDE_RAD](), self._read[P.LONGITUDE_RAD]())
        if self.pacer is not None:
            self.pacer.restart()

    # -- one packet ---------------------------------------------------------------------------
    def handle(self, data: bytes) -> bytes | None:
        """The reply to one datagram (None: refused, logged)."""
        try:
            packet = decode_servo_packet(data)
        except BadPacket as exc:
            self.stats.refused[exc.reason] = self.stats.refused.get(exc.reason, 0) + 1
            self.log(f"refused: {exc}")
            return None
        count, last = packet.frame_count, self._last_count
        if last is not None and count == last:
            if self._last_reply is None:  # that frame's state was not sent: nor is it now
                return None
            self.stats.repeated += 1
            return self._last_reply
        if last is not None and count < last:
            self.stats.restarts += 1
            self.log(f"frame_count went from {last} to {count}: SITL restarted; trimming again")
            try:
                self.retrim()
            except (TrimError, *self.plant.FAILURES) as exc:
                self._untrimmed = _trim_failure(exc)
                self.stats.errors += 1
                self.log(f"{self._untrimmed}; frames are refused until SITL restarts again")
            else:
                self._untrimmed = None
        if self._untrimmed is not None:
            self._last_count, self._last_reply = count, None
            return None
        if last is not None and count > last + 1:
            self.stats.lost += count - last - 1
            self.log(f"frames {last + 1}-{count - 1} never arrived; flying frame {count}")
        self._last_count = count
        self._step(packet)
        self.stats.frames += 1
        state = self.state()
        if not _finite(state):  # JSON has no NaN: SITL would stop on such a reply
            self._last_reply = None
            self.stats.errors += 1
            self.log(f"non-finite state at t = {self.time_s:g} s (the model diverged): not sent; "
                     "restart SITL to trim again")
            return None
        self._last_reply = encode_state(state)
        if self._rows is not None:
            self._keep_row(count, state)
        return self._last_reply

    def _keep_row(self, count: int, state: dict) -> None:
        gyro, servo = self.gyro, self.servo
        pwm_us, drive_v, temperature_on, noise_on = self._frame
        self._rows.extend((state["timestamp"], self.stats.restarts, count, pwm_us, drive_v, servo.voltage,
                           servo.current_a, servo.output * RAD_TO_DEG, servo.rate * RAD_TO_DEG,
                           state["attitude"][1] * RAD_TO_DEG, self._read[P.Q_RAD_S]() * RAD_TO_DEG,
                           self.gyro_q * RAD_TO_DEG, gyro.temperature_K, temperature_on, noise_on))
        self._rows.extend(self.plant.sample().raw)

    def history(self) -> pd.DataFrame:
        """The frames replied to, one row each, indexed by ``time_s`` (:data:`SITL_COLUMNS`, then
        the plant's ``EXTRA_COLUMNS`` in their units); empty unless made with ``record=True``."""
        extra = tuple(self.plant.EXTRA_COLUMNS)
        names = SITL_COLUMNS + extra
        rows = np.frombuffer(self._rows, dtype=float) if self._rows is not None else np.empty(0)
        table = rows.reshape(-1, 1 + len(names))
        columns = {name: table[:, i + 1].copy() for i, name in enumerate(names)}
        self.plant.convert_raw(columns)
        for name in _INTEGER_COLUMNS:
            columns[name] = columns[name].astype(np.int64)
        return pd.DataFrame(columns, index=pd.Index(table[:, 0].copy(), name="time_s"))

    def _step(self, packet: ServoPacket) -> None:
        dt = 1.0 / packet.frame_rate
        if dt != self._dt:
            self.plant.set_frame_dt(dt)
            self._dt = dt
        t = self.scenario.start_s + self.time_s
        if self.pacer is not None:
            self.pacer.wait(t)
        self._apply_events(t)
        pwm = packet.pwm
        for m, set_control, low, high in self._direct:
            set_control(low + (m.normalised(_pwm(pwm, m)) + 1.0) * 0.5 * (high - low))
        # the drive voltage: U > 0 moves the servo nose up, an output above the middle trailing edge down
        elevator_pwm_us = _pwm(pwm, self._servo_map)
        drive_v = -self.drive_limit_v * self._servo_map.normalised(elevator_pwm_us)
        sample = self.plant.sample()
        gyro = self.gyro
        on, offset = self._faults[P.FAULT_TEMPERATURE_ON][0]() >= 0.5, self._faults[P.FAULT_TEMPERATURE_OFFSET_K][0]()
        gyro.set_temperature(sample.ambient_K + offset if on else gyro.params.reference_temperature_K)
        noise_on = self._faults[P.FAULT_NOISE_ON][0]() >= 0.5
        gyro.set_noise(noise_on, self._faults[P.FAULT_NOISE_SCALE][0]())
        self._frame = (elevator_pwm_us, drive_v, float(on), float(noise_on))
        self.servo.load_stiffness = sample.load_stiffness
        angle = self.servo.step(dt, self.amplifier.step(dt, drive_v))
        try:
            self.plant.step(dt, angle, self.servo.rate)
        except self.plant.FAILURES as exc:
            self.stats.errors += 1
            self.log(f"JSBSim failed at t = {self.time_s:g} s: {str(exc).strip()}; restart SITL to trim again")
        self.gyro_q = gyro.step(dt, self._read[P.Q_RAD_S]())
        self.time_s += dt

    def _apply_events(self, t: float) -> None:
        eps = 1e-9 * max(1.0, abs(t))
        while self._events[self._next_event][0] <= t + eps:
            for (getter, setter), action in self._events[self._next_event][1]:
                target = getter() + action.value if action.delta else action.value
                if action.action == "step":
                    setter(target)
                else:
                    self._transitions.append(_Transition(setter, getter(), target, t, action.tc_s, action.action))
            self._next_event += 1
        if self._transitions:
            self._transitions = [tr for tr in self._transitions if not tr.update(t)]

    def state(self) -> dict:
        """The reply's JSON object for the current frame (SI units)."""
        r = self._read
        lat0, lon0 = self._origin
        north = (r[P.LATITUDE_RAD]() - lat0) * EARTH_RADIUS_M
        east = (r[P.LONGITUDE_RAD]() - lon0) * EARTH_RADIUS_M * math.cos(lat0)
        ax, ay, az = (r[name]() * FT for name in P.PILOT_ACCEL_FPS2)
        return {
            "timestamp": self.time_s,
            "imu": {"gyro": [r[P.P_RAD_S](), self.gyro_q, r[P.R_RAD_S]()],
                    "accel_body": [ax, ay, az]},
            "position": [north, east, -r[P.H_AGL_FT]() * FT],
            "attitude": [r[P.PHI_RAD](), r[P.THETA_RAD](), r[P.PSI_RAD]()],
            "velocity": [r[P.V_NORTH_FPS]() * FT, r[P.V_EAST_FPS]() * FT, r[P.V_DOWN_FPS]() * FT],
            "airspeed": r[P.VTRUE_FPS]() * FT,
        }


def _trim_failure(exc: Exception) -> str:
    """One line for a trim that failed (a TrimError says it all; JSBSim's errors are named)."""
    text = " ".join(str(exc).split())
    return text if isinstance(exc, TrimError) else f"JSBSim failed at the trim: {text}"


def _finite(value) -> bool:
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return math.isfinite(value)


def _pwm(pwm: tuple, m) -> float:
    return float(pwm[m.pwm_channel - 1]) if m.pwm_channel <= len(pwm) else 0.5 * sum(m.pwm_range_us)


def open_socket(host: str, port: int) -> socket.socket:
    """The backend's UDP socket, bound to ``host:port``; PitchlabError (one line) if it cannot be."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except (OSError, OverflowError) as exc:
        sock.close()
        why = getattr(exc, "strerror", None) or str(exc)
        raise PitchlabError(f"sitl: cannot listen on UDP {host}:{port}: {why}") from None
    return sock


def serve(backend: SitlBackend, sock: socket.socket, *, stop: Callable[[], bool] | None = None,
          max_frames: int | None = None, idle_timeout_s: float | None = None) -> SitlStats:
    """Answer servo packets on ``sock`` until ``stop()`` is true, ``max_frames`` frames are flown,
    or no packet came for ``idle_timeout_s`` (None: wait for ever; Ctrl-C ends it)."""
    sock.settimeout(0.2)
    last_packet = time.monotonic()
    while not (stop is not None and stop()):
        if max_frames is not None and backend.stats.frames >= max_frames:
            break
        try:
            data, peer = sock.recvfrom(4096)
        except TimeoutError:
            if idle_timeout_s is not None and time.monotonic() - last_packet > idle_timeout_s:
                break
            continue
        except ConnectionResetError:  # an ICMP refusal of an earlier reply (Windows): the peer went away
            continue
        last_packet = time.monotonic()
        reply = backend.handle(data)
        if reply is not None:
            try:
                sock.sendto(reply, peer)
            except OSError as exc:
                backend.log(f"could not reply to {peer[0]}:{peer[1]}: {exc.strerror or exc}")
    return backend.stats
