"""Force-limit and drop sweep: seeded random conditions through the compare experiment's Hydra multirun.

    python bench/force_limit_sweep.py                         # 100 conditions x 4 policies, limit 8 N
    python bench/force_limit_sweep.py --conditions 20 --limit 20

Each seed draws a cup (mass, friction) and a pour (water mass, start, duration) from
``experiment.random`` (conf/experiment/compare.yaml); every policy (fixed, lfd, hebbian, combined)
runs that condition. The robot's grip-force limit is lowered (``--limit``, default 8 N: the policies'
command cap is experiment.force_cap_fraction = 0.75 of it) so that some cups with their water cannot be held within it. Prints, per
policy and over all jobs: jobs, errors, non-finite commands, jobs whose measured grip ever exceeded the
limit (the force held over 0.1 s: a squeeze) and the largest such force / limit, jobs whose raw per-tick
force did (contact transients of the simulation: stick-slip events, impacts) and the largest / limit,
jobs the robot clamped, and drops where the cup could and could not be held within the command cap.
The reliability targets: 0 breaches, 0 non-finite commands, and combined drops nothing that is
holdable.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from forcelfd.experiments.compare import limit_and_drop_counts

COLUMNS = ("jobs", "errors", "nonfinite", "breach_jobs", "max_held_over_limit", "spike_jobs", "max_grip_over_limit",
           "clamped_jobs", "holdable", "drops_holdable", "unholdable", "drops_unholdable")


def run_sweep(sweep_dir: Path, conditions: int, limit_n: float, hold_s: float, extra: list[str]) -> float:
    """Run the sweep in a fresh process; returns its wall time (s)."""
    cmd = [sys.executable, "-m", "forcelfd", "+experiment=compare", "experiment.condition=random",
           f"seed=range(0,{conditions})", f"robot.grip_force_limit_n={limit_n}", f"task.duration_s={hold_s}",
           f"hydra.sweep.dir={sweep_dir}", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"the sweep failed:\n{proc.stderr[-3000:]}")
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--conditions", type=int, default=100, help="random conditions (seeds)")
    parser.add_argument("--limit", type=float, default=8.0, help="robot.grip_force_limit_n (N)")
    parser.add_argument("--hold", type=float, default=4.0, help="task.duration_s: hold after lift-off (s)")
    parser.add_argument("--sweep-dir", type=Path, default=None, help="keep the sweep here (default: a temp dir)")
    parser.add_argument("overrides", nargs="*", help="more Hydra overrides")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sweep = args.sweep_dir or Path(tmp) / "sweep"
        wall = run_sweep(sweep, args.conditions, args.limit, args.hold, args.overrides)
        counts = limit_and_drop_counts(sweep)
    print(f"\nforce-limit and drop sweep: {args.conditions} random conditions, limit {args.limit:g} N, "
          f"hold {args.hold:g} s, {wall:.0f} s wall")
    print(f"{'policy':<9} " + " ".join(f"{c:>{max(len(c), 8)}}" for c in COLUMNS))
    for policy in ("fixed", "lfd", "hebbian", "combined", "all"):
        c = counts.get(policy)
        if c is None:
            continue
        cells = [f"{c[k]:{max(len(k), 8)}.3f}" if isinstance(c[k], float) else f"{c[k]:{max(len(k), 8)}d}"
                 for k in COLUMNS]
        print(f"{policy:<9} " + " ".join(cells))
    total = counts.get("all", {})
    comb = counts.get("combined", {})
    print(f"\nbreaches: {total.get('breach_jobs')} of {total.get('jobs')} jobs (raw single-tick spikes above the "
          f"limit in {total.get('spike_jobs')}); non-finite commands: "
          f"{total.get('nonfinite')}; errors: {total.get('errors')}; combined drops where holdable: "
          f"{comb.get('drops_holdable')} of {comb.get('holdable')}")
    for msg in sorted(set(total.get("error_messages", [])))[:5]:
        print("  error:", msg[:300])


if __name__ == "__main__":
    main()
