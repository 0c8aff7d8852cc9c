"""The compare experiment: conditions, the sweep's summary (Hydra callback), the cache its jobs share, and the
force-limit and drop sweep over seeded random conditions."""

import csv
import json

import numpy as np
import pytest
import yaml

from helpers import COMPARE_HEBBIAN
from forcelfd import registry
from forcelfd.errors import ConfigError
from forcelfd.experiments.compare import SUMMARY_COLUMNS, limit_and_drop_counts, summarize, write_summary
from forcelfd.runner import RunContext, run_experiment

NO_CACHE = ["+experiment=compare", "experiment.cache_dir=null"]


def experiment_and_ctx(compose, tmp_path, *overrides):
    cfg = compose([*NO_CACHE, *overrides])
    exp = registry.build("experiment", cfg.experiment, path="experiment")
    return exp, RunContext(cfg=cfg, run_dir=tmp_path, seed=int(cfg.seed), progress_enabled=False)


def test_named_conditions_override_the_task(compose, tmp_path):
    exp, ctx = experiment_and_ctx(compose, tmp_path, "experiment.condition=heavy_slippery")
    task = exp.condition_task(ctx)
    assert (task.object.mass_kg, task.object.lateral_friction) == (0.3, 0.5)
    assert task.water.mass_kg == ctx.task().water.mass_kg  # untouched keys keep the task's values
    exp, ctx = experiment_and_ctx(compose, tmp_path, "experiment.condition=early_pour")
    assert (exp.condition_task(ctx).water.start_s, exp.condition_task(ctx).water.duration_s) == (1.0, 1.0)


def test_random_conditions_are_seeded_and_within_their_ranges(compose, tmp_path):
    drawn = []
    for seed in range(12):
        exp, ctx = experiment_and_ctx(compose, tmp_path, "experiment.condition=random", f"seed={seed}")
        t = exp.condition_task(ctx)
        drawn.append((t.object.mass_kg, t.object.lateral_friction, t.water.mass_kg, t.water.start_s,
                      t.water.duration_s))
        assert t.water.start_s + t.water.duration_s <= t.duration_s
    d = np.array(drawn)
    r = exp.random
    for col, (lo, hi) in enumerate([r.mass_kg, r.lateral_friction, r.water_mass_kg]):
        assert lo <= d[:, col].min() and d[:, col].max() <= hi and d[:, col].std() > 0.05 * (hi - lo)
    exp, ctx = experiment_and_ctx(compose, tmp_path, "experiment.condition=random", "seed=7")
    t = exp.condition_task(ctx)  # the same seed draws the same condition
    assert drawn[7] == (t.object.mass_kg, t.object.lateral_friction, t.water.mass_kg, t.water.start_s,
                        t.water.duration_s)


@pytest.mark.parametrize("overrides, message", [
    (["experiment.condition=windy"], r"unknown condition 'windy'; experiment.conditions has nominal, dry"),
    (["experiment.policy=greedy"], r"unknown policy 'greedy'; choose from fixed, lfd, hebbian, combined"),
    (["experiment.random.mass_kg=[0.4,0.1]"], r"experiment.random.mass_kg: expected \[low, high\]"),
])
def test_bad_policy_or_condition_fails_naming_it(compose, tmp_path, overrides, message):
    with pytest.raises(ConfigError, match=message):
        experiment_and_ctx(compose, tmp_path, *overrides)


def test_a_bad_condition_names_its_key(compose, tmp_path):
    exp, ctx = experiment_and_ctx(compose, tmp_path, "experiment.condition=bad",
                                  "+experiment.conditions.bad={object: {mass_kg: -1}}")
    with pytest.raises(ConfigError, match=r"experiment\.conditions\.bad\.object\.mass_kg"):
        exp.condition_task(ctx)


def _job(folder, num, **m):
    d = folder / str(num)
    d.mkdir(parents=True)
    (d / "metrics.json").write_text(json.dumps({"experiment": "compare", **m}))
    return d


