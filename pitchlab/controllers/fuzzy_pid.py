"""Fuzzy-PI and fuzzy-PID pitch controllers: Mamdani gain scheduling (thesis Chapter 4, Tables 4.2-4.4).

Two inputs, the error e (V) and its rate de (V/s, the filtered derivative of e), each with the
seven sets NB NM NS Z PS PM PB, schedule the gains Kp, Ki (and Kd), each with the seven sets
Z VS MS M MB VB VL, through the rule tables 4.2-4.4. The controller law is then the PID of
:mod:`.pid` with the scheduled gains::

    Kp = Kp0 g(yp(e, de)),  Ki = Ki0 g(yi(e, de)),  Kd = Kd0 g(yd(e, de))
    U  = Kp e + integral(Ki e dt) + Kd de

with y the centroid on the surface's universe [0, 2] and g the reading's map (``a + b y``).

How the rule tables are read is a parameter, :class:`FuzzyReading` (registry :data:`READINGS`):
what the output sets mean, which input indexes the rows, how e and de are scaled, and whether
de is a rate or a difference per sample. docs/fuzzy_readings.md measures every combination
against Table 4.5's fuzzy rows; :data:`DEFAULT_READING` is the one they pick. The remaining
choices where the thesis is silent (docs/controllers.md gives the reasons):

- Inputs scaled to [-1, 1]: ``e / error_range_v`` and ``de / error_rate_range_v_per_s``,
  clipped (scikit-fuzzy clips to the universe too); the reading's scaling sets the ranges.
- Input sets: triangles with peaks evenly spaced at -1, -2/3, ..., 1 (NB and PB are shoulders
  at the universe's ends), so at most four rules fire at once and the surface is exact on the
  vertex lines.
- Output sets: triangles evenly spaced over the universe (peaks at 0, 1/3, ..., 2 on the
  surface's [0, 2]; the ``normalised`` reading reads that universe as [0, 1]).
- Inference: min for AND, max for accumulation, centroid defuzzification (scikit-fuzzy's
  defaults, and MATLAB's).
- The integral integrates ``Ki e``, so a change of Ki does not bump the output; anti-windup by
  conditional integration as :class:`.pid.PIDController`.

scikit-fuzzy defines the system (:func:`skfuzzy_system`) and is the reference in tests; it
takes 35-67 ms a call (findings.md), so the loop reads a lookup surface instead: the exact
centroid of the Mamdani system (:func:`mamdani_gain_factors`, vectorised numpy) tabulated on
a grid with its nodes on the membership vertices and read by bilinear interpolation in pure
Python. :data:`SURFACE_POINTS` sets the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from pitchlab.controllers.pid import PIDGains, limit_with_conditional_integration
from pitchlab.controllers.kinds import GROUP_BASE, ControllerKind, DesignContext, _pid_text
from pitchlab.controllers.small_signal import SmallSignal, partial

INPUT_TERMS = ("NB", "NM", "NS", "Z", "PS", "PM", "PB")
"""Sets of the error and the error rate, in order."""
OUTPUT_TERMS = ("Z", "VS", "MS", "M", "MB", "VB", "VL")
"""Sets of each gain factor, in order."""
INPUT_PEAKS = tuple(-1.0 + k / 3.0 for k in range(7))
"""Peaks of the input triangles on the normalised universe [-1, 1]."""
OUTPUT_PEAKS = tuple(k / 3.0 for k in range(7))
"""Peaks of the output triangles on the gain-factor universe [0, 2]."""
OUTPUT_UNIVERSE = (0.0, 2.0)

TABLE_4_2_KP = (
    ("VL", "VL", "VB", "VB", "MB", "M", "M"),
    ("VL", "VL", "VB", "MB", "MB", "M", "MS"),
    ("VB", "VB", "VB", "MB", "M", "MS", "MS"),
    ("VB", "VB", "MB", "M", "MS", "VS", "VS"),
    ("MB", "MB", "M", "MS", "MS", "VS", "VS"),
    ("VS", "MB", "M", "MS", "VS", "VS", "Z"),
    ("M", "M", "VS", "VS", "VS", "Z", "Z"),
)
"""Table 4.2, Kp, as printed: rows e = NB..PB, columns de = NB..PB."""
TABLE_4_3_KI = (
    ("Z", "Z", "VS", "VS", "MS", "M", "M"),
    ("Z", "Z", "VS", "MS", "MS", "M", "M"),
    ("Z", "VS", "MS", "MS", "M", "MB", "MB"),
    ("VS", "VS", "MS", "M", "MB", "VB", "VB"),
    ("VS", "MS", "M", "MB", "MB", "VB", "VL"),
    ("M", "M", "MB", "MB", "VB", "VL", "VL"),
    ("M", "M", "MB", "VB", "VB", "VL", "VL"),
)
"""Table 4.3, Ki."""
TABLE_4_4_KD = (
    ("MB", "MS", "Z", "Z", "Z", "VS", "MB"),
    ("MB", "VS", "Z", "VS", "VS", "MS", "M"),
    ("M", "MS", "VS", "MS", "M", "MB", "MB"),
    ("M", "MS", "MS", "MS", "MS", "MS", "M"),
    ("M", "M", "M", "M", "M", "M", "M"),
    ("VL", "MS", "MB", "MB", "MB", "MB", "VL"),
    ("VL", "VB", "VB", "VB", "MB", "MB", "VL"),
)
"""Table 4.4, Kd."""

VARIANTS = {"pi": ("kp", "ki"), "pid": ("kp", "ki", "kd")}
"""Scheduled gains of each variant."""
TABLES = {"kp": TABLE_4_2_KP, "ki": TABLE_4_3_KI, "kd": TABLE_4_4_KD}

SURFACE_POINTS = 601
"""Grid nodes per axis of the lookup surface: 6 m + 1, so the membership vertices are nodes.
601 keeps the bilinear error within 0.1-0.2 % of each output's range (bench/fuzzy_speed.py)."""
RISE_TIME_TABLE_4_5_S = 0.17756
"""Rise time of the thesis's PI at 12.5 deg (Table 4.5), the default time scale of de."""
SKFUZZY_UNIVERSE_POINTS = 301
"""Points of the scikit-fuzzy universes (input steps 1/150, output 1/150: every vertex is a
point; its centroid then differs from the exact one by about 4e-5)."""


