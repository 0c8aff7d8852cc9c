"""Stable-Baselines3 on ``forcelfd/CupGrasp-v0`` (``pip install "forcelfd[rl]"``).

    from stable_baselines3 import PPO
    from forcelfd.rl import SB3VecEnv

    venv = SB3VecEnv(num_envs=2, overrides=["task.duration_s=4"])   # CupGraspVectorEnv: one process per env
    model = PPO("MlpPolicy", venv, seed=0).learn(100_000)

:class:`SB3VecEnv` is Stable-Baselines3's ``VecEnv`` over :class:`forcelfd.vector.CupGraspVectorEnv` (its
``SameStep`` autoreset, as SB3 expects), with the observation flattened into one ``Box``
(:func:`flat_observation_space`: the grip command, the receptors, the camera's state one-hot) and each
episode's end reported the SB3 way (``info["episode"]`` with ``r``, ``l``, ``t``; ``terminal_observation``;
``TimeLimit.truncated``), the env's own summary of the episode in ``info["cup_episode"]``. :func:`flat_env`
is one env wrapped alike (``gymnasium.wrappers.FlattenObservation``), e.g. for SB3's ``check_env``.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium
import numpy as np
from gymnasium.spaces.utils import flatten, flatten_space
from stable_baselines3.common.vec_env import VecEnv

from forcelfd.gym import CupGraspEnv
from forcelfd.vector import CupGraspVectorEnv

__all__ = ["SB3VecEnv", "flat_env", "flat_observation_space"]


def flat_env(**env_kwargs: Any) -> gymnasium.Env:
    """One :class:`forcelfd.gym.CupGraspEnv` (``env_kwargs``) with its observation flattened into one ``Box``."""
    return gymnasium.wrappers.FlattenObservation(CupGraspEnv(**env_kwargs))


def flat_observation_space(space: gymnasium.spaces.Dict) -> gymnasium.spaces.Box:
    """The env's observation space flattened (Gymnasium's ``flatten_space``: keys in order, Discrete one-hot)."""
    return flatten_space(space)


class SB3VecEnv(VecEnv):
    """Stable-Baselines3's ``VecEnv`` over :class:`forcelfd.vector.CupGraspVectorEnv` (see the module doc).

    ``num_envs`` envs, one process each; ``env_kwargs``: :class:`forcelfd.gym.CupGraspEnv`'s keyword arguments
    (or ``env_fn``, a picklable function building one env). Seeds: SB3's ``seed(s)`` (env ``i``: ``s + i``) for
    the next reset.
    """

    def __init__(self, num_envs: int = 1, **env_kwargs: Any) -> None:
        self.venv = CupGraspVectorEnv(num_envs, autoreset_mode="SameStep", **env_kwargs)
        self.dict_space = self.venv.single_observation_space
        super().__init__(num_envs, flat_observation_space(self.dict_space), self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._t0 = time.perf_counter()

    def _flat(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The batched observation flattened as Gymnasium's ``flatten`` flattens each env's (keys in order, a Box
        as its values, a Discrete one-hot), for all envs at once."""
        n, parts = self.num_envs, []
        for key, space in self.dict_space.spaces.items():
            x = obs[key]
            if isinstance(space, gymnasium.spaces.Discrete):
                one_hot = np.zeros((n, space.n), dtype=space.dtype)
                one_hot[np.arange(n), np.asarray(x).reshape(n) - space.start] = 1
                parts.append(one_hot)
            else:
                parts.append(np.asarray(x, dtype=space.dtype).reshape(n, -1))
        return np.concatenate(parts, axis=1)

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.venv.reset(seed=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [self._env_info(info, i) for i in range(self.num_envs)]
        return self._flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.venv.action_space.shape)

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            final = self._env_info(info["final_info"], i)
            summary = final["episode"]
            infos[i] = {"episode": {"r": float(summary["return"]), "l": int(summary["length"]),
                                    "t": round(time.perf_counter() - self._t0, 6)},
                        "cup_episode": summary, "outcome": final["outcome"],
                        "terminal_observation": flatten(self.dict_space, info["final_obs"][i]),
                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
        return self._flat(obs), reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        values = self.venv.get_attr(attr_name)
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise NotImplementedError("SB3VecEnv: the envs' attributes are read-only (build it with other arguments)")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        values = self.venv.call(method_name, *method_args, **method_kwargs)
        return [values[i] for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper], indices=None) -> list[bool]:
        """False: the envs run unwrapped in their processes (SB3's ``Monitor`` included: episodes are reported by
        this ``VecEnv`` itself)."""
        return [False for _ in self._get_indices(indices)]

    @staticmethod
    def _env_info(info: dict[str, Any], i: int) -> dict[str, Any]:
        return {k: (v[i] if not isinstance(v, dict) else {kk: vv[i] for kk, vv in v.items() if not kk.startswith("_")})
                for k, v in info.items() if not k.startswith("_")}

