"""Generalisation to new object and place poses: a world-frame GMM/GMR (the paper's) against a TP-GMM.

    python bench/generalise.py                  # N = 3 and 6 demonstrations, 20 inside + 10 outside pairs
    python bench/generalise.py --quick          # N = 3, 4 inside + 2 outside pairs
    python bench/generalise.py --png out.png --jobs 2

For each N, one pickplace calibration and N demonstrations whose cup and target are drawn within
``--spread`` (0.08 m) of the paper's pose (cup at (0.5, 0), target 0.15 m further along +x), the
same demonstrations for both learners. Each learner then reproduces the task at held-out (object,
place) pairs: ``--inside`` pairs with both poses within the spread, ``--outside`` pairs with both
between the spread and ``--far`` (0.15 m), every pose within the robot's reach and the place at
least 7 cm from the object. ``gmm_gmr`` replays the demonstrated poses (it has no frames),
``tp_gmm`` is asked for the pair's frames (forcelfd.learner.FrameConditioned). Every reproduction
runs on the robot through pickplace's own ``execute`` stage (judged against the pair's target),
the jobs spread over ``--jobs`` processes. Prints per N, learner and set: pairs, lifted, placed
(lifted, not dropped, set down upright within experiment.place_tolerance_m = 2 cm of the target), dropped (the
cup left the fingers or slid out of the hand, forcelfd.judge), the place
error (median and max, mm) and the tracking force RMS (mean, N); then the wall time. Writes a PNG of
the held-out poses coloured by outcome (``--png``, default generalise.png).

Target (N = 6): tp_gmm lifts and places at 18 or more of the 20 inside pairs and places more of the
outside pairs than gmm_gmr.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import math
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import numpy as np

LEARNERS = ("gmm_gmr", "tp_gmm")
_WORKER: dict = {}


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import config_dir

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return hydra_compose("config", overrides=overrides)


def context(overrides: list[str], run_dir: Path):
    from forcelfd import registry
    from forcelfd.runner import RunContext, seed_everything

    cfg = compose(overrides)
    seed_everything(int(cfg.seed))
    exp = registry.build("experiment", cfg.experiment, path="experiment")
    return cfg, exp, RunContext(cfg=cfg, run_dir=run_dir, seed=int(cfg.seed), progress_enabled=False)


def held_out_pairs(exp, robot, rng: np.random.Generator, n: int, lo_m: float, hi_m: float) -> list[tuple]:
    """``n`` (object xy, place xy) pairs, each pose at a distance in [lo_m, hi_m] of its demonstrated centre
    (uniform over that annulus), both reachable, the place at least 7 cm from the object."""
    from forcelfd.errors import ConfigError

    centres = exp.demo_centres()
    out = []
    while len(out) < n:
        poses = []
        for c in centres:
            r = math.sqrt(rng.uniform(lo_m ** 2, hi_m ** 2))
            a = rng.uniform(0.0, 2 * math.pi)
            poses.append(c + r * np.array([math.cos(a), math.sin(a)]))
        if np.linalg.norm(poses[1] - poses[0]) < 0.07:
            continue
        try:
            for xy in poses:
                robot.check_reach(xy, 0.0, key="pose")
        except ConfigError:
            continue
        out.append((poses[0].round(4), poses[1].round(4)))
    return out


def task_at(cfg, obj_xy, place_xy):
    from forcelfd.params import to_plain, validate
    from forcelfd.task import TaskConfig

    node = to_plain(cfg.task)
    node["object"] = {**node["object"], "xy_m": [float(v) for v in obj_xy]}
    node["place"] = {"xy_m": [float(v) for v in place_xy], "yaw_rad": None}
    return validate(TaskConfig, node, path="task")


def _init(overrides: list[str], folder: str) -> None:
    cfg, exp, ctx = context(overrides, Path(tempfile.mkdtemp(dir=folder)))
    _WORKER.update(cfg=cfg, exp=exp, ctx=ctx, robot=ctx.build("robot"))


def _execute(job: dict) -> dict:
    w = _WORKER
    task = task_at(w["cfg"], job["object"], job["place"])
    _, m = w["exp"].execute(w["ctx"], task, w["robot"], job["traj"])
    keep = ("lifted", "dropped", "placed", "place_error_m", "tracking_force_rms_n", "lift_gate_timed_out",
            "force_limit_hits")
    return {**{k: job[k] for k in ("n", "learner", "set", "object", "place")}, **{k: m.get(k) for k in keep}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="N = 3 only, 4 inside and 2 outside pairs")
    parser.add_argument("--n", type=int, nargs="*", default=None, help="numbers of demonstrations (default 3 6)")
    parser.add_argument("--inside", type=int, default=None, help="held-out pairs within the spread (default 20)")
    parser.add_argument("--outside", type=int, default=None, help="held-out pairs beyond it (default 10)")
    parser.add_argument("--spread", type=float, default=0.08, help="experiment.demo_spread_m (m)")
    parser.add_argument("--far", type=float, default=0.15, help="outside pairs up to this far (m)")
    parser.add_argument("--seed", type=int, default=0, help="the runs' seed (the pairs: seed + 1000)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--png", type=Path, default=Path("generalise.png"))
    parser.add_argument("overrides", nargs="*", help="more Hydra overrides (e.g. sensor.image_size_px=48)")
    args = parser.parse_args()
    ns = args.n or ([3] if args.quick else [3, 6])
    n_in = args.inside if args.inside is not None else (4 if args.quick else 20)
    n_out = args.outside if args.outside is not None else (2 if args.quick else 10)
    t0 = time.perf_counter()
    base = ["+experiment=pickplace", f"seed={args.seed}", f"experiment.demo_spread_m={args.spread}",
            "experiment.figures=false", *args.overrides]
    from forcelfd.learner import demo_frames

    with tempfile.TemporaryDirectory() as tmp:
        jobs, demo_poses, pairs = [], {}, None
        for n in ns:
            cfg, exp, ctx = context([*base, f"experiment.n_demos={n}"], Path(tmp) / f"n{n}")
            pl = exp.build_plugins(ctx)
            task = ctx.task()
            if pairs is None:
                rng = np.random.default_rng(args.seed + 1000)
                pairs = {"inside": held_out_pairs(exp, pl.robot, rng, n_in, 0.0, args.spread),
                         "outside": held_out_pairs(exp, pl.robot, rng, n_out, args.spread, args.far)}
            if exp.demonstrations is not None:  # experiment.demonstrations: a dataset of recorded demonstrations
                demos = exp.recorded_demonstrations(ctx, pl.learner)
            else:
                exp.calibrate(ctx, pl.source, pl.flex)
                demos, _ = exp.demonstrate(ctx, task, pl.source, pl.flex)
            demo_poses[n] = [demo_frames(d.meta) for d in demos]
            for name in LEARNERS:
                learner = ctx.build("learner", {**_learner_node(name)}, path="learner")
                learner.fit(demos)
                for which, chosen in pairs.items():
                    for obj, place in chosen:
                        traj = exp.generate(learner, demos, task_at(cfg, obj, place))
                        jobs.append({"n": n, "learner": name, "set": which, "object": obj, "place": place,
                                     "traj": traj})
        t_prep = time.perf_counter() - t0
        overrides = [*base, f"experiment.n_demos={ns[0]}"]
        with cf.ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn"), initializer=_init,
                                    initargs=(overrides, tmp)) as pool:
            results = list(pool.map(_execute, jobs))
    wall = time.perf_counter() - t0
    print(f"\ngeneralisation: demonstrations within {args.spread:g} m of the paper's pose, held-out pairs "
          f"{n_in} inside + {n_out} outside (up to {args.far:g} m), seed {args.seed}")
    head = (f"{'N':>2} {'learner':<8} {'set':<8} {'pairs':>5} {'lifted':>6} {'dropped':>7} {'placed':>6} "
            f"{'err med mm':>10} {'err max mm':>10} {'track rms N':>11}")
    print(head)
    print("-" * len(head))
    for n in ns:
        for name in LEARNERS:
            for which in ("inside", "outside"):
                rows = [r for r in results if r["n"] == n and r["learner"] == name and r["set"] == which]
                if not rows:
                    continue
                err = np.array([r["place_error_m"] for r in rows]) * 1000
                rms = [r["tracking_force_rms_n"] for r in rows if r["tracking_force_rms_n"] is not None]
                placed = sum(bool(r["lifted"] and r["placed"]) for r in rows)
                print(f"{n:>2} {name:<8} {which:<8} {len(rows):>5} {sum(bool(r['lifted']) for r in rows):>6} "
                      f"{sum(bool(r['dropped']) for r in rows):>7} {placed:>6} {np.median(err):>10.1f} "
                      f"{err.max():>10.1f} "
                      f"{(np.mean(rms) if rms else float('nan')):>11.3f}")
    _figure(results, ns, demo_poses, args)
    print(f"\n{len(results)} executions on {args.jobs} processes; preparation (calibration, demonstrations, fits) "
          f"{t_prep:.0f} s; wall time {wall:.0f} s; figure {args.png}")


def _learner_node(name: str) -> dict:
    from forcelfd.params import to_plain

    return to_plain(compose([f"learner={name}"]).learner)


def _figure(results: list[dict], ns: list[int], demo_poses: dict, args) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    fig = Figure(figsize=(5.2 * len(LEARNERS), 4.4 * len(ns)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(len(ns), len(LEARNERS), squeeze=False))
    colours = {"placed": "tab:green", "dropped": "tab:purple", "lifted": "tab:orange", "missed": "tab:red"}
    for i, n in enumerate(ns):
        for j, name in enumerate(LEARNERS):
            ax = axes[i, j]
            for centre in ((0.5, 0.0), (0.65, 0.0)):
                for radius, style in ((args.spread, "-"), (args.far, ":")):
                    ax.add_patch(Circle(centre, radius, fill=False, ls=style, color="0.6", lw=0.8))
            for f in demo_poses[n]:
                ax.plot(*f["object"].position_m[:2], "s", color="0.3", ms=4)
                ax.plot(*f["place"].position_m[:2], "D", color="0.3", ms=4)
            for r in (r for r in results if r["n"] == n and r["learner"] == name):
                outcome = ("placed" if r["lifted"] and r["placed"] else "dropped" if r["dropped"] else
                           "lifted" if r["lifted"] else "missed")
                c = colours[outcome]
                marker = "o" if r["set"] == "inside" else "^"
                ax.plot([r["object"][0], r["place"][0]], [r["object"][1], r["place"][1]], color=c, lw=0.6, alpha=0.6)
                ax.plot(*r["object"], marker, color=c, ms=5, mfc="none")
                ax.plot(*r["place"], marker, color=c, ms=5)
            ax.set_title(f"{name}, N = {n}")
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.grid(True, lw=0.3)
    handles = [axes[0, 0].plot([], [], "o", color=c, label=k)[0] for k, c in colours.items()]
    handles += [axes[0, 0].plot([], [], "s", color="0.3", label="demonstrated object")[0],
                axes[0, 0].plot([], [], "D", color="0.3", label="demonstrated place")[0]]
    axes[0, 0].legend(handles=handles, fontsize=7, loc="upper left")
    fig.suptitle("held-out (object: open, place: filled) pairs; circles inside, triangles outside the spread")
    fig.savefig(args.png, dpi=110)


if __name__ == "__main__":
    main()
