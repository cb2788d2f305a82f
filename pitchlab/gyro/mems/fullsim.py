"""Full time-domain simulation: the 3-DoF mechanics, drive, rate input and read-out.

The mechanical model of :mod:`.lumped`, ``M q'' + (C + W G) q' + K q = f cos(wd t)``, is
augmented with the drive oscillator ``[c, s]' = [-wd s, wd c]`` (c = cos wd t, s = sin wd t),
so that for a constant rate W the whole system is linear and autonomous::

    x = [q, q', c, s],   x' = A(W) x,   x[k + 1] = expm(A(W) dt) x[k]

exact for W piecewise constant on the fine grid (no integration error: the only errors are
round-off). ``dt`` is one drive period over ``samples_per_period`` (>= 40). Within a stretch
of constant W the states at every step are ``Phi^j x0``; the powers ``Phi^j`` are built by
doubling (log2 of the block length batched products) and applied in blocks, so the stepping
is vectorised and costs microseconds per thousand steps.

Read-out (:mod:`.readout`): the pick-off displacement ``y`` is demodulated against the drive
reference, ``p = y * 2 cos(wd t + phi_ref)``, and low-passed by the 2nd-order filter,
discretised with a first-order hold on the fine grid (the product is smooth at 40 samples a
period); the in-phase output times ``kappa`` is the reported rate, then the output stage.
The simulation starts in the periodic steady state for the initial rate (drive and sense
at their phasors, the low-pass settled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pitchlab.blocks.lti import scipy_expm as expm  # scipy's, loaded on first use
from pitchlab.gyro.mems.device import Device, PhysicalParams
from pitchlab.gyro.mems.lumped import LumpedModel, phasor_response

MIN_SAMPLES_PER_PERIOD = 40
_BLOCK = 1024


def system_matrix(model: LumpedModel, rate_rad_s: float) -> np.ndarray:
    """A(W) of the augmented state [q, q', c, s], shape (2n + 2, 2n + 2)."""
    n = model.n
    Minv = np.linalg.inv(model.M)
    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -Minv @ model.K
    A[n:2 * n, n:2 * n] = -Minv @ model.damping_with_rate(rate_rad_s)
    A[n:2 * n, 2 * n] = Minv @ model.drive_force
    wd = model.drive_frequency_rad_s
    A[2 * n, 2 * n + 1] = -wd
    A[2 * n + 1, 2 * n] = wd
    return A


def steady_state(model: LumpedModel, rate_rad_s: float, t_s: float = 0.0) -> np.ndarray:
    """The periodic steady state at time ``t_s`` for a constant rate (phasor solve)."""
    wd = model.drive_frequency_rad_s
    Z = phasor_response(model, wd, rate_rad_s)[0]
    e = np.exp(1j * wd * t_s)
    return np.concatenate([(Z * e).real, (1j * wd * Z * e).real, [math.cos(wd * t_s), math.sin(wd * t_s)]])


def matrix_powers(phi: np.ndarray, count: int) -> np.ndarray:
    """``P[j] = phi^j`` for j = 0..count, by doubling: P[m + j] = P[j] P[m]."""
    n = phi.shape[0]
    P = np.empty((count + 1, n, n))
    P[0] = np.eye(n)
    if count >= 1:
        P[1] = phi
    m = 1
    while m < count:
        k = min(m, count - m)
        P[m + 1:m + 1 + k] = P[1:1 + k] @ P[m]
        m += k
    return P


class MechanicalStepper:
    """Exact stepping of the augmented mechanics on a fixed fine step ``dt``."""

    def __init__(self, model: LumpedModel, dt: float, block: int = _BLOCK):
        self.model = model
        self.dt = float(dt)
        self.block = int(block)
        self._cache: dict[float, np.ndarray] = {}

    def powers(self, rate_rad_s: float, count: int) -> np.ndarray:
        key = float(rate_rad_s)
        P = self._cache.get(key)
        if P is None or P.shape[0] <= count:
            phi = expm(system_matrix(self.model, key) * self.dt)
            P = matrix_powers(phi, max(count, 1))
            if count == self.block:
                if len(self._cache) > 8:
                    self._cache.clear()
                self._cache[key] = P
        return P

    def run(self, x0: np.ndarray, segment_steps, segment_rates, rows) -> tuple[np.ndarray, np.ndarray]:
        """Advance through segments of constant rate; record ``rows`` of the state.

        Returns (recorded, x_end): ``recorded[k]`` holds the rows at step k = 0..N.
        """
        rows = list(rows)
        total = int(sum(segment_steps))
        out = np.empty((total + 1, len(rows)))
        x = np.asarray(x0, dtype=float).copy()
        out[0] = x[rows]
        k = 0
        for steps, rate in zip(segment_steps, segment_rates):
            steps = int(steps)
            if steps <= 0:
                continue
            P = self.powers(rate, min(steps, self.block) if steps < self.block else self.block)
            Prow = P[:, rows, :]
            left = steps
            while left > 0:
                c = min(left, P.shape[0] - 1)
                out[k + 1:k + 1 + c] = Prow[1:c + 1] @ x
                x = P[c] @ x
                k += c
                left -= c
        return out, x


@dataclass(frozen=True)
class FullResult:
    """Samples of a full simulation (every ``record_every`` fine steps).

    Attributes
    ----------
    time_s, rate_rad_s : numpy.ndarray
        Time and the held input rate (rad/s, as fed to the mechanics).
    drive_m, detect_m : numpy.ndarray
        Drive-coordinate and pick-off displacements, m.
    filtered_rad_s : numpy.ndarray
        Low-passed in-phase demodulator output, as a rate (before the output stage).
    output_rad_s : numpy.ndarray
        Reported rate after the output stage.
    dt_s : float
        Fine step.
    """

    time_s: np.ndarray
    rate_rad_s: np.ndarray
    drive_m: np.ndarray
    detect_m: np.ndarray
    filtered_rad_s: np.ndarray
    output_rad_s: np.ndarray
    dt_s: float


def fine_step(params_or_device, samples_per_period: int = MIN_SAMPLES_PER_PERIOD) -> float:
    """The fine step: one drive period over ``samples_per_period``, s."""
    device = params_or_device if isinstance(params_or_device, Device) else Device(params_or_device)
    if samples_per_period < MIN_SAMPLES_PER_PERIOD:
        raise ValueError(f"samples_per_period must be at least {MIN_SAMPLES_PER_PERIOD}")
    return 2.0 * math.pi / device.reference.wd / samples_per_period


def simulate(params: PhysicalParams | Device, duration_s: float, rate_times_s, rate_values_rad_s,
             temperature_K: float | None = None, samples_per_period: int = MIN_SAMPLES_PER_PERIOD,
             record_every: int = 1, offset_rad_s: float = 0.0) -> FullResult:
    """Simulate the full device.

    Parameters
    ----------
    params : PhysicalParams or Device
    duration_s : float
    rate_times_s, rate_values_rad_s : array_like
        Piecewise-constant rate: ``rate_values[i]`` from ``rate_times[i]`` (rounded to the
        fine grid) to the next time; ``rate_times[0]`` must be 0.
    temperature_K : float, optional
        Device temperature throughout (default T0); the read-out keeps its T0 calibration.
    samples_per_period : int
        Fine steps per drive period (>= 40).
    record_every : int
        Record every this many fine steps.
    offset_rad_s : float
        Turn-on offset added by the output stage.
    """
    device = params if isinstance(params, Device) else Device(params)
    T = device.params.reference_temperature_K if temperature_K is None else float(temperature_K)
    op = device.at(T)
    model = op.model
    dt = fine_step(device, samples_per_period)
    n_steps = int(round(duration_s / dt))
    times = np.asarray(rate_times_s, dtype=float)
    values = np.asarray(rate_values_rad_s, dtype=float)
    if times.size == 0 or times[0] != 0.0 or np.any(np.diff(times) < 0):
        raise ValueError("rate_times_s must start at 0 and not decrease")
    edges = np.minimum(np.round(times / dt).astype(np.int64), n_steps)
    edges = np.append(edges, n_steps)
    seg_steps = np.diff(edges)
    x0 = steady_state(model, float(values[0]))
    stepper = MechanicalStepper(model, dt)
    rows = [model.drive_index, model.detect_index]
    rec, _ = stepper.run(x0, seg_steps, values, rows)
    k = np.arange(n_steps + 1)
    t = k * dt
    cal = device.calibration
    kappa = abs(cal.kappa_per_m)
    product = kappa * rec[:, 1] * 2.0 * np.cos(op.wd * t + cal.phi_ref_rad)
    filtered = _lowpass(device, product, dt, u0=_settled(op, float(values[0])))
    held = np.repeat(values, np.maximum(seg_steps, 0))
    held = np.append(held, values[-1] if held.size == 0 else held[-1])[: n_steps + 1]
    sel = slice(0, n_steps + 1, int(record_every))
    stage = device.output_stage(offset_rad_s)
    return FullResult(time_s=t[sel], rate_rad_s=held[sel], drive_m=rec[sel, 0], detect_m=rec[sel, 1],
                      filtered_rad_s=filtered[sel], output_rad_s=stage.apply_array(filtered[sel]), dt_s=dt)


def _settled(op, rate_rad_s: float) -> float:
    """In-phase demodulator output of the steady state at a constant rate (rad/s)."""
    Y = op.H_wd * (op.Fc * rate_rad_s + op.Fq)
    return float((op.calibration.kappa_per_m * Y).real)


def _lowpass(device: Device, u: np.ndarray, dt: float, u0: float) -> np.ndarray:
    """The read-out low-pass on the fine grid, first-order hold, settled on ``u0``."""
    # imported here: a measured start-up cost, scipy.signal is 1.05 s of pitchlab.cli's 1.96 s
    from scipy.signal import cont2discrete, lfilter, lfilter_zi, ss2tf

    A, B, C = device.params.readout.lowpass_state_space()
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, np.zeros((1, 1))), dt, method="foh")
    b, a = ss2tf(Ad, Bd, Cd, Dd)
    b = np.asarray(b).ravel()
    zi = lfilter_zi(b, a) * u0
    y, _ = lfilter(b, a, u, zi=zi)
    return y


def step_input(t_step_s: float, rate_rad_s: float, rate0_rad_s: float = 0.0) -> tuple[list, list]:
    """(times, values) of a rate step at ``t_step_s``."""
    return [0.0, t_step_s], [rate0_rad_s, rate_rad_s]
