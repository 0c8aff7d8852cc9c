"""Benchmark: the compare grid on both robot backends, PyBullet (``panda``) and MuJoCo (``mujoco_panda``), side by side.

    python bench/engines.py                      # 4 policies x 5 conditions x 3 seeds x 2 engines = 120 jobs
    python bench/engines.py --seeds 0 1 --out multirun/engines

One Hydra multirun of ``+experiment=compare`` with the robot as a variant axis, ``robot=panda_tick_mean,
mujoco_panda`` (each engine at its best for the sweep: compare's PyBullet preset averages the fingertip forces over
each tick's physics steps, since one step's rigid contact impulse can read above the force limit; MuJoCo's soft
contacts read smoothly and need no such preset). The same demonstrations, the same Hebbian learning lifts on each
engine, the same judge. Prints one table per engine and policy over the conditions and seeds (success, hold-force
ratio before and after the water, slip, slip reaction, drops), one line per engine over everything, and the jobs
whose outcome differs between the engines with what each one's judge said.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from forcelfd.experiments.compare import summarize

ENGINES = {"robot=panda_tick_mean": "pybullet", "robot=mujoco_panda": "mujoco"}
"""The variant each engine runs as, and its name in the table."""
POLICIES = ("fixed", "lfd", "hebbian", "combined")
CONDITIONS = ("nominal", "dry", "more_water", "early_pour", "heavy_slippery")


def run_grid(out: Path, seeds: list[int], jobs: int) -> None:
    """The compare multirun into ``out`` (a rerun into the same folder skips the jobs that completed)."""
    cmd = [sys.executable, "-m", "forcelfd", "+experiment=compare", "robot=" + ",".join(v.split("=")[1] for v in ENGINES),
           "experiment.policy=" + ",".join(POLICIES), "experiment.condition=" + ",".join(CONDITIONS),
           "seed=" + ",".join(map(str, seeds)), f"hydra.sweep.dir={out}", f"hydra.launcher.n_jobs={jobs}"]
    print("bench/engines.py:", " ".join(cmd[1:]), file=sys.stderr)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    print(f"bench/engines.py: {len(list(out.glob('*/metrics.json')))} jobs in {time.perf_counter() - t0:.0f} s",
          file=sys.stderr)


def _mean(rows: list[dict], key: str) -> str:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return f"{statistics.fmean(vals):.2f}" if vals else "-"


def table(rows: list[dict]) -> list[tuple]:
    """Per engine and policy (then per engine over all policies): jobs, success rate, hold-force ratio before and
    after the water (mean over the cups kept), slip (mm), slip reaction (ms, where something slipped), drops."""
    out = []
    for variant, engine in ENGINES.items():
        mine = [r for r in rows if r["variant"] == variant]
        for policy in (*POLICIES, "all"):
            group = mine if policy == "all" else [r for r in mine if r["policy"] == policy]
            if not group:
                continue
            kept = [r for r in group if not r["dropped"]]
            out.append((engine, policy, len(group), f"{statistics.fmean(bool(r['success']) for r in group):.2f}",
                        _mean(kept, "hold_force_ratio"), _mean(kept, "hold_force_after_water_ratio"),
                        _mean(kept, "slip_mm"), _mean(group, "slip_reaction_ms"),
                        sum(bool(r["dropped"]) for r in group)))
    return out


def disagreements(rows: list[dict]) -> list[str]:
    """The (policy, condition, seed) whose success differs between the engines, with each engine's message."""
    by = {}
    for r in rows:
        by.setdefault((r["policy"], r["condition"], r["seed"]), {})[ENGINES.get(r["variant"], r["variant"])] = r
    lines = []
    for (policy, condition, seed), pair in by.items():
        if len(pair) == 2 and len({bool(r["success"]) for r in pair.values()}) == 2:
            said = "; ".join(f"{e}: {'success' if r['success'] else r['message']}" for e, r in pair.items())
            lines.append(f"{policy:<9} {condition:<15} seed {seed}: {said}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", type=Path, default=None, help="sweep folder (default: multirun/engines/<time>)")
    ap.add_argument("--jobs", type=int, default=2, help="jobs in parallel (joblib workers)")
    args = ap.parse_args()
    out = args.out or Path("multirun/engines") / time.strftime("%Y-%m-%d_%H-%M-%S")
    run_grid(out, args.seeds, args.jobs)
    rows, _ = summarize(out)
    print(f"# compare grid: {len(POLICIES)} policies x {len(CONDITIONS)} conditions x {len(args.seeds)} seeds per "
          f"engine; ratios: mean grip over the hold / the least that holds, before and after the water ({out})")
    head = ("engine", "policy", "jobs", "success", "ratio before", "ratio after", "slip mm", "reaction ms", "drops")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for row in table(rows):
        print("| " + " | ".join(map(str, row)) + " |")
    lines = disagreements(rows)
    print(f"\n{len(lines)} jobs succeed on one engine and not the other" + (":" if lines else ""))
    for line in lines:
        print("  " + line)


if __name__ == "__main__":
    main()
