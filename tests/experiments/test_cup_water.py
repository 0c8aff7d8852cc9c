"""The cup_water experiment (Tada et al. end to end) on the PyBullet Panda."""

import dataclasses
import itertools
import json

import numpy as np
import pytest

from forcelfd import registry
from forcelfd.engine import Engine
from forcelfd.errors import ConfigError
from forcelfd.experiments.cup_water import CupWaterExperiment, TrialRecord, dry, hold_forces, learn_from_trial
from forcelfd.io import load_arrays
from forcelfd.runner import RunContext, RunFailed, run_experiment
from forcelfd.task import ObjectConfig, TaskConfig, WaterConfig
from learners.hebbian import HebbianGraspLearner
from sensors.soft_fingertip import SoftFingertip

TARGETS = "trials <= 5, hold force 1.0-1.3x m g / (2 mu) before and after the water, no drop, slip < 3 mm"
# the grid of the targets: the default 0.2 kg cup 50 % lighter and heavier, friction 0.4-1.0, water 0.05-0.2 kg
# (bench/cup_water_grid.py runs all 27 points; here its 8 corners)
CORNERS = list(itertools.product((0.1, 0.3), (0.4, 1.0), (0.05, 0.2)))
# the corners' hold: 8 s with the pour 3-5 s after lift-off instead of 16 s with it at 12-14 s, the same
# learning lifts and the same 2 s pour and force windows (before the pour, and after it has ended); half the
# simulated hold. All 8 corners meet the targets either way (ratios 1.03-1.17 against 1.04-1.16 for the full
# hold, slip below 1.4 mm); the default cup and the light cup keep the paper's timing.
SHORT_HOLD = ["task.duration_s=8", "task.water.start_s=3"]


def run(compose, tmp_path, *overrides):
    cfg = compose(["+experiment=cup_water", *overrides])
    return run_experiment(cfg, tmp_path, progress=False)


def assert_targets(m):
    assert m["trials_to_converge"] is not None and m["trials_to_converge"] <= 5  # the paper: five trials
    assert 1.0 <= m["hold_force_n"] / m["min_hold_force_n"] <= 1.3
    assert 1.0 <= m["hold_force_after_water_n"] / m["min_hold_force_after_water_n"] <= 1.3
    assert not m["dropped"] and m["slip_mm"] < 3.0
    # faster than the human grip reflex of about 70 ms (Johansson & Westling 1987: 74 +/- 9 ms): the true
    # finger force rises within 60 ms of the slip onset
    assert m["slip_reaction_ms"] is None or m["slip_reaction_ms"] < 60.0
    assert m["success"] is True


@pytest.mark.slow
@pytest.mark.xdist_group("cup_water_default")
def test_default_cup_learns_its_minimum_grip_and_tracks_the_water(shared_run):
    """The default run; tests/test_gym.py compares the environment's hold with it (same xdist group)."""
    m, tmp_path = shared_run(["+experiment=cup_water"])
    assert_targets(m)
    # after learning, the grip follows the heavier cup from touch alone
    assert m["hold_force_after_water_n"] > m["hold_force_n"] * 1.2
    assert m["slip_command_ms"] is not None and m["slip_command_ms"] <= m["slip_reaction_ms"]
    assert json.loads((tmp_path / "metrics.json").read_text())["experiment"] == "cup_water"
    for fig in ("fig7_receptor_outputs", "fig8_learning", "fig9_after_learning"):
        assert (tmp_path / "figures" / f"{fig}.png").stat().st_size > 10_000
    learning, meta = load_arrays(tmp_path / "data" / "learning.npz", "cup_water_learning")
    hold, _ = load_arrays(tmp_path / "data" / "hold.npz", "cup_water_hold")
    assert len(meta["receptors"]) == 24 and meta["selected_strain"] and len(meta["selected_pvdf"]) == 1
    assert learning["trial0.volts"].shape[1] == 24 and hold["w_s"].shape[1] == len(meta["selected_strain"])
    # the cup is held from the lift on, and the camera says so: +1 while the arm lifts it, 0 while it stands
    # still (one-frame noise failures at the lift's end, 1.66 s, and with the hand still, 6.22 s, are gone)
    i_lift = int(np.flatnonzero(hold["lifted"])[0])
    assert not (hold["vision"] == -1).any() and (hold["vision"][i_lift:] == 1).any()
    assert set(hold["vision"][hold["phase"] == 2][10:]) == {0}