def test_summary_has_one_row_per_job_and_names_failed_ones(tmp_path):
    ok = dict(success=True, hold_force_ratio=1.2, hold_force_after_water_ratio=1.1, slip_mm=0.5, dropped=False,
              placed=True, force_limit_hits=0, force_limit_breaches=0, tracking_force_rms_n=0.3, wall_s=2.0,
              holdable=True, grip_force_limit_n=20.0, max_grip_n=2.5)
    _job(tmp_path, 0, policy="combined", condition="dry", seed=1, **ok)
    _job(tmp_path, 1, policy="lfd", condition="dry", seed=0, **{**ok, "dropped": True, "success": False})
    _job(tmp_path, 2, policy="combined", condition="dry", seed=0, **{**ok, "force_limit_breaches": 3})
    failed = _job(tmp_path, 3, success=False, error="experiment.policy: boom", seed=2, wall_s=0.1)
    (failed / ".hydra").mkdir()
    (failed / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(
        ["experiment.policy=hebbian", "experiment.condition=dry", "seed=2"]))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "metrics.json").write_text(json.dumps({"experiment": "check"}))

    rows, table = summarize(tmp_path)
    assert [(r["policy"], r["seed"]) for r in rows] == [("lfd", 0), ("hebbian", 2), ("combined", 0), ("combined", 1)]
    assert rows[1]["error"] == "experiment.policy: boom" and rows[1]["condition"] == "dry"
    assert {t["policy"]: t["success_rate"] for t in table} == {"lfd": 0.0, "hebbian": 0.0, "combined": 1.0}
    text = write_summary(tmp_path)
    assert "compare: 4 jobs" in text and "1 job(s) failed" in text and "combined" in text
    with open(tmp_path / "summary.csv") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == [*SUMMARY_COLUMNS, "error"]
        assert len(list(reader)) == 4
    assert json.loads((tmp_path / "summary.json").read_text())[0]["policy"] == "lfd"
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    counts = limit_and_drop_counts(tmp_path)
    assert counts["all"]["jobs"] == 4 and counts["all"]["errors"] == 1
    assert counts["combined"]["breach_jobs"] == 1 and counts["combined"]["breach_ticks"] == 3
    assert counts["lfd"]["drops_holdable"] == 1 and counts["combined"]["drops_holdable"] == 0


@pytest.mark.slow
def test_sweep_of_random_conditions_summary_force_limit_and_drops(tmp_path, compose, app):
    """A reduced run of bench/force_limit_sweep.py (which runs 100 conditions) through the compare sweep: the
    demonstration's grip and the combined policy (the networks on top of it; the fixed grip and the networks
    alone are the other two policies of the sweep) on seeded random cups and pours with the
    robot's limit lowered to 8 N, so that the networks' squeeze meets the command cap; the summary, and the cached
    products changing nothing.

    One seed, two jobs, in this process (Hydra's basic launcher: the second job loads the seed's products the
    first made; jobs that start together wait on the cache's lock, test_products_are_computed_once_by_jobs_that_
    start_together): its cup is one every policy can hold within the cap, so combined's no-drop and
    lfd's drop are judged on it. Seed 101 of the old range(100, 102) drew a second such cup and added nothing
    else (the same drops and no breach), and range(100, 103) a third."""
    sweep = tmp_path / "sweep"
    # the demonstrations from the thin-film sensor (no nail camera to calibrate or image: the force source is not what
    # this judges; the sweep over sources is test_a_sweep_compares_force_sources_of_the_demonstrations)
    limits = ["robot.grip_force_limit_n=8", "task.duration_s=3", "experiment.pickplace.n_demos=2", "sensor=flexiforce"]
    code, out, err = app("-m", "+experiment=compare", "experiment.condition=random", "seed=100",
                         "experiment.policy=lfd,combined", *limits, "hydra/launcher=basic", f"hydra.sweep.dir={sweep}")
    assert code == 0, err[-2000:]
    # the Hydra callback's summary: one row per job, the table printed
    assert "compare: 2 jobs" in out and "success_rate" in out
    rows = json.loads((sweep / "summary.json").read_text())
    assert [(r_["policy"], r_["seed"]) for r_ in rows] == [("lfd", 100), ("combined", 100)]
    assert (sweep / "compare.png").is_file() and (sweep / "summary.csv").is_file()
    # force limit: no squeeze beyond it, no non-finite command; combined drops no cup it can hold
    c = limit_and_drop_counts(sweep)
    assert c["all"]["jobs"] == 2 and c["all"]["errors"] == 0, c["all"]["error_messages"]
    assert c["all"]["nonfinite"] == 0 and c["all"]["breach_jobs"] == 0 and c["all"]["max_held_over_limit"] <= 1.0
    assert c["combined"]["drops_holdable"] == 0 and c["combined"]["holdable"] == c["combined"]["jobs"] == 1
    assert c["lfd"]["drops_holdable"] == 1  # the demonstrated force alone lets the cup slip out
    # the products were made once for the seed and shared; a job that loaded them equals one that made its own
    assert len(list((sweep / ".products").glob("demonstration-*.npz"))) == 1
    assert "demonstration from the cache" in out + err
    jobs = [json.loads(p.read_text()) for p in sweep.glob("*/metrics.json")]
    cached = next(m for m in jobs if m["policy"] == "combined" and m["seed"] == 100)
    fresh = run_experiment(compose([*NO_CACHE, "experiment.condition=random", "seed=100", "experiment.policy=combined",
                                    *limits]), tmp_path / "fresh", progress=False)

    def timeless(m):
        return {k: v for k, v in m.items() if not k.endswith("wall_s") and k != "config_sha256"}

    assert timeless(cached) == timeless(fresh)


