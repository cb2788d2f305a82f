"""Files of a tuning: the artefact, its convergence CSV and plot, and ANFIS training data."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pitchlab.outputs.flight_report import atomic_write, write_history
from pitchlab.controllers.anfis import INPUT_MODES


def convergence_files(name: str) -> tuple[str, str, str]:
    """Artefact, convergence CSV and plot file names of a tuning called ``name``."""
    return f"{name}.json", f"{name}_convergence.csv", f"{name}_convergence.png"


def write_convergence(out: Path, name: str, outcome) -> None:
    """The best cost after each iteration, as CSV and PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, csv_name, png_name = convergence_files(name)
    frame = pd.DataFrame(outcome.artefact["history"]).set_index("iteration")
    frame = frame.rename(columns={"evaluations": "evaluations_count", "best_cost": "best_cost"})
    write_history(out / csv_name, frame)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(frame.index, frame["best_cost"], marker=".")
    ax.set_xlabel("iteration")
    ax.set_ylabel("best cost")
    ax.set_yscale("log" if (frame["best_cost"] > 0).all() else "linear")
    ax.grid(True, alpha=0.3)
    a = outcome.artefact
    ax.set_title(f"{name} on the {a['plant']} ({a['scenario']}, {a['objective']}), seed {a['seed']}", fontsize=9)
    fig.tight_layout()
    atomic_write(out / png_name, lambda tmp: fig.savefig(tmp, dpi=100, format="png", metadata={"Software": None}))
    plt.close(fig)


SET_TABLES = ("design_costs", "heldout", "heldout_summary")
"""A robust tuning's tables, ``NAME_TABLE.csv`` (:func:`write_set_tables`)."""


def set_files(name: str) -> tuple[str, ...]:
    """Every result file of a robust tuning called ``name``: the artefact, its convergence,
    the cost per design condition, the held-out evaluation per condition and its summary."""
    return (*convergence_files(name), *(f"{name}_{t}.csv" for t in SET_TABLES))


def write_set_tables(out: Path, name: str, outcome) -> None:
    """The robust tuning's three tables as CSV (:func:`pitchlab.tuning.robust.condition_table`,
    :func:`~pitchlab.tuning.robust.summary_table`)."""
    for table, frame in zip(SET_TABLES, (outcome.design, outcome.heldout, outcome.heldout_summary)):
        write_history(out / f"{name}_{table}.csv", frame)


def write_training_data(path: Path, data) -> None:
    """The ANFIS training set as CSV: its two inputs, named as :data:`INPUT_MODES` names them,
    and the FIS's target: the teacher's output, less its integral term for ``e_de_i``."""
    first, second = INPUT_MODES[data.inputs_mode]
    target = "teacher_output_less_integral_v" if data.inputs_mode == "e_de_i" else "teacher_output_v"
    frame = pd.DataFrame({first: data.inputs[:, 0], second: data.inputs[:, 1], target: data.target})
    frame.index.name = "sample"
    write_history(path, frame)
