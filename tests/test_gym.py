"""The Gymnasium environment forcelfd/CupGrasp-v0 (forcelfd/gym.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from helpers import run_cli  # noqa: E402
from forcelfd.errors import ConfigError, DataError  # noqa: E402

import forcelfd.gym as fgym  # noqa: E402

SHORT = ["task.duration_s=3", "task.water.start_s=1", "task.water.duration_s=1"]


@pytest.fixture(scope="module")
def env():
    e = fgym.CupGraspEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def short_env():
    """A 3 s hold of a fixed, water-free cup (0.25 kg, mu 0.6)."""
    e = fgym.CupGraspEnv(overrides=SHORT, mass_kg=0.25, lateral_friction=0.6, water_kg=0.0)
    yield e
    e.close()


def episode(env, policy, **reset):
    obs, info = env.reset(**reset)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        if terminated or truncated:
            return terminated, truncated, info


def grip_to(ratio, max_step_n=0.1):
    """A policy that drives the grip command to ``ratio`` times the cup's least holding force."""
    def policy(obs, info):
        return np.array([np.clip((ratio * info["min_grip_n"] - obs["grip_cmd_n"][0]) / max_step_n, -1, 1)],
                        dtype=np.float32)
    return policy


def test_gymnasium_make_by_id_after_import():
    e = gym.make(fgym.ENV_ID, mass_kg=0.3)
    try:
        assert e.unwrapped.spec.id == "forcelfd/CupGrasp-v0"
        assert e is e.unwrapped and isinstance(e, fgym.CupGraspEnv)  # no checker wrappers: it checks itself
        with pytest.raises(gym.error.ResetNeeded):  # what OrderEnforcing would have said
            e.step(np.zeros(1, dtype=np.float32))
        assert e.observation_space["receptors_v"].shape == (24,)  # the soft fingertip's 24 receptors
        _, info = e.reset(seed=0)
        assert info["task"]["mass_kg"] == 0.3
    finally:
        e.close()
    checked = gym.make(fgym.ENV_ID, disable_env_checker=False, overrides=SHORT)  # the passive checker on request
    try:
        assert isinstance(checked, gym.wrappers.PassiveEnvChecker)
    finally:
        checked.close()