# --- how the tables are read ------------------------------------------------------------------

OUTPUT_READINGS = ("factor", "normalised", "zti")
"""What a rule output means (:class:`FuzzyReading`)."""
ORIENTATIONS = ("rows_e", "rows_de")
INPUT_SCALINGS = ("drive", "command", "unit", "fitted")
ERROR_RATES = ("filtered", "per_sample")
ZTI_FACTOR_RANGES = {"pid": {"kp": (0.32 / 0.6, 1.0), "ki": (0.8, 2.0), "kd": (0.08 / 0.075, 0.15 / 0.075)},
                     "pi": {"kp": (0.32 / 0.45, 0.6 / 0.45), "ki": (0.8, 2.0)}}
"""[K_min, K_max] / K0 of the ``zti`` reading: Zhao, Tomizuka and Isaka (1993, *IEEE Trans. SMC*
23(5)) bound Kp in [0.32, 0.6] Ku and Kd in [0.08, 0.15] Ku Tu, here divided by the
Ziegler-Nichols base gains (Kp0 = 0.6 Ku for PID, 0.45 Ku for PI; Kd0 = 0.075 Ku Tu); their
Ki = Kp^2 / (alpha Kd) with alpha in [2, 5] is 4 / alpha = [0.8, 2] times the ZN Ki at the ZN point."""
FITTED_ERROR_FRACTION = 0.6898
"""The ``fitted`` scaling's error range as a fraction of the ``drive`` scaling's (output_limit / kp),
and :data:`FITTED_RATE_TIME_S` the time over which that error makes the rate's range: the values
``python -m pitchlab.tuning.calibration --fit-scaling`` finds for the normalised, rows-e, filtered
reading against Table 4.5's fuzzy rise times and slew rates (docs/fuzzy_readings.md)."""
FITTED_RATE_TIME_S = 0.3876
COMMAND_RANGE_V = 3.3
"""Error at the edge of the ``command`` scaling's universe, V: the thesis's largest command, 33 deg,
through Ktr = 0.1 V/deg (:class:`pitchlab.blocks.transmitters.TransmitterParams`)."""


