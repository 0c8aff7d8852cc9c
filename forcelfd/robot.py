"""The robot protocol: what experiments and learners see of a robot backend.

A backend (``robots/``) implements :class:`Robot`: ``reset`` for a task, ``step``
with a :class:`RobotCommand`, a :class:`RobotObservation` out. Nobody outside the
backend touches the physics engine, so a second backend (another simulator, a
real arm) can implement the same protocol. Optional capabilities are small protocols tested with
``isinstance``: :class:`Renderable` (pictures of the scene, for ``experiment.video``), :class:`TableReach`
(which table poses the arm can grasp at and carry to: checked before an experiment's first stage).
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Protocol, runtime_checkable

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState, as_array, unchecked

__all__ = ["ObjectLoad", "NO_LOAD", "RobotCommand", "RobotObservation", "Robot", "Renderable", "TableReach"]


_F64 = np.dtype(np.float64)  # native float64 (numpy's one instance of it)
_NO_FORCE_AXES = np.zeros(6)
_NO_FORCE_AXES.flags.writeable = False
"""The default ``force_selection`` and ``wrench_n`` of a command (pure motion control), shared and read-only."""


@dataclasses.dataclass(frozen=True)
class RobotCommand:
    """One control command.

    Attributes
    ----------
    pose : ndarray, shape (6,)
        Desired gripper pose: position (m), roll-pitch-yaw (rad), world frame.
    grip_force_n : float
        Desired normal force per finger (N), >= 0; used when ``open_width_m`` is None.
    open_width_m : float or None
        If set, the fingers are position-controlled to this opening (m) instead of force-controlled.
    force_selection : ndarray, shape (6,)
        Hybrid-control selection in the gripper frame: 1 = force-controlled direction,
        0 = position-controlled. The grip itself is always the 1-D finger force loop.
    wrench_n : ndarray, shape (6,)
        Desired force/torque (N, N·m) along the force-controlled directions.
    """

    pose: np.ndarray
    grip_force_n: float = 0.0
    open_width_m: float | None = None
    force_selection: np.ndarray = dataclasses.field(default_factory=lambda: _NO_FORCE_AXES)
    wrench_n: np.ndarray = dataclasses.field(default_factory=lambda: _NO_FORCE_AXES)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "pose", as_array("RobotCommand.pose (non-finite commands are rejected)", self.pose, (6,)))
        g = float(self.grip_force_n)
        if not math.isfinite(g) or g < 0:
            raise DataError(f"RobotCommand.grip_force_n: expected a finite force >= 0 N, got {self.grip_force_n!r}")
        set_(self, "grip_force_n", g)
        if self.open_width_m is not None:
            w = float(self.open_width_m)
            if not math.isfinite(w) or w < 0:
                raise DataError(f"RobotCommand.open_width_m: expected a finite width >= 0 m, got {w!r}")
            set_(self, "open_width_m", w)
        if self.force_selection is not _NO_FORCE_AXES:  # the default needs no check
            sel = as_array("RobotCommand.force_selection", self.force_selection, (6,))
            if not ((sel == 0) | (sel == 1)).all():
                raise DataError(f"RobotCommand.force_selection: expected 0/1 entries, got {sel.tolist()}")
            set_(self, "force_selection", sel)
        if self.wrench_n is not _NO_FORCE_AXES:
            set_(self, "wrench_n", as_array("RobotCommand.wrench_n", self.wrench_n, (6,)))


    @classmethod
    def motion(cls, pose: np.ndarray, grip_force_n: float) -> RobotCommand:
        """A pose with a grip force and no force-controlled axes, built without re-checking the pose: for a
        controller's own per-tick command, ``pose`` a float64 array (6,) it computed (m, rad). The grip force is
        checked as the constructor checks it (a finite force >= 0 N, else the same error); the result equals
        ``RobotCommand(pose=pose, grip_force_n=grip_force_n)``. The backend rejects non-finite commands."""
        g = float(grip_force_n)
        if not (0.0 <= g < math.inf) or not (type(pose) is np.ndarray and pose.dtype is _F64 and pose.shape == (6,)):
            return cls(pose=pose, grip_force_n=grip_force_n)  # anything else: the constructor's checks
        return unchecked(cls, pose=pose, grip_force_n=g, open_width_m=None, force_selection=_NO_FORCE_AXES,
                         wrench_n=_NO_FORCE_AXES)


@dataclasses.dataclass(frozen=True)
class ObjectLoad:
    """What the scene asks the robot backend to apply to the object over the next tick.

    ``fill_kg``: mass added to the object's own (``task.object.mass_kg``), e.g. the water poured so far (kg);
    ``forces``: external forces, each ``(force (3,) N, point (3,) m or None)`` in the world frame, held over the
    tick (``None``: at the object's centre of mass).
    """

    fill_kg: float = 0.0
    forces: tuple[tuple[tuple[float, float, float], tuple[float, float, float] | None], ...] = ()

    def __add__(self, other: ObjectLoad) -> ObjectLoad:
        return ObjectLoad(self.fill_kg + other.fill_kg, self.forces + other.forces)


NO_LOAD = ObjectLoad()
"""No load: the object as the task describes it."""


@dataclasses.dataclass(frozen=True)
class RobotObservation:
    """What the robot reports after a control tick.

    Attributes
    ----------
    t_s : float
        Simulated (or wall) time since reset (s).
    contacts : tuple of ContactState
        One per fingertip.
    ee_pose, object_pose : ndarray, shape (6,)
        Gripper and object poses (m, rad), world frame.
    object_velocity_m_s : ndarray, shape (3,)
        Object linear velocity (m/s).
    grip_force_cmd_n : float
        Grip force actually commanded after the force limit (N).
    force_limited : bool
        True when the requested grip force was clamped to the limit this tick.
    finger_width_m : float
        Opening between the fingertips (m); 0 if the backend does not report it.
    object_mass_kg : float
        Current object mass including poured water (kg, simulation ground truth); 0 if unknown.
    object_lifted : bool
        The object is off its support (risen above its resting height).
    force_limit_hits : int
        Ticks since reset in which the grip force was clamped to the limit.
    force_samples_t_s : ndarray, shape (M,)
        Times of high-rate fingertip force samples taken during this tick (s); empty if none.
    force_samples_n : ndarray, shape (M, n_fingertips, 3)
        Those samples (N): normal, shear x, shear y per fingertip, noise included.
    """

    t_s: float
    contacts: tuple[ContactState, ...]
    ee_pose: np.ndarray
    object_pose: np.ndarray
    object_velocity_m_s: np.ndarray
    grip_force_cmd_n: float
    force_limited: bool = False
    finger_width_m: float = 0.0
    object_mass_kg: float = 0.0
    object_lifted: bool = False
    force_limit_hits: int = 0
    force_samples_t_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    force_samples_n: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0, 3)))

    @classmethod
    def trusted(cls, *, t_s: float, contacts: tuple[ContactState, ...], ee_pose: np.ndarray,
                object_pose: np.ndarray, object_velocity_m_s: np.ndarray, grip_force_cmd_n: float,
                force_limited: bool, finger_width_m: float, object_mass_kg: float, object_lifted: bool,
                force_limit_hits: int, force_samples_t_s: np.ndarray, force_samples_n: np.ndarray
                ) -> RobotObservation:
        """An observation built without the dataclass machinery, every field given (units as above).

        For a backend's own per-tick values: about half the cost of ``RobotObservation(...)``, which sets
        one frozen field at a time; the result equals the constructor's.
        """
        return unchecked(cls, t_s=t_s, contacts=contacts, ee_pose=ee_pose, object_pose=object_pose,
                         object_velocity_m_s=object_velocity_m_s, grip_force_cmd_n=grip_force_cmd_n,
                         force_limited=force_limited, finger_width_m=finger_width_m, object_mass_kg=object_mass_kg,
                         object_lifted=object_lifted, force_limit_hits=force_limit_hits,
                         force_samples_t_s=force_samples_t_s, force_samples_n=force_samples_n)

    @property
    def grip_force_n(self) -> float:
        """Measured grip force: mean normal force over the fingertips (N)."""
        return float(np.mean([c.normal_force_n for c in self.contacts])) if self.contacts else 0.0

    @property
    def slip_velocity_m_s(self) -> float:
        """Largest slip speed over the fingertips (m/s)."""
        return max((c.slip_velocity_m_s for c in self.contacts), default=0.0)


class Robot(abc.ABC):
    """A robot backend: everything experiments use of a robot, with units. Use as a context manager so its
    resources are released on error.

    Attributes
    ----------
    control_dt_s : float
        Length of one :meth:`step` (s).
    grip_force_limit_n : float
        The largest grip force per finger (N) the backend ever applies: a larger command is clamped
        (the observation's ``force_limited``), and experiments never command above it. ``math.inf``
        when the backend has no limit.

    The backend simulates the arm, the hand and the bodies of the task's scene (the object on its table); the
    world's schedule (water poured, a tug, the lift-off clock) is the core's :class:`forcelfd.scene.Scene`,
    which hands the backend the load to apply each tick (:meth:`apply_load`). Runs go through
    :class:`forcelfd.engine.Engine`.
    """

    control_dt_s: float = 0.01
    grip_force_limit_n: float = math.inf

    @abc.abstractmethod
    def reset(self, task: TaskConfig, seed: int) -> RobotObservation:
        """Build the scene for ``task`` and return the first observation."""

    @abc.abstractmethod
    def step(self, command: RobotCommand) -> RobotObservation:
        """Apply ``command`` for one control tick (``control_dt_s``) and observe."""

    def apply_load(self, load: ObjectLoad) -> None:
        """Apply ``load`` (:class:`ObjectLoad`: contents added to the object's mass, kg, and external
        forces on it, N, world frame) over the following :meth:`step`s until the next call. A backend that cannot
        (a real arm, whose world is real) accepts only the empty load."""
        if load.fill_kg != 0.0 or load.forces:
            raise ConfigError(f"robot: {type(self).__module__}.{type(self).__qualname__} cannot apply the scene's "
                              f"loads on the object (water, pushes: task.water, task.disturbances); use a simulated "
                              f"backend or run the task without them")

    @abc.abstractmethod
    def close(self) -> None:
        """Release the backend's resources; safe to call twice."""

    @abc.abstractmethod
    def grasp_pose(self, task: TaskConfig) -> np.ndarray:
        """Gripper pose (6,) that puts the fingertips around ``task``'s object where the task declares it
        (``task.object.xy_m``; not where the simulation has it): position (m), roll-pitch-yaw (rad), world frame.
        The orientation is the backend's grasp of an object at yaw 0; a trajectory turns it."""

    @abc.abstractmethod
    def open_width_m(self, task: TaskConfig) -> float:
        """Finger opening (m) that clears ``task``'s object on the way to the grasp."""

    @property
    def true_contacts(self) -> tuple[ContactState, ...]:
        """The last tick's physical contact states, one per fingertip, without force-sensor noise (N, m/s):
        what a skin on the fingertip feels. Empty where the backend has no such reading (a real arm): use
        the observation's ``contacts`` then (:meth:`felt_contacts`)."""
        return ()

    def felt_contacts(self, obs: RobotObservation) -> tuple[ContactState, ...]:
        """What a tactile sensor on the fingertips feels this tick: :attr:`true_contacts`, else ``obs.contacts``."""
        return self.true_contacts or obs.contacts

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@runtime_checkable
class Renderable(Protocol):
    """A backend that can picture its scene: what ``experiment.video`` records.

    ``render(width_px, height_px)`` returns an RGB image of shape (height_px, width_px, 3), dtype uint8,
    of the scene as it is after the last :meth:`Robot.step`, from a camera fixed in the world (the same
    view all episode long), without a display. It must not change the simulation.
    """

    def render(self, width_px: int, height_px: int) -> np.ndarray:
        ...


@runtime_checkable
class TableReach(Protocol):
    """A backend that says which table poses it can grasp an object at, or set one down at.

    ``check_reach(xy_m, yaw_rad, key=..., yaw_key=...)`` returns None for a pose ``[x, y]`` m (the robot's table
    coordinates, the task's) and yaw (rad) the arm reaches with the grasp and the carry above it, and otherwise
    raises a :class:`forcelfd.errors.ConfigError` that names ``key`` (e.g. ``task.object.xy_m``) for a position out
    of reach, or ``yaw_key`` (None: ``key`` with ``xy_m`` replaced by ``yaw_rad``) for a yaw, with the value and
    the accepted region. Experiments call it before their first stage for the task's object and place.
    """

    def check_reach(self, xy_m, yaw_rad: float = 0.0, *, key: str, yaw_key: str | None = None) -> None:
        ...
