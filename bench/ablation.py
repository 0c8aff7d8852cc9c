"""Every departure from the two papers, measured: the paper presets, the project defaults, and each
departure switched on alone from the paper or off alone from the default.

    python bench/ablation.py --quick          # smoke run: 3 cup_water conditions x 1 seed, 2 pickplace seeds
    python bench/ablation.py                  # 27 cup_water conditions x 3 seeds, 10 pickplace seeds
    python bench/ablation.py --only cup_water --workers 2 --out ablation.json

cup_water (Tada, Hosoda & Asada), the grid of bench/cup_water_grid.py (cup 0.1 / 0.2 / 0.3 kg x friction
0.4 / 0.7 / 1.0 x water 0.05 / 0.1 / 0.2 kg) per seed; the paper is ``+experiment=cup_water_paper``, the
default ``+experiment=cup_water``; the departures:

- ``step``: the grip's step per tick, relative to the force with a slow release (project) or a fixed
  +-0.035 N by the sign of S^m (paper): ``learner.grip_rule``;
- ``threshold``: the strain gauges kept, maximum output above 0.8 V (project) or 1.5 V (paper):
  ``learner.strain_threshold_v``;
- ``S^a``: the hold with S^a = 0 (project) or the learned S^a (paper): ``learner.hold_pickup``;
- ``settle``: the arm lifts once the networks settle, at most 4 s (project), or at once (paper):
  ``experiment.hold_settle_s``;
- ``hand``: the grip loop at 100 Hz inverting the actuator lag (project) or 50 Hz without (Lin et al.'s
  BarrettHand): the robot presets ``robot=panda_reflex`` and ``robot=panda``.

Columns: success rate (the cup_water targets), mean trials to converge, mean hold-force ratio before and
after the water (against m g / (2 mu)), mean and worst slip (mm), drops, failed runs.

pickplace (Lin et al.), over seeds; the paper is ``+experiment=pickplace_paper``, the default
``+experiment=pickplace`` (K = 4 in both); the departures:

- ``tare``: the nail-camera estimate zeroed on its fingers-free start (``experiment.tare_s`` 0.3 s) or not (0);
- ``carry``: a 0.15 m sideways carry in the demonstration or the paper's four stages, placed back where it
  stood (``experiment.demonstrator.transport_m``);
- ``landing``: the executed trajectory's heights bent smoothly onto the grasp height over a 5 mm band
  (``experiment.landing_m`` 0.005) or a hard clamp (0).

Columns: success rate, mean GLS calibration RMS (N), mean and worst force-tracking RMS (N), lifted, dropped
(forcelfd.judge: the cup left the fingers or slid out of the hand in the air) and placed rates, failed runs.

Jobs run in ``--workers`` processes (default 2: both cores); each job prints one progress line to stderr,
and the wall time is printed at the end.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import cup_water_grid  # noqa: E402  (bench/cup_water_grid.py: the grid and one run per grid point)

# (row name, overlay, overrides): the paper, each departure on alone, the default, each departure off alone
CUP_WATER_PAPER, CUP_WATER_DEFAULT = "cup_water_paper", "cup_water"
CUP_WATER_DEPARTURES = {  # name: (project's overrides, paper's overrides)
    "step": (["learner.grip_rule=relative"], ["learner.grip_rule=sign"]),
    "threshold": (["learner.strain_threshold_v=0.8"], ["learner.strain_threshold_v=1.5"]),
    "S^a": (["learner.hold_pickup=unseen"], ["learner.hold_pickup=learned"]),
    "settle": (["experiment.hold_settle_s=4.0"], ["experiment.hold_settle_s=0.0"]),
    "hand": (["robot=panda_reflex"], ["robot=panda"]),
}
PICKPLACE_PAPER, PICKPLACE_DEFAULT = "pickplace_paper", "pickplace"
PICKPLACE_DEPARTURES = {
    "tare": (["experiment.tare_s=0.3"], ["experiment.tare_s=0.0"]),
    "carry": (["experiment.demonstrator.transport_m=0.15"], ["experiment.demonstrator.transport_m=0.0"]),
    "landing": (["experiment.landing_m=0.005"], ["experiment.landing_m=0.0"]),
    "lag": (["sensor.lag_compensation=true"], ["sensor.lag_compensation=false"]),
    "Sigma": (["sensor.sigma=full"], ["sensor.sigma=diag"]),
    "shear": (["sensor.calib_friction=0.4"], ["sensor.calib_friction=0.0"]),
    "regions": (["sensor.region_grid=12"], ["sensor.region_grid=48"]),
}
SIGN_STEPS_N = (0.005, 0.01, 0.02, 0.035, 0.05, 0.1)
"""The sign rule's step per tick swept (N): the paper gives none; the paper preset's is 0.035 N."""
OFFSETS_DN = (0.0, 1.0, 2.0)
"""The demonstration station's light offset swept (DN, ``sensor.demo_offset_dn``): the tare's benefit depends on it."""


def sensitivity_rows() -> tuple[list[tuple[str, str, list[str]]], list[tuple[str, str, list[str]]]]:
    """The sensitivity rows (cup_water, pickplace): the sign rule's step from the paper and from the default, two
    choices Tada et al. leave open (the PVDF node's threshold on its normalised magnitude, 0.4, and the learning
    ramp's time constant, 1 s) either side, and the pickplace default with and without the tare at each
    demonstration light offset."""
    cw = [(f"paper, sign step {x:g} N", CUP_WATER_PAPER, [f"learner.sign_step_n={x}"]) for x in SIGN_STEPS_N
          if x != 0.035]  # 0.035 N: the paper row itself
    cw += [(f"default, sign step {x:g} N", CUP_WATER_DEFAULT, ["learner.grip_rule=sign", f"learner.sign_step_n={x}"])
           for x in SIGN_STEPS_N]
    cw += [(f"default, p_k threshold {x:g}", CUP_WATER_DEFAULT, [f"sensor.pvdf_threshold={x}"]) for x in (0.2, 0.6)]
    cw += [(f"default, ramp tau {x:g} s", CUP_WATER_DEFAULT, [f"experiment.ramp_tau_s={x}"]) for x in (0.5, 2.0)]
    pp = [(f"default, offset {o:g} DN{' - tare' if not tare else ''}", PICKPLACE_DEFAULT,
           [f"sensor.demo_offset_dn={o}", *([] if tare else ["experiment.tare_s=0.0"])])
          for o in OFFSETS_DN for tare in (True, False)]
    return cw, pp
READINGS = {  # name: the alternative's overrides (the project's reading is the default's)
    "saturated gauges kept": ["experiment.exclude_saturated=false"],
    "node scale each lift": ["experiment.node_scale=each"],
    "pour on the trial clock": ["task.water.clock=trial"],
    "linear ramp": ["experiment.ramp_shape=linear"],
}
"""Four readings of Tada et al. the project had to choose, switched to their alternative from the default: the
designer's selection without the gauges that hit the rails in the first lift (or with them), the nodes' scale from
the first learning lift (or each lift's own maximum), the pour 12 s after lift-off (or 12 s into the hold trial,
fig. 9's axis), the learning ramp's exponential rise (or a linear one, 1.5 N/s)."""


def reading_rows() -> list[tuple[str, str, list[str]]]:
    """The cup_water rows of :data:`READINGS`: the default with one reading switched to its alternative."""
    return [(f"default, {name}", CUP_WATER_DEFAULT, list(overrides)) for name, overrides in READINGS.items()]


QUICK_POINTS = [(0.1, 1.0, 0.05), (0.2, 0.7, 0.1), (0.3, 0.4, 0.2)]  # light/grippy, default, heavy/slippery


def variants(paper: str, default: str, departures: dict, paper_extra: list[str] = ()
             ) -> list[tuple[str, str, list[str]]]:
    """The rows: ``(name, overlay, overrides)`` for the paper, the paper with each project departure, the
    default and the default with each departure undone (the paper's setting). ``paper_extra``: overrides
    every paper row starts with (what the paper's overlay cannot say yet)."""
    rows = [("paper", paper, list(paper_extra))]
    rows += [(f"paper + {name}", paper, [*paper_extra, *project]) for name, (project, _) in departures.items()]
    rows.append(("default", default, []))
    rows += [(f"default - {name}", default, paper_) for name, (_, paper_) in departures.items()]
    return rows


def corner_points() -> list[tuple[float, float, float]]:
    """The cup_water grid's 8 corners and its centre (the default cup)."""
    return [*cup_water_grid.grid(corners=True), (0.2, 0.7, 0.1)]


# ---------------------------------------------------------------------------------------------- jobs

def _quiet_threads() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def run_cup_water(job: dict) -> dict:
    """One cup_water run of a row at a grid point and seed (in a worker): cup_water_grid.run_point."""
    folder = Path(job["folder"]) / f"{job['row_id']}-s{job['seed']}"
    m = cup_water_grid.run_point((job["point"], [*job["overrides"], f"seed={job['seed']}"], str(folder),
                                  job["overlay"]))
    return {**m, "row": job["row"], "seed": job["seed"]}


def run_pickplace(job: dict) -> dict:
    """One pickplace run of a row and seed (in a worker)."""
    import logging

    logging.getLogger("forcelfd").setLevel(logging.WARNING)
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import config_dir
    from forcelfd.runner import RunFailed, run_experiment

    overrides = [f"+experiment={job['overlay']}", "experiment.figures=false", *job.get("extra", []),
                 *job["overrides"], f"seed={job['seed']}"]
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            m = run_experiment(cfg, Path(job["folder"]) / f"{job['row_id']}-s{job['seed']}", progress=False)
    except RunFailed as exc:
        m = {"error": str(exc).splitlines()[0]}
    return {**m, "row": job["row"], "seed": job["seed"], "run_s": time.perf_counter() - t0}


def _run_job(job: dict) -> dict:
    _quiet_threads()
    return (run_cup_water if job["kind"] == "cup_water" else run_pickplace)(job)


def run_jobs(jobs: list[dict], workers: int) -> list[dict]:
    """Every job, in ``workers`` processes (0 or 1: here), one progress line each to stderr."""
    out, t0 = [], time.perf_counter()

    def note(m: dict) -> None:
        out.append(m)
        done = len(out)
        eta = (time.perf_counter() - t0) / done * (len(jobs) - done)
        where = f"m{m['mass_kg']} mu{m['mu']} w{m['water_kg']} " if "mass_kg" in m else ""
        print(f"[{done:4d}/{len(jobs)}] {m['row']:<22} {where}seed {m['seed']}: "
              f"{'error' if 'error' in m else ('pass' if m.get('success') else 'fail')} "
              f"({m.get('run_s', 0.0):.1f} s; {time.perf_counter() - t0:.0f} s elapsed, ~{eta:.0f} s left)",
              file=sys.stderr, flush=True)

    if workers > 1:
        _quiet_threads()
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            for m in pool.imap_unordered(_run_job, jobs, chunksize=1):
                note(m)
    else:
        for job in jobs:
            note(_run_job(job))
    return out


def make_jobs(kind: str, rows: list[tuple[str, str, list[str]]], seeds, folder: str, points=None,
              extra: list[str] = ()) -> list[dict]:
    """One job per (row, [grid point,] seed)."""
    jobs = []
    for i, (name, overlay, overrides) in enumerate(rows):
        for seed in seeds:
            for pt in (points if kind == "cup_water" else [None]):
                job = {"kind": kind, "row": name, "row_id": f"{kind}{i:02d}", "overlay": overlay, "seed": seed,
                       "overrides": [*extra, *overrides] if kind == "cup_water" else list(overrides),
                       "extra": list(extra), "folder": folder}
                if pt is not None:
                    job["point"] = pt
                    job["row_id"] += f"-m{pt[0]}-mu{pt[1]}-w{pt[2]}"
                jobs.append(job)
    return jobs


# --------------------------------------------------------------------------------------------- tables

def _mean(values) -> float | None:
    vals = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return sum(vals) / len(vals) if vals else None


def _max(values) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return max(vals) if vals else None


def _f(value, spec: str) -> str:
    """``value`` formatted by ``spec``, or a dash as wide."""
    return format(value, spec) if value is not None else "-".rjust(int("".join(c for c in spec.split(".")[0]
                                                                           if c.isdigit()) or 1))


def summarise(rows: list[dict], order: list[str], kind: str) -> list[dict]:
    """One summary per row name, in ``order``."""
    out = []
    for name in order:
        runs = [m for m in rows if m["row"] == name]
        ok = [m for m in runs if "error" not in m]
        s = {"row": name, "runs": len(runs), "errors": len(runs) - len(ok),
             "success_rate": sum(bool(m.get("success")) for m in ok) / len(runs) if runs else None}
        if kind == "cup_water":
            s.update(trials=_mean(m.get("trials_to_converge") for m in ok),
                     unconverged=sum(m.get("trials_to_converge") is None for m in ok),
                     ratio=_mean(m.get("hold_force_ratio") for m in ok if not m.get("dropped")),
                     after=_mean(m.get("hold_force_after_water_ratio") for m in ok if not m.get("dropped")),
                     slip_mm=_mean(m.get("slip_mm") for m in ok if not m.get("dropped")),
                     slip_max_mm=_max(m.get("slip_mm") for m in ok if not m.get("dropped")),
                     drops=sum(bool(m.get("dropped")) or not m.get("lifted", False) for m in ok))
        else:
            s.update(gls_rms_n=_mean(m.get("gls_rms_n") for m in ok),
                     gls_normal_n=_mean(m.get("gls_rms_normal_n") for m in ok),
                     tracking_rms_n=_mean(m.get("tracking_force_rms_n") for m in ok),
                     tracking_max_n=_max(m.get("tracking_force_rms_n") for m in ok),
                     lifted=_mean(float(bool(m.get("lifted"))) for m in ok),
                     dropped=_mean(float(bool(m.get("dropped"))) for m in ok),
                     placed=_mean(float(bool(m.get("placed"))) for m in ok),
                     place_error_mm=_mean(None if m.get("place_error_m") is None else 1e3 * m["place_error_m"]
                                          for m in ok))
        out.append(s)
    return out


TABLE_COLUMNS = {
    "cup_water": [("success", "success_rate", "7.0%"), ("trials", "trials", "6.2f"), ("unconv", "unconverged", "6d"),
                  ("ratio", "ratio", "6.3f"), ("after", "after", "6.3f"), ("slip mm", "slip_mm", "7.2f"),
                  ("max mm", "slip_max_mm", "7.2f"), ("drops", "drops", "5d"), ("errors", "errors", "6d")],
    "pickplace": [("success", "success_rate", "7.0%"), ("gls N", "gls_rms_n", "6.3f"),
                  ("normal N", "gls_normal_n", "8.3f"),
                  ("track N", "tracking_rms_n", "7.4f"), ("max N", "tracking_max_n", "6.4f"),
                  ("lifted", "lifted", "6.0%"), ("dropped", "dropped", "7.0%"), ("placed", "placed", "6.0%"),
                  ("err mm", "place_error_mm", "6.2f"),
                  ("errors", "errors", "6d")],
}
"""Per experiment, the table's columns: (header, summary key, format spec; the width leads the spec)."""
TABLE_NOTES = {
    "cup_water": "  ratio / after / slip: means over the runs that kept the cup (drops: dropped or never lifted); "
                 "trials: Tada et al. converged in 5",
    "pickplace": "  gls N: held-out RMS over the three axes; normal N: over the normal axis, Lin et al.'s 0.3012 N"}


def print_summary(kind: str, summary: list[dict]) -> None:
    """The ``kind`` (cup_water or pickplace) table of :func:`summarise`'s rows, one line per row."""
    columns = TABLE_COLUMNS[kind]
    width = [int(spec.split(".")[0].rstrip("d%f")) for _, _, spec in columns]
    name_w = max([22, *(len(s["row"]) for s in summary)])
    print(f"{kind:<{name_w}} {'runs':>4} | " + " ".join(f"{head:>{w}}" for (head, _, _), w in zip(columns, width)))
    for s in summary:
        print(f"{s['row']:<{name_w}} {s['runs']:4d} | " + " ".join(_f(s[key], spec) for _, key, spec in columns))
    if kind in TABLE_NOTES:
        print(TABLE_NOTES[kind])


# ----------------------------------------------------------------------------------------------- main

def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smoke run: 3 cup_water conditions x 1 seed, "
                        "2 pickplace seeds")
    parser.add_argument("--only", choices=("cup_water", "pickplace"), default=None, help="one experiment only")
    parser.add_argument("--seeds", type=int, default=None, help="cup_water seeds (default 3; --quick 1)")
    parser.add_argument("--pickplace-seeds", type=int, default=None, help="pickplace seeds (default 10; --quick 2)")
    parser.add_argument("--placement", action="store_true", help="cup_water: each seed also draws its own "
                        "receptor placement (sensor.placement_seed = seed): a new fingertip per seed")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2: both cores)")
    parser.add_argument("--out", type=Path, default=None, help="write every run's metrics and the summaries (JSON)")
    parser.add_argument("--keep", type=Path, default=None, help="keep the run folders here")
    parser.add_argument("--rows", choices=("departures", "sensitivity", "readings", "all"), nargs="+",
                        default=["all"], help="the departures' rows, the sensitivity sweeps (the sign rule's step, "
                        "two thresholds, the light offset under the tare), the readings' alternatives (cup_water), "
                        "or all; several may be named")
    parser.add_argument("--match", nargs="+", default=None, metavar="TEXT", help="only the rows whose name contains "
                        "one of these (and the default rows, to read them against), e.g. --match 'linear ramp'")
    parser.add_argument("--corners", action="store_true", help="cup_water on the grid's 8 corners and its centre "
                        "instead of all 27 points")
    args = parser.parse_args(argv)
    seeds = range(args.seeds if args.seeds is not None else (1 if args.quick else 3))
    pp_seeds = range(args.pickplace_seeds if args.pickplace_seeds is not None else (2 if args.quick else 10))
    points = QUICK_POINTS if args.quick else (corner_points() if args.corners else cup_water_grid.grid(corners=False))
    cw_rows, pp_rows = [], []
    wanted = set(args.rows) if "all" not in args.rows else {"departures", "sensitivity", "readings"}
    if "departures" in wanted:
        cw_rows += variants(CUP_WATER_PAPER, CUP_WATER_DEFAULT, CUP_WATER_DEPARTURES)
        pp_rows += variants(PICKPLACE_PAPER, PICKPLACE_DEFAULT, PICKPLACE_DEPARTURES)
    if "sensitivity" in wanted:
        cw_sens, pp_sens = sensitivity_rows()
        cw_rows += cw_sens
        pp_rows += pp_sens
    if "readings" in wanted:
        cw_rows += reading_rows()
    if not any(r[0] == "default" for r in cw_rows):
        cw_rows.insert(0, ("default", CUP_WATER_DEFAULT, []))  # what the swept rows are read against
    if args.match:
        cw_rows, pp_rows = ([r for r in rows if r[0] == "default" or any(m in r[0] for m in args.match)]
                            for rows in (cw_rows, pp_rows))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = str(args.keep or tmp)
        jobs = []
        if args.only in (None, "cup_water"):
            cw_jobs = make_jobs("cup_water", cw_rows, seeds, folder, points)
            if args.placement:
                for j in cw_jobs:
                    j["overrides"].append(f"sensor.placement_seed={j['seed']}")
            jobs += cw_jobs
        if args.only in (None, "pickplace"):
            jobs += make_jobs("pickplace", pp_rows, pp_seeds, folder)
        print(f"{len(jobs)} runs on {args.workers} workers", file=sys.stderr, flush=True)
        runs = run_jobs(jobs, args.workers)
    wall = time.perf_counter() - t0
    result = {"runs": runs, "wall_s": wall}
    cw = [m for m in runs if "mass_kg" in m]
    pp = [m for m in runs if "mass_kg" not in m]
    if cw:
        result["cup_water"] = summarise(cw, [r[0] for r in cw_rows], "cup_water")
        print(f"\ncup_water: {len(points)} conditions x {len(seeds)} seeds per row")
        print_summary("cup_water", result["cup_water"])
    if pp:
        result["pickplace"] = summarise(pp, [r[0] for r in pp_rows], "pickplace")
        print(f"\npickplace: {len(pp_seeds)} seeds per row")
        print_summary("pickplace", result["pickplace"])
    cpu = sum(m.get("run_s", 0.0) for m in runs)
    print(f"\n{len(runs)} runs in {wall:.0f} s wall ({cpu:.0f} s in the runs, {args.workers} workers)")
    if args.out:
        args.out.write_text(json.dumps(result, indent=1, default=str))
    return result


if __name__ == "__main__":
    main()