@dataclass(frozen=True)
class FuzzyReading:
    """How the rule tables of Tables 4.2-4.4 are read: four choices the thesis leaves open.

    Attributes
    ----------
    output : {"factor", "normalised", "zti"}
        What a scheduled gain is, for the centroid y of the output sets evenly spaced Z..VL:
        ``factor``, y on [0, 2] times the base gain (M = 1 leaves it; pitchlab's first reading);
        ``normalised``, y on MATLAB's default output range [0, 1] times the base gain (M = 1/2);
        ``zti``, K_min + (K_max - K_min) y on [0, 1], the ranges of :data:`ZTI_FACTOR_RANGES`.
    orientation : {"rows_e", "rows_de"}
        Which input indexes the printed rows (the corner label "de/e" leaves it open).
    input_scaling : {"drive", "command", "unit", "fitted"}
        The error at the universe's edge: where the base proportional term alone saturates the
        drive (output_limit / kp); the largest command (:data:`COMMAND_RANGE_V`); 1 V (the
        voltages fed unscaled to universes of [-1, 1]); or :data:`FITTED_ERROR_FRACTION` of the
        drive's, fitted to Table 4.5's fuzzy rows. The rate's edge is that error over Table 4.5's
        PI rise time (0.17756 s), over :data:`FITTED_RATE_TIME_S` for ``fitted``, or 1 V/s for
        ``unit``.
    error_rate : {"filtered", "per_sample"}
        The FIS's de input: the filtered de/dt (V/s), or the difference e_k - e_(k-1) of
        successive controller samples (V, normalised by the error's own range): a Simulink
        diagram with a unit delay. The PID law's own derivative term stays de/dt.
    """

    output: str = "factor"
    orientation: str = "rows_e"
    input_scaling: str = "drive"
    error_rate: str = "filtered"

    def __post_init__(self):
        for field, allowed in (("output", OUTPUT_READINGS), ("orientation", ORIENTATIONS),
                               ("input_scaling", INPUT_SCALINGS), ("error_rate", ERROR_RATES)):
            value = getattr(self, field)
            if value not in allowed:
                raise ValueError(f"fuzzy reading {field} {value!r}: allowed {', '.join(allowed)}")

    def gain_map(self, variant: str, gain: str) -> tuple[float, float]:
        """(a, b) with the scheduled factor a + b y for the surface's y on [0, 2]."""
        if self.output == "factor":
            return 0.0, 1.0
        if self.output == "normalised":
            return 0.0, 0.5
        low, high = ZTI_FACTOR_RANGES[variant][gain]
        return low, (high - low) * 0.5

    def ranges(self, base: "PIDGains") -> tuple[float, float]:
        """Default (error range V, error-rate range) of this reading for ``base``."""
        time_s = RISE_TIME_TABLE_4_5_S
        if self.input_scaling == "unit":
            e_range = 1.0
        elif self.input_scaling == "command":
            e_range = COMMAND_RANGE_V
        else:
            if not base.kp > 0:
                raise ValueError(f"fuzzy base gain kp must be positive for the {self.input_scaling} scaling")
            e_range = base.output_limit_v / base.kp
            if self.input_scaling == "fitted":
                e_range *= FITTED_ERROR_FRACTION
                time_s = FITTED_RATE_TIME_S
        if self.error_rate == "per_sample":
            return e_range, e_range
        return e_range, (1.0 if self.input_scaling == "unit" else e_range / time_s)

    def as_dict(self) -> dict:
        return {"output": self.output, "orientation": self.orientation, "input_scaling": self.input_scaling,
                "error_rate": self.error_rate}

    @classmethod
    def from_dict(cls, data) -> "FuzzyReading":
        if not isinstance(data, dict):
            raise ValueError("fuzzy reading must be a JSON object")
        unknown = set(data) - {"output", "orientation", "input_scaling", "error_rate"}
        if unknown:
            raise ValueError(f"fuzzy reading: unknown field {sorted(unknown)[0]!r}")
        return cls(**{k: str(v) for k, v in data.items()})

    def label(self) -> str:
        return f"{self.output}/{self.orientation}/{self.input_scaling}/{self.error_rate}"


LEGACY_READING = FuzzyReading()
"""The reading pitchlab flew before it was a parameter: an artefact without a ``reading`` field
was made under it and loads with it."""
READINGS = {
    "factor": LEGACY_READING,
    "normalised": FuzzyReading("normalised", "rows_e", "fitted", "filtered"),
    "normalised-drive": FuzzyReading("normalised", "rows_e", "drive", "filtered"),
    "zti": FuzzyReading("zti", "rows_e", "drive", "filtered"),
}
"""Named readings (``--fuzzy-reading``); docs/fuzzy_readings.md measures all 48 combinations."""
DEFAULT_READING = "normalised"
"""The reading Table 4.5's fuzzy rows pick (docs/fuzzy_readings.md)."""


def reading_named(name: str) -> FuzzyReading:
    """The registered reading ``name``; ValueError naming the allowed ones."""
    try:
        return READINGS[name]
    except KeyError:
        raise ValueError(f"unknown fuzzy reading {name!r}; allowed: {', '.join(READINGS)}") from None


