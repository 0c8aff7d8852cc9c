"""The ``cup_water`` targets over a grid of cups (mass x friction x water), without retuning.

    python bench/cup_water_grid.py                    # 27 runs: mass x friction x water
    python bench/cup_water_grid.py --corners          # the 8 corners only
    python bench/cup_water_grid.py --workers 2 seed=1 sensor.placement_seed=1

Grid: empty cup 0.1 / 0.2 / 0.3 kg (the default 0.2 kg and
50 % lighter and heavier), finger friction 0.4 / 0.7 / 1.0, water 0.05 / 0.1 / 0.2 kg. Each run is
the whole experiment (learning trials, then the hold with the pour) with the default config plus
the grid point and any extra overrides given on the command line; the runs of one cup share its learning
(``experiment.cache_dir``: the first learns, the others with other water replay its trials, the same
networks). Prints one row per run: trials to
converge, hold-force ratios before (``ratio``) and after (``after``) the water against m·g/(2μ),
``slip_mm``, the slip reactions (``react``: onset to the first rise of the true finger force, the
target < 60 ms; ``cmd``: onset to the first raised grip command; ``max``: the slowest force reaction
over every slip after lift-off), drop, pass and the targets it misses; then the worst value of each
metric over the grid and the pass count. A run takes about 2 s of one core, 0.8 s with its cup's learning
shared.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import multiprocessing
import sys
import tempfile
import time
from pathlib import Path

from forcelfd.experiments.cup_water import missed_targets

MASSES_KG = (0.1, 0.2, 0.3)
FRICTIONS = (0.4, 0.7, 1.0)
WATERS_KG = (0.05, 0.1, 0.2)


def grid(corners: bool) -> list[tuple[float, float, float]]:
    """Grid points ``(cup mass kg, friction, water kg)``: all 27 or the 8 corners."""
    axes = [(a[0], a[-1]) if corners else a for a in (MASSES_KG, FRICTIONS, WATERS_KG)]
    return list(itertools.product(*axes))


def misses(m: dict) -> list[str]:
    """The cup_water targets a run misses (empty when it meets all): the experiment's own list
    (:func:`forcelfd.experiments.cup_water.missed_targets`: trials <= 5, no drop, not crushed, hold force 1.0-1.3x
    the least before and after the water, slip < 3 mm, slip reaction < 60 ms), or that the cup was never lifted."""
    if not m.get("lifted", False):
        return [m.get("message") or "the cup was not lifted"]
    return missed_targets(m)


def run_point(args: tuple) -> dict:
    """One whole experiment at a grid point (in a worker process): ``(point, extra overrides, folder)``, and
    optionally the experiment overlay as a fourth item (default ``cup_water``; e.g. ``cup_water_paper``)."""
    (mass, mu, water), extra, folder, *rest = args
    experiment = rest[0] if rest else "cup_water"
    import logging

    logging.getLogger("forcelfd").setLevel(logging.WARNING)
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import config_dir
    from forcelfd.runner import RunFailed, run_experiment

    overrides = [f"+experiment={experiment}", "experiment.figures=false", f"task.object.mass_kg={mass}",
                 f"task.object.lateral_friction={mu}", f"task.water.mass_kg={water}", *extra]
    if not any(o.startswith("experiment.cache_dir=") for o in extra):  # the water levels of a cup share its learning
        overrides.append(f"experiment.cache_dir={Path(folder) / 'products'}")
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    run_dir = Path(folder) / f"m{mass}-mu{mu}-w{water}"
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # the runner prints each run's metrics table
            m = run_experiment(cfg, run_dir, progress=False)
    except RunFailed as exc:
        m = {"error": str(exc).splitlines()[0]}
    m.update(mass_kg=mass, mu=mu, water_kg=water, run_s=time.perf_counter() - t0)
    return m


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_table(rows: list[dict]) -> None:
    print(f"{'mass':>5} {'mu':>4} {'water':>5} | {'trials':>6} {'ratio':>6} {'after':>6} {'slip mm':>7} "
          f"{'react ms':>8} {'cmd ms':>6} {'max ms':>6} {'drop':>5} | pass  misses")
    for m in rows:
        miss = misses(m) if "error" not in m else [m["error"]]
        print(f"{m['mass_kg']:5.2f} {m['mu']:4.1f} {m['water_kg']:5.2f} | {_fmt(m.get('trials_to_converge'), '6d')} "
              f"{_fmt(m.get('hold_force_ratio'), '6.3f')} {_fmt(m.get('hold_force_after_water_ratio'), '6.3f')} "
              f"{_fmt(m.get('slip_mm'), '7.2f')} {_fmt(m.get('slip_reaction_ms'), '8.0f')} "
              f"{_fmt(m.get('slip_command_ms'), '6.0f')} {_fmt(m.get('slip_reaction_max_ms'), '6.0f')} "
              f"{str(bool(m.get('dropped'))):>5} | "
              f"{'yes ' if not miss else 'NO  '}  {', '.join(miss)}")


def print_worst(rows: list[dict]) -> None:
    ok = [m for m in rows if "error" not in m and m.get("lifted")]
    print(f"\npassed {sum(not misses(m) for m in rows if 'error' not in m)} of {len(rows)}")
    if not ok:
        return

    def worst(key: str, fn, lo_hi: str) -> None:
        vals = [(m[key], m) for m in ok if m.get(key) is not None]
        if not vals:
            print(f"  {key:<30} -")
            return
        v, m = fn(vals, key=lambda x: x[0])
        print(f"  {key:<30} {lo_hi:<4} {v:8.3f}  at mass {m['mass_kg']} kg, mu {m['mu']}, water {m['water_kg']} kg")

    print("worst case over the grid:")
    worst("trials_to_converge", max, "max")
    worst("hold_force_ratio", min, "min")
    worst("hold_force_ratio", max, "max")
    worst("hold_force_after_water_ratio", min, "min")
    worst("hold_force_after_water_ratio", max, "max")
    worst("slip_mm", max, "max")
    worst("slip_reaction_ms", max, "max")
    worst("slip_command_ms", max, "max")
    worst("slip_reaction_max_ms", max, "max")
    print(f"  dropped                        {sum(bool(m.get('dropped')) for m in rows)} runs")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run (e.g. seed=1)")
    parser.add_argument("--corners", action="store_true", help="the 8 corners of the grid only")
    parser.add_argument("--points", default=None, help="grid points 'mass,mu,water;...' instead of the grid")
    parser.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    parser.add_argument("--keep", type=Path, default=None, help="keep the run folders here")
    args = parser.parse_args()
    points = grid(args.corners) if args.points is None else \
        [tuple(float(x) for x in pt.split(",")) for pt in args.points.split(";")]
    with tempfile.TemporaryDirectory() as tmp:
        folder = str(args.keep or tmp)
        jobs = [(pt, list(args.overrides), folder) for pt in points]
        t0 = time.perf_counter()
        if args.workers > 1:
            with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
                rows = pool.map(run_point, jobs, chunksize=1)
        else:
            rows = [run_point(j) for j in jobs]
        print(f"{len(rows)} runs in {time.perf_counter() - t0:.0f} s; overrides: {' '.join(args.overrides) or '-'}",
              file=sys.stderr)
    print_table(rows)
    print_worst(rows)


if __name__ == "__main__":
    main()
