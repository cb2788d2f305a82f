"""Lumped 3-DoF model: M, C, K, the Coriolis matrix, E(T), and the T-matrix frequency response.

Equations of motion (thesis section 2, standard form of (3.2)-(3.7)), for the 2dof-drive
topology with q = [x1, x2, y2]::

    m1 x1'' + c1x x1' + (k1x + k2x) x1 - k2x x2             = Fd(t)
    Md x2'' + c2x x2' + (k2x + ka) x2 - k2x x1 - 2 m2 W y2' = 0      (back-action)
    m2 y2'' + c2y y2' + k2y y2             + 2 m2 W x2'     = 0      (Coriolis)

and for the 2dof-sense topology with q = [x, y1, y2] (Md = m1 + mf)::

    Md x'' + cx x' + k1x x - 2 m1 W y1'                      = Fd(t)
    m1 y1'' + c1y y1' + (k1y + k2y) y1 - k2y y2 + 2 m1 W x'  = 0
    m2 y2'' + c2y y2' + (k2y + ka) y2 - k2y y1               = 0

that is (3.8) ``M q'' + (C + W G) q' + K q = f cos(wd t)`` with the skew-symmetric
gyroscopic matrix G (both directions of the Coriolis coupling). Temperature enters every
spring through (3.32)-(3.35): ``E(T) = E0 (1 - kE (T - T0))``, so ``K(T) = K0 (1 - kE (T - T0))``.
An optional quadrature stiffness couples the Coriolis-driven sense coordinate to the drive
coordinate symmetrically (anisoelasticity of imperfect flexures); it is a spring too.

Frequency response, (3.14)-(3.19): for a harmonic force, ``q = A sin(wt) + B cos(wt)`` with
``[A; B] = T^-1 [F_s; F_c]`` and ``T = [[K - w^2 M, -w C], [w C, K - w^2 M]]``; the thesis
writes (3.18) for a sine force, ``[F; 0]``. The amplitude is ``|q_i| = sqrt(A_i^2 + B_i^2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pitchlab.gyro.mems.design import GyroDesign, drive_frequency_rad_s, operating_frequency_rad_s, spring_stiffnesses_T0


def youngs_modulus_Pa(design: GyroDesign, temperature_K: float) -> float:
    """Eq. (3.32): E(T) = E0 - kE E0 (T - T0), Pa."""
    return design.E0_Pa * (1.0 - design.kE_per_K * (temperature_K - design.reference_temperature_K))


def stiffness_scale(design: GyroDesign, temperature_K: float) -> float:
    """E(T) / E0: the factor on every spring at ``temperature_K`` (Eq. 3.33)."""
    return youngs_modulus_Pa(design, temperature_K) / design.E0_Pa


@dataclass(frozen=True, eq=False)
class LumpedModel:
    """The matrices of one design at one temperature.

    Attributes
    ----------
    design : GyroDesign
    temperature_K : float
    coordinates : tuple of str
        Names of the generalised coordinates (m).
    M, C, K : numpy.ndarray
        Mass (kg), damping (N s/m) and stiffness (N/m) matrices, 3x3.
    G : numpy.ndarray
        Gyroscopic matrix per unit rate (kg): the term ``W G q'`` of the equations.
    drive_force : numpy.ndarray
        Amplitude vector f of the drive force f cos(wd t), N.
    drive_index : int
        Coordinate whose velocity makes the Coriolis force (x2, or x).
    coriolis_index : int
        Coordinate the Coriolis force acts along (y2, or y1).
    detect_index : int
        Coordinate the pick-off reads (y2 in both topologies).
    drive_block, sense_block : tuple of int
        Coordinates of the drive and of the sense subsystem.
    drive_frequency_rad_s, operating_frequency_rad_s : float
        wd and w0 (:mod:`.design`).
    stiffnesses : dict
        Spring stiffnesses at this temperature, N/m.
    """

    design: GyroDesign
    temperature_K: float
    coordinates: tuple
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G: np.ndarray
    drive_force: np.ndarray
    drive_index: int
    coriolis_index: int
    detect_index: int
    drive_block: tuple
    sense_block: tuple
    drive_frequency_rad_s: float
    operating_frequency_rad_s: float
    stiffnesses: dict

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def damping_with_rate(self, rate_rad_s: float) -> np.ndarray:
        """C + W G: the velocity matrix at a constant rate W (rad/s)."""
        return self.C + rate_rad_s * self.G


def lumped_model(design: GyroDesign, temperature_K: float | None = None,
                 quadrature_N_per_m: float = 0.0) -> LumpedModel:
    """M, C, K, G of ``design`` at ``temperature_K`` (default T0).

    Parameters
    ----------
    design : GyroDesign
    temperature_K : float, optional
    quadrature_N_per_m : float
        Quadrature stiffness at T0 between the Coriolis coordinate and the drive coordinate,
        N/m (scaled by E(T)/E0 like every spring).
    """
    design.validate()
    T = design.reference_temperature_K if temperature_K is None else float(temperature_K)
    s = stiffness_scale(design, T)
    k = {name: value * s for name, value in spring_stiffnesses_T0(design).items()}
    kq = quadrature_N_per_m * s
    w0 = operating_frequency_rad_s(design)
    qd, qs = design.drive_quality_factor, design.sense_quality_factor
    m1, mf, m2 = design.m1_kg, design.mf_kg, design.m2_kg
    if design.topology == "2dof-drive":
        coords = ("x1", "x2", "y2")
        md = m2 + mf
        M = np.diag([m1, md, m2])
        C = np.diag([m1 * w0 / qd, md * w0 / qd, m2 * w0 / qs])
        K = np.array([[k["k1x"] + k["k2x"], -k["k2x"], 0.0],
                      [-k["k2x"], k["k2x"] + k["ka"], kq],
                      [0.0, kq, k["k2y"]]])
        G = np.zeros((3, 3))
        G[1, 2] = -2.0 * m2
        G[2, 1] = 2.0 * m2
        f = np.array([design.drive_force_N, 0.0, 0.0])
        drive_index, coriolis_index, detect_index = 1, 2, 2
        drive_block, sense_block = (0, 1), (2,)
    else:
        coords = ("x", "y1", "y2")
        md = m1 + mf
        M = np.diag([md, m1, m2])
        C = np.diag([md * w0 / qd, m1 * w0 / qs, m2 * w0 / qs])
        K = np.array([[k["k1x"], kq, 0.0],
                      [kq, k["k1y"] + k["k2y"], -k["k2y"]],
                      [0.0, -k["k2y"], k["k2y"] + k["ka"]]])
        G = np.zeros((3, 3))
        G[0, 1] = -2.0 * m1
        G[1, 0] = 2.0 * m1
        f = np.array([design.drive_force_N, 0.0, 0.0])
        drive_index, coriolis_index, detect_index = 0, 1, 2
        drive_block, sense_block = (0,), (1, 2)
    return LumpedModel(design=design, temperature_K=T, coordinates=coords, M=M, C=C, K=K, G=G,
                       drive_force=f, drive_index=drive_index, coriolis_index=coriolis_index,
                       detect_index=detect_index, drive_block=drive_block, sense_block=sense_block,
                       drive_frequency_rad_s=drive_frequency_rad_s(design),
                       operating_frequency_rad_s=w0, stiffnesses=k)


# -- frequency response -------------------------------------------------------------------

def t_matrix(model: LumpedModel, omega_rad_s: float, rate_rad_s: float = 0.0) -> np.ndarray:
    """Eq. (3.17): T = [[K - w^2 M, -w C], [w C, K - w^2 M]] (C includes W G)."""
    Kd = model.K - omega_rad_s ** 2 * model.M
    wC = omega_rad_s * model.damping_with_rate(rate_rad_s)
    return np.block([[Kd, -wC], [wC, Kd]])


def t_matrix_response(model: LumpedModel, omega_rad_s, rate_rad_s: float = 0.0,
                      force: np.ndarray | None = None, forcing: str = "sin"):
    """Eq. (3.18)-(3.19): the coefficients A, B and the amplitudes |q_i| at each frequency.

    Parameters
    ----------
    omega_rad_s : float or array_like
        Forcing frequencies, rad/s.
    rate_rad_s : float
        Constant input rate W, rad/s (enters through C + W G).
    force : array_like, optional
        Force amplitude vector, N (default: the drive force).
    forcing : {"sin", "cos"}
        F sin(wt) gives the right-hand side [F; 0] of (3.18); F cos(wt) gives [0; F].

    Returns
    -------
    A, B, amplitude : numpy.ndarray
        Shape (n_freq, n): q = A sin(wt) + B cos(wt), amplitude = sqrt(A^2 + B^2).
    """
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    n = model.n
    F = model.drive_force if force is None else np.asarray(force, dtype=float)
    Kd = model.K[None, :, :] - (w ** 2)[:, None, None] * model.M[None, :, :]
    wC = w[:, None, None] * model.damping_with_rate(rate_rad_s)[None, :, :]
    T = np.empty((w.size, 2 * n, 2 * n))
    T[:, :n, :n] = Kd
    T[:, :n, n:] = -wC
    T[:, n:, :n] = wC
    T[:, n:, n:] = Kd
    rhs = np.zeros((w.size, 2 * n))
    if forcing == "sin":
        rhs[:, :n] = F
    elif forcing == "cos":
        rhs[:, n:] = F
    else:
        raise ValueError("forcing must be 'sin' or 'cos'")
    AB = np.linalg.solve(T, rhs[:, :, None])[:, :, 0]
    A, B = AB[:, :n], AB[:, n:]
    return A, B, np.hypot(A, B)


def phasor_response(model: LumpedModel, omega_rad_s, rate_rad_s: float = 0.0,
                    force: np.ndarray | None = None) -> np.ndarray:
    """Complex phasors Z of q = Re{Z e^(jwt)} for the force F cos(wt): (K - w^2 M + jw C) Z = F.

    Shape (n_freq, n). Independent of the T-matrix: a complex solve per frequency.
    """
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    F = (model.drive_force if force is None else np.asarray(force, dtype=float)).astype(complex)
    D = model.damping_with_rate(rate_rad_s)
    out = np.empty((w.size, model.n), dtype=complex)
    for i, wi in enumerate(w):
        out[i] = np.linalg.solve(model.K - wi * wi * model.M + 1j * wi * D, F)
    return out


# -- modes and the flat region ------------------------------------------------------------

def _block_modes_rad_s(M: np.ndarray, K: np.ndarray) -> list[float]:
    """Undamped natural frequencies of a 1x1 or 2x2 block with diagonal M, in closed form."""
    if M.shape == (1, 1):
        return [math.sqrt(K[0, 0] / M[0, 0])]
    a, b = K[0, 0] / M[0, 0], K[1, 1] / M[1, 1]
    c2 = K[0, 1] * K[1, 0] / (M[0, 0] * M[1, 1])
    mean, half = 0.5 * (a + b), math.sqrt(0.25 * (a - b) ** 2 + c2)
    return [math.sqrt(mean - half), math.sqrt(mean + half)]


def mode_frequencies_Hz(model: LumpedModel) -> np.ndarray:
    """Undamped natural frequencies, Hz, ascending.

    Without quadrature coupling the drive and sense blocks are uncoupled and each has a
    closed form (the characteristic polynomial of a 2x2 block is a quadratic in w^2).
    With coupling, the generalised symmetric eigenproblem K v = w^2 M v is solved.
    """
    d, s = list(model.drive_block), list(model.sense_block)
    if np.all(model.K[np.ix_(d, s)] == 0.0):
        w = (_block_modes_rad_s(model.M[np.ix_(d, d)], model.K[np.ix_(d, d)])
             + _block_modes_rad_s(model.M[np.ix_(s, s)], model.K[np.ix_(s, s)]))
    else:
        from scipy.linalg import eigh
        w = list(np.sqrt(eigh(model.K, model.M, eigvals_only=True)))
    return np.sort(np.asarray(w)) / (2.0 * math.pi)


def two_dof_block(model: LumpedModel) -> tuple[tuple[int, ...], int, int]:
    """The 2-DoF subsystem: (its coordinates, the forced coordinate, the watched coordinate).

    2dof-drive: the drive pair, forced at x1, watched at x2 (the frame that carries the sense
    mass). 2dof-sense: the sense pair, forced at y1 (Coriolis), watched at y2 (pick-off).
    """
    if model.design.topology == "2dof-drive":
        return model.drive_block, 0, 1
    return model.sense_block, 1, 2


def two_dof_amplitude(model: LumpedModel, frequency_Hz) -> np.ndarray:
    """Amplitude of the 2-DoF subsystem's watched coordinate per unit force, m/N."""
    block, forced, watched = two_dof_block(model)
    idx = list(block)
    M, C, K = (X[np.ix_(idx, idx)] for X in (model.M, model.C, model.K))
    F = np.zeros(len(idx))
    F[idx.index(forced)] = 1.0
    w = 2.0 * math.pi * np.atleast_1d(np.asarray(frequency_Hz, dtype=float))
    out = np.empty(w.size)
    j = idx.index(watched)
    for i, wi in enumerate(w):
        out[i] = abs(np.linalg.solve(K - wi * wi * M + 1j * wi * C, F.astype(complex))[j])
    return out


