"""The vector env of forcelfd/CupGrasp-v0 (forcelfd/vector.py): what gymnasium.make_vec builds."""

from __future__ import annotations

import faulthandler
import os
import time

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import forcelfd.gym as fgym  # noqa: E402
from forcelfd.errors import DataError  # noqa: E402
from forcelfd.vector import CupGraspVectorEnv  # noqa: E402

SHORT = ["task.duration_s=0.3", "task.water.start_s=0.1", "task.water.duration_s=0.1", "experiment.hold_settle_s=0.3",
         "experiment.hold_lift_s=0.3", "robot.start=around"]
"""Episodes of about 1.2 s (120 ticks), each from the fingers open around the cup: a few end within a test."""

pytestmark = pytest.mark.xdist_group("vector_env")


@pytest.fixture(autouse=True)
def no_hang():
    """A test whose processes stop answering each other ends its test process after 120 s with every thread's
    traceback (faulthandler), instead of stalling the suite."""
    faulthandler.dump_traceback_later(120, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="module")
def vec():
    envs = gym.make_vec(fgym.ENV_ID, num_envs=2, overrides=SHORT)
    yield envs
    envs.close()


@pytest.fixture(scope="module")
def singles():
    envs = [fgym.CupGraspEnv(overrides=SHORT) for _ in range(2)]
    yield envs
    for e in envs:
        e.close()


def test_make_vec_builds_it_on_one_process_per_env(vec):
    assert isinstance(vec, CupGraspVectorEnv) and vec.num_envs == 2
    assert vec.single_observation_space == fgym.CupGraspEnv(overrides=SHORT).observation_space
    assert vec.action_space.shape == (2, 1)
    (worker,) = vec.worker_processes
    assert worker.is_alive()


def test_steps_equal_those_of_the_single_envs_with_the_same_seeds_and_actions(vec, singles):
    """Observations, rewards, flags and infos, episode ends and autoresets included, to the bit."""
    obs, info = vec.reset(seed=11)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=11 + i)
        np.testing.assert_array_equal(obs["receptors_v"][i], o["receptors_v"])
        assert all(info["task"][k][i] == v for k, v in inf["task"].items())
    rng = np.random.default_rng(0)
    ended, ends = [False, False], 0
    for _ in range(300):
        actions = rng.uniform(-0.2, 1.0, (2, 1)).astype(np.float32)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:  # Gymnasium's NextStep autoreset: the step after an end resets, reward 0
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = env.step(actions[i])
            ended[i] = te or tr
            for key in o:
                np.testing.assert_array_equal(obs[key][i], o[key])
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr)
            assert all(info[key][i] == inf[key] and info[f"_{key}"][i] for key, _ in fgym.STEP_INFO)
            if "outcome" in inf:
                ends += 1
                assert info["_outcome"][i] and info["outcome"][i] == inf["outcome"]
                assert info["episode"]["return"][i] == inf["episode"]["return"]
            else:
                assert "_outcome" not in info or not info["_outcome"][i]
    assert ends >= 3 and reward.dtype == np.float64 and info["phase"].dtype == np.int64
    with pytest.raises(ValueError, match="read-only"):  # the per-tick keys share one mask: it cannot be changed
        info["_t_s"][0] = False



def test_each_step_s_arrays_are_its_own_and_later_steps_leave_them_alone(vec):
    """A step's observations, rewards, flags and per-tick info are fresh arrays: kept across 150 steps (the result
    arrays are made in batches) they hold what they held when returned, and writing into one changes no other."""
    vec.reset(seed=5)
    per_tick = [key for key, _ in fgym.STEP_INFO]

    def arrays(out):
        obs, reward, terminated, truncated, info = out
        return [*obs.values(), reward, terminated, truncated, *(info[k] for k in per_tick)]

    kept, copies = [], []
    for k in range(150):
        out = vec.step(np.full((2, 1), 0.5 if k % 2 else -0.5, np.float32))
        kept.append(arrays(out))
        copies.append([a.copy() for a in kept[-1]])
    for now, then in zip(kept, copies):
        for a, b in zip(now, then):
            np.testing.assert_array_equal(a, b)
    kept[0][0][...] = 7  # the first step's first observation array
    assert all(not np.any(step[0] == 7) for step in kept[1:]) and np.all(kept[0][0] == 7)