# --- the definition, in scikit-fuzzy ---------------------------------------------------------

def _trimf_points(peaks, k):
    h = peaks[1] - peaks[0]
    left = peaks[k] - h if k > 0 else peaks[k]
    right = peaks[k] + h if k < len(peaks) - 1 else peaks[k]
    return [left, peaks[k], right]


def _table(gain: str, orientation: str = "rows_e") -> tuple:
    """The rule table of ``gain`` indexed [e][de]: as printed, or transposed for ``rows_de``."""
    table = TABLES[gain]
    return table if orientation == "rows_e" else tuple(zip(*table))


def skfuzzy_system(variant: str = "pid", orientation: str = "rows_e"):
    """The Mamdani system in scikit-fuzzy, on normalised inputs ``e`` and ``de`` in [-1, 1].

    Antecedents ``e``, ``de``; consequents ``kp``, ``ki`` (and ``kd``), gain factors on [0, 2].
    Returns a ``skfuzzy.control.ControlSystem``.
    """
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    gains = _variant_gains(variant)
    u_in = np.linspace(-1.0, 1.0, SKFUZZY_UNIVERSE_POINTS)
    u_out = np.linspace(*OUTPUT_UNIVERSE, SKFUZZY_UNIVERSE_POINTS)
    e = ctrl.Antecedent(u_in, "e")
    de = ctrl.Antecedent(u_in, "de")
    for var in (e, de):
        for k, term in enumerate(INPUT_TERMS):
            var[term] = fuzz.trimf(u_in, _trimf_points(INPUT_PEAKS, k))
    outs = {}
    for gain in gains:
        out = ctrl.Consequent(u_out, gain, defuzzify_method="centroid")
        for k, term in enumerate(OUTPUT_TERMS):
            out[term] = fuzz.trimf(u_out, _trimf_points(OUTPUT_PEAKS, k))
        outs[gain] = out
    rules = []
    for i, e_term in enumerate(INPUT_TERMS):
        for j, de_term in enumerate(INPUT_TERMS):
            consequents = [outs[g][_table(g, orientation)[i][j]] for g in gains]
            rules.append(ctrl.Rule(e[e_term] & de[de_term], consequents))
    return ctrl.ControlSystem(rules)


def _variant_gains(variant: str) -> tuple:
    try:
        return VARIANTS[variant]
    except KeyError:
        raise ValueError(f"fuzzy variant {variant!r}: allowed {', '.join(VARIANTS)}") from None


# --- the exact centroid, vectorised -------------------------------------------------------------

def _input_memberships(x: np.ndarray) -> np.ndarray:
    """Memberships of the seven input triangles, shape x.shape + (7,); x clipped to [-1, 1]."""
    x = np.clip(x, -1.0, 1.0)
    peaks = np.asarray(INPUT_PEAKS)
    return np.clip(1.0 - np.abs(x[..., None] - peaks) * 3.0, 0.0, 1.0)


def _centroid(cuts: np.ndarray) -> np.ndarray:
    """Exact centroid of max_k min(cut_k, T_k(y)) over [0, 2]; cuts shape (N, 7), in [0, 1].

    Between peaks j and j+1 (u in [0, 1] across the interval) only T_j = 1 - u and
    T_j+1 = u are non-zero, so the aggregate is f(u) = max(g1, g2) with g1 = min(a, 1 - u)
    non-increasing and g2 = min(b, u) non-decreasing (a, b the two cuts). They cross once, at
    u* = 1/2 if min(a, b) >= 1/2, else a if a <= b, else 1 - b; f is g1 before u* and g2 after,
    and both have closed-form integrals and first moments.
    """
    h = 1.0 / 3.0
    a = cuts[:, :-1]
    b = cuts[:, 1:]
    t = np.where(np.minimum(a, b) >= 0.5, 0.5, np.where(a <= b, a, 1.0 - b))
    s = 1.0 - a                                   # where g1 leaves its plateau
    low = t <= s
    t2, t3, s2, s3 = t * t, t * t * t, s * s, s * s * s
    area1 = np.where(low, a * t, a * s + (t - s) - (t2 - s2) * 0.5)               # int_0^t g1
    moment1 = np.where(low, a * t2 * 0.5, a * s2 * 0.5 + (t2 - s2) * 0.5 - (t3 - s3) / 3.0)
    high = t >= b                                 # g2 is on its plateau after t
    b2 = b * b
    area2 = np.where(high, b * (1.0 - t), (b2 - t2) * 0.5 + b * (1.0 - b))        # int_t^1 g2
    moment2 = np.where(high, b * (1.0 - t2) * 0.5, (b2 * b - t3) / 3.0 + b * (1.0 - b2) * 0.5)
    area = area1 + area2
    moment = moment1 + moment2
    starts = np.asarray(OUTPUT_PEAKS[:-1])
    return (h * starts * area + h * h * moment).sum(axis=1) / (h * area).sum(axis=1)