def test_products_are_computed_once_by_jobs_that_start_together(tmp_path):
    """Two processes asking for one product at once: the first computes it under the cache's lock, the other waits
    for it and loads it (a sweep's jobs on the joblib or Slurm launcher)."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    start = ctx.Barrier(2)
    jobs = [ctx.Process(target=_product_job, args=(tmp_path, start, i)) for i in range(2)]
    for j in jobs:
        j.start()
    for j in jobs:
        j.join(30)
    assert [j.exitcode for j in jobs] == [0, 0]
    assert (tmp_path / "computed").read_text() == "x"  # one computation
    assert sorted((tmp_path / f"got{i}").read_text() for i in range(2)) == ["computed", "loaded"]


def _product_job(folder, start, i):
    """One job of test_products_are_computed_once_by_jobs_that_start_together: waits for the other, then asks for the
    product (a computation of 0.3 s that marks the file ``computed``); writes how it got it."""
    import time

    from forcelfd.experiments.products import cached

    def compute(path):
        with open(folder / "computed", "a") as f:
            f.write("x")
        time.sleep(0.3)
        np.savez(path, value=np.arange(3))
        return "computed"

    def load(path):
        assert np.load(path)["value"].tolist() == [0, 1, 2]
        return "loaded"

    start.wait()
    (folder / f"got{i}").write_text(cached(folder / "cache", "product-0123", compute, load))


def test_summary_rows_name_the_other_swept_axes(tmp_path):
    """A sweep over learners or force sources as well as policies: one row per (axis value, condition, seed)."""
    ok = dict(success=True, hold_force_ratio=1.2, hold_force_after_water_ratio=1.1, slip_mm=0.5, dropped=False,
              placed=True, force_limit_hits=0, force_limit_breaches=0, tracking_force_rms_n=0.3, wall_s=2.0)
    num = 0
    for learner, ratio in (("gmm_gmr6", 1.2), ("promp", 1.5)):
        for seed in (0, 1):
            d = _job(tmp_path, num, policy="lfd", condition="dry", seed=seed, **{**ok, "hold_force_ratio": ratio})
            (d / ".hydra").mkdir()
            (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(
                ["+experiment=compare", "experiment.policy=lfd", "experiment.condition=dry", f"seed={seed}",
                 f"learner={learner}"]))
            num += 1
    rows, table = summarize(tmp_path)
    assert [(r["variant"], r["seed"]) for r in rows] == [("learner=gmm_gmr6", 0), ("learner=gmm_gmr6", 1),
                                                         ("learner=promp", 0), ("learner=promp", 1)]
    assert {t["variant"]: t["hold_force_ratio"] for t in table} == {"learner=gmm_gmr6": 1.2, "learner=promp": 1.5}
    text = write_summary(tmp_path)
    assert "learner=promp" in text and "variant" in text
    with open(tmp_path / "summary.csv") as f:
        assert {r["variant"] for r in csv.DictReader(f)} == {"learner=gmm_gmr6", "learner=promp"}


@pytest.mark.slow
def test_a_sweep_compares_force_sources_of_the_demonstrations(app, tmp_path):
    """The nail camera against the thin-film sensor as the demonstrations' force source, through the sweep.

    On Hydra's basic launcher (the two jobs one after the other in the sweep's process, here the test's own):
    the variant rows are the summary callback's, whatever the launcher; the overlay's joblib launcher, in a
    fresh interpreter, is tests/test_cli.py's test_tiny_multirun_joblib_launcher's."""
    sweep = tmp_path / "sweep"
    code, out, err = app("+experiment=compare", "experiment.policy=lfd", "experiment.condition=dry", "seed=0",
                         "sensor=nail_gls_quick,flexiforce", "task.duration_s=3", "experiment.pickplace.n_demos=2",
                         "hydra/launcher=basic", f"hydra.sweep.dir={sweep}")
    assert code == 0, err[-2000:]
    assert "compare: 2 jobs" in out
    rows = json.loads((sweep / "summary.json").read_text())
    assert [row["variant"] for row in rows] == ["sensor=nail_gls_quick", "sensor=flexiforce"]
    assert all("error" not in row and row["placed"] for row in rows), rows
    metrics = [json.loads(p.read_text()) for p in sorted(sweep.glob("*/metrics.json"))]
    assert sorted(m["demo_sensor"] for m in metrics) == ["flexiforce", "nail_gls"]


@pytest.mark.slow
@pytest.mark.xdist_group("compare_hebbian")
def test_the_hebbian_baseline_holds_near_the_least_force_as_in_cup_water(shared_run):
    """A fair baseline: the Hebbian policy in the nominal condition holds 1.0-1.3x the least force before the
    water (cup_water: 1.14x), and the job says how each policy ran (tests/experiments/test_determinism.py repeats
    this run, same xdist group)."""
    m, _ = shared_run(COMPARE_HEBBIAN)  # NO_CACHE, policy hebbian, condition nominal, seed 0, two demonstrations
    assert 1.0 <= m["hold_force_ratio"] <= 1.3 and not m["dropped"] and m["placed"], m
    assert "Hebbian networks" in m["configuration"] and "hand still" in m["configuration"]
