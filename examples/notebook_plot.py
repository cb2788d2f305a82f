"""Notebook-style: plots of flights, as figures to show, change or save.

``pitchlab.plot_flight(flight)`` returns a matplotlib Figure (the figure of response.png) and
writes nothing unless given a path; a notebook shows it as it is. Run it as a script::

    python examples/notebook_plot.py [OUT_DIR]       # or PITCHLAB_EXAMPLES_OUT=OUT_DIR

It writes ``OUT_DIR/plot_pi.png`` (plot_flight's figure), ``OUT_DIR/plot_overlay.png`` (PI
against PID, drawn by hand) and ``OUT_DIR/plot_zoom.png`` (the first figure, zoomed on the step).
"""

import os
import sys
import tempfile
from pathlib import Path

import pitchlab


def out_dir() -> Path:
    """The folder to write into: argv[1], else $PITCHLAB_EXAMPLES_OUT, else a new temporary one."""
    given = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("PITCHLAB_EXAMPLES_OUT")
    folder = Path(given) if given else Path(tempfile.mkdtemp(prefix="pitchlab-examples-"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def main() -> Path:
    out = out_dir()

    # %% two flights on the bench
    flights = {name: pitchlab.fly("thesis_12p5deg_bench", controller=name, seed=1) for name in ("pi", "pid")}

    # %% the standard figure: returned, written only because a path is given
    fig = pitchlab.plot_flight(flights["pi"], out / "plot_pi.png")

    # %% the same figure, changed: zoom on the step window, then saved by hand
    for ax in fig.axes:
        ax.set_xlim(0.0, 2.0)
    fig.savefig(out / "plot_zoom.png", dpi=80)

    # %% an overlay of one's own, from the histories (no pyplot: nothing to close)
    from matplotlib.figure import Figure

    overlay = Figure(figsize=(7, 3.5))
    ax = overlay.subplots()
    ax.plot(flights["pi"].run.history.index, flights["pi"].run.history["theta_cmd_deg"], "k--", lw=1, label="command")
    for name, flight in flights.items():
        ax.plot(flight.run.history.index, flight.run.history["theta_deg"], lw=1.2, label=name)
    ax.set_xlabel("time, s")
    ax.set_ylabel("pitch, deg")
    ax.legend()
    ax.grid(True, alpha=0.3)
    overlay.tight_layout()
    overlay.savefig(out / "plot_overlay.png", dpi=80)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