def flat_region(model: LumpedModel, band: float = 0.05) -> tuple[float, float, float]:
    """The flat region of the 2-DoF response between its two resonances, Hz.

    Returns ``(f_low, f_flat, f_high)``: the flat point is the minimum of the watched
    amplitude between the two natural frequencies of the 2-DoF subsystem; the region is
    the band around it where the amplitude stays within ``(1 + band)`` of that minimum.
    """
    # imported here: a measured start-up cost, scipy.optimize is 0.35 s of pitchlab.cli's import
    from scipy.optimize import brentq, minimize_scalar

    block, _, _ = two_dof_block(model)
    idx = list(block)
    f_lo, f_hi = (np.asarray(_block_modes_rad_s(model.M[np.ix_(idx, idx)], model.K[np.ix_(idx, idx)]))
                  / (2.0 * math.pi))
    amp = lambda f: float(two_dof_amplitude(model, f)[0])  # noqa: E731
    res = minimize_scalar(amp, bounds=(f_lo * 1.01, f_hi * 0.99), method="bounded",
                          options={"xatol": 1e-6 * f_lo})
    f_flat, a_min = float(res.x), float(res.fun)
    level = (1.0 + band) * a_min
    low = brentq(lambda f: amp(f) - level, f_lo * 1.0001, f_flat, xtol=1e-9 * f_lo)
    high = brentq(lambda f: amp(f) - level, f_flat, f_hi * 0.9999, xtol=1e-9 * f_lo)
    return float(low), f_flat, float(high)