def test_same_step_autoreset_returns_the_final_observation_in_info():
    envs = CupGraspVectorEnv(1, autoreset_mode="SameStep", overrides=SHORT)
    try:
        envs.reset(seed=3)
        for _ in range(400):
            obs, reward, terminated, truncated, info = envs.step(np.ones((1, 1), dtype=np.float32))
            if terminated[0] or truncated[0]:
                break
        assert terminated[0] or truncated[0]
        assert info["_final_obs"][0] and info["final_info"]["outcome"][0] in ("held", "dropped", "not lifted")
        assert info["t_s"][0] < info["final_info"]["t_s"][0]  # the reset's first observation, not the last
        assert obs["grip_cmd_n"][0, 0] == pytest.approx(0.3, abs=1e-6)  # the closing force of a new episode
    finally:
        envs.close()


def test_a_worker_s_error_names_its_env_and_call_reaches_every_env(vec):
    vec.reset(seed=0)
    assert vec.call("max_grip_n") == (10.0, 10.0)
    with pytest.raises(RuntimeError, match=r"env 1 \(its worker process\) failed: DataError: .*finite grip increment"):
        vec.step(np.array([[0.0], [np.nan]], dtype=np.float32))
    with pytest.raises(DataError, match="finite grip increment"):  # this process's env: every answer read first
        vec.step(np.array([[np.nan], [0.0]], dtype=np.float32))
    vec.reset(seed=0)  # still usable, in step
    assert vec.call("max_grip_n") == (10.0, 10.0)
    with pytest.raises(ValueError, match=r"actions of shape \(2, 1\)"):
        vec.step(np.zeros(2, dtype=np.float32))


def test_close_ends_the_worker_processes():
    envs = CupGraspVectorEnv(2, overrides=SHORT)
    processes = envs.worker_processes
    envs.close()
    assert len(processes) == 1 and not processes[0].is_alive() and envs.closed and envs.worker_processes == ()


def test_a_side_that_sleeps_between_steps_is_woken_and_steps_the_same():
    """With ``spin_s=0`` every wait sleeps on its semaphore, and a pause longer than the spin puts the default env's
    worker to sleep: both step as a spinning env does, to the bit."""
    actions = [np.full((2, 1), 0.3 if k % 3 else -0.2, np.float32) for k in range(40)]
    outs = []
    for spin_s, pause_s in ((1e-3, 0.0), (0.0, 0.0), (1e-3, 0.004)):
        envs = CupGraspVectorEnv(2, overrides=SHORT, spin_s=spin_s)
        try:
            envs.reset(seed=3)
            steps = []
            for a in actions:
                steps.append(envs.step(a)[:4])
                time.sleep(pause_s)
            outs.append(steps)
        finally:
            envs.close()
    for other in outs[1:]:
        for (o1, r1, te1, tr1), (o2, r2, te2, tr2) in zip(outs[0], other):
            np.testing.assert_array_equal(o1["receptors_v"], o2["receptors_v"])
            np.testing.assert_array_equal(np.stack([r1, te1, tr1]), np.stack([r2, te2, tr2]))


def test_a_worker_that_dies_fails_the_next_step_naming_its_env():
    envs = CupGraspVectorEnv(2, overrides=SHORT)
    try:
        envs.reset(seed=0)
        (worker,) = envs.worker_processes
        worker.kill()
        worker.join(5)
        with pytest.raises(RuntimeError, match=r"env 1's worker process ended \(exit code -9\)"):
            envs.step(np.zeros((2, 1), np.float32))
    finally:
        envs.close()


