"""The ``compare`` experiment: the grip policies side by side over conditions and seeds.

One run is one job of a Hydra multirun: one grip policy (``experiment.policy``: ``fixed``, ``lfd``,
``hebbian``, ``combined``, see :mod:`forcelfd.experiments.episode`) under one condition
(``experiment.condition``: a named set of task overrides from ``experiment.conditions``, or
``random``: cup mass, friction and water drawn from ``experiment.random`` with the run's seed) with
one seed. Every policy runs the ``combined`` experiment's episode (same demonstration, same learned
networks, same trajectory with the hold at the top of the carry while water is poured) and differs
only in its grip. The job writes its ``metrics.json``.

The demonstration products (the GMR trajectory) and the Hebbian learning trials depend on the seed
and the empty cup, not on the policy or the water, so a sweep computes them once: with
``cache_dir`` set (the overlay: ``${hydra:sweep.dir}/.products``) the first job that needs them
saves them there (atomically, under a file lock) and the others load them; the learner is rebuilt
by replaying the recorded learning trials (:func:`forcelfd.experiments.cup_water.replay_learning`),
which gives the same networks as the run that recorded them.

:class:`SummaryCallback` (a Hydra callback, ``on_multirun_end``) gathers the jobs' ``metrics.json``
into ``summary.csv`` and ``summary.json`` in the sweep folder (one row per policy, condition and
seed), draws ``compare.png`` (success rate and hold-force ratio per condition and policy) and prints
the table, averaged over seeds.

Run it (the overlay sets the multirun, the grid and the joblib launcher with two workers)::

    python -m forcelfd +experiment=compare
    python -m forcelfd +experiment=compare seed=0,1,2,3 experiment.condition=nominal,dry
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import os
import time
from collections.abc import Iterator, Mapping
from io import StringIO
from pathlib import Path
from typing import Any

import numpy as np
from hydra.experimental.callback import Callback

from forcelfd import io
from forcelfd.errors import ConfigError
from forcelfd.experiments.episode import POLICIES, run_episode
from forcelfd.experiments.combined import CombinedExperiment, Plugins
from forcelfd.experiments.cup_water import TrialRecord, dry, replay_learning, trial_arrays, trials_of
from forcelfd.experiments.products import cached, product_key
from forcelfd.io import load_arrays, save_arrays, write_json
from forcelfd.params import param, to_plain, validate
from forcelfd.registry import register
from forcelfd.runner import RunContext, format_table, json_safe
from forcelfd.sources import ReceptorNodes
from forcelfd.task import G_M_S2, TaskConfig
from forcelfd.types import Trajectory

__all__ = ["CompareExperiment", "RandomConditions", "SummaryCallback", "SUMMARY_COLUMNS", "summarize",
           "write_summary", "holdable", "limit_and_drop_counts"]

log = logging.getLogger("forcelfd")

SUMMARY_COLUMNS = ("policy", "variant", "condition", "seed", "configuration", "success", "lifted", "dropped",
                   "placed", "place_error_m", "crushed", "hold_force_ratio", "hold_force_after_water_ratio", "slip_mm",
                   "slip_reaction_ms", "force_limit_hits", "force_limit_breaches", "tracking_force_rms_n", "message", "wall_s")
"""Columns of ``summary.csv`` (``hold_force_*_ratio``: mean grip over the hold window / analytic minimum, of a
cup that was not dropped; ``slip_reaction_ms``: the grip's first reaction to the first slip after the pour,
None where nothing slipped or nothing reacted; ``variant``: the job's values of the sweep's other axes, e.g. ``learner=promp``, empty
when it has none; ``dropped``: the judge's, forcelfd.judge; ``crushed``: the grip crushed the object,
``task.object.crush_force_n``; ``message``: why the job did not succeed)."""

_TABLE_COLUMNS = ("policy", "variant", "condition", "seeds", "success_rate", "lifted", "placed", "drops", "crushes",
                  "hold_force_ratio", "hold_force_after_water_ratio", "slip_mm", "force_limit_hits",
                  "tracking_force_rms_n", "wall_s")
"""Columns of the printed table: per policy, variant and condition, counts over seeds and ``mean±sd`` over the
seeds (the ratio after the water and the slip over the seeds that kept the cup)."""

MIN_SEEDS = 3
"""Fewer seeds than this in a cell, and the summary warns that it judges a variant on too few."""


@dataclasses.dataclass(frozen=True)
class RandomConditions:
    """Ranges of the ``random`` condition: each drawn uniformly from the run's seed."""

    mass_kg: list[float] = param([0.1, 0.4], gt=0.0, le=10.0, unit="kg", doc="empty cup mass [low, high]")
    lateral_friction: list[float] = param([0.4, 1.0], gt=0.0, le=2.0, doc="finger-cup friction [low, high]")
    water_mass_kg: list[float] = param([0.0, 0.3], ge=0.0, le=5.0, unit="kg", doc="water [low, high]")
    water_start_s: list[float] = param([1.0, 3.0], ge=0.0, unit="s", doc="pour start after lift-off [low, high]")
    water_duration_s: list[float] = param([1.0, 2.0], gt=0.0, unit="s", doc="pour duration [low, high]")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            lo_hi = getattr(self, f.name)
            if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1]:
                raise ConfigError(f"experiment.random.{f.name}: expected [low, high] with low <= high, got {lo_hi!r}")

    def draw(self, task: TaskConfig, rng: np.random.Generator) -> TaskConfig:
        """``task`` with a cup and a pour drawn from the ranges; the pour always ends within the hold."""
        u = {f.name: float(rng.uniform(*getattr(self, f.name))) for f in dataclasses.fields(self)}
        duration = min(u["water_duration_s"], task.duration_s)
        start = min(u["water_start_s"], task.duration_s - duration)
        obj = dataclasses.replace(task.object, mass_kg=u["mass_kg"], lateral_friction=u["lateral_friction"])
        water = dataclasses.replace(task.water, mass_kg=u["water_mass_kg"], start_s=start, duration_s=duration)
        return dataclasses.replace(task, object=obj, water=water)