def test_module_form_of_the_id_registers_in_a_fresh_interpreter(tmp_path):
    code = ("import gymnasium as gym; e = gym.make('forcelfd.gym:forcelfd/CupGrasp-v0'); "
            "print(e.unwrapped.spec.id, e.action_space.shape, sorted(e.observation_space.spaces))")
    out = run_cli(["-c", code], cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "forcelfd/CupGrasp-v0 (1,) ['grip_cmd_n', 'receptors_v', 'vision']" in out.stdout


def test_passes_the_gymnasium_env_checker():
    from gymnasium.utils.env_checker import check_env

    e = gym.make(fgym.ENV_ID)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(e.unwrapped)
        assert [str(w.message) for w in caught if "gymnasium" in w.filename] == []
    finally:
        e.close()


def test_seeded_resets_draw_cups_in_the_ranges(env):
    obs1, info1 = env.reset(seed=3)
    obs2, info2 = env.reset(seed=3)
    assert info1["task"] == info2["task"]
    np.testing.assert_array_equal(obs1["receptors_v"], obs2["receptors_v"])
    tasks = [env.reset(seed=s)[1]["task"] for s in range(4, 9)]
    for key, (lo, hi) in (("mass_kg", (0.15, 0.35)), ("lateral_friction", (0.4, 1.0)), ("water_kg", (0.0, 0.2))):
        values = [t[key] for t in tasks]
        assert all(lo <= v <= hi for v in values) and len(set(values)) == len(values)
    _, info = env.reset(seed=3, options={"task": {"mass_kg": 0.31, "water_kg": 0.0}})
    assert info["task"]["mass_kg"] == 0.31 and info["task"]["water_kg"] == 0.0
    assert info["task"]["lateral_friction"] == info1["task"]["lateral_friction"]
    closing = info["closing"]  # the sensor record of the closing, starting without contact
    assert closing["receptors_v"].shape == (closing["t_s"].size, 24) and closing["t_s"].size > 5
    assert np.all(np.diff(closing["t_s"]) > 0) and info["t_s"] > closing["t_s"][-1]


def test_reward_is_highest_at_the_least_force_that_holds(short_env):
    results = {k: episode(short_env, grip_to(k), seed=1) for k in (0.9, 1.15, 1.5, 2.5)}
    too_light = results[0.9]
    assert too_light[0] and too_light[2]["outcome"] == "not lifted" and too_light[2]["episode"]["return"] < 0
    held = {k: r[2]["episode"] for k, r in results.items() if k > 1}
    for k, ep in held.items():
        assert results[k][1] and ep["outcome"] == "held" and not ep["dropped"]
        assert ep["hold_force_ratio"] == pytest.approx(k, rel=0.03)
        assert ep["slip_mm"] < 1.0
    returns = [held[k]["return"] for k in sorted(held)]
    assert returns[0] > returns[1] > returns[2] > 0
    # while held, each tick earns F_min / F
    assert held[2.5]["return"] / held[1.15]["return"] < 0.6


def test_learning_lift_raises_the_grip_regardless_of_the_action(short_env):
    obs, info = short_env.reset(seed=2, options={"mode": "learn"})
    grips, motors = [], []
    while True:
        obs, reward, terminated, truncated, info = short_env.step(np.array([-1.0], dtype=np.float32))
        if terminated or truncated:
            break
        grips.append(float(obs["grip_cmd_n"][0]))
        motors.append(info["motor"])
    assert truncated and not terminated and info["outcome"] == "learned"
    assert grips[-1] > 3 * grips[0] and all(m == 1.0 for m in motors)
    assert info["episode"]["lifted"]


@pytest.mark.slow
@pytest.mark.xdist_group("cup_water_default")
def test_hebbian_policy_reaches_the_cup_water_hold_force_ratio(shared_run):
    """Tada et al.'s learner through the environment holds like in the cup_water experiment.

    Tolerance: over seeds 0-5 the hold-force ratio (hold force / m g (2 mu)) has a standard
    deviation of about 0.024, in the experiment (1.09-1.16) and through the environment (1.09-1.16)
    alike; the difference of two independent runs then has an SD of about 0.034, and 0.1 is three of
    them. Both also meet the experiment's target band 1.0-1.3. The experiment's run is the default one that
    tests/experiments/test_cup_water.py judges (same xdist group; its figures change none of its metrics).
    """
    metrics, _ = shared_run(["+experiment=cup_water"])
    e = fgym.CupGraspEnv(mass_kg=None, lateral_friction=None, water_kg=None)  # the experiment's cup
    try:
        policy = fgym.HebbianPolicy(e).learn(e, seed=0)
        assert policy.learner.trials_to_converge_ is not None and policy.learner.trials_to_converge_ <= 5
        assert policy.task_ == {"mass_kg": 0.2, "lateral_friction": 0.7, "water_kg": 0.1}
        terminated, truncated, info = episode(e, lambda obs, info: policy(obs), seed=1,
                                              options={"task": policy.task_})
    finally:
        e.close()
    ep = info["episode"]
    assert truncated and ep["outcome"] == "held" and not ep["dropped"] and ep["slip_mm"] < 3.0
    assert 1.0 <= ep["hold_force_ratio"] <= 1.3 and 1.0 <= metrics["hold_force_ratio"] <= 1.3
    assert ep["hold_force_ratio"] == pytest.approx(metrics["hold_force_ratio"], abs=0.1)
    assert ep["min_hold_force_n"] == pytest.approx(metrics["min_hold_force_n"])
    # after the pour the grip followed the heavier cup from touch alone
    assert ep["hold_force_after_water_ratio"] >= 1.0
    assert ep["hold_force_after_water_n"] > 1.2 * ep["hold_force_n"]


def test_bad_arguments_fail_clearly(short_env):
    with pytest.raises(ConfigError, match=r"CupGrasp-v0\.max_step_n: got 0"):
        fgym.CupGraspEnv(max_step_n=0)
    with pytest.raises(ConfigError, match=r"CupGrasp-v0\.mass_kg: got \[0.3, 0.1\].*lo <= hi"):
        fgym.CupGraspEnv(mass_kg=[0.3, 0.1])
    with pytest.raises(ConfigError, match=r"CupGrasp-v0\.lateral_friction: got \[0.5, 3.0\]"):
        fgym.CupGraspEnv(lateral_friction=[0.5, 3.0])
    with pytest.raises(ConfigError, match="unknown parameter"):
        fgym.CupGraspEnv(mass=0.2)
    with pytest.raises(ConfigError, match="render_mode='human'"):
        fgym.CupGraspEnv(render_mode="human")
    with pytest.raises(ConfigError, match=r"sensor: plugin sensors\.flexiforce\.\w+ lacks .*n_receptors"):
        fgym.CupGraspEnv(overrides=["sensor=flexiforce"])
    with pytest.raises(DataError, match="unknown option 'speed'"):
        short_env.reset(options={"speed": 2})
    with pytest.raises(DataError, match=r"options\['mode'\] = 'fly'"):
        short_env.reset(options={"mode": "fly"})
    with pytest.raises(DataError, match=r"options\['task'\] has unknown key 'radius_m'"):
        short_env.reset(options={"task": {"radius_m": 0.02}})
    short_env.reset(seed=0)
    with pytest.raises(DataError, match="finite grip increment"):
        short_env.step(np.array([np.nan], dtype=np.float32))
    fresh = fgym.CupGraspEnv(overrides=SHORT)
    with pytest.raises(gym.error.ResetNeeded):
        fresh.step(np.zeros(1, dtype=np.float32))
    fresh.close()


def test_the_values_each_step_reads_are_the_engine_row_s(short_env):
    """The env reads a tick's reward and info inputs without building the whole record row: the same values."""
    from forcelfd.engine import tick_row

    short_env.reset(seed=4)
    for k in range(60):
        short_env.step(np.array([1.0 if k < 20 else 0.0], dtype=np.float32))
        tick = short_env.engine.last
        row, values = tick_row(tick), fgym.tick_values(tick)
        assert values == {key: row[key] for key in values}
    assert values["both_contact"] and values["grip_n"] > 0 and values["phase"] >= 1



def test_the_env_keeps_no_record_of_its_ticks_and_leaves_no_garbage_behind(short_env):
    """The env reads each tick as it comes: its engine keeps none (Engine(record=False)), so a long run leaves the
    garbage collector nothing of its ticks to walk again; an engine of the experiments keeps them all."""
    import gc

    from forcelfd.engine import Engine

    short_env.reset(seed=2)
    gc.collect()
    before = len(gc.get_objects())
    for k in range(300):
        short_env.step(np.array([1.0 if k < 20 else 0.0], dtype=np.float32))
    assert short_env.engine.ticks == [] and short_env.engine.last.t_s > 0
    assert len(gc.get_objects()) - before < 300  # no tick, percept or contact state left per step
    with pytest.raises(RuntimeError, match=r"keeps none: Engine\(record=False\)"):
        short_env.engine.execution()
    assert Engine(short_env.robot).record

def test_every_step_s_info_has_exactly_the_declared_per_tick_keys(short_env):
    """STEP_INFO (what the vector env passes through shared memory) is what a step's and a reset's info hold, with its
    types; only a reset's and an episode's end add more (pickled by the vector env once an episode)."""
    _, info = short_env.reset(seed=2)
    infos = [info]
    for k in range(40):
        infos.append(short_env.step(np.array([1.0 if k < 10 else -0.2], dtype=np.float32))[4])
    declared = dict(fgym.STEP_INFO)
    assert set(infos[0]) - set(declared) == {"task", "closing"}
    for k, info in enumerate(infos):
        assert k == 0 or set(info) == set(declared)
        assert all(type(info[key]) is kind for key, kind in declared.items()), {k: type(v) for k, v in info.items()}


def test_configs_are_composed_once_per_overrides_until_a_yaml_file_changes(tmp_path, monkeypatch):
    """compose_config hands out copies of one composition per list of overrides, and composes again once a YAML
    file of the config folder has changed."""
    import os
    import shutil

    import forcelfd.app

    conf = tmp_path / "conf"
    shutil.copytree(forcelfd.app.config_dir(), conf)
    monkeypatch.setattr(forcelfd.app, "config_dir", lambda: conf)
    first = fgym.compose_config(["seed=3"])
    first.task.water.duration_s = 99.0  # a copy: the next call's is untouched
    assert fgym.compose_config(["seed=3"]).task.water.duration_s == 2.0
    yaml = conf / "experiment" / "cup_water.yaml"
    text = yaml.read_text()
    assert "    duration_s: 2.0       # s" in text
    yaml.write_text(text.replace("    duration_s: 2.0       # s", "    duration_s: 2.5       # s", 1))
    stat = yaml.stat()  # a later modification time, whatever the file system's resolution
    os.utime(yaml, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert fgym.compose_config(["seed=3"]).task.water.duration_s == 2.5
