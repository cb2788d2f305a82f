"""Controller kinds: everything pitchlab knows of a kind of controller, carried by the kind.

A :class:`ControllerKind` knows its name and parameter class (build, to and from a dict), how
to design its untuned parameters on a plant (:meth:`ControllerKind.design`, given a
:class:`DesignContext`), whether it needs an artefact instead, its tunable vector's bounds
for the optimisers, the measurement-bus signals it reads, its group for the thesis's claims,
and where it came from (:class:`ControllerSource`, recorded with every run).

The registry (:mod:`.registry`) collects the built-in kinds from the ``KINDS`` of every module
of this package, adds a tuned variant per tunable kind and optimiser, and loads users' own
(:mod:`.loading`): adding a controller is one new file.

The protocol a user's controller class follows (:class:`UserKind` wraps it):

- ``design(plant)`` (classmethod): the untuned parameters on ``plant`` (a :class:`DesignContext`:
  the plant's PI/PID gains, drive limit, trim);
- ``build()``: a fresh controller block (``reset()``, ``step(dt, error_v)`` -> output V,
  ``output``; optionally ``bind(bus)`` for :mod:`.bus`);
- ``as_dict()`` and ``from_dict(data)`` (classmethod): JSON-ready parameters;
- optional: ``name`` (default the class name), ``signals`` (bus signal names read),
  ``group``, and for tuning ``to_vector()``, ``from_vector(x)`` and ``bounds`` (low, high) of
  the factors the optimisers search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import check_name
from pitchlab.controllers.styles import SINGLE_CASE
from pitchlab.controllers.bus import SIGNALS
from pitchlab.controllers import boundary

THESIS_OPTIMISERS = ("pso", "fpa")
"""The optimisers of the thesis's Chapter 5 (Tables 5.1/5.2); GA is the appendix's option."""
GROUP_BASE, GROUP_OPTIMISED, GROUP_OTHER = "base", "optimised", "other"
"""Ranking groups: the thesis's Table 4.5, its Tables 5.1/5.2, and everything else."""


@dataclass(frozen=True)
class ControllerSource:
    """Where a kind came from: ``origin`` is ``pitchlab`` (built in), ``module pkg.mod:Class``,
    ``file path.py:Class`` or ``entry point NAME (pkg.mod:Class)``; ``sha256`` is the digest of
    the file that defines it (None for built-ins: the code digest covers them). ``code`` is a
    file-loaded controller's source text, shipped to workers that may not share the disk."""

    origin: str = "pitchlab"
    sha256: str | None = None
    reference: str | None = None
    code: str | None = field(default=None, repr=False, compare=False)

    def as_dict(self) -> dict:
        return {"origin": self.origin, "sha256": self.sha256}


BUILTIN = ControllerSource()