def mamdani_gain_factors(e_norm, de_norm, variant: str = "pid", orientation: str = "rows_e") -> dict:
    """Gain factors of the Mamdani system at normalised inputs (arrays of one shape).

    The same system as :func:`skfuzzy_system` (min, max, centroid), with the centroid taken
    exactly on the continuous output universe. Returns ``{gain: array}``.
    """
    gains = _variant_gains(variant)
    e_norm = np.asarray(e_norm, dtype=float)
    de_norm = np.asarray(de_norm, dtype=float)
    shape = np.broadcast(e_norm, de_norm).shape
    me = _input_memberships(np.broadcast_to(e_norm, shape).ravel())
    md = _input_memberships(np.broadcast_to(de_norm, shape).ravel())
    strength = np.minimum(me[:, :, None], md[:, None, :])                         # (N, 7 e, 7 de)
    out = {}
    for gain in gains:
        index = np.array([[OUTPUT_TERMS.index(t) for t in row] for row in _table(gain, orientation)])
        cuts = np.zeros((strength.shape[0], len(OUTPUT_TERMS)))
        for k in range(len(OUTPUT_TERMS)):
            mask = index == k
            if mask.any():
                cuts[:, k] = strength[:, mask].max(axis=1)
        out[gain] = _centroid(cuts).reshape(shape)
    return out


# --- the lookup surface ---------------------------------------------------------------------------

class GainSurface:
    """The gain factors tabulated on an ``n`` x ``n`` grid over [-1, 1]^2 (rows e, columns de),
    as flat Python lists, read by bilinear interpolation: pure-Python scalars, no numpy.

    Attributes
    ----------
    n : int
    gains : tuple of str
    tables : tuple of list
        One flat list per gain, node (i, j) at ``i * n + j``.
    """

    def __init__(self, variant: str = "pid", n: int = SURFACE_POINTS, chunk: int = 20000,
                 orientation: str = "rows_e"):
        if n < 7 or (n - 1) % 6:
            raise ValueError(f"surface points n = {n} must be 6 m + 1 (at least 7)")
        self.variant = variant
        self.orientation = orientation
        self.gains = _variant_gains(variant)
        self.n = n
        grid = np.linspace(-1.0, 1.0, n)
        ee, dd = np.meshgrid(grid, grid, indexing="ij")
        ee, dd = ee.ravel(), dd.ravel()
        values = {g: np.empty(ee.size) for g in self.gains}
        for start in range(0, ee.size, chunk):
            part = mamdani_gain_factors(ee[start:start + chunk], dd[start:start + chunk], variant, orientation)
            for g in self.gains:
                values[g][start:start + chunk] = part[g]
        self.tables = tuple(values[g].tolist() for g in self.gains)

    def lookup(self, e_norm: float, de_norm: float) -> tuple:
        """Gain factors at one point (inputs clipped to [-1, 1])."""
        n = self.n
        top = n - 1
        x = (e_norm + 1.0) * 0.5 * top
        y = (de_norm + 1.0) * 0.5 * top
        x = top if x > top else (x if x > 0.0 else 0.0)     # NaN reads the corner; the law keeps it
        y = top if y > top else (y if y > 0.0 else 0.0)
        i = int(x)
        j = int(y)
        if i == top:
            i -= 1
        if j == top:
            j -= 1
        fx = x - i
        fy = y - j
        k = i * n + j
        out = []
        for t in self.tables:
            a = t[k]
            b = t[k + 1]
            c = t[k + n]
            out.append(a + (b - a) * fy + (c - a + (t[k + n + 1] - c - b + a) * fy) * fx)
        return tuple(out)


def gain_surface(variant: str = "pid", n: int = SURFACE_POINTS, orientation: str = "rows_e") -> GainSurface:
    """The shared surface of a variant and table orientation, built once per process (about 1 s),
    however its arguments are passed."""
    return _shared_surface(variant, n, orientation)


@lru_cache(maxsize=None)
def _shared_surface(variant: str, n: int, orientation: str) -> GainSurface:
    return GainSurface(variant, n, orientation=orientation)


