"""The execution engine: the one tick loop every robot run goes through.

Every experiment, every learning lift, the Gymnasium environment, the scripted runs of the tests and
benches and the video recorder step the robot through :class:`Engine`::

    engine = Engine(robot, tactile=fingertip, camera=camera)
    tick = engine.reset(task, seed)                   # the scene of the task: object, disturbances
    tick = engine.run(Approach(grasp, 1.0, width_m))  # a phase: a controller until it is done
    engine.start_sensing(seed)                        # the tactile sensor and the camera read from here on
    tick = engine.run(my_controller)
    execution = engine.execution()                    # what the judge reads (forcelfd.judge)

One tick (:meth:`Engine.step`): the scene's load on the object (water poured so far, a tug) goes to the
backend, the backend runs one control tick with the command, the scene sees what happened (the lift-off
clock), the sensors are read (the tactile sensor on the true contact states, the camera on the
observation) and the scene's sensor faults applied, and the tick (:class:`Tick`) is recorded and handed to
the hooks (a video recorder films it here, for every experiment).

A tick carries two views. :class:`Percept` is what a controller may read: the fingertip force sensors, the
hand's pose and opening, the grip command the backend sent, the tactile receptors and the camera state.
The rest (the object's true pose, mass and lift-off, the true contact states) is simulator truth, for the
sensor models, the judge and the metrics (:attr:`Tick.obs`, :attr:`Tick.felt`, :attr:`Tick.liftoff_t_s`).

Phases are controllers (:class:`Controller`): ``command(percept)`` gives the next command, or None once the
phase is over; ``observe(percept)`` sees each tick it commanded. A controller is never handed a :class:`Tick`:
what it reads is what the sensors give. A new task is a recipe of controllers run one after another, not a
new loop.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from forcelfd.errors import ConfigError
from forcelfd.judge import Execution
from forcelfd.robot import Robot, RobotCommand, RobotObservation
from forcelfd.scene import Scene
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState, all_in_contact, unchecked

__all__ = ["Percept", "Tick", "Controller", "Engine", "minimum_jerk", "Approach", "MoveTo", "HoldPose",
           "read_vision", "tick_row", "tick_scalars", "columns", "record", "execution_of", "execution_from"]


def minimum_jerk(s: float) -> float:
    """The minimum-jerk blend at phase ``s`` in [0, 1]: 0 -> 1 with zero velocity and acceleration at both ends."""
    return 10 * s**3 - 15 * s**4 + 6 * s**5


@dataclasses.dataclass(frozen=True)
class Percept:
    """What a controller may read after a tick: the robot's own sensors and state, no simulator truth.

    ``t_s`` (s since reset); ``contacts``: the fingertip force sensors, one :class:`ContactState` per fingertip
    (N, noise and faults included; ``in_contact`` is the sensor's touch); ``ee_pose`` (6,): the hand's pose from
    the joint encoders (m, rad); ``finger_width_m``; ``grip_force_cmd_n``: the grip force the backend sent after
    its limit (N); ``force_limited``; ``receptors_v`` (R,): the tactile sensor's outputs (V), None before
    :meth:`Engine.start_sensing` or without one; ``vision``: the camera's state (+1, 0, -1), None likewise.
    """

    t_s: float
    contacts: tuple[ContactState, ...]
    ee_pose: np.ndarray
    finger_width_m: float
    grip_force_cmd_n: float
    force_limited: bool
    receptors_v: np.ndarray | None = None
    vision: int | None = None

    @property
    def grip_force_n(self) -> float:
        """The sensed grip force: the fingertips' mean normal force (N)."""
        c = self.contacts
        return sum(x.normal_force_n for x in c) / len(c) if c else 0.0

    @property
    def slip_velocity_m_s(self) -> float:
        """The largest slip speed the fingertip sensors report (m/s)."""
        return max((c.slip_velocity_m_s for c in self.contacts), default=0.0)

    @property
    def touching(self) -> bool:
        """Every fingertip sensor reports contact."""
        return all_in_contact(self.contacts)


@dataclasses.dataclass(frozen=True, eq=False)
class Tick:
    """One control tick: what a controller may read (:attr:`percept`) and the simulator's truth.

    ``obs``: the backend's whole observation (the object's true pose, velocity, mass, lifted); ``felt``: the
    true contact states (what a skin feels, the tactile sensor's input); ``liftoff_t_s``: the scene's lift-off
    clock (None before); ``command``: the command of this tick (None for the reset); ``phase``: the name of the
    controller that commanded it; ``extras``: what that controller reported of the tick (its own columns).
    """

    percept: Percept
    obs: RobotObservation
    felt: tuple[ContactState, ...]
    liftoff_t_s: float | None
    command: RobotCommand | None = None
    phase: str = ""
    extras: dict = dataclasses.field(default_factory=dict)

    @property
    def t_s(self) -> float:
        return self.percept.t_s

    @property
    def held(self) -> bool:
        """Both fingertips truly touch the object (truth)."""
        return all_in_contact(self.felt)


@runtime_checkable
class Controller(Protocol):
    """One phase of a task: commands from what the sensors give, until the phase is over.

    ``command(percept)`` returns the next tick's command, or None when the phase is over (before any tick of
    its own, a phase with nothing to do). Optional: ``observe(percept)``, called after each tick it commanded
    with that tick's percept; ``extras()``, the columns it records of the tick just run (e.g. the networks'
    outputs), read after ``observe``. ``name`` labels its ticks.
    """

    name: str

    def command(self, percept: Percept) -> RobotCommand | None:
        ...


def read_vision(camera: Any, obs: RobotObservation) -> int:
    """The camera's state (+1, 0, -1); a plugin that cannot read an observation fails naming the node."""
    try:
        v = camera.read(obs)
    except (TypeError, AttributeError) as exc:
        raise ConfigError(f"experiment.vision: {type(camera).__name__} cannot read a robot observation "
                          f"({exc}); experiment.vision must be a vision sensor (e.g. name: vision)") from exc
    if isinstance(v, bool) or v not in (-1, 0, 1):
        raise ConfigError(f"experiment.vision: {type(camera).__name__}.read returned {v!r}; a vision sensor "
                          f"returns +1, 0 or -1")
    return int(v)


class Engine:
    """The tick loop of every run: scene, robot, sensors, record (see the module doc).

    ``robot``: a :class:`forcelfd.robot.Robot`; ``tactile``: a receptor array (``reset``, ``read`` of the true
    contact states), read each tick once sensing starts; ``camera``: a vision sensor (``reset``, ``read`` of the
    observation), likewise. ``on_tick``: hooks called with every tick (e.g. a video recorder); they must not
    touch the robot. ``record``: keep every tick since the reset in :attr:`ticks` (what :meth:`execution` and the
    experiments' records read); False keeps only the last one (:attr:`last`), for a consumer that reads each tick
    as it comes (the Gymnasium environment: kept ticks would be objects the garbage collector walks again and
    again over a long training run, with the backends' noise blocks about 35 µs a tick on average).
    """

    def __init__(self, robot: Robot, *, tactile: Any = None, camera: Any = None,
                 on_tick: Iterable[Callable[[Tick], None]] = (), record: bool = True) -> None:
        self.robot, self.tactile, self.camera = robot, tactile, camera
        self.hooks: list[Callable[[Tick], None]] = list(on_tick)
        self.record = bool(record)
        self.scene: Scene | None = None
        self.ticks: list[Tick] = []
        self._sensing = False
        self._tick: Tick | None = None

    # --- the run ---------------------------------------------------------------------------------

    def reset(self, task: TaskConfig, seed: int, scene: Scene | None = None) -> Tick:
        """Build ``task``'s world on the robot (``scene``: its disturbances, default the task's own) and return the
        first tick. Sensing is off until :meth:`start_sensing`; the record starts empty."""
        obs = self.robot.reset(task, int(seed))
        felt = self.robot.felt_contacts(obs)
        self.scene = Scene(task) if scene is None else scene
        self.scene.reset(int(seed), obs, felt)
        self.task, self.seed = task, int(seed)
        self.rest_z_m = float(obs.object_pose[2])  # the object's centre standing on the table at reset (m)
        self.ticks, self._sensing = [], False
        self._tick = self._make(obs, felt, None, "reset")
        return self._tick

    def start_sensing(self, seed: int | None = None) -> None:
        """Reset the tactile sensor and the camera (with ``seed``, default the run's) and read them every tick
        from the next one on."""
        seed = self.seed if seed is None else int(seed)
        for sensor in (self.tactile, self.camera):
            if sensor is not None:
                sensor.reset(seed)
        self._sensing = True

    @property
    def last(self) -> Tick:
        """The last tick (the reset's before any step)."""
        if self._tick is None:
            raise RuntimeError("Engine: call reset(task, seed) first")
        return self._tick

    @property
    def liftoff_t_s(self) -> float | None:
        """The scene's lift-off time (s since reset; truth), None before."""
        return None if self.scene is None else self.scene.liftoff_t_s

    def step(self, command: RobotCommand, phase: str = "") -> Tick:
        """One control tick with ``command`` (see the module doc); returns it, recorded."""
        scene = self.scene
        if scene is None:
            raise RuntimeError("Engine.step: call reset(task, seed) first")
        self.robot.apply_load(scene.load())
        obs = self.robot.step(command)
        felt = self.robot.felt_contacts(obs)
        scene.observe(obs, felt)
        tick = self._make(obs, felt, command, phase)
        if self.record:
            self.ticks.append(tick)
        self._tick = tick
        for hook in self.hooks:
            hook(tick)
        return tick

    def run(self, controller: Controller, *, until: Callable[[Tick], bool] | None = None,
            progress: Callable[..., Iterable] | None = None, total: int | None = None) -> Tick:
        """Run ``controller`` until its ``command`` returns None or ``until(tick)`` (the task's own stopping rule,
        e.g. the hold's end on the task's clock: it may read the truth, the controller never does) holds after a
        tick; the last tick. The controller sees only percepts: ``command(percept)``, then ``observe(percept)``
        after its tick; its ``extras()`` after that are the tick's extras. ``progress``: e.g.
        :meth:`forcelfd.runner.RunContext.progress` over the ticks (``total`` expected)."""
        bar = progress(iter(int, 1), desc=controller.name, total=total) if progress is not None else None
        while True:
            cmd = controller.command(self.last.percept)
            if cmd is None:
                break
            tick = self.step_with(controller, cmd)
            if bar is not None:
                bar.update(1)
            if until is not None and until(tick):
                break
        if bar is not None:
            bar.close()
        return self.last

    def step_with(self, controller: Controller, command: RobotCommand) -> Tick:
        """One tick of ``controller``'s ``command``: the step, then its ``observe(percept)``, then its ``extras()``
        as the tick's extras (what :meth:`run` does each tick; a caller that steps a controller itself, the
        Gymnasium environment, uses this)."""
        tick = self.step(command, controller.name)
        observe = getattr(controller, "observe", None)
        if observe is not None:
            observe(tick.percept)
        extras = getattr(controller, "extras", None)
        if extras is not None:
            tick.extras.update(extras())
        return tick

    def _make(self, obs: RobotObservation, felt: tuple[ContactState, ...], command: RobotCommand | None,
              phase: str) -> Tick:
        scene, t = self.scene, float(obs.t_s)
        volts = vision = None
        if self._sensing:
            if self.tactile is not None:
                volts = scene.receptors(t, self.tactile.read(felt))
            if self.camera is not None:
                vision = scene.vision(t, read_vision(self.camera, obs))
        percept = unchecked(Percept, t_s=t, contacts=scene.contacts(t, obs.contacts), ee_pose=obs.ee_pose,
                       finger_width_m=obs.finger_width_m, grip_force_cmd_n=obs.grip_force_cmd_n,
                       force_limited=obs.force_limited, receptors_v=volts, vision=vision)
        return unchecked(Tick, percept=percept, obs=obs, felt=felt, liftoff_t_s=scene.liftoff_t_s, command=command,
                    phase=phase, extras={})

    # --- the record ------------------------------------------------------------------------------

    def execution(self, ticks: Sequence[Tick] | None = None, **meta: Any) -> Execution:
        """The recorded ticks (all since reset, or ``ticks``) as the judge's :class:`forcelfd.judge.Execution`
        (``meta``: more for a later judge, e.g. the place target)."""
        ticks = self.ticks if ticks is None else list(ticks)
        if not ticks:
            raise RuntimeError("Engine.execution: no ticks recorded since the reset" + (
                "" if self.record else " (this engine keeps none: Engine(record=False))"))
        return execution_of(ticks, self.task, rest_z_m=self.rest_z_m, **meta)


def tick_row(tick: Tick) -> dict[str, Any]:
    """The columns every run records of a tick (one schema), then the extras its controller reported (its own
    columns). Simulator truth included: a record is the judge's and the metrics'. Units: s, m, rad, N, kg.

    ``t_s``; ``desired_pose``, ``ee_pose``, ``cup_pose`` (6,); ``ee_z_m``, ``cup_z_m``; ``grip_cmd_n`` (the force
    sent per finger, 0 with the fingers position-controlled), ``force_mode``, ``force_limited``;
    ``measured_grip_n`` (the fingertip sensors' mean normal force) and ``measured_fingers_n`` (per finger);
    ``grip_n`` and ``true_fingers_n`` the true ones; ``in_contact_fingers``, ``both_contact`` (true contact);
    ``lifted``; ``slip_m_s`` (largest true slip speed); ``mass_kg`` (with its water); ``vision`` (the camera's
    state, 0 without one); ``volts`` (the tactile sensor's outputs, V) while it is read.
    """
    return {**_base_row(tick), **tick.extras}


def tick_scalars(tick: Tick) -> dict[str, Any]:
    """The scalar columns of :func:`tick_row` (the same values), without building the whole row: ``t_s``,
    ``grip_cmd_n``, ``grip_n``, ``slip_m_s``, ``lifted``, ``both_contact``, ``mass_kg``, ``vision``; for a consumer
    that reads them every tick (the Gymnasium environment)."""
    obs, felt, cmd, vision = tick.obs, tick.felt, tick.command, tick.percept.vision
    total_n, slip = 0, None  # one pass over the fingertips (the sum and max of tick_row's lists)
    for c in felt:
        total_n += c.normal_force_n
        v = c.slip_velocity_m_s
        if slip is None or v > slip:
            slip = v
    return {"t_s": obs.t_s, "grip_cmd_n": cmd.grip_force_n if cmd is not None and cmd.open_width_m is None else 0.0,
            "grip_n": total_n / len(felt) if felt else 0.0, "slip_m_s": 0.0 if slip is None else slip,
            "lifted": bool(obs.object_lifted), "both_contact": tick.held, "mass_kg": float(obs.object_mass_kg),
            "vision": float(vision) if vision is not None else 0.0}


def _base_row(tick: Tick) -> dict[str, Any]:
    obs, felt, percept, cmd = tick.obs, tick.felt, tick.percept, tick.command
    v = tick_scalars(tick)
    row = {
        "t_s": v["t_s"], "desired_pose": cmd.pose if cmd is not None else obs.ee_pose, "ee_pose": obs.ee_pose,
        "cup_pose": obs.object_pose, "ee_z_m": float(obs.ee_pose[2]), "cup_z_m": float(obs.object_pose[2]),
        "grip_cmd_n": v["grip_cmd_n"], "force_mode": cmd is not None and cmd.open_width_m is None,
        "force_limited": bool(obs.force_limited), "measured_grip_n": obs.grip_force_n,
        "measured_fingers_n": [c.normal_force_n for c in obs.contacts],
        "grip_n": v["grip_n"], "true_fingers_n": [c.normal_force_n for c in felt],
        "in_contact_fingers": [bool(c.in_contact) for c in felt], "both_contact": v["both_contact"],
        "lifted": v["lifted"], "slip_m_s": v["slip_m_s"], "mass_kg": v["mass_kg"], "vision": v["vision"],
    }
    if percept.receptors_v is not None:
        row["volts"] = percept.receptors_v
    return row


def columns(rows: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Rows of :func:`tick_row` as one array per column, ticks along the first axis."""
    if not rows:
        raise RuntimeError("no ticks recorded")
    keys = rows[0].keys()
    bad = next((k for k, r in enumerate(rows) if r.keys() != keys), None)
    if bad is not None:
        raise RuntimeError(f"tick {bad} records columns {sorted(rows[bad])}, the first {sorted(keys)}")
    return {k: np.asarray([r[k] for r in rows]) for k in keys}


def record(ticks: Sequence[Tick]) -> dict[str, np.ndarray]:
    """``ticks`` as a record: :func:`tick_row`'s columns (their controllers' extras included), one array each."""
    return columns([tick_row(t) for t in ticks])


def execution_of(ticks: Sequence[Tick], task: TaskConfig, *, rest_z_m: float, **meta: Any) -> Execution:
    """``ticks`` as an :class:`forcelfd.judge.Execution` of ``task`` (``rest_z_m``: the object's centre standing on
    the table, m); the camera's states go with it where every tick read the camera."""
    arrays = columns([_base_row(t) for t in ticks])
    return execution_from(arrays, task, rest_z_m=rest_z_m, liftoff_t_s=ticks[-1].liftoff_t_s,
                          with_vision=all(t.percept.vision is not None for t in ticks), **meta)


def execution_from(arrays: Mapping[str, np.ndarray], task: TaskConfig, *, rest_z_m: float,
                   liftoff_t_s: float | None, with_vision: bool = False, **meta: Any) -> Execution:
    """A record's columns (:func:`record`) as the judge's :class:`forcelfd.judge.Execution`: the receptor outputs
    go with it where the record has them, the camera's states with ``with_vision``."""
    a = arrays
    extras = {"receptors_v": a["volts"]} if "volts" in a else {}
    if with_vision:
        extras["vision"] = np.asarray(a["vision"], dtype=np.float64)
    return Execution(
        t_s=a["t_s"], ee_pose=a["ee_pose"], object_pose=a["cup_pose"], desired_pose=a["desired_pose"],
        grip_cmd_n=np.repeat(np.asarray(a["grip_cmd_n"], dtype=np.float64)[:, None], a["true_fingers_n"].shape[1],
                             axis=1),
        grip_measured_n=a["measured_fingers_n"], grip_true_n=a["true_fingers_n"],
        in_contact=np.asarray(a["in_contact_fingers"], dtype=bool), force_mode=np.asarray(a["force_mode"], dtype=bool),
        object_mass_kg=a["mass_kg"],
        meta={"rest_z_m": float(rest_z_m), "liftoff_t_s": liftoff_t_s, "task": dataclasses.asdict(task), **meta},
        extras=extras)


# --- controllers every task uses ------------------------------------------------------------------


class MoveTo:
    """Move the hand from ``start`` (3,) m (default: where it is) to ``goal`` (6,) along a minimum-jerk path of
    ``duration_s`` (position; the orientation is the goal's throughout), the fingers open to ``width_m`` or
    gripping with ``grip_force_n`` (N, or a function of the last percept)."""

    def __init__(self, goal: np.ndarray, duration_s: float, dt_s: float, *, width_m: float | None = None,
                 grip_force_n: float | Callable[[Percept], float] = 0.0, start: np.ndarray | None = None,
                 name: str = "move", extras: dict | None = None) -> None:
        self._extras = dict(extras or {})
        self.goal = np.asarray(goal, dtype=np.float64)
        self.n = max(1, int(round(duration_s / dt_s)))
        self.width_m, self.grip, self.name = width_m, grip_force_n, name
        self.k = 0
        self.start = None if start is None else np.asarray(start, dtype=np.float64)[:3]

    def extras(self) -> dict:
        """The columns each of its ticks records (``extras`` given, a copy)."""
        return dict(self._extras)

    def command(self, percept: Percept) -> RobotCommand | None:
        if self.start is None:
            self.start = np.asarray(percept.ee_pose[:3], dtype=np.float64)
        if self.k >= self.n:
            return None
        self.k += 1
        w = minimum_jerk(self.k / self.n)
        pose = np.concatenate([self.start + w * (self.goal[:3] - self.start), self.goal[3:]])
        return _command(pose, self.width_m, self.grip, percept)


class Approach(MoveTo):
    """The hand from its start pose to ``goal`` with the fingers open (``width_m``), then ``rest_ticks`` ticks at
    the goal for the arm to come to rest; nothing if it is there already (within 1 mm)."""

    def __init__(self, goal: np.ndarray, duration_s: float, dt_s: float, width_m: float, rest_ticks: int = 20,
                 name: str = "approach") -> None:
        super().__init__(goal, duration_s, dt_s, width_m=width_m, name=name)
        self.rest_ticks = int(rest_ticks)

    def command(self, percept: Percept) -> RobotCommand | None:
        if self.start is None and np.linalg.norm(np.asarray(percept.ee_pose[:3]) - self.goal[:3]) < 1e-3:
            self.k = self.n + self.rest_ticks  # already there
        cmd = super().command(percept)
        if cmd is not None or self.k >= self.n + self.rest_ticks:
            return cmd
        self.k += 1
        return RobotCommand(pose=self.goal, open_width_m=self.width_m)


class HoldPose:
    """Hold the hand at ``pose`` for ``duration_s``, gripping with ``grip_force_n`` (a force, or a function of the
    percept) or the fingers at ``width_m``."""

    def __init__(self, pose: np.ndarray, duration_s: float, dt_s: float, *, width_m: float | None = None,
                 grip_force_n: float | Callable[[Percept], float] = 0.0, name: str = "hold") -> None:
        self.pose = np.asarray(pose, dtype=np.float64)
        self.n = int(round(duration_s / dt_s))
        self.width_m, self.grip, self.name = width_m, grip_force_n, name
        self.k = 0

    def command(self, percept: Percept) -> RobotCommand | None:
        if self.k >= self.n:
            return None
        self.k += 1
        return _command(self.pose, self.width_m, self.grip, percept)


def _command(pose: np.ndarray, width_m: float | None, grip, percept: Percept) -> RobotCommand:
    if width_m is not None:
        return RobotCommand(pose=pose, open_width_m=width_m)
    return RobotCommand(pose=pose, grip_force_n=float(grip(percept)) if callable(grip) else float(grip))
