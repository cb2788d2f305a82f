"""The aircraft linearised at a scenario's trim: JSBSim's ``FGLinearization`` as a state-space model.

The plant is built and engaged as a run does it (:func:`pitchlab.run.make_plant`, then
``engage()``: reset, ``simulation/do_simple_trim``), then JSBSim's own linearisation
(``jsbsim.FGLinearization``, FGStateSpace's numerical Jacobians of the state derivatives) is
taken there. The wing leveler is switched off for the linearisation: its aileron integrator is
no state of JSBSim's state vector, so with it on every perturbed evaluation also moves the
ailerons and the Jacobian picks up a bias (c172x at 3084 m, 100 KCAS, measured: about -0.028
1/s^2 in every column of the q row, and a phugoid that comes out unstable). The leveler acts
on the lateral axis only; the longitudinal modes are the bare airframe's.

JSBSim's units (ft, ft/s, rev/min) are converted to SI (m, m/s, rad/s); inputs are JSBSim's
normalised commands (``ThtlCmd``, ``DaCmd``, ``DeCmd``, ``DrCmd``: ``fcs/*-cmd-norm``).

Analysis needs python-control (``pip install control``); it is imported when called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import PitchlabError
from ..settings import RunSettings
from ..units import FT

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
    scenario : pitchlab.scenarios.Scenario
        An aircraft scenario; its aircraft and initial conditions give the trim.
    root : Path, optional
        Project root.
    models : pitchlab.plants.jsbsim_model.ModelCache, optional
        Where to take the loaded model from.

    Returns
    -------
    Linearisation

    Notes
    -----
    Needs python-control (imported here). Costs about 0.4 s (FGLinearization's Jacobians).
    """
    import control
    import jsbsim

    from ..run import make_plant

    plant = make_plant(scenario, RunSettings(plant="aircraft"), root, models)
    plant.engage()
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
    return Linearisation(
        system=system,
        state_names=tuple(lin.x_names), input_names=tuple(lin.u_names), output_names=tuple(lin.y_names),
        state_units=x_units, input_units=u_units, output_units=y_units,
        x0=tuple(np.asarray(lin.x0, dtype=float) * sx), u0=tuple(np.asarray(lin.u0, dtype=float) * su),
        y0=tuple(np.asarray(lin.y0, dtype=float) * sy),
        trim=dict(plant.trim), scenario=scenario.name,
    )
