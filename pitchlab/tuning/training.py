"""ANFIS training data, as the thesis's "anfis12_5": a teacher controller flies the 12.5 deg
scenario, and the inputs it saw and its output are logged, shuffled and split 90/10.

The teacher is the fuzzy-PID on the plant's own base gains. A PI or PID teacher would make
the ANFIS an exact copy of a linear controller (its first-order Sugeno rules can represent
U = Kp e + Ki integral(e) exactly: docs/controllers.md), which would empty the ANFIS-against-PI
comparison; the fuzzy-PID's gain scheduling is the non-linear behaviour worth learning.
The ANFIS inputs are e and its integral (``e_ie``), made from the log by
:func:`pitchlab.controllers.anfis.anfis_features` exactly as the ANFIS controller will make them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pitchlab import __version__
from pitchlab.controllers import AnfisControllerParams, train_anfis
from pitchlab.controllers.anfis import anfis_features, split_training_data
from pitchlab.flight.run import simulate
from pitchlab.flight.scenarios import Scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.design.artefacts import FORMAT
from pitchlab.design.controllers import untuned_spec
from pitchlab.plants import plant_kind

TEACHER = "fuzzy-pid"
INPUTS = "e_de_i"
EPOCHS = 100


@dataclass(frozen=True)
class TrainingData:
    """Logged teacher flight: ``inputs`` (N, 2) and ``target`` (N,), split 90/10 by ``seed``;
    ``inputs_mode`` says what the inputs are (:data:`pitchlab.controllers.anfis.INPUT_MODES`)."""

    inputs: np.ndarray
    target: np.ndarray
    train_inputs: np.ndarray
    train_target: np.ndarray
    check_inputs: np.ndarray
    check_target: np.ndarray
    teacher: dict
    inputs_mode: str = "e_de_i"
    error_v: np.ndarray | None = None
    """The whole recording at each controller update: the error the teacher saw (V), ..."""
    output_v: np.ndarray | None = None
    """... its output (V), ..."""
    dt_s: float = 0.0
    """... and the update interval (s)."""
    seed: int = 1
    """The teacher flight's and the shuffled split's seed."""


def teacher_data(scenario: Scenario, settings: RunSettings, teacher_spec, seed: int = 1, models=None) -> TrainingData:
    """Fly ``teacher_spec`` on ``scenario`` and log what an ANFIS would see and do."""
    from dataclasses import replace

    result = simulate(scenario, replace(settings, seed=seed), teacher_spec, models=models)
    if not result.ok:
        raise ValueError(f"the teacher flight ended {result.status}: {result.message}")
    h = result.history
    every = int(round(1.0 / (scenario.dt_s * result.meta["controller_rate_hz"])))
    log = h.iloc[::every]
    dt = scenario.dt_s * every
    base = teacher_spec.base
    inputs = anfis_features(log["error_v"].to_numpy(), log["controller_output_v"].to_numpy(), dt, INPUTS, base)
    target = log["controller_output_v"].to_numpy()
    # row k of the log holds the output computed from the error of row k
    if INPUTS == "e_de_i":
        inputs, target = without_integral(teacher_spec, log["error_v"].to_numpy(), target, dt, inputs)
    split = split_training_data(inputs, target, seed=seed)
    return TrainingData(inputs, target, *split, teacher=teacher_spec.as_dict(), inputs_mode=INPUTS,
                        error_v=log["error_v"].to_numpy(), output_v=log["controller_output_v"].to_numpy(),
                        dt_s=dt, seed=seed)


def without_integral(teacher_spec, error_v, output_v, dt, inputs):
    """The teacher's output less its own integral term, where it is not saturated: for
    ``e_de_i``, whose FIS learns the rest (a function of e and de/dt for the fuzzy-PID) while
    its integral path stands for the teacher's.

    The teacher is replayed on the logged errors, which reproduces its outputs exactly (checked)
    and gives its integral state at each update.
    """
    teacher = teacher_spec.build()
    replayed, integral = [], []
    for e in error_v:
        replayed.append(teacher.step(dt, float(e)))
        integral.append(teacher.integral)
    replayed = np.array(replayed)
    if not np.allclose(replayed, output_v, rtol=0.0, atol=1e-9):
        raise ValueError("replaying the teacher on its logged errors does not give its logged outputs")
    limit = getattr(teacher_spec, "base", teacher_spec).output_limit_v
    free = np.abs(output_v) < limit * (1.0 - 1e-9)
    return inputs[free], (output_v - np.array(integral))[free]


def train_controller(data: TrainingData, base, seed: int = 1, epochs: int = EPOCHS) -> AnfisControllerParams:
    """An ANFIS controller trained on ``data`` (genfis3 start, hybrid learning, best checking epoch)."""
    fis = train_anfis(data.train_inputs, data.train_target, seed=seed, epochs=epochs,
                      check=(data.check_inputs, data.check_target))
    return AnfisControllerParams(fis=fis, base=base, inputs=INPUTS)


TRAIN_STEPS = ("designing the teacher", "flying the teacher", "training the ANFIS")
"""The steps of :func:`train_anfis_artefact` (``pitchlab train-anfis`` shows them as step n of 3)."""


def train_anfis_artefact(scenario: Scenario, settings: RunSettings, seed: int = 1, command: str = "",
                         step=None, zn_progress=None):
    """Train the ANFIS on a fuzzy-PID teacher's flight of ``scenario`` (``pitchlab train-anfis``).

    Parameters
    ----------
    scenario : Scenario
        The scenario the teacher flies (already on its aircraft).
    settings : RunSettings
        Its resolved settings (the plant, the teacher's fuzzy reading).
    seed : int
        Seed of the teacher's flight, the 90/10 split and the training.
    command : str
        The command line recorded in the artefact.
    step : callable, optional
        ``step(n, total, detail)`` at the start of each of :data:`TRAIN_STEPS`.
    zn_progress : callable, optional
        ``zn_progress(trial, kc)`` while the teacher's Ziegler-Nichols search runs.

    Returns
    -------
    (dict, TrainingData)
        The ANFIS artefact (RMSEs in V) and the teacher's training data.
    """
    def report(n):
        if step is not None:
            step(n, len(TRAIN_STEPS), TRAIN_STEPS[n - 1] + (f" ({EPOCHS} epochs)" if n == 3 else f" ({TEACHER})"))

    report(1)
    teacher = untuned_spec(scenario, settings, TEACHER, progress=zn_progress)[0]
    report(2)
    data = teacher_data(scenario, settings, teacher, seed=seed)
    report(3)
    spec = train_controller(data, teacher.gains_at_rest(), seed=seed)

    def rmse(x, y):
        return float(np.sqrt(np.mean((spec.fis.evaluate(x) - y) ** 2)))

    artefact = {"format": FORMAT, "controller": "anfis", "base_controller": "anfis", "plant": settings.plant,
                **plant_kind(settings.plant).artefact_tags(scenario),
                "scenario": scenario.name, "teacher": TEACHER, "teacher_params": data.teacher,
                "seed": seed, "epochs": EPOCHS, "samples": int(len(data.target)),
                "train_rmse_v": rmse(data.train_inputs, data.train_target),
                "check_rmse_v": rmse(data.check_inputs, data.check_target),
                "params": spec.as_dict(), "command": command,
                "pitchlab_version": __version__}
    return artefact, data
