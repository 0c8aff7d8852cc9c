"""A Gymnasium environment of the cup grasp: ``forcelfd/CupGrasp-v0``.

Importing this module registers the environment with Gymnasium (``pip install forcelfd[gym]``)::

    import gymnasium as gym
    import forcelfd.gym  # noqa: F401  registers forcelfd/CupGrasp-v0
    env = gym.make("forcelfd/CupGrasp-v0")
    env = gym.make("forcelfd.gym:forcelfd/CupGrasp-v0")  # the same, without the import

``gym.make`` wraps it in no checker: the environment checks its actions and that ``reset`` comes before ``step``
itself, and passes Gymnasium's ``check_env`` and Stable-Baselines3's (``tests/test_gym.py``, ``tests/test_rl.py``), so
the registration turns off ``make``'s ``PassiveEnvChecker`` and ``OrderEnforcing`` wrappers, which cost every step a
few microseconds; ``gym.make(..., disable_env_checker=False)`` puts the passive checker back.

Gymnasium 1.x does not load third-party environments from package entry points any more (0.x
releases such as 0.29 did, from the entry-point group ``gymnasium.envs``; :func:`register_envs` is
such an entry point's function), so the module has to be imported or named in the id; the
Gymnasium 1.x idiom ``gym.register_envs(forcelfd.gym)`` works too.

The environment is the hold of the ``cup_water`` experiment (Tada et al. section IV-C) with the
grip left to the policy, built from the same configs and registry plugins: Hydra composes
``+experiment=cup_water`` and the given ``overrides`` from :func:`forcelfd.app.config_dir`, and the
robot, the tactile sensor (``sensor``), the camera (``experiment.vision``) and the experiment's
parameters come from :func:`forcelfd.registry.build`; the tick-by-tick plan is the experiment's.

Episode
    ``reset(seed=...)`` draws a cup (mass, friction and poured water, uniform in the ranges given)
    and a seed for the robot and sensors from the environment's generator; the hand descends to the
    grasp pose and the fingers close with ``experiment.start_force_n`` until both have touched for
    ``experiment.touch_settle_s``. The observation of that tick is the first. From then on each
    ``step`` is one control tick (``robot.control_dt_s``, 10 ms on the Panda): the grip command
    moves by ``action * max_step_n`` within ``[0, max_grip_n]``; the arm lifts the cup by
    ``experiment.hold_lift_m`` (minimum jerk, ``experiment.hold_lift_s``) once the policy stops
    raising the grip (an action <= 0, then 0.1 s) or after ``experiment.hold_settle_s``, and holds
    it; the robot pours the water ``task.water.start_s`` after lift-off. The episode is truncated
    ``task.duration_s`` after lift-off and terminated when the cup is dropped (the judge's rule,
    :class:`forcelfd.judge.DropMonitor`: in the air it slid more than ``experiment.drop_m`` relative to the hand,
    or left the fingers for 50 ms), is not lifted
    ``0.5 s`` after the lift motion ends, or is crushed (a fragile object, ``task=box``: the true grip
    above ``task.object.crush_force_n`` for ``task.object.crush_window_s``). Any of the project's objects
    (``overrides=["task=box"]``; pass ``mass_kg=None, lateral_friction=None`` to keep the object's own).

Observation (``Dict``)
    ``receptors_v`` (R,) float32: the tactile sensor's outputs (V; the soft fingertip's 24
    receptors); ``vision``: the camera's state, +1 picking-up success, 0 hand stopped, -1
    failure; ``grip_cmd_n`` (1,) float32: the grip force commanded (N).

Action (``Box(-1, 1, (1,))``)
    The grip-force increment of this tick as a fraction of ``max_step_n`` (N).

Reward, per tick
    ``held * F_min / max(F, F_min) - slip_cost_per_mm * d(slide_mm) - drop_penalty * failed``:
    while the cup is held (off the table, both fingers touching) the ratio of the least force that
    holds it, ``F_min = m g / (2 mu)`` with the current mass (water included), to the true grip
    force ``F``: 1 at the least force, less when squeezing harder; minus the growth of the largest
    slide of the cup relative to the hand since lift-off (so an episode pays ``slip_cost_per_mm``
    times ``slip_mm``); minus ``drop_penalty`` when the episode fails.

``reset(options=...)``
    ``{"task": {"mass_kg": ..., "lateral_friction": ..., "water_kg": ...}}`` fixes any of the cup's
    values; ``{"mode": "learn"}`` runs a learning lift of Tada et al. (section IV-B) instead of a hold:
    no water, the arm lifts at constant speed from the first tick and the grip follows the
    experiment's ramp regardless of the action (the paper: the force is increased regardless of the
    motor output); the episode is truncated when the lift is over. Self-supervised learners learn
    from these episodes (:class:`HebbianPolicy`).

``info``
    Each tick: ``t_s``, ``phase`` (0 closing, 1 lifting, 2 holding), ``grip_cmd_n``, ``grip_n`` (true
    mean normal force, N), ``min_grip_n`` (``F_min``), ``slip_m_s``, ``slide_mm``, ``lifted``,
    ``held``, ``vision``, ``motor`` (+1 while a learning ramp raises the grip), ``mass_kg``. The
    reset's info adds ``task`` (the cup drawn and the episode's seed) and ``closing`` (the sensor
    record of the closing ticks before the first observation, which starts without contact). The
    last step's info adds ``outcome`` (``"held"``, ``"dropped"``, ``"not lifted"``, ``"crushed"``: the true
    grip stood above ``task.object.crush_force_n`` for ``task.object.crush_window_s``, ``"learned"``)
    and ``episode``: the cup_water hold metrics (DESIGN section 6: ``hold_force_n``,
    ``hold_force_ratio``, ``hold_force_after_water_ratio``, ``slip_mm``, ``dropped``, ...), the
    return and the length.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

from forcelfd import registry as plugins
from forcelfd.errors import ConfigError, DataError
from forcelfd.judge import CrushMonitor, DropMonitor
from forcelfd.contracts import require
from forcelfd.engine import Engine, Tick, tick_scalars
from forcelfd.experiments.cup_water import (HoldClock, TrialRecord, check_plugins, check_robot, hold_forces,
                                            learn_from_trial)
from forcelfd.params import param, to_plain, validate
from forcelfd.sources import ReceptorArray, VisionSensor
from forcelfd.task import TaskConfig, min_grip_force_n, task_from_config

__all__ = ["ENV_ID", "STEP_INFO", "CupGraspEnv", "CupGraspParams", "HebbianPolicy", "compose_config",
           "register_envs", "tick_values"]

ENV_ID = "forcelfd/CupGrasp-v0"
EXPERIMENT = "cup_water"
MODES = ("hold", "learn")
TASK_KEYS = ("mass_kg", "lateral_friction", "water_kg")
_NOT_LIFTED_S = 0.5   # grace after the lift motion before "not lifted"
STEP_INFO: tuple[tuple[str, type], ...] = (
    ("t_s", float), ("phase", int), ("grip_cmd_n", float), ("grip_n", float), ("min_grip_n", float),
    ("slip_m_s", float), ("slide_mm", float), ("lifted", bool), ("held", bool), ("vision", int), ("motor", float),
    ("mass_kg", float), ("reward", float))
"""The keys of every step's (and reset's) ``info`` and their types (the vector env passes them as one array)."""


def register_envs() -> None:
    """Register ``forcelfd/CupGrasp-v0`` with Gymnasium (done on import; safe to call again)."""
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="forcelfd.gym:CupGraspEnv",
                 vector_entry_point="forcelfd.vector:CupGraspVectorEnv",
                 disable_env_checker=True, order_enforce=False)  # the env checks itself (the module doc)


def compose_config(overrides: Sequence[str] = ()) -> Any:
    """The project's config with ``+experiment=cup_water`` and ``overrides`` (Hydra's compose API); a copy of
    its own for each call.

    Hydra composes each list of overrides once per process while the YAML files of the project's ``conf/`` are
    unchanged (their modification times are checked at each call; a composition costs about 0.25 s, a copy
    a few ms): building many envs (a vector env's workers, a sweep of env parameters) composes once.
    ``compose_config.cache_clear()`` forgets the compositions (e.g. after installing a plugin package whose
    config groups the same overrides should now find). Works inside a running Hydra application too: its
    global state is restored afterwards.
    """
    overrides = [str(o) for o in overrides]
    if not any(o.lstrip("+").startswith("experiment=") for o in overrides):
        overrides.insert(0, f"+experiment={EXPERIMENT}")
    return copy.deepcopy(_composed(tuple(overrides), _config_stamp()))


def _config_stamp() -> tuple[tuple[str, int], ...]:
    """Every YAML file of the project's ``conf/`` and its modification time (ns): a composition's cache key."""
    from forcelfd.app import config_dir

    stamp, folders = [], [str(config_dir())]
    while folders:
        for entry in os.scandir(folders.pop()):
            if entry.is_dir():
                folders.append(entry.path)
            elif entry.name.endswith((".yaml", ".yml")):
                stamp.append((entry.path, entry.stat().st_mtime_ns))
    return tuple(sorted(stamp))


@functools.lru_cache(maxsize=32)
def _composed(overrides: tuple[str, ...], stamp: tuple) -> Any:
    """Hydra's composition of ``overrides`` (the cache of :func:`compose_config`; ``stamp`` only keys it)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.initialize import get_gh_backup, restore_gh_from_backup

    from forcelfd.app import config_dir

    backup = get_gh_backup()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            return compose("config", overrides=list(overrides))
    finally:
        restore_gh_from_backup(backup)


compose_config.cache_clear = _composed.cache_clear  # type: ignore[attr-defined]


@dataclasses.dataclass(frozen=True)
class CupGraspParams:
    """Keyword arguments of :class:`CupGraspEnv` (and of ``gymnasium.make``)."""

    overrides: list[str] = param([], doc="Hydra overrides of the cup_water config, e.g. 'task.duration_s=6'")
    mass_kg: float | list[float] | None = param([0.15, 0.35], gt=0.0, le=10.0, unit="kg", doc="empty cup "
                                                "mass: a value, a uniform [lo, hi] range, or None for task's")
    lateral_friction: float | list[float] | None = param([0.4, 1.0], gt=0.0, le=2.0, doc="finger-cup Coulomb "
                                                         "coefficient: a value, [lo, hi] or None")
    water_kg: float | list[float] | None = param([0.0, 0.2], ge=0.0, le=5.0, unit="kg", doc="water poured "
                                                 "during the hold: a value, [lo, hi] or None")
    max_step_n: float = param(0.1, gt=0.0, le=5.0, unit="N", doc="grip-force change of an action of 1 (per tick)")
    max_grip_n: float | None = param(None, gt=0.0, le=100.0, unit="N", doc="largest grip command; None: "
                                     "experiment.force_cap_n")
    slip_cost_per_mm: float = param(100.0, ge=0.0, unit="1/mm", doc="reward lost per mm of slide relative to "
                                    "the hand")
    drop_penalty: float = param(100.0, ge=0.0, doc="reward lost when the cup is dropped or not lifted")


class CupGraspEnv(gymnasium.Env):
    """Grip a cup with the least force that holds it without slip while water is poured in."""

    metadata = {"render_modes": []}

    def __init__(self, cfg: Any = None, render_mode: str | None = None, **params: Any) -> None:
        if render_mode is not None:
            raise ConfigError(f"{ENV_ID}: render_mode={render_mode!r}; the environment renders nothing (for a "
                              f"window pass overrides=['robot.gui=true'])")
        self.params = validate(CupGraspParams, params, path=ENV_ID)
        self.cfg = compose_config(self.params.overrides) if cfg is None else cfg
        name = (to_plain(self.cfg.get("experiment")) or {}).get("name")
        if name != EXPERIMENT:
            raise ConfigError(f"{ENV_ID}: cfg.experiment.name is {name!r}, expected {EXPERIMENT!r} (compose the "
                              f"config with +experiment={EXPERIMENT})")
        self.experiment = plugins.build("experiment", self.cfg.experiment, path="experiment")
        self.base_task = task_from_config(self.cfg.task)
        self._ranges = {k: self._range(k) for k in TASK_KEYS}
        self.robot = plugins.build("robot", self.cfg.robot, path="robot")
        self.tactile = plugins.build("sensor", self.cfg.sensor, path="sensor")
        self.camera = plugins.build("sensor", self.cfg.experiment.vision, path="experiment.vision")
        check_robot(self.robot)
        require(self.tactile, ReceptorArray, key="sensor", needed_by=ENV_ID, example="sensor=soft_fingertip")
        require(self.camera, VisionSensor, key="experiment.vision", needed_by=ENV_ID, example="name: vision")
        # the env reads each tick as it comes (engine.last): the engine keeps no record of them
        self.engine = Engine(self.robot, tactile=self.tactile, camera=self.camera, record=False)
        self.max_grip_n = float(self.params.max_grip_n or self.experiment.force_cap_n)
        if self.experiment.start_force_n > self.max_grip_n:
            raise ConfigError(f"{ENV_ID}.max_grip_n: got {self.max_grip_n:g} N, below experiment.start_force_n = "
                              f"{self.experiment.start_force_n:g} N")
        n, rail = _receptor_layout(self.tactile)
        self.observation_space = spaces.Dict({
            "receptors_v": spaces.Box(-rail, rail, (n,), np.float32),
            "vision": spaces.Discrete(3, start=-1),
            "grip_cmd_n": spaces.Box(0.0, self.max_grip_n, (1,), np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.render_mode = None
        self._st: dict[str, Any] | None = None

    # --- the cup ------------------------------------------------------------------------------

    def _range(self, key: str) -> tuple[float, float]:
        """``(lo, hi)`` of a task value; both ends checked against the task's own limits."""
        value = getattr(self.params, key)
        if value is None:
            lo = hi = _task_value(self.base_task, key)
        elif isinstance(value, list):
            if len(value) != 2 or value[0] > value[1]:
                raise ConfigError(f"{ENV_ID}.{key}: got {value!r}, expected a value or a range [lo, hi] with lo <= hi")
            lo, hi = value
        else:
            lo = hi = value
        for end in (lo, hi):
            self._task({**{k: _task_value(self.base_task, k) for k in TASK_KEYS}, key: end})
        return float(lo), float(hi)

    def _task(self, values: Mapping[str, float], learn: bool = False) -> TaskConfig:
        node = dataclasses.asdict(self.base_task)
        node["object"].update(mass_kg=float(values["mass_kg"]), lateral_friction=float(values["lateral_friction"]))
        node["water"]["mass_kg"] = 0.0 if learn else float(values["water_kg"])
        return task_from_config(node)

    # --- gymnasium API ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        super().reset(seed=seed)
        mode, fixed = _parse_options(options)
        values = {k: float(self.np_random.uniform(*self._ranges[k])) for k in TASK_KEYS}
        values.update(fixed)
        episode_seed = int(self.np_random.integers(2**31 - 1))
        task = self._task(values, learn=mode == "learn")
        exp = self.experiment
        ctrl = exp.start_trial(self.engine, task, episode_seed, hold=mode == "hold", grip_cap_n=self.max_grip_n)
        self._ctrl, self._st, self._last, self._task_now, self._mode = ctrl, ctrl.state, self.engine.last, task, mode
        self._t_liftoff = None
        self._clock = HoldClock(ctrl, task.duration_s)  # the task's clock of the hold, as cup_water's
        self._drops = DropMonitor(task, self.engine.rest_z_m, exp.drop_rule)
        self._slide_max, self._return, self._length = 0.0, 0.0, 0
        self._f_min = (None, 0.0)  # (mass kg, least grip N) of _min_grip_n
        self._crush = CrushMonitor(task, self.engine.robot.control_dt_s)  # the judge's crush rule, tick by tick
        self._hist: dict[str, list] = {"t_s": [], "grip_n": []}
        closing: dict[str, list] = {"t_s": [], "receptors_v": [], "vision": []}
        while True:  # the fingers close with a light force until both settle on the cup
            self._tick(self._ctrl.command(self._last.percept))
            if self._st["phase"] >= 1:
                break
            closing["t_s"].append(self._row["t_s"])
            closing["receptors_v"].append(self._volts.astype(np.float32))
            closing["vision"].append(self._row["vision"])
        info = self._info(0.0)
        info["task"] = {**values, "seed": episode_seed}  # a learning lift pours none of water_kg
        info["closing"] = {"t_s": np.asarray(closing["t_s"], dtype=np.float64),
                           "receptors_v": np.asarray(closing["receptors_v"], dtype=np.float32).reshape(
                               -1, self.observation_space["receptors_v"].shape[0]),
                           "vision": np.asarray(closing["vision"], dtype=np.int64)}
        return self._observation(), info

    def step(self, action):
        st = self._st
        if st is None:
            raise gymnasium.error.ResetNeeded(f"{ENV_ID}: call reset() before step()")
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":  # a policy's action
            a = [float(action[0])]
        else:
            a = np.asarray(action, dtype=np.float64).reshape(-1).tolist()
        if len(a) != 1 or not math.isfinite(a[0]):
            raise DataError(f"{ENV_ID}: expected an action of shape (1,) with a finite grip increment in [-1, 1], "
                            f"got {np.asarray(action).tolist()!r}")
        a = min(max(a[0], -1.0), 1.0)
        hold = self._mode == "hold"
        if hold:
            st["grip"] = min(max(st["grip"] + a * self.params.max_step_n, 0.0), self.max_grip_n)
            if a <= 0 and st.get("t_ready") is None:
                st["t_ready"] = self._last.t_s
        cmd = self._ctrl.command(self._last.percept)
        if cmd is None:  # the learning lift is over
            return self._end(0.0, False, True, "learned")
        self._tick(cmd)
        reward, outcome = self._reward_and_outcome()
        if outcome is not None:
            return self._end(reward, outcome != "held", outcome == "held", outcome)
        self._return += reward
        self._length += 1
        return self._observation(), reward, False, False, self._info(reward)

    def close(self) -> None:
        self.robot.close()
        self._st = None

    # --- one tick -----------------------------------------------------------------------------

    def _tick(self, cmd) -> None:
        """One control tick of the trial's controller (the engine's step, the controller's observation)."""
        tick = self.engine.step_with(self._ctrl, cmd)
        self._last, self._row = tick, tick_values(tick)
        self._volts = np.asarray(tick.percept.receptors_v, dtype=np.float64)

    def _reward_and_outcome(self) -> tuple[float, str | None]:
        row, exp, st, tick = self._row, self.experiment, self._st, self._last
        hold_over = self._clock(tick)
        self._t_liftoff = self._clock.liftoff_t_s
        drops = self._drops  # the judge's drop rule, tick by tick
        drops.update(tick.t_s, tick.obs.ee_pose, tick.obs.object_pose, [c.in_contact for c in tick.felt],
                     self._t_liftoff)
        grown = max(1e-3 * (drops.carry_slip_mm or 0.0) - self._slide_max, 0.0)
        self._slide_max += grown
        f_min = self._min_grip_n()
        held = self._held()
        reward = (f_min / max(row["grip_n"], f_min) if held else 0.0) - self.params.slip_cost_per_mm * grown * 1e3
        self._hist["t_s"].append(row["t_s"])
        self._hist["grip_n"].append(row["grip_n"])
        if self._mode == "learn":
            return reward, None
        if self._crush.update(row["t_s"], row["grip_n"]):  # a fragile object: task.object.crush_force_n
            return reward - self.params.drop_penalty, "crushed"
        if self._t_liftoff is not None:
            if drops.dropped or (hold_over and drops.finish()):  # finish: the judge's end-of-hold rule
                return reward - self.params.drop_penalty, "dropped"
            if hold_over:
                return reward, "held"
        elif st["t_lift"] is not None and row["t_s"] - st["t_lift"] > exp.hold_lift_s + _NOT_LIFTED_S:
            return reward - self.params.drop_penalty, "not lifted"
        return reward, None

    def _held(self) -> bool:
        """The cup lifted off, still lifted and between both fingertips."""
        return bool(self._t_liftoff is not None and self._row["lifted"] and self._row["both_contact"])

    def _min_grip_n(self) -> float:
        """The least grip that holds the cup with its water now (N per finger), computed again when the mass changes."""
        task = self._task_now
        mass = self._row["mass_kg"] if self._row["mass_kg"] > 0 else task.object.mass_kg
        if mass != self._f_min[0]:
            self._f_min = (mass, min_grip_force_n(mass, task.object.lateral_friction, 2))
        return self._f_min[1]

    def _end(self, reward: float, terminated: bool, truncated: bool, outcome: str):
        self._return += reward
        self._length += 1
        info = self._info(reward)
        info["outcome"] = outcome
        info["episode"] = self._summary(outcome)
        return self._observation(), reward, terminated, truncated, info

    # --- what the policy and the user see ----------------------------------------------------

    def _observation(self) -> dict[str, np.ndarray]:
        return {"receptors_v": self._volts.astype(np.float32),
                "vision": np.int64(self._row["vision"]),
                "grip_cmd_n": np.array([self._st["grip"]], dtype=np.float32)}

    def _info(self, reward: float) -> dict[str, Any]:
        row = self._row
        held = self._held()
        return {"t_s": row["t_s"], "phase": int(row["phase"]), "grip_cmd_n": row["grip_cmd_n"],
                "grip_n": row["grip_n"], "min_grip_n": self._min_grip_n(), "slip_m_s": row["slip_m_s"],
                "slide_mm": self._slide_max * 1e3, "lifted": row["lifted"], "held": bool(held),
                "vision": int(row["vision"]), "motor": float(row["motor"]), "mass_kg": row["mass_kg"],
                "reward": float(reward)}

    def _summary(self, outcome: str) -> dict[str, Any]:
        """The cup_water hold metrics of this episode (DESIGN section 6), its return and length."""
        task, window = self._task_now, self.experiment.force_window_s
        out: dict[str, Any] = {
            "outcome": outcome, "return": float(self._return), "length": self._length,
            "lifted": self._t_liftoff is not None, "dropped": outcome == "dropped", "crushed": outcome == "crushed",
            "slip_mm": float(self._slide_max * 1e3),
            "min_hold_force_n": task.min_grip_force_n(with_water=False),
            "min_hold_force_after_water_n": task.min_grip_force_n(with_water=True),
            "hold_force_n": None, "hold_force_after_water_n": None,
            "hold_force_ratio": None, "hold_force_after_water_ratio": None,
        }
        if self._t_liftoff is None:
            return out
        before_n, after_n = hold_forces(np.asarray(self._hist["t_s"]) - self._t_liftoff,
                                        np.asarray(self._hist["grip_n"]), task, window, self._t_liftoff)
        if before_n is not None:
            out["hold_force_n"] = before_n
            out["hold_force_ratio"] = before_n / out["min_hold_force_n"]
        out["hold_force_after_water_n"] = after_n
        out["hold_force_after_water_ratio"] = out["hold_force_after_water_n"] / out["min_hold_force_after_water_n"]
        return out


class HebbianPolicy:
    """Tada et al.'s Hebbian networks as a policy of :class:`CupGraspEnv`, learning through it too.

    :meth:`learn` runs learning lifts (``options={"mode": "learn"}``) on one cup until the
    strain-vision weights converge, as the ``cup_water`` experiment does; calling the policy on an
    observation then gives the after-learning grip command: one ``grip_step_n`` up or down by the sign
    of the motor output (eqs. 1-7 with ``v = 0``, ``m = 0``; the weights keep learning from touch).

    Parameters
    ----------
    env : CupGraspEnv or a wrapper of it
    learner : optional
        A Hebbian grasp learner; default: built from ``env.cfg.learner`` through the registry.
    """

    def __init__(self, env, learner=None) -> None:
        base = env.unwrapped
        self.learner = plugins.build("learner", base.cfg.learner, path="learner") if learner is None else learner
        self.tactile = base.tactile
        check_plugins(base.tactile, base.camera, self.learner)
        self.max_step_n = base.params.max_step_n
        self.max_trials = int(base.experiment.max_trials)
        step = float(self.learner.grip_force(0.0, 1.0))  # the learner's smallest increment up
        if step > self.max_step_n:
            raise ConfigError(f"learner: {type(self.learner).__name__} raises the grip by {step:g} N per tick from "
                              f"0 N (grip_step_n), more than the environment's max_step_n = {self.max_step_n:g} N")
        self.nodes_ = None
        self.task_: dict[str, float] | None = None

    def learn(self, env, *, seed: int | None = None, task: Mapping[str, float] | None = None) -> HebbianPolicy:
        """Learning lifts on one cup (``task``, else the first episode's draw) until convergence.

        The receptors are selected and the node transform fitted on the first lift; afterwards the
        learner is put in its after-learning mode. The cup learned on is ``self.task_``: pass
        ``options={"task": policy.task_}`` to hold the same cup.
        """
        learner, tactile = self.learner, self.tactile
        self.task_ = None if task is None else {k: float(v) for k, v in dict(task).items()}
        for k in range(self.max_trials):
            volts, vision, motor, drawn = _learning_lift(env, seed if k == 0 else None, self.task_)
            self.task_ = drawn
            trial = TrialRecord({"volts": volts, "vision": vision, "motor": motor})
            self.nodes_ = learn_from_trial(tactile, learner, trial, self.nodes_)
            if learner.converged_:
                break
        learner.start_hold()
        return self

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The action for ``observation``: the learner's grip increment as a fraction of ``max_step_n``."""
        if self.nodes_ is None:
            raise DataError("HebbianPolicy: call learn(env) before using the policy")
        volts = np.asarray(observation["receptors_v"], dtype=np.float64)
        s_m = self.learner.step(self.nodes_.strain(volts), self.nodes_.pvdf(volts), 0.0, 0.0)
        grip = float(np.asarray(observation["grip_cmd_n"]).reshape(-1)[0])
        delta = self.learner.grip_force(grip, s_m) - grip
        return np.array([min(max(delta / self.max_step_n, -1.0), 1.0)], dtype=np.float32)


def _learning_lift(env, seed: int | None, task: Mapping[str, float] | None):
    """One learning episode: ``(volts (T, R), vision (T,), motor (T,), the cup's values)``."""
    obs, info = env.reset(seed=seed, options={"mode": "learn", **({"task": task} if task else {})})
    closing = info["closing"]
    volts = [*closing["receptors_v"], obs["receptors_v"]]
    vision = [*closing["vision"].tolist(), int(obs["vision"])]
    motor = [0.0] * len(vision)
    zero = np.zeros(1, dtype=np.float32)
    while True:
        obs, _, terminated, truncated, step_info = env.step(zero)
        if terminated or truncated:
            if step_info["outcome"] != "learned":
                raise DataError(f"HebbianPolicy: a learning lift ended with {step_info['outcome']!r}")
            break
        volts.append(obs["receptors_v"])
        vision.append(int(obs["vision"]))
        motor.append(step_info["motor"])
    drawn = {k: float(info["task"][k]) for k in TASK_KEYS}
    return np.asarray(volts, dtype=np.float64), np.asarray(vision, dtype=np.float64), np.asarray(motor), drawn


def tick_values(tick: Tick) -> dict[str, Any]:
    """The columns of :func:`forcelfd.engine.tick_row` that the environment's reward, termination and info read
    (:func:`forcelfd.engine.tick_scalars` and the trial controller's ``phase`` and ``motor``; ``tests/test_gym.py``
    checks them against the row), without building the whole row each tick."""
    extras, row = tick.extras, tick_scalars(tick)  # a fresh dict: the two columns added to it
    row["phase"], row["motor"] = extras["phase"], extras["motor"]
    return row


def _parse_options(options: Mapping[str, Any] | None) -> tuple[str, dict[str, float]]:
    options = dict(options or {})
    unknown = sorted(set(options) - {"mode", "task"})
    if unknown:
        raise DataError(f"{ENV_ID}.reset: unknown option {unknown[0]!r}; options are 'mode' and 'task'")
    mode = options.get("mode", "hold")
    if mode not in MODES:
        raise DataError(f"{ENV_ID}.reset: options['mode'] = {mode!r}, expected one of {list(MODES)}")
    fixed = dict(options.get("task") or {})
    bad = sorted(set(fixed) - set(TASK_KEYS))
    if bad:
        raise DataError(f"{ENV_ID}.reset: options['task'] has unknown key {bad[0]!r}; expected {list(TASK_KEYS)}")
    for k, v in fixed.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
            raise DataError(f"{ENV_ID}.reset: options['task'][{k!r}] = {v!r}, expected a finite number")
    return mode, {k: float(v) for k, v in fixed.items()}


def _task_value(task: TaskConfig, key: str) -> float:
    return {"mass_kg": task.object.mass_kg, "lateral_friction": task.object.lateral_friction,
            "water_kg": task.water.mass_kg}[key]


def _receptor_layout(tactile) -> tuple[int, float]:
    """Number of the tactile sensor's outputs and the bound of their range (V; inf if unknown)."""
    n = tactile.n_receptors
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"sensor: {type(tactile).__name__}.n_receptors is {n!r}; expected the length of its "
                          f"read() output, an int >= 1")
    return int(n), float(tactile.rail_v)


register_envs()
