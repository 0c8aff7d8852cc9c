"""The combined experiment: GMR force from demonstration as the nominal grip, Hebbian adaptation on top,
and the episode machinery it shares with compare (clock with the hold extension, grip policies)."""

import contextlib
import math
from types import SimpleNamespace

import numpy as np
import pytest

from forcelfd.errors import DataError
from forcelfd.experiments.episode import CombinedGrip, EpisodePlan, GripPolicy, TrajectoryClock, run_episode
from forcelfd.runner import RunFailed, run_experiment
from forcelfd.types import Trajectory
from helpers import COMBINED_SMALL

# the nail camera's own reduced run (conf/sensor/nail_gls.yaml) and two demonstrations
SMALL = COMBINED_SMALL
CUP_WATER_KEYS = ("trials_to_converge", "hold_force_n", "min_hold_force_n", "hold_force_after_water_n",
                  "min_hold_force_after_water_n", "slip_mm", "dropped")


def run(compose, tmp_path, *overrides):
    return run_experiment(compose([*SMALL, *overrides]), tmp_path, progress=False)


@pytest.mark.slow
@pytest.mark.xdist_group("combined_small")
def test_combined_survives_the_water_and_follows_the_demonstration(shared_run):
    """The reduced run (SMALL); tests/experiments/test_determinism.py repeats it (same xdist group)."""
    m, tmp_path = shared_run(SMALL)
    for key in (*CUP_WATER_KEYS, "tracking_force_rms_n", "lifted", "placed", "experiment", "seed", "wall_s"):
        assert key in m, key
    # combined: carried through the pour without a drop, placed, gentle
    assert m["success"] is True and m["lifted"] and m["placed"] and not m["dropped"]
    assert m["slip_mm"] < 3.0 and m["force_limit_hits"] == 0 and m["force_limit_breaches"] == 0
    assert m["hold_force_after_water_n"] >= m["min_hold_force_after_water_n"]
    assert m["final_gain"] > 1.1  # the networks raised the demonstrated grip for the water
    # pure learning from demonstration under the same pour: the empty cup's force lets the cup slip out
    assert m["lfd_dropped"] is True and m["lfd_slip_mm"] > 20 and not m["lfd_placed"]
    # the Hebbian networks alone hold the cup but do not follow the demonstrated force profile
    assert not m["hebbian_dropped"]
    assert m["tracking_force_rms_before_water_n"] < 0.3 * m["hebbian_tracking_force_rms_before_water_n"]
    # over the whole episode too (the water's gain included); the fair Hebbian baseline (the hand still from
    # closing to the lift) tracks closer than before: 0.45 against 0.73 N at seed 0
    assert m["tracking_force_rms_n"] < 0.7 * m["hebbian_tracking_force_rms_n"]
    for name in ("fig11_gmr", "fig12_robot_execution", "fig_combined_grip"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 10_000
    for name in ("combined", "lfd", "hebbian"):
        assert (tmp_path / "data" / f"episode_{name}.npz").is_file()


@pytest.mark.parametrize("override, message", [
    ("experiment.baselines=[combined]", "experiment.baselines: unknown baseline 'combined'"),
    ("experiment.pickplace.n_demos=0", r"experiment\.pickplace\.n_demos"),
    ("+experiment.cup_water.max_trial=3", r"experiment\.cup_water\.max_trial: unknown parameter"),
    ("experiment.demo_sensor={name: soft_fingertip}", r"experiment\.demo_sensor: plugin sensors\.soft_fingertip\.SoftFingertip lacks calibrate\(\), measure\(\)"),
    ("experiment.grasp_learner.name=gmm_gmr", r"experiment\.grasp_learner: plugin learners\.gmm_gmr\.GMMGMRLearner lacks .*select_receptors\(\)"),
    ("task.water.start_s=5.0", r"pour ends at start_s \+ duration_s = 6.5 s, past the end of the hold"),
])
def test_bad_configuration_fails_early_naming_it(compose, tmp_path, override, message):
    with pytest.raises(RunFailed, match=message):
        run(compose, tmp_path, override)


def test_overlay_lists_every_parameter_and_composes_its_parents(compose):
    import yaml

    from helpers import REPO
    from forcelfd import registry
    from forcelfd.params import to_plain

    def params(name):
        return {p.name for p in registry.get("experiment", name).parameters()}

    conf = yaml.safe_load((REPO / "conf/experiment/combined.yaml").read_text())
    exp = dict(conf["experiment"])
    assert exp.pop("name") == "combined"
    assert set(exp) == params("combined")
    # pickplace's and cup_water's settings come by composition, not copies: the overlay restates none of them
    assert exp["pickplace"] == {} and set(exp["cup_water"]) == {"force_window_s"}
    assert "learner" not in conf  # no parameter of one learner on the learner group
    cfg = compose(["+experiment=combined"])
    assert set(cfg.experiment.pickplace) == params("pickplace")
    assert set(cfg.experiment.cup_water) == params("cup_water")
    assert cfg.experiment.cup_water.force_window_s == 1.5 and cfg.experiment.cup_water.max_trials == 8
    assert cfg.experiment.demo_sensor.name == "nail_gls" and cfg.learner.name == "gmm_gmr"
    assert cfg.learner.n_components == 6
    assert cfg.task.water.start_s + cfg.task.water.duration_s <= cfg.task.duration_s
    # another demonstration learner replaces the group whole: no GMM parameter is left on it
    other = compose(["+experiment=combined", "learner=hebbian"])
    assert to_plain(other.learner) == to_plain(compose(["learner=hebbian"]).learner)


# --- the episode machinery -----------------------------------------------------------------------


def _arc(t_end=4.0, top_s=2.0):
    """A grasp-lift-place path: at rest, up 0.1 m and down again (minimum jerk), force on in the middle."""
    t = np.linspace(0.0, t_end, 401)
    s = np.clip((t - 0.5) / (top_s - 0.5), 0, 1), np.clip((t - top_s) / (t_end - 0.5 - top_s), 0, 1)
    up, down = (x**3 * (10 - 15 * x + 6 * x**2) for x in s)
    pose = np.zeros((t.size, 6))
    pose[:, 0] = 0.5
    pose[:, 2] = 0.1 + 0.1 * (up - down)
    pose[:, 3] = math.pi
    force = np.zeros((t.size, 3))
    force[:, 0] = 2.0 * np.sin(np.pi * np.clip((t - 0.2) / (t_end - 0.4), 0, 1))
    return Trajectory(t, pose, force)


def _clock_run(hold_s, liftoff_at, ramp_s=0.5, dt=0.01):
    traj = _arc()
    clock = TrajectoryClock(traj, EpisodePlan(hold_s=hold_s, clock_ramp_s=ramp_s, settle_s=0.5), dt)
    t, times, taus, poses = 0.0, [], [], []
    while not clock.done:
        pose, _ = clock.desired()
        times.append(t)
        taus.append(clock.t_s)
        poses.append(pose[2])
        t += dt
        clock.tick(t, liftoff_at if t >= liftoff_at else None, len(times))
    return np.array(times), np.array(taus), np.array(poses), clock


def test_clock_holds_at_the_top_until_the_hold_after_liftoff_ends():
    times, tau, z, clock = _clock_run(hold_s=3.0, liftoff_at=0.8)
    values, counts = np.unique(tau, return_counts=True)
    held = tau == values[np.argmax(counts)]
    # the trajectory's time stands still at the top of the path from when the gripper arrives
    # (the clock slowed over 0.5 s) until 3 s after lift-off
    assert 2.0 < times[held][0] < 2.3 and times[held][-1] == pytest.approx(0.8 + 3.0, abs=0.02)
    assert tau[held][0] == pytest.approx(clock.t_top, abs=0.01)
    assert times[clock.hold_end] == pytest.approx(3.8, abs=0.02)
    # the clock's rate changes gradually: the commanded velocity has no steps
    vz = np.diff(z) / 0.01
    assert np.abs(np.diff(vz)).max() < 0.01
    # 4.5 s of trajectory and settling, two half ramps and the hold
    assert times[-1] == pytest.approx(4.5 + 0.5 + (3.8 - times[held][0]), abs=0.05)


def test_clock_does_not_hold_without_a_liftoff():
    times, _, _, clock = _clock_run(hold_s=3.0, liftoff_at=1e9)
    assert times[-1] < 4.5 + 0.6  # just the ramps around the top
    assert clock.hold_end is not None


class _Nodes:
    def strain(self, v):
        return np.asarray(v, float)

    def pvdf(self, v):
        return np.zeros_like(np.asarray(v, float))


class _Tactile:
    def reset(self, seed):
        pass

    def read(self, contacts):
        return np.zeros(3)


class _Learner:
    """Stands in for the Hebbian networks: replays a sequence of motor outputs S^m."""

    grip_step_n = 0.1

    def __init__(self, s_m):
        self.s_m = list(s_m)
        self.last_ = {"S_p": 0.0}

    def start_hold(self):
        pass

    def step(self, s, p, v, m):
        return self.s_m.pop(0)

    def grip_force(self, current_n, s_m):
        return max(0.0, current_n + self.grip_step_n * float(np.sign(s_m)))


def _touching():
    """A percept of both fingertips on the cup, the receptors read (their values are the stand-in nodes')."""
    from forcelfd.engine import Percept

    contact = SimpleNamespace(in_contact=True, normal_force_n=1.0)
    return Percept(0.5, (contact, contact), np.zeros(6), 0.06, 1.0, False, np.zeros(3), 0)


def test_combined_gain_only_rises_while_carrying_and_then_freezes():
    touch = _touching()
    pol = CombinedGrip(_Learner([1, 1, -1, -1, 1]), _Nodes(), _Tactile(), 0.3, touch_settle_s=0.0, dt_s=0.01)
    pol.start(0)
    # before lift-off: the demonstration alone
    assert pol.command(2.0, touch, carrying=False) == pytest.approx(2.0)
    forces = [pol.command(2.0, touch, carrying=True) for _ in range(5)]
    assert forces == pytest.approx([2.1, 2.2, 2.2, 2.2, 2.3])  # up, up, held (a ratchet), held, up
    # set down: the gain freezes and scales the demonstrated release
    assert pol.command(1.0, touch, carrying=False) == pytest.approx(1.15)
    assert pol.command(0.2, touch, carrying=False) == pytest.approx(0.23)


def test_combined_holds_the_grip_where_the_demonstrated_force_falls_and_the_networks_want_more():
    touch = _touching()
    pol = CombinedGrip(_Learner([-1, 1, 1, 1, -1]), _Nodes(), _Tactile(), 0.3, touch_settle_s=0.0, dt_s=0.01)
    pol.start(0)
    nominal = [2.0, 1.8, 1.6, 1.4, 1.2]
    forces = [pol.command(f, touch, carrying=True) for f in nominal]
    # S^m <= 0: the (scaled) demonstration; S^m > 0: one increment above the last command, whatever the
    # demonstration does; then the demonstration again, scaled by the gain reached
    assert forces == pytest.approx([2.0, 2.1, 2.2, 2.3, 2.3 * 1.2 / 1.4])


class _NaNGrip(GripPolicy):
    name = "nan"

    def command(self, nominal_n, percept, carrying):
        return float("nan")


@contextlib.contextmanager
def _robot_at_the_cup(compose, experiment):
    """The experiment's robot, reset on its task: ``(robot, task, grasp pose (6,))``."""
    from forcelfd import registry
    from forcelfd.task import task_from_config

    cfg = compose([f"+experiment={experiment}"])
    task = task_from_config(cfg.task)
    robot = registry.build("robot", cfg.robot)
    with robot:
        robot.reset(task, 0)
        yield robot, task, robot.grasp_pose()


def test_a_non_finite_grip_never_reaches_the_robot(compose):
    with _robot_at_the_cup(compose, "combined") as (robot, task, grasp):
        traj = _arc(t_end=1.5, top_s=0.8)
        rtraj = Trajectory(traj.t_s, np.tile(grasp, (traj.t_s.size, 1)) + traj.pose * [0, 0, 0.2, 0, 0, 0],
                           traj.force_n)
        with pytest.raises(DataError, match="nan grip policy: non-finite grip force nan"):
            run_episode(robot, task, rtraj, _NaNGrip(), EpisodePlan(approach_s=0.2), seed=0)


class _HalfGrip(GripPolicy):
    """Commands half the learned force: the force-gated lift must not start."""

    name = "half"

    def command(self, nominal_n, percept, carrying):
        return 0.5 * nominal_n


def _gated_episode(compose, policy, tolerance=0.1, gate_s=1.0):
    with _robot_at_the_cup(compose, "pickplace") as (robot, task, grasp):
        traj = _arc(t_end=3.0, top_s=1.5)
        lift = (traj.pose - traj.pose[0]) * [0, 0, 1, 0, 0, 0]
        rtraj = Trajectory(traj.t_s, np.tile(grasp, (traj.t_s.size, 1)) + lift, 3.0 * traj.force_n)  # 6 N peak
        plan = EpisodePlan(approach_s=0.3, hold_s=None, lift_force_tolerance=tolerance, force_gate_s=gate_s)
        return run_episode(robot, task, rtraj, policy, plan, seed=0)


def test_the_lift_waits_for_the_learned_force_and_a_weak_grip_ends_the_episode_at_the_grasp(compose):
    from forcelfd.experiments.episode import DemonstratedGrip, lift_gate_metrics

    ok = _gated_episode(compose, DemonstratedGrip())
    gate = lift_gate_metrics(ok)
    assert gate["lift_gate_timed_out"] is False
    assert gate["lift_gate_force_n"] >= 0.9 * gate["lift_gate_target_n"] > 0.5
    assert ok["cup_z_m"].max() - ok["cup_z_m"][0] > 0.05  # lifted

    weak = _gated_episode(compose, _HalfGrip())
    gate = lift_gate_metrics(weak)
    assert gate["lift_gate_timed_out"] is True and gate["lift_gate_wait_s"] == pytest.approx(1.0, abs=0.02)
    assert gate["lift_gate_force_n"] < 0.9 * gate["lift_gate_target_n"]
    grasp_z = weak["desired_pose"][weak.n_approach, 2]
    assert weak["desired_pose"][weak.n_approach:, 2].max() - grasp_z < 0.003  # held where the lift starts
    assert weak["ee_z_m"][weak.n_approach:].max() - grasp_z < 0.003 and not weak["lifted"].any()
    assert weak["t_s"].size < ok["t_s"].size


def test_the_hand_stays_where_it_closed_until_the_lift(compose):
    """still_grasp: the learned path's wobble between closing and lift is not replayed (it slid the fingertips
    over the standing cup, a real slip the Hebbian networks answered by tripling the grip)."""
    from forcelfd.experiments.episode import DemonstratedGrip

    with _robot_at_the_cup(compose, "pickplace") as (robot, task, grasp):
        traj = _arc(t_end=3.0, top_s=1.5)
        pose = np.tile(grasp, (traj.t_s.size, 1)) + (traj.pose - traj.pose[0]) * [0, 0, 1, 0, 0, 0]
        wobble = np.where(traj.t_s < 0.5, 1.0, 0.0) * np.sin(2 * np.pi * traj.t_s / 0.25)
        pose[:, 0] += 0.002 * wobble  # +-2 mm sideways while the hand should be closing on the cup
        pose[:, 2] -= 0.001 * np.abs(wobble)
        rtraj = Trajectory(traj.t_s, pose, 3.0 * traj.force_n)
        recs = {still: run_episode(robot, task, rtraj, DemonstratedGrip(),
                                   EpisodePlan(approach_s=0.3, hold_s=None, still_grasp=still), seed=0)
                for still in (False, True)}
    for still, rec in recs.items():
        closing = rec["force_mode"] & (rec["clock_s"] < 0.45)
        closing[np.flatnonzero(closing)[:1]] = False  # the first force-controlled tick sets the pose kept
        spread = np.ptp(rec["desired_pose"][closing, 0])
        assert (spread < 1e-12) if still else (spread > 1e-3), (still, spread)
