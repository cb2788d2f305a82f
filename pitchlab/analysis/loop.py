"""The pitch channel linearised about the trim, as the sampled loop that flies.

Pure numerics: the blocks' matrices in, python-control discrete-time systems (sample time the
frame, ``dt``) out. Every block is described as :func:`pitchlab.flight.run.simulate` steps it, frame
``k`` by frame ``k``:

1. the plant's sample ``(theta[k], q[k])``;
2. the sensor: in the ``feedback`` placement the gyro steps with the rate ``q[k]`` held over
   the frame (exact zero-order hold of its small-signal model,
   :meth:`pitchlab.gyro.mems.reduced.ReducedGyro.small_signal`) and reports the state after the
   frame, ``g[k]``; the gyro control unit integrates it, ``theta_m[k] = theta_m[k-1] + dt g[k]``.
   In the ``reference`` placement ``theta_m[k] = theta[k]`` and the gyro is on the command path
   instead;
3. the transmitters and the junction: ``e[k] = Ktr theta_ref[k] - Ktr theta_m[k]`` (V);
4. the controller: :class:`~pitchlab.controllers.small_signal.SmallSignal`'s PID as
   :class:`pitchlab.controllers.pid.PIDController` steps it, the integral by backward
   rectangles and the derivative filter by backward Euler,
   ``C(z) = kp + ki T z/(z - 1) + kd (z - 1)/((Tf + T) z - Tf)``, T the controller's period.
   A controller updated every ``m`` frames (``controller_rate_hz``) holds its output for ``m``
   frames: it is described as ``C(z^m)`` (its law at T = m dt) times the hold's average over
   the frame, ``(1 + z^-1 + ... + z^-(m-1)) / m``, the sample-and-hold's fundamental (the
   aliases it also makes are left out; m = 1, the default, is exact);
5. the amplifier: ``Va[k] = Ksa U[k]`` (the supply's clip does not act in small signals);
6. the DC servo with the hinge stiffness at the trim's dynamic pressure, stepped by its exact
   zero-order hold (:func:`pitchlab.blocks.servo.state_space`, :func:`pitchlab.blocks.lti.zoh`), to the
   angle ``s[k+1]`` at the frame's end (its current and rate limits do not act in small
   signals; the bench's dry friction has no first-order part and is left out);
7. the plant steps with ``s[k+1]``: on the bench the attitude *is* the servo angle,
   ``theta[k+1] = s[k+1]``; in the aircraft JSBSim integrates the derivatives of the previous
   frame (:mod:`.linearise`), ``x[k+1] = x[k] + dt sum_j beta_j f[k-j]``, ``f[k] = A x[k] + b
   s[k]``, with each state's own ``beta`` (rectangular Euler for the rotational states,
   Adams-Bashforth 2 and 3 for the translational rates and positions in c172x).

The broken loop at the servo input is ``L(z) = Ksa C(z) Ktr M(z)``, with ``M`` the servo,
plant and sensor from ``Va`` to ``theta_m``; the loop closes with negative feedback. Frequency
responses are evaluated at ``z = exp(j omega dt)``, up to the frame's Nyquist frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pitchlab.blocks.lti import zoh


@dataclass(frozen=True)
class Airframe:
    """The aircraft's longitudinal linear model from the servo angle.

    Attributes
    ----------
    a : numpy.ndarray
        ``(n, n)`` state matrix, SI, 1/s.
    b : numpy.ndarray
        ``(n,)`` input column per servo angle (rad, nose up positive), SI.
    theta_index, q_index : int
        The pitch attitude (rad) and pitch rate (rad/s) among the states.
    integrators : tuple of tuple of float
        Per state, JSBSim's ``beta_j`` (:data:`.linearise.INTEGRATOR_COEFFICIENTS`).
    state_names : tuple of str
    """

    a: np.ndarray
    b: np.ndarray
    theta_index: int
    q_index: int
    integrators: tuple
    state_names: tuple = ()


@dataclass(frozen=True)
class LinearChannel:
    """The channel's blocks about the trim, as they fly.

    Attributes
    ----------
    dt : float
        Frame, s.
    servo_a, servo_b : numpy.ndarray
        The DC servo's continuous (A, B) with the load stiffness (:func:`pitchlab.blocks.servo.state_space`),
        states ``[ia, theta_m, omega_m]``, input Va (V).
    gear_ratio : float
        N: output angle = theta_m / N, output rate = omega_m / N.
    gyro : tuple of numpy.ndarray
        The gyro's continuous small-signal (A, B, C, D) from the true rate to the reported rate.
    placement : {"feedback", "reference"}
    ktr_pitch_v_per_rad, ktr_followup_v_per_rad : float
        The transmitters' gains, V/rad.
    ksa : float
        The amplifier's gain, V/V.
    controller : SmallSignal
        The controller's small-signal PID.
    controller_every : int
        Frames per controller update.
    airframe : Airframe or None
        None on the bench (the attitude is the servo angle).
    """

    dt: float
    servo_a: np.ndarray
    servo_b: np.ndarray
    gear_ratio: float
    gyro: tuple
    placement: str
    ktr_pitch_v_per_rad: float
    ktr_followup_v_per_rad: float
    ksa: float
    controller: object
    controller_every: int = 1
    airframe: Airframe | None = None
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)
    # init=False: dataclasses.replace() (a channel with another controller) starts an empty cache

    # -- blocks as (A, B, C, D) discrete at the frame ----------------------------------------------
    def plant(self) -> tuple:
        """Servo and plant from ``Va[k]`` to ``[theta[k], q[k]]`` (no feedthrough)."""
        phi, gam = zoh(self.servo_a, self.servo_b, self.dt)
        n_s = phi.shape[0]
        angle = np.zeros((1, n_s))
        angle[0, 1] = 1.0 / self.gear_ratio
        rate = np.zeros((1, n_s))
        rate[0, 2] = 1.0 / self.gear_ratio
        if self.airframe is None:
            return phi, gam, np.vstack([angle, rate]), np.zeros((2, 1))
        af = self.airframe
        n = af.a.shape[0]
        order = max(len(c) for c in af.integrators)
        betas = np.zeros((order, n))
        for i, coefficients in enumerate(af.integrators):
            betas[:len(coefficients), i] = coefficients
        # state [xs, x, f[k-1], ..., f[k-order+1]]; f[k] = A x + b angle xs
        size = n_s + n * order
        a = np.zeros((size, size))
        b = np.zeros((size, 1))
        f_now = np.zeros((n, size))
        f_now[:, :n_s] = np.outer(af.b, angle)
        f_now[:, n_s:n_s + n] = af.a
        a[:n_s, :n_s] = phi
        b[:n_s] = gam
        x = slice(n_s, n_s + n)
        a[x, x] = np.eye(n)
        a[x] += self.dt * betas[0][:, None] * f_now
        for j in range(1, order):
            h = slice(n_s + n * j, n_s + n * (j + 1))
            a[x, h] += self.dt * np.diag(betas[j])
        if order > 1:
            a[n_s + n:n_s + 2 * n] = f_now  # f[k-1] at k+1 is f[k]
            for j in range(2, order):
                a[n_s + n * j:n_s + n * (j + 1), n_s + n * (j - 1):n_s + n * j] = np.eye(n)
        c = np.zeros((2, size))
        c[0, n_s + af.theta_index] = 1.0
        c[1, n_s + af.q_index] = 1.0
        return a, b, c, np.zeros((2, 1))

    def _gyro_discrete(self) -> tuple:
        """The gyro stepped a frame, reporting the state after it: (A, B, C, D) with feedthrough."""
        ag, bg, cg, dg = self.gyro
        phi, gam = zoh(ag, bg, self.dt)
        return phi, gam, cg @ phi, cg @ gam + dg

    def sensor(self) -> tuple:
        """From ``[theta[k], q[k]]`` to the measured attitude ``theta_m[k]``."""
        if self.placement != "feedback":
            return np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.array([[1.0, 0.0]])
        ga, gb, gc, gd = self._gyro_discrete()
        n = ga.shape[0]
        dt = self.dt
        a = np.zeros((n + 1, n + 1))
        a[:n, :n] = ga
        a[n, :n] = dt * gc[0]
        a[n, n] = 1.0
        b = np.zeros((n + 1, 2))
        b[:n, 1] = gb[:, 0]
        b[n, 1] = dt * gd[0, 0]
        c = np.zeros((1, n + 1))
        c[0, :n] = dt * gc[0]
        c[0, n] = 1.0
        d = np.array([[0.0, dt * gd[0, 0]]])
        return a, b, c, d

    def reference(self) -> tuple:
        """From the command to ``theta_ref``: 1, or the gyro in the ``reference`` placement."""
        if self.placement == "feedback":
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
        return self._gyro_discrete()

    def controller_tf(self) -> tuple[np.ndarray, np.ndarray]:
        """``C(z)`` at the frame rate, (num, den) in descending powers of z (module docstring)."""
        c = self.controller
        m = int(self.controller_every)
        t = self.dt * m
        tf = c.derivative_filter_s
        num = np.array([c.kp])
        den = np.array([1.0])
        parts = []
        if c.ki:
            parts.append((np.array([c.ki * t, 0.0]), np.array([1.0, -1.0])))
        if c.kd:
            parts.append((c.kd * np.array([1.0, -1.0]), np.array([tf + t, -tf])))
        for pn, pd in parts:
            num = np.polyadd(np.polymul(num, pd), np.polymul(pn, den))
            den = np.polymul(den, pd)
        if m > 1:
            def stretch(p):  # p(z) -> p(z^m)
                out = np.zeros((len(p) - 1) * m + 1)
                out[::m] = p
                return out

            num, den = stretch(num), stretch(den)
            num = np.polymul(num, np.ones(m) / m)
            den = np.polymul(den, np.concatenate([[1.0], np.zeros(m - 1)]))
        return num, den

    def controller_ss(self) -> tuple:
        """``C(z)`` as (A, B, C, D)."""
        from scipy.signal import tf2ss

        num, den = self.controller_tf()
        num = np.concatenate([np.zeros(len(den) - len(num)), num])
        if len(den) == 1:
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num[0] / den[0]]])
        a, b, c, d = tf2ss(num, den)
        return a, b, c, d

    # -- the closed loop --------------------------------------------------------------------------
    def closed_loop(self):
        """The closed loop as a python-control discrete StateSpace (sample time ``dt``).

        Inputs ``[theta_cmd (rad), r (V)]``, ``r`` added at the servo input; outputs
        ``[theta (rad), q (rad/s), theta_m (rad), U (V), Va (V), servo angle (rad)]``.
        """
        if "closed" in self._cache:
            return self._cache["closed"]
        import control

        blocks = [self.plant(), self.sensor(), self.reference(), self.controller_ss()]
        sizes = [blk[0].shape[0] for blk in blocks]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        n = int(offsets[-1])
        (pa, pb, pc, _), (sa, sb, sc, sd), (ra, rb, rc, rd), (ca, cb, cc, cd) = blocks
        sl = [slice(int(offsets[i]), int(offsets[i + 1])) for i in range(4)]
        # each signal as a row map of [X (n), theta_cmd, r]
        def zero(rows):
            return np.zeros((rows, n + 2))

        y = zero(2)
        y[:, sl[0]] = pc
        theta_m = zero(1)
        theta_m[:, sl[1]] = sc
        theta_m += sd @ y
        theta_ref = zero(1)
        theta_ref[:, sl[2]] = rc
        theta_ref[0, n] += rd[0, 0]
        e = self.ktr_pitch_v_per_rad * theta_ref - self.ktr_followup_v_per_rad * theta_m
        u = zero(1)
        u[:, sl[3]] = cc
        u += cd @ e
        va = self.ksa * u
        va[0, n + 1] += 1.0
        cmd = zero(1)
        cmd[0, n] = 1.0
        rows = np.zeros((n, n + 2))
        rows[sl[0]] = pb @ va
        rows[sl[0], sl[0]] += pa
        rows[sl[1]] = sb @ y
        rows[sl[1], sl[1]] += sa
        rows[sl[2]] = rb @ cmd
        rows[sl[2], sl[2]] += ra
        rows[sl[3]] = cb @ e
        rows[sl[3], sl[3]] += ca
        angle = zero(1)
        angle[0, sl[0].start + 1] = 1.0 / self.gear_ratio  # the servo's states lead the plant's
        out = np.vstack([y, theta_m, u, va, angle])
        sys = control.ss(rows[:, :n], rows[:, n:], out[:, :n], out[:, n:], self.dt)
        self._cache["closed"] = sys
        return sys

    # -- frequency responses ----------------------------------------------------------------------
    def nyquist_rad_s(self) -> float:
        """The frame's Nyquist frequency, pi / dt, rad/s."""
        return math.pi / self.dt

    def broken_loop(self, omega: np.ndarray) -> np.ndarray:
        """``L(exp(j omega dt))`` at the servo input (negative feedback), complex."""
        z = np.exp(1j * np.asarray(omega, dtype=float) * self.dt)
        m = _response(_series(self.sensor(), self.plant()), z)
        num, den = self.controller_tf()
        c = np.polyval(num, z) / np.polyval(den, z)
        return self.ksa * c * self.ktr_followup_v_per_rad * m

    def attitude_response(self, omega: np.ndarray) -> np.ndarray:
        """The closed loop's ``theta / theta_cmd`` at ``exp(j omega dt)``, complex."""
        sys = self.closed_loop()
        z = np.exp(1j * np.asarray(omega, dtype=float) * self.dt)
        return _response((np.asarray(sys.A), np.asarray(sys.B)[:, :1], np.asarray(sys.C)[:1],
                          np.asarray(sys.D)[:1, :1]), z)

    def response(self, omega: np.ndarray, output: int, input_: int) -> np.ndarray:
        """Any closed-loop response (``closed_loop``'s output and input indices), complex."""
        sys = self.closed_loop()
        z = np.exp(1j * np.asarray(omega, dtype=float) * self.dt)
        return _response((np.asarray(sys.A), np.asarray(sys.B)[:, input_:input_ + 1],
                          np.asarray(sys.C)[output:output + 1], np.asarray(sys.D)[output:output + 1,
                                                                                 input_:input_ + 1]), z)

    def closed_loop_poles(self) -> np.ndarray:
        """The closed loop's poles as continuous equivalents, ``log(z) / dt`` (1/s); the poles at
        z = 0 (the servo's electrical mode, the integrators' history) are left out."""
        z = np.linalg.eigvals(np.asarray(self.closed_loop().A))
        z = z[np.abs(z) > 1e-9]
        return np.log(z.astype(complex)) / self.dt


def _series(second: tuple, first: tuple) -> tuple:
    """``second`` after ``first`` (each (A, B, C, D)); the first's outputs feed the second's inputs."""
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n1, :n1] = a1
    a[n1:, :n1] = b2 @ c1
    a[n1:, n1:] = a2
    b = np.vstack([b1, b2 @ d1])
    c = np.hstack([d2 @ c1, c2])
    d = d2 @ d1
    return a, b, c, d


def _response(block: tuple, z: np.ndarray) -> np.ndarray:
    """SISO ``C (z I - A)^-1 B + D`` at every ``z``."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in block)
    n = a.shape[0]
    out = np.empty(z.shape, dtype=complex)
    eye = np.eye(n)
    for i, zi in enumerate(z.ravel()):
        out.flat[i] = (c @ np.linalg.solve(zi * eye - a, b))[0, 0] + d[0, 0] if n else d[0, 0]
    return out
