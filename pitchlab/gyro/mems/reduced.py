"""The reduced, in-loop gyroscope: the complex envelope of the sense mode, stepped at the frame rate.

Derived from the same design as the full simulation (:mod:`.device`): the drive is held at
its steady phasor (quasi-static; the drive settles in ``2 Q / w`` = 5 ms in air), and the
sense mode is carried as its slow complex envelope ``Yh`` (rate units)::

    Yh' = lam Yh + beta W + gamma          (lam = p - j wd: the exact slow pole)
    u   = Re(Yh) + d_c W + d_q             (in-phase demodulator output, rad/s)
    z'' + 2 zeta wn z' + wn^2 z = wn^2 u   (read-out low-pass)
    output = output_stage(z)

with W the input rate after the rate-referred noise and the turn-on scale-factor draw
(:mod:`.faults`). The whole linear part is discretised exactly for W held over the step
(zero-order hold), in closed form: the mode's response is ``e^(lam t)``, the low-pass's
response to it follows from its transfer function at ``lam``, the rest is the low-pass's
own ZOH. Temperature acts through the design: E(T) moves the sense pole, the drive phasor
and the quadrature force; the read-out keeps its T0 calibration.

Cost: :meth:`ReducedGyro.step` is pure-Python scalar arithmetic on precomputed coefficients
(about 1-2 us); normal deviates come in blocks. Coefficients are recomputed, in closed form
(about 20 us), when ``dt`` changes or the temperature moves by 0.1 K or more (6 ppm of
scale factor in the thesis preset: far below its noise, and a frame-rate saving).
"""

from __future__ import annotations

import cmath
import math

import numpy as np

from pitchlab.blocks.lti import zoh
from pitchlab.core.units import DEG, DEG_PER_HOUR
from pitchlab.gyro.mems.device import Device, PhysicalParams
from pitchlab.gyro.mems.faults import FLICKER_PROCESSES
from pitchlab.gyro.mems.lumped import stiffness_scale

_BLOCK_STEPS = 1024
"""Steps of noise drawn at once."""


def envelope_closed_form(device: Device, temperature_K: float) -> tuple[complex, complex, complex, float, float]:
    """(lam, beta, gamma, d_c, d_q) of the 2dof-drive topology in closed form (pure Python).

    The same quantities as :meth:`.device.OperatingPoint.envelope`, without numpy: Cramer's
    rule for the 2x2 drive block and the two poles of the 1-DoF sense mode.
    """
    p = device.params
    d = p.design
    ref = device.reference
    model0 = ref.model
    s = stiffness_scale(d, temperature_K)
    K0, M, C = model0.K.tolist(), model0.M.tolist(), model0.C.tolist()
    s0 = stiffness_scale(d, model0.temperature_K)
    f = s / s0
    wd = float(ref.wd)
    w2 = wd * wd
    a11 = complex(K0[0][0] * f - M[0][0] * w2, wd * C[0][0])
    a22 = complex(K0[1][1] * f - M[1][1] * w2, wd * C[1][1])
    k12 = K0[0][1] * f
    X2 = -k12 * d.drive_force_N / (a11 * a22 - k12 * k12)
    m2 = M[2][2]
    c2 = C[2][2]
    k2 = K0[2][2] * f
    kq = K0[1][2] * f
    Fc = -1j * wd * 2.0 * m2 * X2
    Fq = -kq * X2
    sigma = c2 / (2.0 * m2)
    wdamp = cmath.sqrt(k2 / m2 - sigma * sigma)
    p1, p2 = -sigma + 1j * wdamp, -sigma - 1j * wdamp
    R1 = 1.0 / (m2 * (p1 - p2))
    R2 = -R1
    kc = complex(device.calibration.kappa_per_m)
    D = R2 / (1j * wd - p2)
    return (p1 - 1j * wd, kc * R1 * Fc, kc * R1 * Fq, float((kc * D * Fc).real), float((kc * D * Fq).real))