@pytest.mark.slow
@pytest.mark.xdist_group("cup_water_default")
def test_learning_figure_draws_the_run_s_motor_network(shared_run, compose, tmp_path):
    """Tada et al. fig. 8 of the default run is the figure of its saved learning trials: vision, the selected
    nodes, w^s, w^p and the motor network's S^m and w^v (the learner's history, trial by trial)."""
    from matplotlib.image import imread

    from forcelfd.plots.tactile import learning_figure
    from forcelfd.runner import RunContext

    _, out = shared_run(["+experiment=cup_water"])
    learning, meta = load_arrays(out / "data" / "learning.npz", "cup_water_learning")
    trials = [k for k in range(50) if f"trial{k}.t_s" in learning]
    assert len(trials) >= 2 and all(learning[f"trial{k}.net.S_m"].shape == learning[f"trial{k}.t_s"].shape
                                    and learning[f"trial{k}.net.w_v"].shape == learning[f"trial{k}.t_s"].shape
                                    for k in trials)
    nodes = registry.build("sensor", compose(["+experiment=cup_water"]).sensor).fit_nodes(learning["trial0.volts"])
    strain, pvdf = meta["selected_strain"], meta["selected_pvdf"]

    def col(name):
        return [learning[f"trial{k}.{name}"] for k in trials]

    def draw(s_m, w_v):
        fig = learning_figure(col("t_s"), col("vision"), [nodes.strain(v)[:, strain] for v in col("volts")],
                              [nodes.pvdf(v)[:, pvdf] for v in col("volts")], col("net.w_s"), col("net.w_p"), s_m, w_v)
        return imread(RunContext(None, tmp_path, 0).save_figure(fig, "fig8"))

    drawn = imread(out / "figures" / "fig8_learning.png")
    np.testing.assert_array_equal(drawn, draw(col("net.S_m"), col("net.w_v")))
    other = draw([-x for x in col("net.S_m")], col("net.w_v"))  # the S^m panel is the run's own
    assert other.shape != drawn.shape or not np.array_equal(other, drawn)


@pytest.fixture(scope="module")
def corner_products(tmp_path_factory):
    """The corners' learning, shared as in a water sweep (the corners run on one xdist worker)."""
    return tmp_path_factory.mktemp("corner_products")


@pytest.mark.slow
@pytest.mark.xdist_group("cup_water_corners")
@pytest.mark.parametrize("mass_kg, mu, water_kg", CORNERS)
def test_grid_corners_meet_the_targets_without_retuning(compose, tmp_path, corner_products, mass_kg, mu, water_kg):
    m = run(compose, tmp_path, f"task.object.mass_kg={mass_kg}", f"task.object.lateral_friction={mu}",
            f"task.water.mass_kg={water_kg}", "experiment.figures=false", *SHORT_HOLD,
            f"experiment.cache_dir={corner_products}")
    assert_targets(m)


def fitted(plugin) -> dict:
    """A plugin's fitted state: its attributes that end in ``_``."""
    return {k: v for k, v in vars(plugin).items() if k.endswith("_") and not k.startswith("_")}