class _ClosingOfItsSeed(gym.Wrapper):
    """The env, its reset's closing record cut to a length that depends on the seed (as a cup that settles later
    would give)."""

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        n = len(info["closing"]["t_s"]) - (seed or 0) % 2 * 5
        info["closing"] = {k: v[:n] for k, v in info["closing"].items()}
        return obs, info


def _closing_of_its_seed():
    return _ClosingOfItsSeed(fgym.CupGraspEnv(overrides=SHORT))


def test_a_reset_whose_envs_closed_in_different_numbers_of_ticks_batches_their_records():
    """Gymnasium's vector info needs arrays of one shape; closing records of other lengths become one array per env."""
    envs = CupGraspVectorEnv(2, env_fn=_closing_of_its_seed)
    try:
        _, info = envs.reset(seed=0)  # env 0: seed 0, its whole closing; env 1: seed 1, 5 ticks fewer
        t_s, volts = info["closing"]["t_s"], info["closing"]["receptors_v"]
        assert t_s.dtype == object and len(t_s[0]) == len(t_s[1]) + 5 and volts[1].shape == (len(t_s[1]), 24)
        assert info["closing"]["_t_s"].all()
        _, info = envs.reset(seed=[4, 6])  # the same lengths: Gymnasium's batched arrays, as always
        assert info["closing"]["t_s"].dtype == np.float64 and info["closing"]["t_s"].shape[0] == 2
    finally:
        envs.close()


_PARENT = os.getpid()
_BUILT: list = []


def _env_that_fails_in_a_worker():
    if os.getpid() != _PARENT:
        raise RuntimeError("no env in this process")
    _BUILT.append(fgym.CupGraspEnv(overrides=SHORT))
    return _BUILT[-1]


def test_a_worker_that_cannot_build_its_env_fails_the_vector_env_which_closes_its_own():
    with pytest.raises(RuntimeError, match=r"env 1 \(its worker process\) failed: RuntimeError: no env in this"):
        CupGraspVectorEnv(2, env_fn=_env_that_fails_in_a_worker)
    assert _BUILT and _BUILT[-1].robot.scene is None  # the env of this process was closed, not left open


class _KeepsActions(gym.Wrapper):
    """The env, keeping every action it was given (as a recording wrapper would)."""

    def __init__(self, env):
        super().__init__(env)
        self.kept = []

    def step(self, action):
        self.kept.append(action)
        return self.env.step(action)

    def kept_actions(self):
        return np.array([a.tolist() for a in self.kept])


def _keeping_env():
    return _KeepsActions(fgym.CupGraspEnv(overrides=SHORT))


def test_an_env_that_keeps_its_actions_keeps_what_it_was_given():
    envs = CupGraspVectorEnv(2, env_fn=_keeping_env)
    try:
        envs.reset(seed=0)
        sent = [np.array([[0.1 * k], [-0.1 * k]], np.float32) for k in range(5)]
        for a in sent:
            envs.step(a)
        local, worker = envs.call("kept_actions")
        np.testing.assert_array_equal(local, np.array([a[0] for a in sent]))
        np.testing.assert_array_equal(worker, np.array([a[1] for a in sent]))
    finally:
        envs.close()


class _FreezeProbe(gym.Wrapper):
    def objects_out_of_full_collections(self) -> int:
        import gc

        return gc.get_freeze_count()


def _probed_env():
    return _FreezeProbe(fgym.CupGraspEnv(overrides=SHORT))


def test_a_worker_keeps_what_it_holds_out_of_the_garbage_collector_s_full_passes():
    """A worker's env, modules and forked copy of the parent live as long as it does: frozen out of the full
    collections (which walked them every few thousand ticks, about 70 ms each)."""
    envs = CupGraspVectorEnv(2, env_fn=_probed_env)
    try:
        _, in_worker = envs.call("objects_out_of_full_collections")
        assert in_worker > 10_000
    finally:
        envs.close()
