"""The aircraft linearised at a scenario's trim: JSBSim's ``FGLinearization`` as a state-space model.

The plant is built and engaged as a run does it (:func:`pitchlab.flight.run.make_plant`, then
``engage()``: reset, ``simulation/do_simple_trim``), then JSBSim's own linearisation
(``jsbsim.FGLinearization``, FGStateSpace's numerical Jacobians of the state derivatives) is
taken there. The wing leveler is switched off for the linearisation: its aileron integrator is
no state of JSBSim's state vector, so with it on every perturbed evaluation also moves the
ailerons and the Jacobian picks up a bias (c172x at 3084 m, 100 KCAS, measured: about -0.028
1/s^2 in every column of the q row, and a phugoid that comes out unstable). The leveler acts
on the lateral axis only; the longitudinal modes are the bare airframe's.

JSBSim's units (ft, ft/s, rev/min) are converted to SI (m, m/s, rad/s); inputs are JSBSim's
normalised commands (``ThtlCmd``, ``DaCmd``, ``DeCmd``, ``DrCmd``: ``fcs/*-cmd-norm``).

Two more things are measured at the trim for the loop's linear model (:mod:`.loop`):

- ``elevator_rad_per_cmd``, the static gain from ``DeCmd`` to the profile's elevator property,
  by a central difference with JSBSim's integration suspended (no time passes): the channel's
  servo writes the elevator in rad, so the input column ``DeCmd`` is divided by it
  (c172x: 0.40135 rad, the down side of its -28/+23 deg ``aerosurface_scale``, where the trim
  sits);
- ``integrators``: the explicit integration scheme JSBSim applies to each state
  (:data:`STATE_INTEGRATORS`, the ``simulation/integrator/*`` properties). JSBSim 1.x runs
  FGPropagate first in a frame, integrating the derivatives the previous frame computed, so
  the frame's integration is ``x[k+1] = x[k] + dt sum_j beta_j f[k-j]`` with
  ``f[k] = f(x[k], u[k])`` and ``u[k]`` the input set *before the previous* ``run()``: an
  elevator change shows in the states one frame after it is written (measured: q does not move
  in the first frame after a step of ``pitchlab/servo/elevator-delta-rad``, and moves by
  ``dt * dq'/d(delta)`` in the second).

Analysis needs python-control (``pip install control``); it is imported when called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pitchlab.core.errors import PitchlabError
from pitchlab.flight.settings import RunSettings
from pitchlab.plants import AircraftKind
from pitchlab.core.units import FT
from pitchlab.core import jsbsim_properties as P
from pitchlab.flight.run import make_plant
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.plants.base import TrimError
from pitchlab.analysis.loop import Airframe
from pitchlab.analysis.modes import longitudinal_states

SI_UNITS = {"ft/s": (FT, "m/s"), "ft": (FT, "m"), "rev/min": (2.0 * math.pi / 60.0, "rad/s")}
"""JSBSim unit -> (factor to SI, SI unit); other units (rad, rad/s, norm) are kept."""


@dataclass(frozen=True)
class Linearisation:
    """A linear model of the aircraft about its trim, dx/dt = A x + B u, y = C x + D u.

    Attributes
    ----------
    system : control.StateSpace
        ``control.ss(A, B, C, D)``, SI states and outputs (see ``state_units``), time in s.
    state_names, input_names, output_names : tuple of str
        JSBSim's names (``Vt``, ``Alpha``, ``Theta``, ``Q``, ``Rpm0``, ..., ``Alt``).
    state_units, input_units, output_units : tuple of str
        SI units of each (``m/s``, ``rad``, ``rad/s``, ``m``, ``norm``).
    x0, u0, y0 : tuple of float
        The trim point in those units.
    trim : dict
        The plant's trim report (:attr:`pitchlab.plants.aircraft.AircraftPlant.trim`).
    scenario : str
        The scenario whose trim this is.
    elevator_rad_per_cmd : float
        d(elevator, rad, JSBSim sign) / d(DeCmd) at the trim (nan: not measured).
    integrators : dict
        State name -> JSBSim's Adams-Bashforth-type coefficients ``(beta_0, beta_1, ...)`` of
        its integration (:data:`STATE_INTEGRATORS`).
    """

    system: object
    state_names: tuple
    input_names: tuple
    output_names: tuple
    state_units: tuple
    input_units: tuple
    output_units: tuple
    x0: tuple
    u0: tuple
    y0: tuple
    trim: dict = field(default_factory=dict)
    scenario: str = ""
    elevator_rad_per_cmd: float = math.nan
    integrators: dict = field(default_factory=dict)

    @property
    def A(self) -> np.ndarray:
        """System matrix, SI, 1/s (per unit of the states' ratio)."""
        return np.asarray(self.system.A)

    def state_index(self, name: str) -> int:
        """Index of the state ``name``; PitchlabError if the model has none."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise PitchlabError(f"the linearisation has no state {name!r} "
                                f"(states: {', '.join(self.state_names)})") from None

    def subsystem(self, states) -> np.ndarray:
        """The rows and columns of A for ``states`` (names), in that order."""
        idx = [self.state_index(s) for s in states]
        return self.A[np.ix_(idx, idx)]


STATE_INTEGRATORS = {
    "Vt": "translational_rate", "Alpha": "translational_rate", "Beta": "translational_rate",
    "P": "rotational_rate", "Q": "rotational_rate", "R": "rotational_rate",
    "Phi": "rotational_position", "Theta": "rotational_position", "Psi": "rotational_position",
    "Alt": "translational_position", "Latitude": "translational_position", "Longitude": "translational_position",
}
"""FGLinearization state -> the group of FGPropagate's integrators it follows
(:data:`pitchlab.core.jsbsim_properties.INTEGRATOR_PROPERTIES`); other states (the engines' ``Rpm*``,
integrated by their own models once a frame) are taken as rectangular Euler."""

INTEGRATOR_COEFFICIENTS = {
    0: (0.0,),
    1: (1.0,),
    2: (0.5, 0.5),
    3: (1.5, -0.5),
    4: (23.0 / 12.0, -16.0 / 12.0, 5.0 / 12.0),
    5: (55.0 / 24.0, -59.0 / 24.0, 37.0 / 24.0, -9.0 / 24.0),
}
"""FGPropagate's eIntegrateType -> ``beta_j`` of ``x[k+1] = x[k] + dt sum_j beta_j f[k-j]``: none,
rectangular Euler, trapezoidal, Adams-Bashforth 2, 3, 4 (JSBSim's FGPropagate::Integrate)."""


def integrator_coefficients(fdm, state_names) -> dict:
    """State name -> its integration coefficients (:data:`INTEGRATOR_COEFFICIENTS`) in ``fdm``."""
    groups = {group: int(round(fdm[name])) for group, name in P.INTEGRATOR_PROPERTIES.items()}
    out = {}
    for name in state_names:
        kind = groups.get(STATE_INTEGRATORS.get(name, ""), 1)
        if kind not in INTEGRATOR_COEFFICIENTS:
            raise PitchlabError(f"JSBSim integrator type {kind} of state {name} has no linear description here "
                                f"(known: {', '.join(map(str, INTEGRATOR_COEFFICIENTS))})")
        out[name] = INTEGRATOR_COEFFICIENTS[kind]
    return out


def elevator_gain(plant, step: float = 1e-3) -> float:
    """d(elevator rad)/d(DeCmd) at the engaged ``plant``'s trim: a central difference with JSBSim's
    integration suspended (the model is evaluated, no time passes); the command is restored."""
    fdm = plant.fdm
    elevator = plant.profile.elevator_property
    c0 = fdm[P.ELEVATOR_CMD_NORM]
    fdm.suspend_integration()
    try:
        values = []
        for cmd in (c0 + step, c0 - step):
            fdm[P.ELEVATOR_CMD_NORM] = cmd
            fdm.run()
            values.append(fdm[elevator])
        fdm[P.ELEVATOR_CMD_NORM] = c0
        fdm.run()
    finally:
        fdm.resume_integration()
    return (values[0] - values[1]) / (2.0 * step)


def _si(units) -> tuple[np.ndarray, tuple]:
    factors, names = [], []
    for u in units:
        factor, si = SI_UNITS.get(u, (1.0, u))
        factors.append(factor)
        names.append(si)
    return np.array(factors), tuple(names)


def linearise(scenario, root: Path | None = None, models=None) -> Linearisation:
    """Linearise the scenario's aircraft at the scenario's trim.

    Parameters
    ----------
    scenario : pitchlab.flight.scenarios.Scenario
        An aircraft scenario; its aircraft and initial conditions give the trim.
    root : Path, optional
        Project root.
    models : pitchlab.plants.jsbsim_model.ModelCache, optional
        Not used: the linearisation loads a model of its own, since FGLinearization leaves a model
        in a state that a reset and trim do not undo bit for bit (a cached model flown after it
        flies differently).

    Returns
    -------
    Linearisation

    Notes
    -----
    Needs python-control (imported here). Costs about 0.4 s (FGLinearization's Jacobians).
    """
    import control
    import jsbsim

    plant = make_plant(scenario, RunSettings(plant=AircraftKind.name), root, ModelCache(root))
    try:
        plant.engage()
    except TrimError as exc:  # an untrimmable condition: one line
        raise PitchlabError(f"{scenario.path}: {exc}") from None
    fdm = plant.fdm
    fdm[plant.profile.roll_engage_property] = 0.0  # see the module's note
    lin = jsbsim.FGLinearization(fdm)
    sx, x_units = _si(lin.x_units)
    su, u_units = _si(lin.u_units)
    sy, y_units = _si(lin.y_units)
    # x_SI = Sx x: A_SI = Sx A Sx^-1, B_SI = Sx B Su^-1, C_SI = Sy C Sx^-1, D_SI = Sy D Su^-1
    a = np.array(lin.system_matrix, dtype=float) * sx[:, None] / sx[None, :]
    b = np.array(lin.input_matrix, dtype=float) * sx[:, None] / su[None, :]
    c = np.array(lin.output_matrix, dtype=float) * sy[:, None] / sx[None, :]
    d = np.array(lin.feedforward_matrix, dtype=float) * sy[:, None] / su[None, :]
    if not np.all(np.isfinite(a)):
        raise PitchlabError(f"the linearisation of {scenario.aircraft} at {scenario.initialize} is not finite")
    system = control.ss(a, b, c, d)
    integrators = integrator_coefficients(fdm, tuple(lin.x_names))
    gain = elevator_gain(plant)
    return Linearisation(
        system=system,
        state_names=tuple(lin.x_names), input_names=tuple(lin.u_names), output_names=tuple(lin.y_names),
        state_units=x_units, input_units=u_units, output_units=y_units,
        x0=tuple(np.asarray(lin.x0, dtype=float) * sx), u0=tuple(np.asarray(lin.u0, dtype=float) * su),
        y0=tuple(np.asarray(lin.y0, dtype=float) * sy),
        trim=dict(plant.trim), scenario=scenario.name, elevator_rad_per_cmd=gain, integrators=integrators,
    )


def airframe(lin: Linearisation, states=None):
    """The longitudinal :class:`.loop.Airframe` of ``lin``: the rows and columns of ``states``
    (default :func:`.modes.longitudinal_states`), the ``DeCmd`` column divided by
    ``elevator_rad_per_cmd`` and negated (the servo's angle is positive nose up, JSBSim's
    elevator positive trailing edge down), and each state's integrator."""
    states = longitudinal_states(lin) if states is None else tuple(states)
    if not math.isfinite(lin.elevator_rad_per_cmd) or lin.elevator_rad_per_cmd == 0.0:
        raise PitchlabError("the linearisation has no elevator gain (DeCmd to the elevator): it cannot drive the servo")
    idx = [lin.state_index(s) for s in states]
    de = lin.input_names.index("DeCmd")
    b = -np.asarray(lin.system.B)[idx, de] / lin.elevator_rad_per_cmd
    return Airframe(a=lin.subsystem(states), b=b, theta_index=states.index("Theta"), q_index=states.index("Q"),
                    integrators=tuple(lin.integrators.get(s, (1.0,)) for s in states), state_names=states)


def linear_airframe(scenario, root: Path | None = None, models=None) -> tuple:
    """(airframe, linearisation) at the scenario's trim: :func:`linearise` and its longitudinal
    part from the servo angle (:func:`airframe`); what a plant kind's ``linear_airframe`` is given."""
    lin = linearise(scenario, root, models)
    return airframe(lin), lin
