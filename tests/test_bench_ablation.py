"""bench/ablation.py: its rows switch exactly one departure each, one tiny run."""

from __future__ import annotations


import pytest
import yaml

from helpers import load_bench


@pytest.fixture
def bench(monkeypatch):
    """bench/ablation.py as a module (its folder on sys.path for cup_water_grid, only meanwhile)."""
    return load_bench(monkeypatch, "ablation")


def _get(cfg, dotted: str):
    node = cfg
    for part in dotted.split("."):
        node = node[part]
    return node


@pytest.mark.parametrize("which", ["cup_water", "pickplace"])
def test_each_row_flips_its_departure_alone(bench, compose, which):
    paper, default, deps = ((bench.CUP_WATER_PAPER, bench.CUP_WATER_DEFAULT, bench.CUP_WATER_DEPARTURES)
                            if which == "cup_water" else
                            (bench.PICKPLACE_PAPER, bench.PICKPLACE_DEFAULT, bench.PICKPLACE_DEPARTURES))
    rows = bench.variants(paper, default, deps)
    assert [r[0] for r in rows] == ["paper", *[f"paper + {d}" for d in deps], "default",
                                    *[f"default - {d}" for d in deps]]
    base = {"paper": compose([f"+experiment={paper}"]), "default": compose([f"+experiment={default}"])}
    for name, (project, paper_) in deps.items():
        for ov in project + paper_:
            key, value = ov.split("=", 1)
            # the project's overrides give the default's value, the paper's the paper preset's
            side, other = ("default", "paper") if ov in project else ("paper", "default")
            if "." not in key:  # a config group (a robot preset): the whole node
                flipped = compose([f"+experiment={paper if side == 'default' else default}", ov])
                assert _get(flipped, key) == _get(base[side], key) != _get(base[other], key), (name, ov)
                continue
            assert _get(base[side], key) == yaml.safe_load(value), (name, ov)
            assert _get(base[other], key) != yaml.safe_load(value), (name, ov)
        for ov in project:
            compose([f"+experiment={paper}", ov])
        for ov in paper_:
            compose([f"+experiment={default}", ov])


def test_pickplace_paper_rows_run_the_paper_overlay_and_switch_the_landing_band(bench):
    rows = dict((n, (ov, o)) for n, ov, o in bench.variants(bench.PICKPLACE_PAPER, bench.PICKPLACE_DEFAULT,
                                                            bench.PICKPLACE_DEPARTURES))
    assert rows["paper"] == (bench.PICKPLACE_PAPER, [])
    assert rows["paper + landing"] == (bench.PICKPLACE_PAPER, ["experiment.landing_m=0.005"])
    assert rows["default - landing"] == (bench.PICKPLACE_DEFAULT, ["experiment.landing_m=0.0"])


def test_summaries_count_successes_and_drops(bench):
    runs = [{"row": "paper", "success": True, "trials_to_converge": 3, "hold_force_ratio": 1.1,
             "hold_force_after_water_ratio": 1.2, "slip_mm": 1.0, "dropped": False, "lifted": True, "mass_kg": 0.1},
            {"row": "paper", "success": False, "trials_to_converge": None, "hold_force_ratio": 1.0,
             "hold_force_after_water_ratio": 0.0, "slip_mm": 40.0, "dropped": True, "lifted": True, "mass_kg": 0.1},
            {"row": "paper", "error": "boom", "mass_kg": 0.1}]
    (s,) = bench.summarise(runs, ["paper"], "cup_water")
    assert s["runs"] == 3 and s["errors"] == 1 and s["success_rate"] == pytest.approx(1 / 3)
    assert s["drops"] == 1 and s["unconverged"] == 1 and s["ratio"] == 1.1 and s["slip_mm"] == 1.0
    bench.print_summary("cup_water", [s])


@pytest.mark.slow
def test_one_cup_water_job_in_process(bench, tmp_path):
    jobs = bench.make_jobs("cup_water", [("paper", bench.CUP_WATER_PAPER, [])], [0], str(tmp_path),
                           [(0.2, 0.7, 0.1)], extra=["experiment.max_trials=2", "task.duration_s=4",
                                                      "task.water.start_s=1", "task.water.duration_s=1"])
    (m,) = bench.run_jobs(jobs, workers=0)
    assert "error" not in m and m["row"] == "paper" and m["seed"] == 0 and m["mass_kg"] == 0.2


def test_the_sensitivity_rows_sweep_one_setting_each(bench, compose):
    """The sign rule's step from the paper and from the default (with the sign rule), and the light offset with and
    without the tare: each row composes, and differs from its preset only in the swept settings."""
    cw, pp = bench.sensitivity_rows()
    others = [r for r in cw if "sign step" not in r[0]]
    cw = [r for r in cw if "sign step" in r[0]]
    steps = [float(r[2][-1].split("=")[1]) for r in cw]
    assert sorted(set(steps)) == sorted(bench.SIGN_STEPS_N)
    assert 0.035 not in [float(r[2][-1].split("=")[1]) for r in cw if r[1] == bench.CUP_WATER_PAPER]
    for name, overlay, overrides in cw[:1] + cw[-1:]:
        cfg = compose([f"+experiment={overlay}", *overrides])
        assert cfg.learner.grip_rule == "sign" and cfg.learner.sign_step_n == steps[cw.index((name, overlay,
                                                                                              overrides))]
    for name, overlay, overrides in others:  # the interpretations either side of the default, one key each
        assert overlay == bench.CUP_WATER_DEFAULT and len(overrides) == 1
        key, value = overrides[0].split("=")
        assert _get(compose([f"+experiment={overlay}", *overrides]), key) == float(value)
        assert _get(compose([f"+experiment={overlay}"]), key) != float(value)
    offsets = {(r[2][0], "tare_s" in " ".join(r[2])) for r in pp}
    assert len(offsets) == 2 * len(bench.OFFSETS_DN)
    untared = compose([f"+experiment={pp[1][1]}", *pp[1][2]])
    assert untared.experiment.tare_s == 0.0 and untared.sensor.demo_offset_dn == bench.OFFSETS_DN[0]


def test_the_paper_preset_uses_lins_nail_imaging(compose):
    cfg = compose(["+experiment=pickplace_paper"])
    assert (cfg.sensor.calib_friction, cfg.sensor.region_grid, cfg.sensor.sigma, cfg.sensor.lag_compensation) == (
        0.0, 48, "diag", False)
    default = compose(["+experiment=pickplace"])
    assert (default.sensor.calib_friction, default.sensor.region_grid, default.sensor.sigma) == (0.4, 12, "full")


def test_the_reading_rows_switch_one_reading_each_from_the_default(bench, compose):
    """Each of the readings of Tada et al. the project chose is one override from the default, to a value
    the default does not have."""
    rows = bench.reading_rows()
    assert len(rows) == len(bench.READINGS) == 4
    for name, overlay, overrides in rows:
        assert overlay == bench.CUP_WATER_DEFAULT and len(overrides) == 1, name
        key, value = overrides[0].split("=")
        switched, default = (str(_get(compose([f"+experiment={overlay}", *o]), key)).lower() for o in (overrides, []))
        assert switched == value and default != value, name
