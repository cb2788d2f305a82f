"""Run every benchmark, one after the other, and print each one's ratios against its target.

    python bench/run_all.py                  # in full: the README's figures (about 5 minutes here)
    python bench/run_all.py --quick          # each in its quick mode, as CI does (about 40 s)
    python bench/run_all.py --only tune_speed,loop_overhead

Each script runs in its own process (``python bench/NAME.py [--quick]``); its output is echoed
as it finishes, then a summary gives every ratio with its target. Exit status 1 if a script
failed or did not print one of its ratios, else 0: a missed target is reported, not an error,
since it depends on the machine (and quick-mode ratios are not judged at all).
"""

from __future__ import annotations

import argparse
import math
import operator
import re
import subprocess
import sys
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
BENCHMARKS = {
    "loop_overhead": {"run_loop_ratio": ("<=", 1.6), "loop_overhead_ratio": ("<=", 1.3)},
    "tuning_flight": {"forked_flight_ratio": None, "tuning_flight_ratio": ("<=", 1.8)},
    "gyro_fullsim": {"gyro_fullsim_speedup": (">=", 5.0)},
    "fuzzy_speed": {"fuzzy_speedup": (">=", 1000.0), "fuzzy_max_error": ("<=", 0.01)},
    "tune_speed": {"tune_parallel_speedup": (">=", 1.6)},
    "campaign_scaling": {"campaign_parallel_efficiency": (">=", 0.85)},
    "campaign_time": {"campaign_time_s": ("<=", 15.0), "campaign_warm_time_s": ("<=", 10.0),
                      "campaign_floor_ratio": ("<=", 8.0)},
    "robust_tune_time": {"robust_tune_2worker_s": ("<=", 240.0), "robust_tune_dask_efficiency": (">=", 0.8)},
    "external_loop": {"external_loop_ratio": ("<=", 1.5)},
}
"""Each script's ratio lines (``name: value``) and their targets (None: printed for information)."""
COMPARE = {"<=": operator.le, ">=": operator.ge}


def read_ratios(stdout: str, names) -> dict[str, float]:
    """The value of each ``name: value`` line of ``stdout`` whose name is in ``names``.

    A name printed twice keeps its last value; a value that is not a finite number is left
    out (and so counts as missing).
    """
    found = {}
    for line in stdout.splitlines():
        match = re.fullmatch(r"(\w+): (\S+)", line.strip())
        if match and match.group(1) in names:
            try:
                value = float(match.group(2))
            except ValueError:
                continue
            if math.isfinite(value):
                found[match.group(1)] = value
    return found


def run_benchmark(name: str, quick: bool, timeout_s: float | None = None) -> dict:
    """Run ``bench/NAME.py`` in its own process.

    Returns
    -------
    dict
        ``returncode``, ``stdout``, ``stderr``, ``seconds``, ``ratios`` (as :func:`read_ratios`)
        and ``missing`` (the script's ratio names it did not print).
    """
    command = [sys.executable, str(BENCH_DIR / f"{name}.py")] + (["--quick"] if quick else [])
    start = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, cwd=BENCH_DIR.parent)
    ratios = read_ratios(proc.stdout, BENCHMARKS[name])
    return {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr,
            "seconds": time.perf_counter() - start, "ratios": ratios,
            "missing": [r for r in BENCHMARKS[name] if r not in ratios]}


def verdict(ratio: str, value: float, name: str, quick: bool) -> str:
    """``target <= 1.5: met`` and the like; quick-mode values are not judged."""
    target = BENCHMARKS[name][ratio]
    if target is None:
        return "for information"
    op, limit = target
    if quick:
        return f"target {op} {limit:g}: not judged in quick mode"
    return f"target {op} {limit:g}: {'met' if COMPARE[op](value, limit) else 'MISSED'}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="each script's quick mode (CI), a few seconds each")
    parser.add_argument("--only", help=f"a comma-separated list of: {', '.join(BENCHMARKS)} (default all)")
    args = parser.parse_args(argv)
    names = list(BENCHMARKS) if args.only is None else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown or not names:
        parser.error(f"--only {args.only!r}: unknown benchmark(s) {', '.join(unknown) or '(none given)'}; "
                     f"allowed: {', '.join(BENCHMARKS)}")
    summary, failed = [], []
    for name in names:
        print(f"== bench/{name}.py{' --quick' if args.quick else ''}", flush=True)
        result = run_benchmark(name, args.quick)
        sys.stdout.write(result["stdout"])
        if result["returncode"] != 0 or result["missing"]:
            failed.append(name)
            last = (result["stderr"].strip().splitlines() or ["(no output on stderr)"])[-1]
            why = (f"exit status {result['returncode']}" if result["returncode"] != 0
                   else f"did not print {', '.join(result['missing'])}")
            print(f"   FAILED ({why}): {last}")
        print(f"   ({result['seconds']:.1f} s)", flush=True)
        for ratio, value in result["ratios"].items():
            summary.append(f"{ratio}: {value:g}  ({verdict(ratio, value, name, args.quick)})")
    print("== summary" + (" (quick mode)" if args.quick else ""))
    for line in summary:
        print(line)
    if failed:
        print(f"failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