class ControllerKind:
    """A kind of controller (subclass it, or let :class:`UserKind` wrap a user's class).

    Attributes
    ----------
    name : str
        The CLI and table name.
    group : str
        Ranking group (:data:`GROUP_BASE`, :data:`GROUP_OPTIMISED`, :data:`GROUP_OTHER`).
    params_type : type
        The parameter class (``build``, ``as_dict``, ``from_dict``).
    needs_artefact : bool
        True when the parameters come only from an artefact (trained or tuned).
    bounds : tuple of float or None
        Factor bounds for the optimisers; None: not tunable.
    signals : tuple of str
        Measurement-bus signals read (:data:`.bus.SIGNALS`).
    rank : int
        Listing order (the thesis's table order for the built-ins).
    """

    name: str = ""
    group: str = GROUP_OTHER
    params_type: type = object
    needs_artefact: bool = False
    bounds: tuple | None = None
    signals: tuple = ()
    optional_signals: tuple = ()
    """Bus signals read when the run gives them (NaN otherwise); never a reason to refuse a run."""
    rank: int = 100
    family: str = ""
    """Kinds tuned together in the thesis's tables (fuzzy-PI and fuzzy-PID: ``fuzzy``); default the name."""
    source: ControllerSource = BUILTIN
    reads_rule_tables: bool = False
    """Whether the untuned parameters depend on the fuzzy reading (``--fuzzy-reading``)."""
    fits_training_data: bool = False
    """Whether the kind has training data to fit (``pitchlab tune --objective fit``)."""
    runs_command: bool = False
    """Whether flying it runs a command its name gives (``exec:``); a scenario file may not name such a kind."""
    talks_to_peer: bool = False
    """Whether flying it hands the elevator to another process (``exec:``, ``tcp://``): it is sent the
    flight's measurements and flies its replies; a scenario file may not name such a kind either."""
    has_linear_model: bool = True
    """Whether :meth:`small_signal` describes the controller; False (an external peer): ``analyse``
    plans its excitation from :meth:`linear_stand_in` and reports only what the flights measure."""
    fit_form: str = ""
    """What the fit compares with the teacher's recording: ``fis`` (the FIS's static output on the
    training features) or ``controller`` (the controller replayed on the recorded errors)."""

    @property
    def tunable(self) -> bool:
        return self.bounds is not None

    @property
    def reference(self) -> str:
        """What names this kind in run settings and in a worker: the name, or a user's reference."""
        return self.source.reference or self.name

    def design(self, ctx: "DesignContext"):
        """The untuned parameters on the context's plant."""
        raise PitchlabError(f"controller {self.name!r} has no untuned form; it needs an artefact "
                            "(pitchlab tune / train-anfis, or --params FILE)")

    def from_dict(self, data: dict):
        """The parameters ``as_dict()`` made (ValueError, one line, if unusable)."""
        return self.params_type.from_dict(data)

    def block(self, spec, settings):
        """A fresh controller block of ``spec`` for a run with ``settings`` (a
        :class:`pitchlab.flight.settings.RunSettings`): ``spec.build()``, behind the boundary for
        a user's kind (:func:`.boundary.build_block`)."""
        return boundary.build_block(self, spec)

    def describe(self, spec) -> str:
        """One line for a flight's summary: the parameters that matter."""
        base = getattr(spec, "base", None)
        text = ", ".join(f"{k} {_short(v)}" for k, v in spec.as_dict().items() if not isinstance(v, (dict, list)))
        if base is not None and hasattr(base, "kp"):
            text = (f"{text}, " if text else "") + _pid_text(base)
        return text

    def small_signal(self, spec):
        """The controller's small-signal description about the trim held
        (:class:`.small_signal.SmallSignal`): its parameters' ``small_signal()``. PitchlabError,
        one line, for parameters that have none."""
        method = getattr(spec, "small_signal", None)
        if not callable(method):
            raise PitchlabError(f"controller {self.name}: its parameters ({type(spec).__name__}) give no "
                                "small_signal() (a SmallSignal: kp, ki, kd, derivative filter), so it cannot be "
                                "linearised (docs/analysis.md)")
        return method()

    def linear_stand_in(self, spec):
        """For a kind without a linear model, ``(reference, parameters)`` of an in-process
        controller whose linear model plans ``analyse``'s excitation (never reported as this
        kind's); None for a kind that has its own (:meth:`small_signal`)."""

    def tuned_base(self):
        """For a tuned variant, the kind it tunes; else None."""
        return None

    def matches(self, spec) -> bool:
        """Whether ``spec`` (of :attr:`params_type`) is this kind's, where kinds share a type."""
        return True

    def reads_dict(self, data: dict) -> bool:
        """Whether a parameter dictionary without a known kind is this kind's (its ``type`` tag)."""
        return False

    def as_dict(self) -> dict:
        """What a run records of the kind."""
        return {"name": self.name, **self.source.as_dict()}

    def __repr__(self) -> str:
        return f"<controller kind {self.name} ({self.source.origin})>"