def test_a_water_sweep_learns_once_and_replays_the_same_networks(compose, tmp_path):
    """With ``experiment.cache_dir``, a job with other water loads the learning trials of the one that learned
    (the empty cup's) and replays them: the same trials, receptor nodes and networks, so the same hold."""
    got = []
    for water_kg in (0.2, 0.05):
        cfg = compose(["+experiment=cup_water", f"task.water.mass_kg={water_kg}",
                       f"experiment.cache_dir={tmp_path / 'products'}"])
        exp = registry.build("experiment", cfg.experiment, path="experiment")
        ctx = RunContext(cfg=cfg, run_dir=tmp_path, seed=int(cfg.seed), progress_enabled=False)
        robot, tactile, learner = ctx.build("robot"), ctx.build("sensor"), ctx.build("learner")
        engine = Engine(robot, tactile=tactile, camera=ctx.build("sensor", cfg.experiment.vision))
        with robot:
            trials, nodes = exp.cached_learning(ctx, engine, learner, dry(ctx.task()))
        got.append(([t.arrays for t in trials], vars(nodes), fitted(learner), fitted(tactile)))
    assert len(list((tmp_path / "products").glob("cup_water_learning-*.npz"))) == 1  # learned once, then loaded
    learned, replayed = got
    assert len(learned[0]) >= 2 and learned[2]["converged_"]
    np.testing.assert_equal(replayed, learned)


@pytest.mark.slow
def test_light_cup_slip_stays_below_3_mm(compose, tmp_path):
    """The 0.1 kg cup's grip once chattered by +-20 % at its slip limit and slid 2.5-27 mm during the pour."""
    m = run(compose, tmp_path, "task.object.mass_kg=0.1", "task.object.lateral_friction=1.0",
            "task.water.mass_kg=0.1", "experiment.figures=false")
    assert m["slip_mm"] < 3.0
    assert_targets(m)


@pytest.mark.slow
@pytest.mark.parametrize("override", ["seed=1", "sensor.placement_seed=1"])
def test_default_cup_meets_the_targets_for_another_seed_and_receptor_placement(compose, tmp_path, override):
    """With the corners' short hold: the same learning, ratios 1.16 / 1.05 (seed 1) and 1.17 / 1.04 (placement 1)
    against 1.16 / 1.05 and 1.17 / 1.06 with the paper's 16 s hold."""
    assert_targets(run(compose, tmp_path, override, "experiment.figures=false", *SHORT_HOLD))


def _hold(grip_n, slip_m_s, s_p=None, cmd_n=None, dt=0.01):
    """A synthetic hold record: lifted from tick 0, the pour from t_hold = 0 on (tick arrays, SI units)."""
    T = len(grip_n)
    arrays = {"t_s": np.arange(T) * dt, "grip_n": np.asarray(grip_n, float), "slip_m_s": np.asarray(slip_m_s, float),
              "S_p": np.zeros(T) if s_p is None else np.asarray(s_p, float),
              "grip_cmd_n": np.asarray(grip_n if cmd_n is None else cmd_n, float), "lifted": np.ones(T, bool)}
    return TrialRecord(arrays)


def _reactions(hold):
    water = WaterConfig(mass_kg=0.1, start_s=0.0, duration_s=1.0)
    task = TaskConfig(duration_s=2.0, object=ObjectConfig(), water=water)
    return CupWaterExperiment().slip_reactions(hold, hold["t_s"] - hold["t_s"][0], task)


def test_slip_reaction_is_the_rise_of_the_finger_force_not_the_command():
    T, onset = 60, 20
    slip = np.where(np.arange(T) >= onset, 0.01, 0.0)
    grip = np.full(T, 1.0)
    grip[onset:onset + 4] = [0.99, 0.98, 0.985, 0.99]  # goes on falling, then turns up
    grip[onset + 4:] = 1.0 + 0.05 * np.arange(1, T - onset - 3)
    cmd = grip.copy()
    cmd[onset + 1:] += 0.2  # the command rose at the first tick after the onset
    s_p = np.where(slip > 0, -1.0, 0.0)
    r = _reactions(_hold(grip, slip, s_p, cmd))
    assert r["slip_command_ms"] == pytest.approx(10.0)
    # the force first stands 2 % of its onset value above its lowest since the onset (0.98) at onset + 4
    assert r["slip_reaction_ms"] == pytest.approx(40.0)
    assert r["slip_force_rise_ms"] == pytest.approx(40.0)  # also the first tick above the pre-onset 1.0
    assert r["slip_reaction_max_ms"] == pytest.approx(40.0)


