"""Device description of the 3-DoF MEMS vibratory gyroscope, and its two topologies.

A :class:`GyroDesign` holds what a designer draws: masses, flexure geometry, material,
quality factors and drive. Stiffnesses are *not* typed in: they follow from the beam
formulas of the thesis (section 2 of ``shared/spec/thesis.md``):

- (3.20) in-plane second moment ``Iy = t w^3 / 12``; (3.21) out-of-plane ``Iz = t^3 w / 12``;
- (3.22) fixed-guided beam ``k = 12 E I / L^3``;
- (3.29)-(3.32) U-turn suspensions of four flexures: ``k = 2 E t w^3 / L^3`` for k1x, k2x,
  ka and k2y (all flexures of width ``w`` in a structure of thickness ``t``). Each U-turn
  flexure is two fixed-guided beams in series (``E t w^3 / (2 L^3)``), four in parallel.
  The thesis applies the same formula to the double U-turn k2y; we follow it.

Topologies
----------
``"2dof-drive"`` (the thesis's device, after Acar and Shkel 2009): drive mass m1 anchored by
k1x (L1x); decoupling frame mf joined to m1 by k2x (L2x), anchored by the extra spring ka
(La); sense mass m2 nested in the frame by k2y (L2y). Coordinates x1, x2 (frame and sense
mass together, Md = m2 + mf), y2. The drive force acts on m1, the Coriolis force on m2.

``"2dof-sense"`` (the first future direction of the thesis, after Acar and Shkel 2003):
a 1-DoF drive, proof mass m1 and drive frame mf moving together in x on k1x (L1x); in y the
proof mass hangs from the frame by k1y (L1y) and drives, through k2y (L2y), the sense mass
m2 (anchored in y by ka, La), whose y motion is detected. Coordinates x, y1, y2. The
Coriolis force acts on m1. ``L2x_m`` is unused (None) here, ``L1y_m`` in ``"2dof-drive"``.

Damping
-------
Slide-film (Couette) damping under a plate scales with the plate's area, and plates of one
thickness have mass proportional to area: each mass gets ``c_i = m_i w0 / Q`` with the
design's operating frequency ``w0`` and the drive or sense quality factor. A 1-DoF mode
then has exactly that Q; the modes of a 2-DoF subsystem have ``Q w_mode / w0``.

Numbers
-------
The default design is findings.md's derived set ("Gyroscope numbers"), re-derived here by
:func:`derive_design` from the design rules, not typed in:

- material: polysilicon ``E0 = 160 GPa`` (findings.md), density 2330 kg/m^3 (silicon),
  ``kE = 60 ppm/K`` (findings.md: an assumption to check; silicon's temperature coefficient
  of Young's modulus is of that size, e.g. -64 ppm/K for <110> Si, Hopcroft et al. 2010);
- structure thickness 10 um, flexure width 2 um (findings.md);
- masses m1 = 3.0 ug, m2 = 2.0 ug, mf = 1.0 ug. findings.md prints "ng", but with its
  stiffnesses (0.296-0.494 N/m) only micrograms give its 1581/2500/3162 Hz; at 10 um
  thickness 3 ug is a 359 um square plate (:func:`plate_side_m`);
- operating frequency 2500 Hz (3-DoF devices of 1.77 kHz, Shakoor 2009, and 2.5-5.8 kHz,
  Saqib 2018, findings.md), drive modes a factor 2 apart (1581 and 3162 Hz);
- quality factors in air: drive 40, sense 20; in vacuum about 2000 (findings.md);
- drive force amplitude 2.0 uN (findings.md).

Design rules (checked by :func:`pitchlab.gyro.mems.lumped.design_rules`):

1. the sense resonance sits at the flat point of the 2-DoF drive:
   ``sqrt(k2y / m2) = sqrt((k2x + ka) / (m2 + mf))``;
2. flattest drive response: ``(k1x + k2x) / m1 = (k2x + ka) / (m2 + mf)``;
3. the sense resonance lies inside the +-5 % flat region of the drive response;
4. out-of-plane flexure stiffness at least 25 times the in-plane one, ``(t / w)^2 >= 25``
   (Iz / Iy of (3.20)-(3.21)), keeping out-of-plane modes well above the operating modes;
5. every mode above 1 kHz, clear of airframe vibration.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

TOPOLOGIES = ("2dof-drive", "2dof-sense")
"""The 3-DoF topologies: 2-DoF drive and 1-DoF sense (thesis), 1-DoF drive and 2-DoF sense."""

REFERENCE_TEMPERATURE_K = 300.0
"""T0 of Eq. (3.32)-(3.35) (thesis)."""

AIR_QUALITY_FACTORS = (40.0, 20.0)
"""(drive, sense) quality factors in an air package (findings.md, derived)."""
VACUUM_QUALITY_FACTORS = (2000.0, 2000.0)
"""(drive, sense) quality factors in a vacuum package (findings.md: 'about 2000')."""

MICROGRAM = 1e-9
"""One microgram in kg."""
UM = 1e-6
"""One micrometre in m."""

_LENGTHS = {"2dof-drive": ("L1x_m", "L2x_m", "La_m", "L2y_m"),
            "2dof-sense": ("L1x_m", "L1y_m", "L2y_m", "La_m")}


@dataclass(frozen=True)
class GyroDesign:
    """A 3-DoF vibratory gyroscope as drawn. SI units throughout.

    Attributes
    ----------
    name : str
        Label of the design.
    topology : {"2dof-drive", "2dof-sense"}
        See the module docstring.
    m1_kg, mf_kg, m2_kg : float
        Drive (2dof-drive) or proof (2dof-sense) mass, decoupling frame, sense mass, kg.
    thickness_m : float
        Structure thickness t, m.
    flexure_width_m : float
        Width w of every flexure beam, m.
    L1x_m, L2x_m, La_m, L1y_m, L2y_m : float or None
        Flexure beam lengths, m, of k1x, k2x, ka, k1y, k2y (module docstring). The one a
        topology does not use is None.
    E0_Pa : float
        Young's modulus at T0, Pa.
    kE_per_K : float
        Temperature coefficient kE of Eq. (3.32), 1/K: E(T) = E0 (1 - kE (T - T0)).
        May be zero (an ideal, temperature-compensated material); not negative.
    density_kg_m3 : float
        Density of the structural layer, kg/m^3 (plate sizes, :func:`plate_side_m`).
    reference_temperature_K : float
        T0, K.
    drive_quality_factor, sense_quality_factor : float
        Q of the drive and sense suspensions (module docstring, "Damping").
    drive_force_N : float
        Amplitude F0 of the electrostatic drive force Fd(t) = F0 cos(wd t), N.
    drive_frequency_ratio : float
        Drive frequency wd over the operating frequency w0 (:func:`operating_frequency_rad_s`).
        The drive runs open loop at this fixed frequency.
    """

    name: str = "acar-shkel-2dof-drive"
    topology: str = "2dof-drive"
    m1_kg: float = 3.0 * MICROGRAM
    mf_kg: float = 1.0 * MICROGRAM
    m2_kg: float = 2.0 * MICROGRAM
    thickness_m: float = 10.0 * UM
    flexure_width_m: float = 2.0 * UM
    L1x_m: float | None = None
    L2x_m: float | None = None
    La_m: float | None = None
    L1y_m: float | None = None
    L2y_m: float | None = None
    E0_Pa: float = 160e9
    kE_per_K: float = 60e-6
    density_kg_m3: float = 2330.0
    reference_temperature_K: float = REFERENCE_TEMPERATURE_K
    drive_quality_factor: float = AIR_QUALITY_FACTORS[0]
    sense_quality_factor: float = AIR_QUALITY_FACTORS[1]
    drive_force_N: float = 2.0e-6
    drive_frequency_ratio: float = 1.0

    def problems(self) -> list[str]:
        """Every field that is out of range, as 'field: what is wrong; allowed ...'."""
        out = []
        if self.topology not in TOPOLOGIES:
            return [f"topology: {self.topology!r} is not one of {', '.join(TOPOLOGIES)}"]
        used = _LENGTHS[self.topology]
        for f in dataclasses.fields(self):
            name = f.name
            value = getattr(self, name)
            if name in ("name", "topology"):
                if not isinstance(value, str):
                    out.append(f"{name}: must be a string")
                continue
            if name.startswith("L") and name.endswith("_m") and name not in used:
                if value is not None:
                    out.append(f"{name}: not used by topology {self.topology}; allowed: null or absent")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                out.append(f"{name}: {value!r} is not a number")
                continue
            if not math.isfinite(value):
                out.append(f"{name}: {value} is not finite")
            elif name == "kE_per_K":
                if value < 0.0:
                    out.append(f"{name}: {value} must not be negative")
            elif value <= 0.0:
                out.append(f"{name}: {value} must be positive")
        return out

    def validate(self) -> "GyroDesign":
        """Raise ValueError naming the first bad field; return self."""
        problems = self.problems()
        if problems:
            raise ValueError(f"gyro design {self.name!r}: {problems[0]}")
        return self

    @property
    def used_lengths(self) -> tuple[str, ...]:
        """Names of the flexure-length fields this topology uses."""
        return _LENGTHS[self.topology]


# -- beam formulas ------------------------------------------------------------------------

def in_plane_second_moment_m4(thickness_m: float, width_m: float) -> float:
    """Eq. (3.20): Iy = t w^3 / 12 (bending in the plane of the wafer), m^4."""
    return thickness_m * width_m ** 3 / 12.0


def out_of_plane_second_moment_m4(thickness_m: float, width_m: float) -> float:
    """Eq. (3.21): Iz = t^3 w / 12 (bending out of the plane), m^4."""
    return thickness_m ** 3 * width_m / 12.0


def fixed_guided_stiffness(E_Pa: float, I_m4: float, length_m: float) -> float:
    """Eq. (3.22): k = 12 E I / L^3 of one fixed-guided beam, N/m."""
    return 12.0 * E_Pa * I_m4 / length_m ** 3


def u_turn_stiffness(E_Pa: float, thickness_m: float, width_m: float, length_m: float) -> float:
    """Eq. (3.29)-(3.32): four U-turn flexures, k = 2 E t w^3 / L^3, N/m.

    Built from (3.22): one U-turn flexure is two fixed-guided beams in series, and four
    flexures act in parallel, so k = 4 * (12 E Iy / L^3) / 2 = 2 E t w^3 / L^3.
    """
    beam = fixed_guided_stiffness(E_Pa, in_plane_second_moment_m4(thickness_m, width_m), length_m)
    return 4.0 * beam / 2.0


def length_for_stiffness(E_Pa: float, thickness_m: float, width_m: float, k_N_per_m: float) -> float:
    """Inverse of :func:`u_turn_stiffness`: the beam length giving ``k``, m."""
    return (2.0 * E_Pa * thickness_m * width_m ** 3 / k_N_per_m) ** (1.0 / 3.0)


def spring_stiffnesses_T0(design: GyroDesign) -> dict[str, float]:
    """Stiffness of every suspension at T0, N/m, keyed k1x, k2x, ka, k1y, k2y (used ones)."""
    keys = {"L1x_m": "k1x", "L2x_m": "k2x", "La_m": "ka", "L1y_m": "k1y", "L2y_m": "k2y"}
    return {keys[name]: u_turn_stiffness(design.E0_Pa, design.thickness_m, design.flexure_width_m,
                                         getattr(design, name))
            for name in design.used_lengths}


def operating_frequency_rad_s(design: GyroDesign) -> float:
    """The design's operating frequency w0 at T0, rad/s.

    2dof-drive: the sense natural frequency sqrt(k2y / m2) (rule 1 puts it at the drive's
    flat point). 2dof-sense: the drive natural frequency sqrt(k1x / (m1 + mf)).
    """
    k = spring_stiffnesses_T0(design)
    if design.topology == "2dof-drive":
        return math.sqrt(k["k2y"] / design.m2_kg)
    return math.sqrt(k["k1x"] / (design.m1_kg + design.mf_kg))


def drive_frequency_rad_s(design: GyroDesign) -> float:
    """The fixed drive frequency wd = ratio * w0, rad/s."""
    return design.drive_frequency_ratio * operating_frequency_rad_s(design)


def plate_side_m(design: GyroDesign, mass_kg: float) -> float:
    """Side of the square plate of the structure's thickness that has ``mass_kg``, m."""
    return math.sqrt(mass_kg / (design.density_kg_m3 * design.thickness_m))