def _discrete_one_mode(lam: complex, beta: complex, gamma: complex, d_c: float, d_q: float,
                       lpf: tuple, dt: float) -> tuple:
    """Exact ZOH step of [Re Yh, Im Yh, z, z'] for inputs [W, 1], as a 4x6 row-major tuple."""
    wn, zeta, phi, gam = lpf
    e = cmath.exp(lam * dt)
    il = 1.0 / lam
    HL = wn * wn / (lam * lam + 2.0 * zeta * wn * lam + wn * wn)
    rows = [[0.0] * 6 for _ in range(4)]
    for j in range(6):
        yr, yi, z1, z2, w, one = (1.0 if i == j else 0.0 for i in range(6))
        v = beta * w + gamma * one
        A0 = complex(yr, yi) + v * il
        Y1 = e * A0 - v * il
        uc = -(v * il).real + d_c * w + d_q * one
        P0 = A0 * HL
        P1 = P0 * e
        h1, h2 = z1 - P0.real, z2 - (P0 * lam).real
        zn1 = phi[0][0] * h1 + phi[0][1] * h2 + P1.real + gam[0] * uc
        zn2 = phi[1][0] * h1 + phi[1][1] * h2 + (P1 * lam).real + gam[1] * uc
        for i, value in enumerate((Y1.real, Y1.imag, zn1, zn2)):
            rows[i][j] = value
    return tuple(float(x) for row in rows for x in row)


