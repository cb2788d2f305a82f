"""Cost of flying an external controller (the C reference peer, exec:) against the in-process PID.

Both sides fly the thesis's 12.5 deg aircraft case (scenarios/thesis_12p5deg_aircraft.xml, 11 s
at 1/120 s) with the same PID gains (bench/loop_overhead.py's, so no Ziegler-Nichols search
runs), in the same run, alternating, the fastest of seven repeats each (the machine is shared).
Each is timed from the end of the trim to the DataFrame (``pitchlab.flight.run.simulate``); on
the external side that includes starting the peer, its hello, one round trip over the socket
pair per frame, and reaping it. The peer is examples/external/pid_peer.c, built with the
system's ``cc`` into a temporary folder; the two histories are checked to agree to 1e-9 deg.
Started by ``exec:``, the peer takes the shared page (docs/integration.md, "The shared page"),
and the frames go through it; the same peer with ``--no-page`` gives the socket's figure, for
comparison (``socket_loop_ratio``, where the page is offered; no target).

Prints ``external_loop_ratio: X`` (external over in-process, the default path) last. Target X <= 1.5.
BLAS runs single-threaded (bench/_common.py). ``--quick`` (CI): 3 s flights, two repeats.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from pitchlab.controllers.external import ExternalSpec
from pitchlab.controllers.peer import PAGE_AVAILABLE
from pitchlab.controllers.pid import PIDGains
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants.jsbsim_model import ModelCache

REPEATS = 7
QUICK_DURATION_S, QUICK_REPEATS = 3.0, 2
GAINS = PIDGains(kp=1.06, ki=2.25, kd=0.125, output_limit_v=0.548)
PEER = Path(__file__).resolve().parent.parent / "examples" / "external" / "pid_peer.c"


def build_peer(folder: Path) -> Path:
    cc = shutil.which("cc")
    if cc is None:
        sys.exit("external_loop: no C compiler (cc) to build examples/external/pid_peer.c")
    exe = folder / "pid_peer"
    subprocess.run([cc, "-O2", "-ffp-contract=off", "-o", str(exe), str(PEER)], check=True)
    return exe


def timed(scenario, settings, spec, models):
    """(seconds from the end of the trim to the result, the result)."""
    return _common.simulate_from_engage(scenario, settings, spec, models)


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, "3 s flights, two repeats", argv)
    scenario = load_scenario("thesis_12p5deg_aircraft")
    repeats = REPEATS
    if quick:
        scenario, repeats = replace(scenario, end_s=scenario.start_s + QUICK_DURATION_S), QUICK_REPEATS
    frames = round(scenario.duration_s / scenario.dt_s) + 1
    models = ModelCache()
    with tempfile.TemporaryDirectory() as folder:
        target = f"exec:{build_peer(Path(folder))}"
        inside = (RunSettings(plant="aircraft", controller="pid"), GAINS)
        outside = (RunSettings(plant="aircraft", controller=target), ExternalSpec(target, GAINS))
        socket_target = f"{target} --no-page"
        on_socket = (RunSettings(plant="aircraft", controller=socket_target), ExternalSpec(socket_target, GAINS))
        t_in, t_out, t_socket = [], [], []
        for _ in range(repeats):
            t, a = timed(scenario, *inside, models)
            t_in.append(t)
            t, b = timed(scenario, *outside, models)
            t_out.append(t)
            if PAGE_AVAILABLE:
                t, c = timed(scenario, *on_socket, models)
                t_socket.append(t)
                if not np.array_equal(c.history["theta_deg"].to_numpy(), b.history["theta_deg"].to_numpy()):
                    sys.exit("external_loop: the C peer flies another history on the socket than on the page")
    worst = float(np.max(np.abs(a.history["theta_deg"].to_numpy() - b.history["theta_deg"].to_numpy())))
    if not worst <= 1e-9:
        sys.exit(f"external_loop: the C peer's history is {worst:g} deg from the in-process PID's")
    i, o = min(t_in), min(t_out)
    print(f"frames per run:                 {frames}")
    print(f"in-process PID, per frame:      {i / frames * 1e6:.2f} us")
    transport = "the shared page" if PAGE_AVAILABLE else "the socket"
    print(f"C peer (exec:), per frame:      {o / frames * 1e6:.2f} us on {transport} (round trip and peer start "
          f"{(o - i) / frames * 1e6:.2f} us)")
    if t_socket:
        s = min(t_socket)
        print(f"C peer on the socket (--no-page): {s / frames * 1e6:.2f} us per frame")
        print(f"socket_loop_ratio:              {s / i:.3f}")
    print(f"largest theta difference:       {worst:.3g} deg")
    print(f"external_loop_ratio: {o / i:.3f}")


if __name__ == "__main__":
    main()