def test_one_tick_contact_jitter_is_no_slip_onset():
    T = 60
    slip = np.zeros(T)
    slip[10] = 0.005  # one tick above slip_onset_m_s: contact jitter
    r = _reactions(_hold(np.full(T, 1.0), slip))
    assert r == dict.fromkeys(("slip_reaction_ms", "slip_command_ms", "slip_force_rise_ms", "slip_reaction_max_ms"))
    slip[30:33] = 0.005  # three ticks: a slip, to which the force never reacts
    r = _reactions(_hold(np.full(T, 1.0), slip))
    assert r["slip_reaction_ms"] is None and r["slip_command_ms"] is None


def test_needs_a_hebbian_learner_and_a_camera(compose, tmp_path):
    with pytest.raises(RunFailed, match=r"learner: plugin learners\.gmm_gmr\.GMMGMRLearner lacks .*partial_fit\(\)"):
        run(compose, tmp_path, "learner=gmm_gmr")
    with pytest.raises(RunFailed, match=r"experiment\.vision: SoftFingertip cannot read a robot observation"):
        run(compose, tmp_path, "experiment.vision={name: soft_fingertip}")


def test_overlay_lists_every_parameter_with_its_default(compose):
    import yaml

    from helpers import REPO
    from forcelfd import registry

    conf = yaml.safe_load((REPO / "conf/experiment/cup_water.yaml").read_text())
    assert conf["defaults"] == ["/experiment_params/cup_water@experiment", {"override /sensor": "soft_fingertip"},
                                {"override /learner": "hebbian"}, {"override /robot": "panda_reflex"}]
    assert "robot" not in conf  # what the experiment needs of a backend is a robot preset, not backend keys
    assert conf["experiment"] == {"name": "cup_water"}
    exp = yaml.safe_load((REPO / "conf/experiment_params/cup_water.yaml").read_text())
    assert exp == {p.name: p.default for p in registry.get("experiment", "cup_water").parameters()}
    cfg = compose(["+experiment=cup_water"])
    assert cfg.sensor.name == "soft_fingertip" and cfg.learner.name == "hebbian"
    assert cfg.task.water.mass_kg == 0.1 and cfg.task.water.start_s == 12.0 and cfg.task.water.duration_s == 2.0
    assert cfg.robot.hand_hz == 100.0 and cfg.robot.grip_lag_compensation is True  # conf/robot/panda_reflex.yaml
    assert cfg.task.object.grasp_depth_m == 0.032


@pytest.mark.slow
def test_on_mujoco_the_default_cup_meets_the_targets(compose, tmp_path):
    """The same experiment on the MuJoCo backend (robot=mujoco_panda): the networks learn from its sensors alone."""
    pytest.importorskip("mujoco")
    m = run(compose, tmp_path, "robot=mujoco_panda", "experiment.figures=false", *SHORT_HOLD)
    assert_targets(m)
    assert m["hold_force_after_water_n"] > m["hold_force_n"] * 1.2


@pytest.mark.slow
def test_a_hold_that_misses_its_targets_says_which(compose, tmp_path):
    """A hand too weak for the cup once it is full (2 N per finger against the 2.1 N the filled cup needs): the run
    completes, fails, and its message names the first target it missed."""
    m = run(compose, tmp_path, "robot.grip_force_limit_n=2.0", "task.duration_s=4", "task.water.start_s=1",
            "task.water.duration_s=1", "experiment.max_trials=3", "experiment.figures=false")
    assert m["success"] is False and m["message"]
    assert any(word in m["message"] for word in ("dropped", "slid", "hold force")), m["message"]