# -- derivation from the design rules -----------------------------------------------------

def derive_design(topology: str = "2dof-drive", *, operating_frequency_Hz: float = 2500.0,
                  mode_ratio: float = 2.0, name: str | None = None, **fields) -> GyroDesign:
    """A design whose flexure lengths satisfy the design rules exactly.

    Parameters
    ----------
    topology : {"2dof-drive", "2dof-sense"}
    operating_frequency_Hz : float
        f0: the flat point of the 2-DoF subsystem and the resonance of the 1-DoF one.
    mode_ratio : float
        Ratio of the 2-DoF subsystem's upper to lower natural frequency (> 1); it sets the
        coupling spring and the width of the flat region.
    name : str, optional
    **fields
        Any other :class:`GyroDesign` field (masses, geometry, material, Q, drive).

    Notes
    -----
    For the 2-DoF subsystem with anchor springs ka1, ka2, coupling kc and masses ma, mb,
    the rules ``(ka1 + kc) / ma = (kc + ka2) / mb = w0^2`` make the characteristic equation
    ``ma mb (w0^2 - w^2)^2 = kc^2``, so ``w^2 = w0^2 -+ kc / sqrt(ma mb)`` and the mode ratio
    rho gives ``kc = sqrt(ma mb) w0^2 (rho^2 - 1) / (rho^2 + 1)``. Each length then follows
    from k = 2 E t w^3 / L^3.
    """
    if topology not in TOPOLOGIES:
        raise ValueError(f"topology {topology!r}: allowed {', '.join(TOPOLOGIES)}")
    if not mode_ratio > 1.0:
        raise ValueError("mode_ratio must exceed 1")
    base = GyroDesign(topology=topology, name=name or f"acar-shkel-{topology}", **fields)
    w0 = 2.0 * math.pi * operating_frequency_Hz
    r2 = mode_ratio ** 2
    m1, mf, m2 = base.m1_kg, base.mf_kg, base.m2_kg
    if topology == "2dof-drive":
        ma, mb = m1, m2 + mf
        kc = math.sqrt(ma * mb) * w0 ** 2 * (r2 - 1.0) / (r2 + 1.0)
        ks = {"L1x_m": ma * w0 ** 2 - kc, "L2x_m": kc, "La_m": mb * w0 ** 2 - kc, "L2y_m": m2 * w0 ** 2}
    else:
        ma, mb = m1, m2
        kc = math.sqrt(ma * mb) * w0 ** 2 * (r2 - 1.0) / (r2 + 1.0)
        ks = {"L1x_m": (m1 + mf) * w0 ** 2, "L1y_m": ma * w0 ** 2 - kc, "L2y_m": kc, "La_m": mb * w0 ** 2 - kc}
    for key, k in ks.items():
        if not k > 0.0:
            raise ValueError(f"no positive spring for {key}: choose a smaller mode_ratio")
    lengths = {key: length_for_stiffness(base.E0_Pa, base.thickness_m, base.flexure_width_m, k)
               for key, k in ks.items()}
    return dataclasses.replace(base, **lengths).validate()


