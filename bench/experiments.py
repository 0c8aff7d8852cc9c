"""Wall time of each experiment and of its stages, as a user runs it (a fresh process per run).

    python bench/experiments.py                       # pickplace and cup_water, 3 runs each
    python bench/experiments.py --repeats 5 pickplace

Prints, per experiment: the whole command's wall time (imports included), the run's own
``wall_s`` and its stages (``*_wall_s`` keys of ``metrics.json``), best and median of the runs,
against the target (pickplace: 30 s on this 2-core machine). Runs of different experiments are
interleaved so that a busy machine slows all of them alike.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = {"pickplace": 30.0, "cup_water": 30.0}


def run_once(experiment: str, seed: int, folder: Path) -> dict:
    out = folder / f"{experiment}-{seed}-{time.monotonic_ns()}"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "forcelfd", f"+experiment={experiment}", f"seed={seed}",
                           f"hydra.run.dir={out}"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{experiment} seed {seed} failed:\n{proc.stderr[-2000:]}")
    metrics = json.loads((out / "metrics.json").read_text())
    return {"process_s": wall, **{k: v for k, v in metrics.items() if k.endswith("wall_s")}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("experiments", nargs="*", default=["pickplace", "cup_water"])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    results: dict[str, list[dict]] = {e: [] for e in args.experiments}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for e in args.experiments:
                results[e].append(run_once(e, seed=r, folder=Path(tmp)))
                print(f"  {e} run {r + 1}/{args.repeats}: {results[e][-1]['process_s']:.1f} s", file=sys.stderr)
    print(f"\n{'experiment':<11} {'timing':<20} {'best s':>8} {'median s':>9} {'target s':>9} {'best/target':>12}")
    for e, runs in results.items():
        keys = ["process_s", "wall_s"] + sorted(k for k in runs[0] if k.endswith("_wall_s"))
        for k in keys:
            vals = [r[k] for r in runs if k in r]
            target = TARGET_S.get(e) if k in ("process_s", "wall_s") else None
            ratio = f"{min(vals) / target:12.2f}" if target else f"{'':>12}"
            print(f"{e:<11} {k:<20} {min(vals):8.2f} {statistics.median(vals):9.2f} "
                  f"{target if target else '':>9} {ratio}")


if __name__ == "__main__":
    main()