def _learning_lift(tactile, peak_v: float, rail_gauge: int | None = None) -> TrialRecord:
    """A synthetic learning lift: every receptor ramps to ``peak_v`` times its rank (V), the camera sees the
    pick-up halfway and a failure before it; ``rail_gauge`` (a strain gauge) is driven into the rails."""
    T, R = 100, tactile.n_receptors
    ramp = np.r_[np.zeros(10), np.linspace(0.0, 1.0, T - 10)]
    volts = ramp[:, None] * peak_v * np.linspace(0.2, 1.0, R)[None, :]
    if rail_gauge is not None:
        volts[:, rail_gauge] = np.minimum(ramp * 3 * tactile.rail_v, tactile.rail_v)
    vision = np.where(np.arange(T) < 50, -1, 1)
    vision[:10] = 0
    return TrialRecord({"volts": volts, "vision": vision, "motor": np.ones(T)})


def test_learning_readings_switch_the_saturated_exclusion_and_the_node_scale():
    """The two readings of the learning the paper leaves open (experiment.exclude_saturated, node_scale)."""
    tactile = SoftFingertip()
    gauge = int(np.flatnonzero(tactile.is_strain)[0])
    first, second = _learning_lift(tactile, 4.0, rail_gauge=gauge), _learning_lift(tactile, 2.0)
    learner = HebbianGraspLearner()
    nodes = learn_from_trial(tactile, learner, first)
    assert gauge not in learner.strain_idx_  # it hit the rails: left out
    kept = HebbianGraspLearner()
    learn_from_trial(tactile, kept, first, exclude_saturated=False)
    assert gauge in kept.strain_idx_ and set(learner.strain_idx_) < set(kept.strain_idx_)
    # the first lift's scale is kept, or each lift's own maximum is taken
    assert learn_from_trial(tactile, learner, second, nodes) is nodes
    other = HebbianGraspLearner()
    each = learn_from_trial(tactile, other, first, node_scale="each")
    refit = learn_from_trial(tactile, other, second, each, node_scale="each")
    np.testing.assert_allclose(refit.scale_v, np.abs(second["volts"]).max(axis=0))
    assert refit.strain(second["volts"]).max() == pytest.approx(1.0)
    assert nodes.strain(second["volts"]).max() < 0.6
    with pytest.raises(ConfigError, match="node_scale='last'"):
        learn_from_trial(tactile, HebbianGraspLearner(), first, node_scale="last")


def test_a_pour_on_the_trial_clock_is_measured_where_it_poured():
    """task.water.clock=trial pours at start_s since the hold trial's start: the force before the water is
    measured in the window before that instant on the hold clock."""
    water = WaterConfig(mass_kg=0.1, start_s=6.0, duration_s=1.0, clock="trial")
    assert water.start_after_liftoff_s(2.5) == pytest.approx(3.5)
    assert WaterConfig(start_s=6.0).start_after_liftoff_s(2.5) == 6.0
    task = TaskConfig(duration_s=8.0, water=water)
    t_hold = np.arange(0.0, 8.0, 0.01)
    grip = np.where(t_hold < 1.5, 1.0, 2.0)  # the window before the pour (1.5-3.5 s) holds 2 N
    before, after = hold_forces(t_hold, grip, task, 2.0, liftoff_t_s=2.5)
    assert before == pytest.approx(2.0) and after == pytest.approx(2.0)
    before_liftoff_clock, _ = hold_forces(t_hold, grip, dataclasses.replace(
        task, water=WaterConfig(mass_kg=0.1, start_s=3.5, duration_s=1.0)), 2.0)
    assert before_liftoff_clock == pytest.approx(before)


def test_the_learning_ramp_rises_exponentially_or_linearly():
    """experiment.ramp_shape: the paper raises the grip 'regardless of the motor output' without a profile."""
    exp = CupWaterExperiment()
    assert exp.ramp_force_n(0.0) == exp.start_force_n
    assert exp.ramp_force_n(2.0) == pytest.approx(exp.start_force_n * np.exp(2.0 / exp.ramp_tau_s))
    linear = CupWaterExperiment(ramp_shape="linear", ramp_rate_n_s=1.5)
    assert linear.ramp_force_n(2.0) == pytest.approx(exp.start_force_n + 3.0)
    assert np.diff([linear.ramp_force_n(t) for t in (0.0, 1.0, 2.0, 3.0)]) == pytest.approx([1.5] * 3)