DEFAULT_DESIGN = derive_design("2dof-drive", name="acar-shkel-2dof-drive")
"""The thesis's topology with findings.md's numbers (module docstring); air package, the
drive at the flat point (ratio 1). L1x = La = 442.2 um, L2x = 386.3 um, L2y = 373.0 um."""

_SENSE_W0 = 2.0 * math.pi * 2500.0
SENSE_TOPOLOGY_DESIGN = derive_design(
    "2dof-sense", name="acar-shkel-2dof-sense",
    m1_kg=2.0 * MICROGRAM, mf_kg=1.0 * MICROGRAM, m2_kg=2.0 * MICROGRAM,
    # driven at its resonance, X = F0 Q / k1x: F0 chosen for the default's 4.5 um drive amplitude
    # (2 uN would give 108 um, a third of the flexure length)
    drive_force_N=4.5 * UM * (3.0 * MICROGRAM * _SENSE_W0 ** 2) / AIR_QUALITY_FACTORS[0])
"""The 1-DoF-drive, 2-DoF-sense topology with the material, geometry, operating frequency,
mode ratio and quality factors of :data:`DEFAULT_DESIGN`: the drive resonance
sits at the flat point of the 2-DoF sense response; the drive force (83 nN) gives the same
4.5 um drive amplitude at resonance as the default's frame. Proof mass m1 = 2 ug with frame
mf = 1 ug (3 ug in the drive, as the default's m1), sense mass m2 = 2 ug: the 2-DoF sense
pair has equal masses, the symmetric case of :func:`derive_design`, like the default's
drive pair (3 ug and 3 ug)."""