# --- parameters and controller ----------------------------------------------------------------

@dataclass(frozen=True)
class FuzzyPIDParams:
    """A fuzzy-PI or fuzzy-PID controller.

    Attributes
    ----------
    variant : {"pi", "pid"}
        Fuzzy-PI schedules Kp and Ki (Tables 4.2-4.3); fuzzy-PID also Kd (Table 4.4).
    base : PIDGains
        Base gains Kp0, Ki0, Kd0, the derivative filter Tf (s) that makes de, and the output
        limit (V).
    error_range_v : float
        Error at the edge of the input universe, V (e / error_range_v is the normalised e).
    error_rate_range_v_per_s : float
        Error rate at the edge of its universe, V/s (V for a ``per_sample`` reading).
    reading : FuzzyReading
        How the tables are read (:class:`FuzzyReading`).
    """

    variant: str
    base: PIDGains
    error_range_v: float
    error_rate_range_v_per_s: float
    reading: FuzzyReading = LEGACY_READING

    def __post_init__(self):
        self.validate()

    @classmethod
    def from_gains(cls, base: PIDGains, variant: str = "pid",
                   reading: FuzzyReading | str = DEFAULT_READING) -> "FuzzyPIDParams":
        """The untuned controller on ``base``, with the input ranges the reading's scaling gives
        (:meth:`FuzzyReading.ranges`). Fuzzy-PI drops ``base.kd``."""
        _variant_gains(variant)
        reading = reading_named(reading) if isinstance(reading, str) else reading
        if variant == "pi":
            base = replace(base, kd=0.0)
        e_range, de_range = reading.ranges(base)
        return cls(variant, base, e_range, de_range, reading)

    def validate(self) -> None:
        """Raise ValueError (one line, naming the field) unless every value is usable."""
        _variant_gains(self.variant)
        if not isinstance(self.base, PIDGains):
            raise ValueError("fuzzy base must be a PIDGains")
        if not isinstance(self.reading, FuzzyReading):
            raise ValueError("fuzzy reading must be a FuzzyReading")
        for name in ("error_range_v", "error_rate_range_v_per_s"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"fuzzy {name} = {value} is not finite")
            if value <= 0:
                raise ValueError(f"fuzzy {name} = {value} must be positive")
        self.base.validate()
        if self.variant == "pi" and self.base.kd != 0.0:
            raise ValueError("fuzzy-PI base kd must be 0")

    # flat vector view, for the optimisers
    def vector_names(self) -> tuple:
        """Names of :meth:`to_vector`'s entries."""
        return ("error_range_v", "error_rate_range_v_per_s") + tuple(self.gains)

    @property
    def gains(self) -> tuple:
        """Scheduled gain names: ``("kp", "ki")`` or ``("kp", "ki", "kd")``."""
        return VARIANTS[self.variant]

    def to_vector(self) -> np.ndarray:
        """The tunable values: the two input ranges and the base gains of :attr:`gains`."""
        return np.array([self.error_range_v, self.error_rate_range_v_per_s]
                        + [getattr(self.base, g) for g in self.gains], dtype=float)

    def from_vector(self, x) -> "FuzzyPIDParams":
        """A copy with :meth:`to_vector`'s values replaced (ValueError if invalid); same reading."""
        x = np.asarray(x, dtype=float).ravel()
        names = self.vector_names()
        if x.size != len(names):
            raise ValueError(f"fuzzy vector has {x.size} values, expected {len(names)}")
        base = replace(self.base, **{g: float(v) for g, v in zip(self.gains, x[2:])})
        return FuzzyPIDParams(self.variant, base, float(x[0]), float(x[1]), self.reading)

    def gains_at_rest(self) -> PIDGains:
        """The base gains as the reading schedules them at e = de = 0: the linear controller
        the fuzzy one is near the set point (an ANFIS trained on it takes its integral gain)."""
        surface = gain_surface(self.variant, orientation=self.reading.orientation)
        factors = dict(zip(self.gains, surface.lookup(0.0, 0.0)))
        scaled = {}
        for g in self.gains:
            a, b = self.reading.gain_map(self.variant, g)
            scaled[g] = getattr(self.base, g) * (a + b * factors[g])
        return replace(self.base, **scaled)

    def small_signal(self):
        """The local description of the law at its set point, e = de = 0 (the trim held):
        a :class:`.small_signal.SmallSignal` from the partial derivatives of the flown law on
        its lookup surface.

        The law is ``U = Kp(e, de) e + integral(Ki(e, de) e) dt + Kd(e, de) de``. Its partial
        derivatives at the origin are taken by central differences (half-width 1e-6 of each
        input's range) on the bilinear surface the controller reads: dU/de, d(Ki e)/de and
        dU/d(de). Since each scheduled gain multiplies e or de, which vanish there, the gain
        factors' own slopes drop out, and the result equals the gains the surface schedules at
        rest (:meth:`gains_at_rest`): to first order a fuzzy-PID about its set point is a PID.
        The scheduling acts only at finite amplitude.
        """
        surface = gain_surface(self.variant, orientation=self.reading.orientation)
        per_sample = self.reading.error_rate == "per_sample"
        maps = {g: self.reading.gain_map(self.variant, g) for g in self.gains}
        base = self.base

        def factors(e, rate):
            rule = e / self.error_range_v if per_sample else rate / self.error_rate_range_v_per_s
            return dict(zip(self.gains, surface.lookup(e / self.error_range_v, rule)))

        def gain(g, f):
            a, b = maps[g]
            return getattr(base, g) * (a + b * f[g])

        def proportional(e, rate):  # U without the integral
            f = factors(e, rate)
            return gain("kp", f) * e + (gain("kd", f) * rate if "kd" in f else 0.0)

        def integrand(e, rate):
            return gain("ki", factors(e, rate)) * e

        he, hr = 1e-6 * self.error_range_v, 1e-6 * self.error_rate_range_v_per_s
        return SmallSignal(kp=partial(proportional, (0.0, 0.0), 0, he), ki=partial(integrand, (0.0, 0.0), 0, he),
                           kd=partial(proportional, (0.0, 0.0), 1, hr), derivative_filter_s=base.derivative_filter_s,
                           exact=False,
                           operating_point={"error_v": 0.0, "error_rate_v_per_s": 0.0, "output_v": 0.0},
                           note=f"fuzzy_{self.variant}: partial derivatives of the law on its lookup surface at "
                                "e = de = 0 (a local description)")

    def build(self) -> "FuzzyPIDController":
        """A fresh controller (the shared gain surface of the variant and orientation)."""
        return FuzzyPIDController(self)

    def as_dict(self) -> dict:
        """JSON-ready; ``type`` names the controller (``fuzzy_pi`` or ``fuzzy_pid``)."""
        return {"type": f"fuzzy_{self.variant}", "variant": self.variant, "base": self.base.as_dict(),
                "error_range_v": self.error_range_v, "error_rate_range_v_per_s": self.error_rate_range_v_per_s,
                "reading": self.reading.as_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> "FuzzyPIDParams":
        """Inverse of :meth:`as_dict`; ValueError (one line, naming the field) on bad values.

        A dictionary without ``reading`` was written before the reading was a parameter, under
        :data:`LEGACY_READING`, and loads with it: never with today's default."""
        try:
            base = data["base"]
            if not isinstance(base, dict):
                raise ValueError("fuzzy controller field base must be a JSON object")
            gains = PIDGains(**{k: _number(f"base.{k}", v) for k, v in base.items()})
            reading = FuzzyReading.from_dict(data["reading"]) if "reading" in data else LEGACY_READING
            return cls(str(data["variant"]), gains, _number("error_range_v", data["error_range_v"]),
                       _number("error_rate_range_v_per_s", data["error_rate_range_v_per_s"]), reading)
        except KeyError as exc:
            raise ValueError(f"fuzzy controller field {exc.args[0]} is missing") from None
        except TypeError as exc:
            raise ValueError(f"fuzzy controller: {exc}") from None


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"fuzzy {name} = {value!r} is not a number")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"fuzzy {name} = {value} is not finite")
    return value


