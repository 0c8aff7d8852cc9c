"""Stable-Baselines3 on forcelfd/CupGrasp-v0 (forcelfd/rl.py): SB3's env checker, its VecEnv, a PPO run."""

from __future__ import annotations

import importlib.util
import warnings

import numpy as np
import pytest

if importlib.util.find_spec("stable_baselines3") is None:  # found, not imported: torch loads only where these run
    pytest.skip("stable_baselines3 is not installed (pip install '.[rl]')", allow_module_level=True)

SHORT = ["task.duration_s=0.3", "task.water.start_s=0.1", "task.water.duration_s=0.1", "experiment.hold_settle_s=0.3",
         "experiment.hold_lift_s=0.3", "robot.start=around"]
"""Episodes of about 1.2 s (120 ticks), each from the fingers open around the cup (no approach)."""

pytestmark = pytest.mark.xdist_group("sb3")


@pytest.fixture(scope="module")
def venv():
    from forcelfd.rl import SB3VecEnv

    env = SB3VecEnv(2, overrides=SHORT)
    yield env
    env.close()


def test_sb3_check_env_passes_on_the_flattened_env():
    from stable_baselines3.common.env_checker import check_env

    from forcelfd.rl import flat_env

    env = flat_env(overrides=SHORT)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, warn=True)
        assert [str(w.message) for w in caught if "stable_baselines3" in w.filename] == []
        assert env.observation_space.shape == (28,)  # grip command, 24 receptors, the camera's state one-hot
    finally:
        env.close()


def test_episodes_end_the_sb3_way(venv):
    """Each env's episode: its return and length in info['episode'], the last observation in
    'terminal_observation', the reset's observation in the batch, the env's own summary beside."""
    venv.seed(7)
    obs = venv.reset()
    assert obs.shape == (2, 28) and obs.dtype == venv.observation_space.dtype
    returns, lengths, ended = np.zeros(2), np.zeros(2, int), []
    actions = np.array([[1.0], [0.6]], dtype=np.float32)
    for _ in range(400):
        obs, rewards, dones, infos = venv.step(actions)
        returns += rewards
        lengths += 1
        for i in np.flatnonzero(dones):
            ep = infos[i]["episode"]
            assert ep["l"] == lengths[i] and ep["r"] == pytest.approx(returns[i], rel=1e-5, abs=1e-3)
            assert ep["r"] == pytest.approx(infos[i]["cup_episode"]["return"], rel=1e-6)
            assert infos[i]["outcome"] in ("held", "dropped", "not lifted", "crushed")
            assert infos[i]["terminal_observation"].shape == (28,)
            assert infos[i]["TimeLimit.truncated"] == (infos[i]["outcome"] == "held")
            assert obs[i, 0] == pytest.approx(0.3, abs=1e-6)  # the next episode's grip command: the closing force
            ended.append(i)
            returns[i], lengths[i] = 0.0, 0
        assert all(infos[i] == {} for i in np.flatnonzero(~dones))
        if len(ended) >= 4:
            break
    assert sorted(set(ended)) == [0, 1]


def test_ppo_learns_on_the_vector_env(venv):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=128, n_epochs=2, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(2048)
    assert model.num_timesteps == 2048
    assert len(model.ep_info_buffer) >= 4 and all(np.isfinite(e["r"]) for e in model.ep_info_buffer)
    assert any(not (p == q).all() for p, q in zip(before, model.policy.parameters()))  # it learned something
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 1) and np.all(np.abs(action) <= 1.0)