@register("experiment", "compare")
@dataclasses.dataclass
class CompareExperiment(CombinedExperiment):
    """One grip policy (fixed, lfd, hebbian, combined) under one condition: a job of the compare sweep."""

    policy: str = param("combined", doc="grip policy: fixed, lfd, hebbian or combined")
    condition: str = param("nominal", doc="a name in conditions, or random (drawn from the seed)")
    conditions: dict = param({"nominal": {}}, doc="named task overrides, e.g. {heavy: {object: {mass_kg: 0.3}}}")
    random: RandomConditions = dataclasses.field(default_factory=RandomConditions)
    cache_dir: str | None = param(None, doc="folder shared by a sweep's jobs for the demonstration and learning "
                                  "products (null: compute them in every job)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.policy not in POLICIES:
            raise ConfigError(f"experiment.policy: unknown policy {self.policy!r}; choose from {', '.join(POLICIES)}")
        if self.condition != "random" and self.condition not in self.conditions:
            raise ConfigError(f"experiment.condition: unknown condition {self.condition!r}; experiment.conditions "
                              f"has {', '.join(self.conditions) or '(none)'} (or use random)")

    def run(self, ctx: RunContext) -> dict[str, Any]:
        task = self.condition_task(ctx)
        pl = self.build_plugins(ctx)
        self.pp_.check_reach(pl.robot, task)
        plan = self.plan(task, pl.robot)
        metrics: dict[str, Any] = ctx.metrics  # filled stage by stage: a crash keeps what finished
        metrics.update({"policy": self.policy, "condition": self.condition, "demo_learner": str(ctx.cfg.learner.name),
                        "demo_sensor": str(self.demo_sensor["name"]), **_task_metrics(task)})
        with pl.robot:
            t0 = time.perf_counter()
            traj, demo_metrics = self.cached_demonstration(ctx, task, pl)
            metrics.update(demo_metrics)
            nodes = trials = None
            if self.policy in ("hebbian", "combined"):
                trials, nodes = self.cached_learning(ctx, task, pl)
            metrics["products_wall_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            seed = ctx.stream_seed("robot")
            rtraj = self.robot_trajectory(pl.robot, task, traj)
            policy = self.make_policy(self.policy, pl, nodes)
            rec = run_episode(pl.robot, task, rtraj, policy, plan, seed)
            metrics.update(self.judge(rec, task, pl, policy, trials))
            self.pp_.execution(rec, task, self.pp_.place_target(task)[0]).save(ctx.path("data", "execution.npz"))
            metrics["configuration"] = policy.describe(plan)
            metrics["episode_wall_s"] = time.perf_counter() - t0
        metrics["force_cap_n"] = plan.force_cap_n
        metrics["holdable"] = holdable(task, plan.force_cap_n)
        return metrics

    # ------------------------------------------------------------------ conditions
    def condition_task(self, ctx: RunContext) -> TaskConfig:
        """The run's task: ``task`` with the condition's overrides (or drawn from the seed for ``random``)."""
        task = to_plain(ctx.cfg.task) or {}
        if self.condition == "random":  # the drawn pour replaces the task's (which need not fit the hold)
            base = validate(TaskConfig, _merge(task, {"water": {"mass_kg": 0.0}}), path="task")
            return self.random.draw(base, ctx.rng("condition"))
        overrides = to_plain(self.conditions[self.condition]) or {}
        if not isinstance(overrides, Mapping):
            raise ConfigError(f"experiment.conditions.{self.condition}: expected a mapping of task overrides, got "
                              f"{overrides!r}")
        return validate(TaskConfig, _merge(task, overrides), path=f"experiment.conditions.{self.condition}")

    # ------------------------------------------------------------------ products, cached per seed and cup
    def _key(self, ctx: RunContext, task: TaskConfig, what: str) -> str:
        cfg = {"what": what, "seed": int(ctx.seed), "object": dataclasses.asdict(dry(task).object),
               "place": dataclasses.asdict(task.place),
               "robot": to_plain(ctx.cfg.robot), "learner": to_plain(ctx.cfg.learner),
               "experiment": {k: to_plain(getattr(self, k)) for k in ("demo_sensor", "tactile", "vision",
                                                                     "grasp_learner", "pickplace", "cup_water")}}
        return product_key(what, cfg)

    def cached_demonstration(self, ctx: RunContext, task: TaskConfig, pl: Plugins) -> tuple[Trajectory, dict]:
        """The GMR trajectory (demonstrator's frame) and its metrics, from the cache when there."""
        def compute(path: Path | None) -> tuple[Trajectory, dict]:
            traj, metrics, _ = self.demonstrate(ctx, task, pl)
            if path is not None:
                io.save(path, traj)
                write_json(path.with_suffix(".json"), json_safe(metrics))
            return traj, metrics

        def load(path: Path) -> tuple[Trajectory, dict]:
            return io.load(path, "trajectory"), json.loads(path.with_suffix(".json").read_text())

        return self._cached(ctx, task, "demonstration", compute, load)

    def cached_learning(self, ctx: RunContext, task: TaskConfig, pl: Plugins
                        ) -> tuple[list[TrialRecord], ReceptorNodes]:
        """The Hebbian learning trials (the empty cup) and their receptor nodes, ``pl.grasp_learner`` trained on
        them: learned here, or the cache's recorded trials replayed into it (the same state)."""
        def compute(path: Path | None) -> tuple[list[TrialRecord], ReceptorNodes]:
            trials, nodes = self.learn_grasp(ctx, task, pl)
            if path is not None:
                save_arrays(path, "compare_learning_trials", trial_arrays(trials, _LEARNING_KEYS),
                            {"n_trials": len(trials)})
            return trials, nodes

        def load(path: Path) -> tuple[list[TrialRecord], ReceptorNodes]:
            arrays, meta = load_arrays(path, "compare_learning_trials")
            trials = trials_of(arrays, int(meta["n_trials"]))
            return trials, replay_learning(pl.tactile, pl.grasp_learner, trials)

        return self._cached(ctx, task, "learning", compute, load)

    def _cached(self, ctx: RunContext, task: TaskConfig, what: str, compute, load):
        return cached(self.cache_dir, self._key(ctx, task, what), compute, load)


_LEARNING_KEYS = ("volts", "vision", "motor", "grip_n")


def holdable(task: TaskConfig, force_cap_n: float, headroom: float = 1.05) -> bool:
    """Whether two fingers can hold the cup with all its water and the pour's impact within the command cap.

    The need per finger is ``(m g + impact) / (2 mu)`` (N); ``headroom`` leaves room for the reaction to
    the slip that tells the networks the water came.
    """
    load_n = task.total_mass_kg(with_water=True) * G_M_S2 + (task.water.impact_n if task.water.mass_kg > 0 else 0.0)
    return bool(load_n / (2 * task.object.lateral_friction) * headroom <= force_cap_n)


def _task_metrics(task: TaskConfig) -> dict[str, float]:
    return {"object": task.object.name, "mass_kg": task.object.mass_kg, "lateral_friction": task.object.lateral_friction,
            "water_mass_kg": task.water.mass_kg, "water_start_s": task.water.start_s,
            "water_duration_s": task.water.duration_s}


def _merge(base: Mapping, overrides: Mapping) -> dict:
    """``base`` with ``overrides`` merged in, nested mappings key by key."""
    out = dict(base)
    for k, v in overrides.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


# --- the sweep's summary ------------------------------------------------------------------------


_FIXED_AXES = ("seed", "experiment.policy", "experiment.condition")


def _compare_jobs(sweep_dir: str | os.PathLike) -> Iterator[tuple[Path, dict[str, Any]]]:
    """``(job folder, metrics)`` of each compare job under ``sweep_dir``, in job order; a job that failed
    before it ran gets what it was (policy, condition, seed) from its overrides. ``metrics["variant"]``:
    the job's values of the axes swept besides policy, condition and seed (``learner=promp``), "" if none."""
    jobs = []
    for path in sorted(Path(sweep_dir).glob("*/metrics.json")):
        m = json.loads(path.read_text())
        if m.get("experiment") != "compare":
            continue
        overrides = _job_overrides(path.parent)
        known = {"policy": overrides.get("experiment.policy"), "condition": overrides.get("experiment.condition"),
                 "seed": int(overrides["seed"]) if str(overrides.get("seed", "")).isdigit() else None}
        m = {**{k: v for k, v in known.items() if v is not None}, **m}
        jobs.append((path.parent, m, overrides))
    jobs.sort(key=lambda j: int(j[0].name) if j[0].name.isdigit() else 0)
    values: dict[str, set[str]] = {}
    for _, _, overrides in jobs:
        for k, v in overrides.items():
            values.setdefault(k, set()).add(v)
    swept = [k for k, v in values.items() if len(v) > 1 and k not in _FIXED_AXES]
    for folder, m, overrides in jobs:
        m["variant"] = " ".join(f"{k}={overrides.get(k, '')}" for k in swept)
        yield folder, m


def summarize(sweep_dir: str | os.PathLike) -> tuple[list[dict], list[dict]]:
    """Rows of the compare jobs under ``sweep_dir`` (one per ``*/metrics.json``), and per policy, variant and
    condition.

    Returns ``(rows, table)``: ``rows`` with :data:`SUMMARY_COLUMNS` (plus ``error`` for a failed job),
    sorted by policy, variant and condition (in sweep order) and seed; ``table`` the counts and means over seeds,
    each mean's spread over the seeds as ``<key>_sd``.
    """
    rows = []
    for _, m in _compare_jobs(sweep_dir):
        row = {c: m.get(c) for c in SUMMARY_COLUMNS}
        if row["dropped"]:  # a dropped cup's hold force is no measurement of a hold
            row["hold_force_after_water_ratio"] = None
        if m.get("error"):
            row["error"] = m["error"]
            row["message"] = row["message"] or m["error"]
        rows.append(row)
    cond_order = {c: i for i, c in enumerate(dict.fromkeys(r["condition"] for r in rows))}
    var_order = {v: i for i, v in enumerate(dict.fromkeys(r["variant"] for r in rows))}
    rows.sort(key=lambda r: (_policy_rank(r["policy"]), var_order[r["variant"]], cond_order.get(r["condition"], 0),
                             r["seed"] or 0))
    table = []
    for (pol, var, cond) in dict.fromkeys((r["policy"], r["variant"], r["condition"]) for r in rows):
        group = [r for r in rows if r["policy"] == pol and r["variant"] == var and r["condition"] == cond]
        kept = [r for r in group if not r["dropped"]]
        table.append({"policy": pol, "variant": var, "condition": cond, "seeds": len(group),
                      "success_rate": float(np.mean([bool(r["success"]) for r in group])),
                      "lifted": int(sum(bool(r["lifted"]) for r in group)),
                      "placed": int(sum(bool(r["placed"]) for r in group)),
                      "drops": int(sum(bool(r["dropped"]) for r in group)),
                      "crushes": int(sum(bool(r["crushed"]) for r in group)),
                      **_spread(kept, ("hold_force_after_water_ratio", "slip_mm")),
                      **_spread(group, ("hold_force_ratio", "tracking_force_rms_n")),
                      "force_limit_hits": int(sum(r["force_limit_hits"] or 0 for r in group)),
                      "wall_s": _mean(group, "wall_s")})
    return rows, table


def _spread(rows: list[dict], keys: tuple[str, ...]) -> dict[str, float | None]:
    """Per key the mean over ``rows`` and, as ``<key>_sd``, the spread over the seeds (None without values)."""
    out: dict[str, float | None] = {}
    for key in keys:
        v = [r[key] for r in rows if r.get(key) is not None]
        out[key] = float(np.mean(v)) if v else None
        out[f"{key}_sd"] = float(np.std(v)) if v else None
    return out


def _shown(t: dict) -> dict:
    """A table row as printed: ``mean±sd`` where the row has a spread over more than one seed."""
    out = dict(t)
    for key in ("hold_force_ratio", "hold_force_after_water_ratio", "slip_mm", "tracking_force_rms_n"):
        mean, sd = t.get(key), t.get(f"{key}_sd")
        out[key] = None if mean is None else (f"{mean:.3g}" if not sd else f"{mean:.3g}±{sd:.2g}")
    return out


def write_summary(sweep_dir: str | os.PathLike) -> str:
    """Write ``summary.csv``, ``summary.json`` and ``compare.png`` into ``sweep_dir``; returns the printed table."""
    sweep_dir = Path(sweep_dir)
    rows, table = summarize(sweep_dir)
    if not rows:
        return f"compare: no compare jobs under {sweep_dir}"
    columns = list(SUMMARY_COLUMNS) + (["error"] if any("error" in r for r in rows) else [])
    buf = StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows([{c: ("" if r.get(c) is None else r.get(c)) for c in columns} for r in rows])
    io.atomic_write(sweep_dir / "summary.csv", lambda f: f.write(buf.getvalue().encode()))
    write_json(sweep_dir / "summary.json", json_safe(rows))
    import matplotlib.pyplot as plt

    from forcelfd.plots.compare import compare_figure

    fig = compare_figure(rows, [p for p in POLICIES if any(r["policy"] == p for r in rows)])
    tmp = sweep_dir / ".compare.tmp.png"
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    os.replace(tmp, sweep_dir / "compare.png")
    plt.close(fig)
    failed = sum(1 for r in rows if "error" in r)
    columns_t = [c for c in _TABLE_COLUMNS if c != "variant" or any(r["variant"] for r in table)]
    text = format_table([_shown(t) for t in table], columns_t)
    note = f"\n{failed} job(s) failed: see their metrics.json" if failed else ""
    few = sorted({t["seeds"] for t in table if t["seeds"] < MIN_SEEDS})
    if few:
        note += (f"\nwarning: {sum(t['seeds'] < MIN_SEEDS for t in table)} of {len(table)} cells judged on "
                 f"{'/'.join(map(str, few))} seed(s), fewer than {MIN_SEEDS}: a difference between variants may be "
                 f"one seed's luck (runs whose trajectories differ by 1e-15 can track 0.04 or 0.08 N); add seeds")
    drops = [r for r in rows if r["dropped"] or r.get("error")]
    if drops:
        note += "\nwhat happened:" + "".join(f"\n  {r['policy']} {r['condition']} seed {r['seed']}: "
                                             f"{'dropped' if r['dropped'] else 'failed'}"
                                             f"{': ' + r['message'] if r.get('message') else ''}" for r in drops[:8])
        if len(drops) > 8:
            note += f"\n  ... and {len(drops) - 8} more (summary.csv, message)"
    configs = dict.fromkeys((r["policy"], r.get("configuration")) for r in rows if r.get("configuration"))
    if configs:
        note += "\nconfigurations:" + "".join(f"\n  {pol}: {cfg}" for pol, cfg in configs)
    return f"\ncompare: {len(rows)} jobs -> {sweep_dir}/summary.csv, summary.json, compare.png\n{text}{note}"


class SummaryCallback(Callback):
    """Hydra callback: at the end of a multirun, summarise the compare jobs of the sweep folder.

    Configured in ``conf/experiment/compare.yaml`` under ``hydra.callbacks``.
    """

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        print(write_summary(config.hydra.sweep.dir), flush=True)


def _job_overrides(folder: Path) -> dict[str, str]:
    """A job's Hydra overrides (``key -> value`` as written, e.g. ``{"learner": "promp", "seed": "1"}``)."""
    path = folder / ".hydra" / "overrides.yaml"
    out: dict[str, str] = {}
    if path.is_file():
        import yaml

        for item in yaml.safe_load(path.read_text()) or []:
            key, _, value = str(item).partition("=")
            out[key.lstrip("+~")] = value
    return out


def _policy_rank(policy: str | None) -> int:
    return POLICIES.index(policy) if policy in POLICIES else len(POLICIES)


def _mean(rows: list[dict], key: str) -> float | None:
    v = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(v)) if v else None



def limit_and_drop_counts(sweep_dir: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The force-limit and drop figures of a compare sweep, per policy and over all jobs (``"all"``).

    For each: ``jobs``; ``errors`` (jobs that failed, each message in ``error_messages``);
    ``nonfinite`` (jobs stopped by a non-finite grip command); ``breach_jobs`` (jobs whose measured
    grip force, held over 0.1 s, ever exceeded the robot's limit) and ``breach_ticks``;
    ``spike_jobs`` / ``spike_ticks`` (the same for the raw per-tick force: contact transients);
    ``clamped_jobs`` (jobs in which the robot clamped a command at its limit); ``max_held_over_limit``
    and ``max_grip_over_limit`` (largest held / raw measured grip over the limit);
    ``holdable`` / ``unholdable`` (jobs whose cup with all its water can / cannot be held within the
    command cap, see :func:`holdable`) and ``drops_holdable`` / ``drops_unholdable``; ``crushes`` (jobs whose
    grip crushed the object: ``task.object.crush_force_n``).
    """
    out: dict[str, dict[str, Any]] = {}
    for _, m in _compare_jobs(sweep_dir):
        for key in (m.get("policy", "?"), "all"):
            c = out.setdefault(key, {"jobs": 0, "errors": 0, "nonfinite": 0, "breach_jobs": 0, "breach_ticks": 0,
                                     "spike_jobs": 0, "spike_ticks": 0, "clamped_jobs": 0, "max_held_over_limit": 0.0,
                                     "max_grip_over_limit": 0.0, "holdable": 0, "unholdable": 0, "drops_holdable": 0,
                                     "drops_unholdable": 0, "crushes": 0, "error_messages": []})
            c["jobs"] += 1
            if m.get("error"):
                c["errors"] += 1
                c["nonfinite"] += int("non-finite" in m["error"])
                c["error_messages"].append(m["error"])
                continue
            breaches = int(m.get("force_limit_breaches") or 0)
            c["breach_jobs"] += int(breaches > 0)
            c["breach_ticks"] += breaches
            spikes = int(m.get("force_limit_spikes") or 0)
            c["spike_jobs"] += int(spikes > 0)
            c["spike_ticks"] += spikes
            c["clamped_jobs"] += int(bool(m.get("force_limit_hits")))
            limit = m.get("grip_force_limit_n") or float("inf")
            c["max_held_over_limit"] = max(c["max_held_over_limit"], float(m.get("max_held_grip_n") or 0.0) / limit)
            c["max_grip_over_limit"] = max(c["max_grip_over_limit"], float(m.get("max_grip_n") or 0.0) / limit)
            kind = "holdable" if m.get("holdable") else "unholdable"
            c[kind] += 1
            c[f"drops_{kind}"] += int(bool(m.get("dropped")))
            c["crushes"] += int(bool(m.get("crushed")))
    return out