class FuzzyPIDController:
    """Fuzzy-PI or fuzzy-PID: error voltage (V) in, controller output (V) out.

    Attributes
    ----------
    output : float
        Latest output, V.
    integral : float
        Integral term, V.
    error_rate : float
        Filtered de/dt, V/s.
    factors : tuple
        Latest gain factors (yp, yi[, yd]).
    """

    def __init__(self, params: FuzzyPIDParams, surface: GainSurface | None = None):
        params.validate()
        self.params = params
        reading = params.reading
        self.surface = surface if surface is not None else gain_surface(params.variant,
                                                                        orientation=reading.orientation)
        if self.surface.gains != params.gains or getattr(self.surface, "orientation", "rows_e") != reading.orientation:
            raise ValueError("the gain surface does not match the fuzzy variant and orientation")
        b = params.base
        # the reading's map a + b y, folded into the base gains: K = K0 a + K0 b y
        maps = {g: reading.gain_map(params.variant, g) for g in params.gains}
        self._kp_a, self._kp0 = b.kp * maps["kp"][0], b.kp * maps["kp"][1]
        self._ki_a, self._ki0 = b.ki * maps["ki"][0], b.ki * maps["ki"][1]
        kd_map = maps.get("kd", (0.0, 1.0))
        self._kd_a, self._kd0 = b.kd * kd_map[0], b.kd * kd_map[1]
        self._per_sample = reading.error_rate == "per_sample"
        self._tf = b.derivative_filter_s
        self._limit = b.output_limit_v
        self._inv_e = 1.0 / params.error_range_v
        self._inv_de = 1.0 / params.error_rate_range_v_per_s
        self._n = self.surface.n
        self._tables = self.surface.tables
        self._pid = params.variant == "pid"
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.error_rate = 0.0
        self._previous_error = None
        self.output = 0.0
        self.factors = (1.0,) * len(self.params.gains)

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` s with error ``u`` (V); return the output (V)."""
        e = u
        prev = self._previous_error
        if prev is None:
            prev = e
        tf = self._tf
        rate = (tf * self.error_rate + (e - prev)) / (tf + dt)
        self.error_rate = rate
        self._previous_error = e
        rule_rate = e - prev if self._per_sample else rate
        # bilinear read of the surface, inlined from GainSurface.lookup
        n = self._n
        top = n - 1
        x = (e * self._inv_e + 1.0) * 0.5 * top
        y = (rule_rate * self._inv_de + 1.0) * 0.5 * top
        x = top if x > top else (x if x > 0.0 else 0.0)     # NaN reads the corner; the law keeps it
        y = top if y > top else (y if y > 0.0 else 0.0)
        i = int(x)
        j = int(y)
        if i == top:
            i -= 1
        if j == top:
            j -= 1
        fx = x - i
        fy = y - j
        k = i * n + j
        k1 = k + 1
        kn = k + n
        kn1 = kn + 1
        tables = self._tables
        t = tables[0]
        a = t[k]; b = t[k1]; c = t[kn]
        fp = a + (b - a) * fy + (c - a + (t[kn1] - c - b + a) * fy) * fx
        t = tables[1]
        a = t[k]; b = t[k1]; c = t[kn]
        fi = a + (b - a) * fy + (c - a + (t[kn1] - c - b + a) * fy) * fx
        candidate = self.integral + (self._ki_a + self._ki0 * fi) * e * dt
        unclipped = (self._kp_a + self._kp0 * fp) * e + candidate
        if self._pid:
            t = tables[2]
            a = t[k]; b = t[k1]; c = t[kn]
            fd = a + (b - a) * fy + (c - a + (t[kn1] - c - b + a) * fy) * fx
            unclipped += (self._kd_a + self._kd0 * fd) * rate
            self.factors = (fp, fi, fd)
        else:
            self.factors = (fp, fi)
        out, self.integral = limit_with_conditional_integration(unclipped, candidate, self.integral, e,
                                                                self._limit)
        self.output = out
        return out


class FuzzyKind(ControllerKind):
    """Fuzzy-PI or fuzzy-PID (Tables 4.2-4.4) on the plant's own PI/PID gains, its rule tables
    read as the run's fuzzy reading says; tuned by factors on its input ranges and base gains in
    [0, 4] (above a few times the plant's own gains the aircraft destabilises)."""

    params_type = FuzzyPIDParams
    group = GROUP_BASE
    bounds = (0.0, 4.0)
    reads_rule_tables = True
    fits_training_data = True
    fit_form = "controller"
    family = "fuzzy"

    def __init__(self, variant: str, rank: int):
        self.variant = variant
        self.name = f"fuzzy-{variant}"
        self.rank = rank

    def design(self, ctx: DesignContext) -> FuzzyPIDParams:
        return FuzzyPIDParams.from_gains(ctx.pid_gains(self.variant), self.variant, ctx.fuzzy_reading)

    def matches(self, spec) -> bool:
        return spec.variant == self.variant

    def reads_dict(self, data: dict) -> bool:
        return data.get("type") == f"fuzzy_{self.variant}"

    def describe(self, spec) -> str:
        return (f"fuzzy_{spec.variant} on base gains {_pid_text(spec.base)}, rule tables read "
                f"{spec.reading.label()}")


KINDS = (FuzzyKind("pi", 3), FuzzyKind("pid", 4))