def _short(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _pid_text(g) -> str:
    return f"Kp {g.kp:.4g}, Ki {g.ki:.4g} 1/s, Kd {g.kd:.4g} s, |U| <= {g.output_limit_v:.3g} V"


class TunedKind(ControllerKind):
    """A tunable kind as one optimiser tuned it: flown from its artefact."""

    needs_artefact = True

    def __init__(self, base: ControllerKind, optimiser: str, rank: int = 200, style=None):
        self.base = base
        self.optimiser = optimiser
        self.style = SINGLE_CASE if style is None else style
        """How it was tuned (:class:`.styles.TuningStyle`)."""
        self.name = self.style.variant_name(base.name, optimiser)
        self.params_type = base.params_type
        thesis = self.style.thesis and optimiser in THESIS_OPTIMISERS and base.group == GROUP_BASE
        self.group = GROUP_OPTIMISED if thesis else GROUP_OTHER
        self.signals = base.signals
        self.family = base.family
        self.rank = rank
        self.source = base.source
        self.reads_rule_tables = False

    @property
    def reference(self) -> str:
        if self.base.source.reference is None:
            return self.style.variant_name(self.base.reference, self.optimiser)
        return self.name

    def from_dict(self, data):
        return self.base.from_dict(data)

    def describe(self, spec) -> str:
        return self.base.describe(spec)

    def tuned_base(self):
        return self.base


class UserKind(ControllerKind):
    """A user's controller class (module docstring: the protocol) as a kind."""

    REQUIRED = ("design", "build", "as_dict", "from_dict")

    def __init__(self, cls: type, source: ControllerSource, strict: bool = True):
        required = self.REQUIRED if strict else ("build", "as_dict")
        missing = [m for m in required if not callable(getattr(cls, m, None))]
        where = source.reference or f"{cls.__module__}:{cls.__qualname__}"
        if missing:
            raise PitchlabError(f"controller {where}: {cls.__qualname__} lacks {', '.join(missing)}; a controller "
                                f"class has {', '.join(self.REQUIRED)} (docs/extending.md)")
        self.params_type = cls
        self.name = check_name(getattr(cls, "name", cls.__name__), f"controller {where}: {cls.__qualname__}.name")
        self.family = self.name
        self.group = str(getattr(cls, "group", GROUP_OTHER))
        self.signals = tuple(getattr(cls, "signals", ()))
        self.source = source

        unknown = [s for s in self.signals if s not in SIGNALS]
        if unknown:
            raise PitchlabError(f"controller {where}: signals names {unknown[0]!r}; allowed: {', '.join(SIGNALS)}")
        bounds = getattr(cls, "bounds", None)
        tunable = callable(getattr(cls, "to_vector", None)) and callable(getattr(cls, "from_vector", None))
        if bounds is not None:
            try:
                low, high = (float(b) for b in bounds)
            except (TypeError, ValueError):
                raise PitchlabError(f"controller {where}: bounds = {bounds!r} must be (low, high)") from None
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise PitchlabError(f"controller {where}: bounds = {bounds!r} must be finite with low < high")
            self.bounds = (low, high) if tunable else None

    def design(self, ctx: "DesignContext"):
        if not callable(getattr(self.params_type, "design", None)):
            return super().design(ctx)
        spec = boundary.call(boundary.where_of(self), "design()", self.params_type.design, ctx)
        check_spec(self, spec)
        return spec

    def from_dict(self, data):
        try:
            spec = self.params_type.from_dict(data)
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"{self.name}: {exc}") from None
        except (KeyboardInterrupt, PitchlabError):
            raise
        except BaseException as exc:  # noqa: BLE001 - the user's code failed, SystemExit included
            raise boundary.failure(boundary.where_of(self), "from_dict()", exc) from None
        check_spec(self, spec)
        return spec


class DesignContext(Protocol):
    """What a kind's :meth:`ControllerKind.design` may ask of the plant it designs for (the design
    layer's :class:`pitchlab.design.context.DesignContext` is the implementation).

    Attributes
    ----------
    plant : str
        The plant's name.
    fuzzy_reading : str
        How the rule tables are read (:data:`pitchlab.controllers.fuzzy_pid.READINGS`).
    drive_output_limit_v : float
        The controller output, V, at which the servo drive saturates.
    transmitter_gain_v_per_rad : float
        The pitch and follow-up transmitters' gain, V/rad.
    """

    plant: str
    fuzzy_reading: str
    drive_output_limit_v: float
    transmitter_gain_v_per_rad: float

    def pid_gains(self, variant: str = "pid"):
        """The plant's untuned PI (``"pi"``) or PID (``"pid"``) gains."""

    def trim(self) -> dict:
        """The plant's trim at the scenario's initial conditions."""


def check_spec(kind: ControllerKind, spec) -> None:
    """PitchlabError unless ``spec`` has ``build`` and ``as_dict``."""
    for method in ("build", "as_dict"):
        if not callable(getattr(spec, method, None)):
            raise PitchlabError(f"controller {kind.name}: its parameters ({type(spec).__name__}) lack {method}()")


