"""The world apart from the robot: the task's object and place target, the disturbances, the lift-off clock.

A robot backend simulates the arm, the hand and the bodies the scene hands it (the task's object on its
table); it applies the loads the scene asks for (:class:`ObjectLoad`: contents added to the object such as
poured water, external forces) and owns no schedule of the task. The scene owns:

- the **lift-off clock** (:attr:`Scene.liftoff_t_s`): the first tick the object is off its support
  (``RobotObservation.object_lifted``) with both fingertips on it (their true contact). Disturbances that
  act during the hold (the water pour, a tug) run on it. It is simulator truth: the judge and the
  disturbances read it, controllers do not (a controller sees the lift through its sensors).
- the **disturbances** (:class:`Disturbance`, plugin kind ``disturbance``; ``task.disturbances`` lists them
  as config nodes, and ``task.water`` is always the ``water_pour`` disturbance): each may load the object
  (:meth:`Disturbance.load`) and corrupt what the robot's sensors report (:meth:`Disturbance.contacts`,
  :meth:`~Disturbance.receptors`, :meth:`~Disturbance.vision`): a tug, a shake, a dead receptor, a stuck
  force sensor, dropped camera frames.

:class:`forcelfd.engine.Engine` asks the scene for the load before each tick and tells it what happened after.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from forcelfd.errors import ConfigError
from forcelfd.robot import NO_LOAD, ObjectLoad, RobotObservation
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState, all_in_contact, unchecked

__all__ = ["ObjectLoad", "NO_LOAD", "WorldState", "Disturbance", "Scene", "build_disturbances"]


@dataclasses.dataclass(frozen=True)
class WorldState:
    """The world after a tick, as the scene's disturbances see it (simulator truth; units m, rad, s).

    ``t_s``: time since reset; ``hold_t_s``: time since lift-off (None before); ``object_pose`` (6,),
    ``object_velocity_m_s`` (3,) and ``ee_pose`` (6,) in the world frame; ``held``: both fingertips touch
    the object.
    """

    t_s: float
    hold_t_s: float | None
    object_pose: np.ndarray
    object_velocity_m_s: np.ndarray
    ee_pose: np.ndarray
    held: bool


class Disturbance:
    """Something the world does during a run: to the object (a load) or to what the sensors report.

    A plugin of kind ``disturbance`` (``@register("disturbance", name)`` on a dataclass of parameters,
    with a YAML file in ``conf/disturbance/``). Every hook has a harmless default, so a disturbance overrides
    only what it does. ``reset`` is called with the task and the run's seed before the first tick; the hooks
    are then called once per control tick in time order.
    """

    def reset(self, task: TaskConfig, seed: int) -> None:
        """Start a run on ``task``; draw any randomness from ``seed``."""

    def load(self, world: WorldState) -> ObjectLoad:
        """The load on the object over the next tick, given the world after the last one."""
        return NO_LOAD

    def contacts(self, t_s: float, contacts: tuple[ContactState, ...]) -> tuple[ContactState, ...]:
        """The fingertip force sensors' reading (N) a controller sees at ``t_s`` (s)."""
        return contacts

    def receptors(self, t_s: float, volts: np.ndarray) -> np.ndarray:
        """The tactile receptors' outputs (V) a controller sees at ``t_s``."""
        return volts

    def vision(self, t_s: float, state: int) -> int:
        """The camera's state (+1, 0, -1) a controller sees at ``t_s``."""
        return state


def build_disturbances(task: TaskConfig) -> list[Disturbance]:
    """The task's disturbances: the water pour of ``task.water`` (when it pours any) and those of
    ``task.disturbances``, built by name through the registry (each fails naming its config key)."""
    from forcelfd import registry

    out: list[Disturbance] = []
    if task.water.mass_kg > 0:
        out.append(registry.build("disturbance", {"name": "water_pour", **dataclasses.asdict(task.water)},
                                  path="task.water"))
    for k, node in enumerate(task.disturbances):
        if not isinstance(node, dict) or "name" not in node:
            raise ConfigError(f"task.disturbances[{k}]: expected a disturbance config node with a 'name' (e.g. "
                              f"{{name: tug, force_n: [0, 0, -2]}}), got {node!r}")
        d = registry.build("disturbance", node, path=f"task.disturbances[{k}]")
        if not isinstance(d, Disturbance):
            raise ConfigError(f"task.disturbances[{k}]: plugin {type(d).__module__}.{type(d).__qualname__} is not a "
                              f"forcelfd.scene.Disturbance")
        out.append(d)
    return out


class Scene:
    """The task's world around the robot: the object's lift-off clock and the disturbances (see the module doc)."""

    def __init__(self, task: TaskConfig, disturbances: Sequence[Disturbance] | None = None) -> None:
        self.task = task
        self.disturbances = list(build_disturbances(task) if disturbances is None else disturbances)
        self.liftoff_t_s: float | None = None
        self._seen: tuple | None = None  # the last tick's time (s), observation and hold, for load()

    def reset(self, seed: int, obs: RobotObservation, felt: Sequence[ContactState]) -> None:
        """Start a run: the disturbances reset with ``seed``; ``obs`` and ``felt`` are the robot's first tick."""
        self.liftoff_t_s = None
        for d in self.disturbances:
            d.reset(self.task, int(seed))
        self.observe(obs, felt)

    def observe(self, obs: RobotObservation, felt: Sequence[ContactState]) -> None:
        """What happened in the last tick: starts the lift-off clock, and the world the next load sees."""
        held = all_in_contact(felt)
        t = float(obs.t_s)
        if self.liftoff_t_s is None and obs.object_lifted and held:
            self.liftoff_t_s = t
        self._seen = (t, obs, held)  # the world the next load sees, made there (none without disturbances)

    def load(self) -> ObjectLoad:
        """The disturbances' load on the object over the next tick."""
        if not self.disturbances:
            return NO_LOAD
        t, obs, held = self._seen
        world = unchecked(WorldState, t_s=t, hold_t_s=None if self.liftoff_t_s is None else t - self.liftoff_t_s,
                          object_pose=obs.object_pose, object_velocity_m_s=obs.object_velocity_m_s,
                          ee_pose=obs.ee_pose, held=held)
        out = NO_LOAD
        for d in self.disturbances:
            out = out + d.load(world)
        return out

    def contacts(self, t_s: float, contacts: tuple[ContactState, ...]) -> tuple[ContactState, ...]:
        for d in self.disturbances:
            contacts = d.contacts(t_s, contacts)
        return contacts

    def receptors(self, t_s: float, volts: np.ndarray) -> np.ndarray:
        for d in self.disturbances:
            volts = d.receptors(t_s, volts)
        return volts

    def vision(self, t_s: float, state: int) -> int:
        for d in self.disturbances:
            state = d.vision(t_s, state)
        return state