class ReducedGyro:
    """The in-loop physical gyro: true rate in, reported rate out, both rad/s.

    Same interface as :class:`pitchlab.gyro.model.MemsGyro`: :meth:`reset`, :meth:`step`,
    :meth:`set_temperature`, :meth:`set_noise`, and ``output``, ``temperature_K``, ``params``.

    Parameters
    ----------
    params : PhysicalParams
    seed : int
        Seeds every random draw (turn-on draws and the noise stream), through
        ``numpy.random.SeedSequence(seed).spawn(2)``.
    """

    TEMPERATURE_RESOLUTION_K = 0.1
    """Temperature changes smaller than this keep the coefficients."""

    def __init__(self, params: PhysicalParams, seed: int = 0, device: Device | None = None):
        self.device = device if device is not None else Device(params)
        self.params = self.device.params
        self.seed = int(seed)
        self._turn_on_seed, self._noise_seed = np.random.SeedSequence(self.seed).spawn(2)
        f = self.params.faults
        self._gm_tc = f.gm_correlation_time_s
        self._gm_scale_sigma = f.gm_scale_sigma
        self._gm_add_sigma = f.gm_sigma_dps * DEG
        self._white_density = f.white_density_dph_rthz * DEG_PER_HOUR
        self._bi = f.has_bias_instability
        self._bi_sigma = f.bias_instability_sigma_dph * DEG_PER_HOUR
        self._bi_tc = f.bias_instability_correlation_s
        self._draws = 3 + (FLICKER_PROCESSES if self._bi else 0)
        self._bi_tcs = [self._bi_tc / 10.0 ** i for i in range(FLICKER_PROCESSES)]
        self._one_mode = (self.params.design.topology == "2dof-drive"
                          and int(np.count_nonzero(self.device.reference.modes.slow)) == 1)
        self._n_modes = int(np.count_nonzero(self.device.reference.modes.slow))
        self._dt = None
        self._coef_T = math.nan
        self.temperature_K = math.nan
        # read every frame: an instance attribute is a cheaper read than a class attribute
        self._resolution_K = self.TEMPERATURE_RESOLUTION_K
        self.reset()

    # -- coefficients ---------------------------------------------------------------------
    def _envelope(self, T: float):
        if self._one_mode:
            return envelope_closed_form(self.device, T)
        env = self.device.at(T).envelope()
        return env["lam"], env["beta"], env["gamma"], env["d_c"], env["d_q"]

    def _set_dt(self, dt: float) -> None:
        ro = self.params.readout
        A, B, _ = ro.lowpass_state_space()
        phi, gam = zoh(A, B, dt)
        wn = 2.0 * math.pi * ro.lowpass_Hz
        self._lpf = (wn, ro.lowpass_damping, phi.tolist(), gam[:, 0].tolist())
        self._dt = dt
        r = math.exp(-dt / self._gm_tc)
        self._gm_phi = r
        self._gm_ws = self._gm_scale_sigma * math.sqrt(1.0 - r * r)
        self._gm_wa = self._gm_add_sigma * math.sqrt(1.0 - r * r)
        self._white_sigma = self._white_density / math.sqrt(dt)
        rb = [math.exp(-dt / tc) for tc in self._bi_tcs]
        self._bi_phi = rb
        self._bi_w = [self._bi_sigma * math.sqrt(1.0 - r * r) for r in rb]
        self._coefficients()

    def _coefficients(self) -> None:
        """Discrete coefficients at the current dt and temperature."""
        T = self.temperature_K
        self._coef_T = T
        if self._dt is None:
            self._pack()
            return
        lam, beta, gamma, d_c, d_q = self._envelope(T)
        if self._one_mode:
            self._coef = _discrete_one_mode(complex(lam), complex(beta), complex(gamma), d_c, d_q,
                                            self._lpf, self._dt)
        else:
            self._phi, self._gam = self._matrices(np.atleast_1d(lam), np.atleast_1d(beta),
                                                  np.atleast_1d(gamma), d_c, d_q)
        self._pack()

    def _continuous(self, lam, beta, gamma, d_c, d_q):
        """Real state-space (A, B) of [Re Yh_i, Im Yh_i ..., z, z'] with inputs [W, 1]."""
        n = len(lam)
        ro = self.params.readout
        wn = 2.0 * math.pi * ro.lowpass_Hz
        A = np.zeros((2 * n + 2, 2 * n + 2))
        B = np.zeros((2 * n + 2, 2))
        for i in range(n):
            l = lam[i]
            A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[l.real, -l.imag], [l.imag, l.real]]
            B[2 * i:2 * i + 2, 0] = [beta[i].real, beta[i].imag]
            B[2 * i:2 * i + 2, 1] = [gamma[i].real, gamma[i].imag]
            A[2 * n + 1, 2 * i] = wn * wn
        A[2 * n, 2 * n + 1] = 1.0
        A[2 * n + 1, 2 * n] = -wn * wn
        A[2 * n + 1, 2 * n + 1] = -2.0 * ro.lowpass_damping * wn
        B[2 * n + 1, :] = [wn * wn * d_c, wn * wn * d_q]
        return A, B

    def _matrices(self, lam, beta, gamma, d_c, d_q):
        A, B = self._continuous(lam, beta, gamma, d_c, d_q)
        phi, gam = zoh(A, B, self._dt)
        return phi, gam

    def small_signal(self, temperature_K: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The continuous small-signal model from the true rate to the reported rate, both rad/s.

        The linear part of :meth:`step` (the sense envelope and the read-out low-pass, states
        ``[Re Yh_i, Im Yh_i ..., z, z']``) with the turn-on scale-factor draw on its input and
        the output stage's slope at zero rate on its output: the mean of the asymmetric gains
        ``1 +- a`` (the slope is ``1 + a`` above zero and ``1 - a`` below). The cubic term,
        the offset, saturation and quantisation have no first-order part at zero rate; noise is
        left out. :meth:`step` discretises this model exactly for the rate held over a frame
        (zero-order hold) and reports the state after the frame.

        Parameters
        ----------
        temperature_K : float, optional
            Device temperature, K (default the calibration temperature T0).

        Returns
        -------
        A, B, C, D : numpy.ndarray
            ``x' = A x + B w``, ``y = C x + D w``, w the true rate (rad/s), y the reported rate.
        """
        T = self.params.reference_temperature_K if temperature_K is None else temperature_K
        lam, beta, gamma, d_c, d_q = self._envelope(T)
        A, B = self._continuous(np.atleast_1d(lam), np.atleast_1d(beta), np.atleast_1d(gamma), d_c, d_q)
        slope = 0.5 * (self._asym_p + self._asym_n)
        C = np.zeros((1, A.shape[0]))
        C[0, -2] = slope
        return A, B[:, :1] * self._sf_turn_on, C, np.zeros((1, 1))

    # -- operating conditions -------------------------------------------------------------
    def set_temperature(self, temperature_K: float) -> None:
        """Set the device temperature, K; coefficients follow when it moves by 0.1 K or more."""
        if not abs(temperature_K - self.temperature_K) < self._resolution_K:
            self.temperature_K = float(temperature_K)
            self._coefficients()

    def set_noise(self, on: bool, scale: float = 1.0) -> None:
        """Switch the noise fault on or off; ``scale`` multiplies every noise amplitude."""
        self._noise_gain = float(scale) if on else 0.0
        self._pack()

    # -- block interface ------------------------------------------------------------------
    def reset(self, initial_rate: float = 0.0) -> None:
        """Turn-on state: draws restarted from the seed, T0, noise off, read-out settled on
        ``initial_rate`` (rad/s)."""
        p = self.params
        f = p.faults
        rng = np.random.default_rng(self._turn_on_seed)
        draws = rng.standard_normal(2)
        self._sf_turn_on = 1.0 + f.scale_factor_repeatability_ppm * 1e-6 * float(draws[0])
        offset = f.bias_repeatability_dph * DEG_PER_HOUR * float(draws[1])
        stage = self.device.output_stage(offset)
        self.output_stage = stage
        self._asym_p = 1.0 + stage.asymmetry
        self._asym_n = 1.0 - stage.asymmetry
        self._cubic = stage.cubic_per_rad2_s2
        self._offset = stage.offset_rad_s
        self._range = stage.range_rad_s
        self._quantum = stage.quantum_rad_s
        self._noise_rng = np.random.default_rng(self._noise_seed)
        self._buf: list[float] = []
        self._buflen = 0
        self._k = 0
        self._noise_gain = 0.0
        # stationary start of the Gauss-Markov processes (first draws of the noise stream)
        first = self._noise_rng.standard_normal(2 + FLICKER_PROCESSES)
        ns = self._gm_scale_sigma * float(first[0])
        na = self._gm_add_sigma * float(first[1])
        self._nb = [self._bi_sigma * float(x) for x in first[2:]]
        w0 = initial_rate * self._sf_turn_on
        lam, beta, gamma, d_c, d_q = self._envelope(p.reference_temperature_K)
        lam, beta, gamma = np.atleast_1d(lam), np.atleast_1d(beta), np.atleast_1d(gamma)
        Y = -(beta * w0 + gamma) / lam
        u = float(np.sum(Y.real)) + d_c * w0 + d_q
        self._s = [ns, na, float(Y[0].real), float(Y[0].imag), u, 0.0]
        self._x = [v for y in Y for v in (float(y.real), float(y.imag))] + [u, 0.0]
        self.temperature_K = math.nan
        self.set_temperature(p.reference_temperature_K)
        self.output = self._stage(u)

    def _stage(self, y: float) -> float:
        y = y * self._asym_p if y >= 0.0 else y * self._asym_n
        y = y + self._cubic * y * y * y + self._offset
        if y > self._range:
            y = self._range
        elif y < -self._range:
            y = -self._range
        if self._quantum > 0.0:
            y = self._quantum * round(y / self._quantum)
        return y

    def _refill(self) -> None:
        self._buf = self._noise_rng.standard_normal(_BLOCK_STEPS * self._draws).tolist()
        self._buflen = len(self._buf)
        self._k = 0

    def effective_rate(self, dt: float, u: float) -> float:
        """Advance only the noise by ``dt`` and return the rate the sense mode sees (rad/s).

        The same arithmetic as :meth:`step`; for the full simulation's noisy runs.
        """
        if dt != self._dt:
            self._set_dt(dt)
        if self._k >= self._buflen:
            self._refill()
        b, k = self._buf, self._k
        s = self._s
        ns = self._gm_phi * s[0] + self._gm_ws * b[k]
        na = self._gm_phi * s[1] + self._gm_wa * b[k + 1]
        n = na + self._white_sigma * b[k + 2]
        if self._bi:
            nb = self._nb
            for i in range(FLICKER_PROCESSES):
                nb[i] = self._bi_phi[i] * nb[i] + self._bi_w[i] * b[k + 3 + i]
                n += nb[i]
        s[0], s[1], self._k = ns, na, k + self._draws
        g = self._noise_gain
        return u * self._sf_turn_on * (1.0 + g * ns) + g * n

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` s with true rate ``u`` (rad/s); return the reported rate (rad/s).

        (Replaced per instance by the fastest variant for the parameter set: see :meth:`_pack`.)
        """
        self._set_dt(dt)
        return self.__dict__["step"](dt, u)

    def _pack(self) -> None:
        """Gather the per-step constants in one tuple and pick the step variant."""
        if self._dt is None:
            self.step = self._step_first
            return
        if not self._one_mode:
            self.step = self._step_general
            return
        c = self._coef
        self._c = ((self._gm_phi, self._gm_ws, self._gm_wa, self._white_sigma, self._sf_turn_on,
                    self._noise_gain) + tuple(c[0:2]) + tuple(c[4:8]) + tuple(c[10:]) + (self._range,))
        plain = (self._asym_p == 1.0 and self._cubic == 0.0 and self._offset == 0.0
                 and self._quantum == 0.0 and not self._bi)
        self.step = self._step_plain if plain else self._step_full

    def _step_first(self, dt: float, u: float) -> float:
        # also reached through a bound method cached before the first step: dispatch only
        if dt != self._dt:
            self._set_dt(dt)
        return self.__dict__["step"](dt, u)

    def _step_plain(self, dt: float, u: float) -> float:
        if dt != self._dt:
            self._set_dt(dt)
            return self.__dict__["step"](dt, u)
        k = self._k
        if k >= self._buflen:
            self._refill()
            k = 0
        b = self._buf
        (phi, ws, wa, sw, sf, g, a0, a1, a4, a5, b0, b1, b4, b5,
         c0, c1, c2, c3, c4, c5, e0, e1, e2, e3, e4, e5, lim) = self._c
        ns, na, yr, yi, z1, z2 = self._s
        ns = phi * ns + ws * b[k]
        na = phi * na + wa * b[k + 1]
        self._k = k + 3
        w = u * sf * (1.0 + g * ns) + g * (na + sw * b[k + 2])
        z = c0 * yr + c1 * yi + c2 * z1 + c3 * z2 + c4 * w + c5
        self._s = [ns, na, a0 * yr + a1 * yi + a4 * w + a5, b0 * yr + b1 * yi + b4 * w + b5,
                   z, e0 * yr + e1 * yi + e2 * z1 + e3 * z2 + e4 * w + e5]
        if z > lim:
            z = lim
        elif z < -lim:
            z = -lim
        self.output = z
        return z

    def _step_full(self, dt: float, u: float) -> float:
        if dt != self._dt:
            self._set_dt(dt)
            return self.__dict__["step"](dt, u)
        k = self._k
        if k >= self._buflen:
            self._refill()
            k = 0
        b = self._buf
        (phi, ws, wa, sw, sf, g, a0, a1, a4, a5, b0, b1, b4, b5,
         c0, c1, c2, c3, c4, c5, e0, e1, e2, e3, e4, e5, lim) = self._c
        ns, na, yr, yi, z1, z2 = self._s
        ns = phi * ns + ws * b[k]
        na = phi * na + wa * b[k + 1]
        n = na + sw * b[k + 2]
        if self._bi:
            nb = self._nb
            for i in range(FLICKER_PROCESSES):
                nb[i] = self._bi_phi[i] * nb[i] + self._bi_w[i] * b[k + 3 + i]
                n += nb[i]
        self._k = k + self._draws
        w = u * sf * (1.0 + g * ns) + g * n
        z = c0 * yr + c1 * yi + c2 * z1 + c3 * z2 + c4 * w + c5
        self._s = [ns, na, a0 * yr + a1 * yi + a4 * w + a5, b0 * yr + b1 * yi + b4 * w + b5,
                   z, e0 * yr + e1 * yi + e2 * z1 + e3 * z2 + e4 * w + e5]
        y = z * self._asym_p if z >= 0.0 else z * self._asym_n
        y = y + self._cubic * y * y * y + self._offset
        if y > lim:
            y = lim
        elif y < -lim:
            y = -lim
        q = self._quantum
        if q > 0.0:
            y = q * round(y / q)
        self.output = y
        return y

    def _step_general(self, dt: float, u: float) -> float:
        w = self.effective_rate(dt, u)
        x = np.asarray(self._x)
        x = self._phi @ x + self._gam @ np.array([w, 1.0])
        self._x = x.tolist()
        self.output = self._stage(self._x[-2])
        return self.output

    @property
    def filtered_rate(self) -> float:
        """The low-pass output before the output stage, rad/s."""
        return self._s[4] if self._one_mode else self._x[-2]