def design_rules(design: GyroDesign, flat_band: float = 0.05) -> list[tuple[str, float, bool]]:
    """The design rules of the module docstring: ``(rule, value, satisfied)`` for each.

    Values are relative mismatches (rules 1-2), the flat region's half-width margin around
    the 1-DoF resonance (rule 3, fraction of f0; satisfied when positive), the stiffness
    ratio (rule 4) and the lowest mode in Hz (rule 5).
    """
    k = spring_stiffnesses_T0(design)
    m1, mf, m2 = design.m1_kg, design.mf_kg, design.m2_kg
    rules = []
    if design.topology == "2dof-drive":
        w1 = math.sqrt(k["k2y"] / m2)
        w_flat = math.sqrt((k["k2x"] + k["ka"]) / (m2 + mf))
        rules.append(("sense at the drive flat point", w1 / w_flat - 1.0, abs(w1 / w_flat - 1.0) < 1e-3))
        a, b = (k["k1x"] + k["k2x"]) / m1, (k["k2x"] + k["ka"]) / (m2 + mf)
    else:
        w1 = math.sqrt(k["k1x"] / (m1 + mf))
        w_flat = math.sqrt((k["k2y"] + k["ka"]) / m2)
        rules.append(("drive at the sense flat point", w1 / w_flat - 1.0, abs(w1 / w_flat - 1.0) < 1e-3))
        a, b = (k["k1y"] + k["k2y"]) / m1, (k["k2y"] + k["ka"]) / m2
    rules.append(("flattest 2-DoF response", a / b - 1.0, abs(a / b - 1.0) < 1e-3))
    model = lumped_model(design)
    low, _, high = flat_region(model, band=flat_band)
    f1 = w1 / (2.0 * math.pi)
    margin = min(f1 - low, high - f1) / f1
    rules.append((f"1-DoF resonance inside the +-{flat_band:.0%} flat region", margin, margin > 0.0))
    ratio = (design.thickness_m / design.flexure_width_m) ** 2
    rules.append(("out-of-plane / in-plane stiffness (t/w)^2", ratio, ratio >= 25.0))
    lowest = float(min(mode_frequencies_Hz(model)))
    rules.append(("lowest mode, Hz", lowest, lowest > 1000.0))
    return rules
