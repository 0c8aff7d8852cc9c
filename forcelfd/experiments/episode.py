"""One grasp-carry-place episode: the one execution path of ``pickplace``, ``combined`` and ``compare``.

The motion is a learned trajectory in the robot's frame (GMR of the demonstrations, mapped by
:func:`forcelfd.experiments.frames.demo_to_robot`): an approach with the fingers open, then the
trajectory with the grip force-controlled while its desired force asks for contact (hysteresis on
``contact_force_n``) and the fingers position-controlled otherwise; once the trajectory is over the
hand opens (a GMR tail need not come down to zero force). The place is guarded: once the cup, lifted
off before, stands on the table again (not lifted, or its lowest rim point back at the table: a cup
tilted in the hand lands on its rim while its centre is still high), the gripper goes no lower (a
cup that slid down in the hand lands early, and pressing it into the table while the fingers slide
down it wedges it between them: 29 N held against a 6 N command, before the rim counted).

**Hold extension** (``combined``, ``compare``; ``pickplace`` runs the trajectory as learned). The
demonstrated carry is short (Lin et al.'s demonstrator carries for about half a second), too short
for water to be poured in. The trajectory therefore runs on its own clock: near the top of the carry
(the highest point of the desired path, where its vertical speed is zero) the clock slows to a stop
over ``clock_ramp_s`` (so the commanded velocity stays continuous), the gripper holds the cup there
until ``hold_s`` after lift-off (``task.duration_s``, the hold clock the robot pours the water on),
and the clock speeds up again to place and release. Every policy gets the same extension, so their
episodes differ only in the grip. A policy may also hold the clock where the lift starts until it is
ready (:meth:`GripPolicy.ready`): the Hebbian networks alone, like the arm in ``cup_water``, lift
once they stop raising the grip (at most ``grasp_wait_s``). The others, with a plan's
``lift_force_tolerance`` (Lin et al.'s force-gated lift), hold there until the measured grip reaches
the learned force within that fraction, and end the episode at the grasp if it has not after
``force_gate_s``.

**Grip policies** (the force per finger sent while force-controlled, capped at ``force_cap_n``):

- :class:`FixedGrip`: a constant force.
- :class:`DemonstratedGrip`: the trajectory's desired force (pure learning from demonstration).
- :class:`HebbianGrip`: Tada et al.'s networks after learning alone (``v = 0``, ``m = 0``): a light
  grip until both fingertips touch, then one increment per tick by ``sign(S^m)``.
- :class:`CombinedGrip`: the demonstrated force is the nominal grip; while the cup is carried (from
  lift-off until it is set down on the table) the networks raise a gain ``g >= 1`` on it: whenever
  ``S^m > 0`` the force goes one increment above the last command (``g`` follows). The gain is a
  ratchet: the demonstrated
  force already holds the cup with a human's margin, so the networks only ever add to it, and what a
  slip added stays (as the slip raises the held grip for good in Tada et al.'s fig. 9). This also
  keeps the grip at the networks' learned minimum where the demonstrated force of the empty cup falls
  (the descent, or a poor stretch of the regression). Once the cup stands on the table the gain
  freezes, so the grip follows the
  demonstrated profile, scaled, through the rest of the place and the release.

The episode's record converts to the ``pickplace`` execution log (:class:`ExecutionLog`, judged by
:func:`judge_execution`: lifted, placed, tracking) and to the ``cup_water`` trial record of the carry
(hold forces, slip, drop, slip reaction: ``CupWaterExperiment.hold_metrics``), so both parents' metric
definitions apply unchanged; :func:`episode_metrics` adds the episode's own (force-limit breaches, peak).

Imports go one way: this module uses ``cup_water``'s trial record; ``pickplace``, ``combined`` and
``compare`` use this module.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from forcelfd.engine import Engine, MoveTo, Percept, Tick, execution_from, minimum_jerk, record
from forcelfd.errors import DataError
from forcelfd.experiments.cup_water import TrialRecord
from forcelfd.judge import DropRule, Execution, judge_place
from forcelfd.learner import GripLearner
from forcelfd.robot import Robot, RobotCommand
from forcelfd.sources import ReceptorArray, ReceptorNodes
from forcelfd.task import TaskConfig
from forcelfd.types import Trajectory

__all__ = ["EpisodePlan", "EpisodeRecord", "ExecutionLog", "GripPolicy", "FixedGrip", "DemonstratedGrip",
           "HebbianGrip", "CombinedGrip", "POLICIES", "TrajectoryClock", "FollowTrajectory", "CarryWatch", "run_episode",
           "judge_execution",
           "carry_xy", "lift_gate_metrics", "episode_metrics", "held_and_placed", "episode_message"]

POLICIES = ("fixed", "lfd", "hebbian", "combined")
"""Names of the grip policies, in the order tables list them."""


@dataclasses.dataclass(frozen=True)
class EpisodePlan:
    """How an episode runs (times in s, forces in N per finger, widths in m).

    ``hold_s``: the hold at the top of the carry lasts until this long after lift-off; None runs the
    trajectory on its own clock with no hold (``pickplace``). ``lift_force_tolerance``: Lin et al.'s
    force-gated lift: the arm holds its pose where the lift starts until the measured grip reaches the
    learned force within this fraction (a policy with ``force_gated``); if it has not after
    ``force_gate_s``, the episode ends there (:attr:`EpisodeRecord.lift_gate`). None: no gate.
    ``still_grasp``: from closing on the cup until the lift starts the hand stays where it closed instead of
    following the learned path's wobble there (about a millimetre down and sideways in the GMR mean), which
    slides the fingertips over a cup that the table still holds: a real slip the tactile networks react to.
    """

    approach_s: float = 1.5
    contact_force_n: float = 0.25
    release_clearance_m: float = 0.02
    settle_s: float = 0.5
    hold_s: float | None = 6.0
    clock_ramp_s: float = 0.5
    force_cap_n: float = 18.0
    grasp_wait_s: float = 4.0
    lift_force_tolerance: float | None = None
    force_gate_s: float = 2.0
    still_grasp: bool = False


# --- grip policies ------------------------------------------------------------------------------


class GripPolicy:
    """A grip force per finger (N) for each force-controlled tick; ``last_`` holds what to record."""

    name = "policy"
    force_gated = True
    """Whether the lift waits for the measured grip to reach the learned force (:class:`EpisodePlan`)."""

    def start(self, seed: int) -> None:
        """Begin an episode."""
        self.last_ = {"S_p": 0.0, "S_m": 0.0, "gain": 1.0}

    tactile: ReceptorArray | None = None
    """The tactile sensor the policy reads (the engine reads it each tick into ``Percept.receptors_v``)."""

    def command(self, nominal_n: float, percept: Percept, carrying: bool) -> float:
        """The grip force (N per finger) to send, from the trajectory's ``nominal_n`` and the last tick's ``percept``
        (what the sensors give); ``carrying``: the controller's sensed estimate that the object is lifted off and
        not yet set down."""
        raise NotImplementedError

    def ready(self, t_s: float) -> bool:
        """Whether the lift may start at ``t_s`` (s); the trajectory waits at the grasp until then."""
        return True

    def describe(self, plan: EpisodePlan) -> str:
        """How this policy runs the episode under ``plan``, in a few words (the compare summary's
        ``configuration``)."""
        gate = (f"lift once the grip is within {100 * plan.lift_force_tolerance:.0f} % of the learned force"
                if self.force_gated and plan.lift_force_tolerance is not None else "")
        still = "hand still from closing to the lift" if plan.still_grasp else ""
        return "; ".join(x for x in (self.grip_text(), gate, still) if x)

    def grip_text(self) -> str:
        """What sets the grip force."""
        return self.name


class FixedGrip(GripPolicy):
    """A constant grip force whenever the trajectory asks for contact."""

    name = "fixed"

    def __init__(self, force_n: float) -> None:
        self.force_n = float(force_n)

    def command(self, nominal_n, percept, carrying):
        return self.force_n

    def grip_text(self) -> str:
        return f"{self.force_n:g} N whenever in contact"


class DemonstratedGrip(GripPolicy):
    """The demonstrated (GMR) grip force: learning from demonstration alone."""

    name = "lfd"

    def grip_text(self) -> str:
        return "the demonstrated (learned) force"

    def command(self, nominal_n, percept, carrying):
        return nominal_n


class HebbianGrip(GripPolicy):
    """Tada et al.'s networks after learning drive the grip alone (section IV-C).

    Parameters
    ----------
    learner
        A learned Hebbian grasp learner (``start_hold``, ``step``, ``grip_force``).
    nodes
        The receptor node transform fitted during learning (``strain``, ``pvdf``).
    tactile
        The tactile sensor (``reset``, ``read``).
    start_force_n : float
        Light grip the fingers close with until both have touched for ``touch_settle_s`` (N).
    touch_settle_s : float
        Both fingertips touching this long before the networks take over (s).
    dt_s : float
        The robot's control tick (s).
    """

    name = "hebbian"
    force_gated = False  # the networks time the lift: once they stop raising the grip

    def grip_text(self) -> str:
        return (f"the Hebbian networks after learning from {self.start_force_n:g} N (one increment a tick by "
                f"sign S^m), lift once they stop raising it")

    def __init__(self, learner: GripLearner, nodes: ReceptorNodes, tactile: ReceptorArray, start_force_n: float,
                 touch_settle_s: float, dt_s: float) -> None:
        self.learner, self.nodes, self.tactile = learner, nodes, tactile
        self.start_force_n, self.touch_settle_s, self.dt_s = float(start_force_n), float(touch_settle_s), dt_s

    def start(self, seed: int) -> None:
        super().start(seed)
        self.learner.start_hold()
        self._grip, self._touch_s, self._t_ready = self.start_force_n, 0.0, None

    def ready(self, t_s: float) -> bool:
        """As in ``cup_water``: 0.1 s after the networks first stopped raising the grip (``S^m <= 0``)."""
        return self._t_ready is not None and t_s - self._t_ready >= 0.1

    def _network(self, percept: Percept, active: bool) -> float | None:
        """Once both fingertips have settled on the cup and while ``active``, step the networks on the fingertip's
        reading (eqs. 1-7 with ``v = m = 0``) and return ``S^m``, else None."""
        volts = percept.receptors_v
        if volts is None:
            raise DataError(f"{self.name} grip policy: the percept carries no receptor outputs; the engine needs "
                            f"the tactile sensor (Engine(robot, tactile=...)) and sensing started")
        both = percept.touching
        self._touch_s = self._touch_s + self.dt_s if both or self._touch_s >= self.touch_settle_s else 0.0
        if not active or self._touch_s < self.touch_settle_s:
            self.last_ = {**self.last_, "S_p": 0.0, "S_m": 0.0}
            return None
        s_m = self.learner.step(self.nodes.strain(volts), self.nodes.pvdf(volts), 0.0, 0.0)
        self.last_ = {**self.last_, "S_p": self.learner.last_["S_p"], "S_m": s_m}
        return s_m

    def command(self, nominal_n, percept, carrying):
        s_m = self._network(percept, active=True)
        if s_m is not None:
            self._grip = self.learner.grip_force(self._grip, s_m)
            if s_m <= 0 and self._t_ready is None:
                self._t_ready = float(percept.t_s)
        return self._grip


class CombinedGrip(HebbianGrip):
    """The demonstrated grip as the nominal, with the networks adapting a gain on it while carrying."""

    name = "combined"
    force_gated = True  # the demonstration times the lift, once its force is reached

    def grip_text(self) -> str:
        return "the demonstrated force times a gain >= 1 the Hebbian networks raise while the cup is carried"

    def start(self, seed: int) -> None:
        super().start(seed)
        self._gain, self._last_n = 1.0, 0.0

    def ready(self, t_s: float) -> bool:
        return True  # the demonstration times the lift

    def command(self, nominal_n, percept, carrying):
        s_m = self._network(percept, active=carrying)
        force = self._gain * nominal_n
        if s_m is not None and s_m > 0 and nominal_n > 1e-6:
            # one increment up from the last command: where the demonstrated force falls (the descent, a
            # poor stretch of the regression) the networks hold the grip instead of following it down
            force = self.learner.grip_force(max(force, self._last_n), s_m)
            self._gain = max(self._gain, force / nominal_n)  # a ratchet: raised for good, never below 1
            force = self._gain * nominal_n
        self._last_n = force
        self.last_["gain"] = self._gain
        return force


# --- the episode ------------------------------------------------------------------------------------


@dataclasses.dataclass
class ExecutionLog:
    """What the robot did, tick by tick (arrays of equal length): ``pickplace``'s record of an execution."""

    t_s: np.ndarray
    desired_pose: np.ndarray       # (T, 6)
    ee_pose: np.ndarray            # (T, 6)
    cup_pose: np.ndarray           # (T, 6)
    desired_grip_n: np.ndarray     # (T,) per finger
    measured_grip_n: np.ndarray    # (T,) mean fingertip normal force, sensor noise included
    true_grip_n: np.ndarray        # (T,) mean fingertip normal force, simulation ground truth
    both_contact: np.ndarray       # (T,) bool
    force_mode: np.ndarray         # (T,) bool: grip force-controlled (else fingers position-controlled)
    force_limited: np.ndarray      # (T,) bool

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclasses.dataclass
class EpisodeRecord:
    """One episode, tick by tick (arrays of equal length), and its landmarks.

    ``arrays``: ``t_s``, ``desired_pose``, ``ee_pose``, ``cup_pose`` (T, 6), ``nominal_grip_n`` (the
    trajectory's desired force while force-controlled, else 0), ``grip_cmd_n`` (force sent),
    ``measured_grip_n`` (the backend's sensed mean normal force), ``grip_n`` (true mean normal force),
    ``both_contact``, ``force_mode``, ``force_limited``, ``lifted``, ``slip_m_s``, ``mass_kg``,
    ``ee_z_m``, ``cup_z_m``, ``S_p``, ``S_m``, ``gain``, ``clock_s`` (trajectory time), ``vision``
    (the camera's state, 0 without a camera). ``n_approach``: ticks of the approach;
    ``hold_end``: first tick after the hold at the top of the carry; ``liftoff_t_s``: the robot's
    lift-off time (None if never); ``lift_gate``: the force-gated lift, if the plan has one
    (``target_n``: the learned force the grip had to reach within the tolerance, ``force_n``: the measured
    grip when the lift started or the gate gave up, ``waited_s``: the time held at the grasp for it,
    ``timed_out``: the grip never got there and the episode ended at the grasp).
    """

    arrays: dict[str, np.ndarray]
    n_approach: int
    hold_end: int
    liftoff_t_s: float | None
    policy: str
    lift_gate: dict[str, Any] | None = None
    rest_z_m: float = 0.0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def execution(self, task: TaskConfig, **meta: Any) -> Execution:
        """The episode's saved execution (:class:`forcelfd.judge.Execution`, what the judge reads; ``meta``: more
        of what a later judge needs, e.g. the place target)."""
        return execution_from(self.arrays, task, rest_z_m=self.rest_z_m, liftoff_t_s=self.liftoff_t_s,
                              policy=self.policy, **meta)

    def execution_log(self) -> ExecutionLog:
        """The ``pickplace`` execution log of this episode (desired grip = the demonstrated force)."""
        a = self.arrays
        return ExecutionLog(a["t_s"], a["desired_pose"], a["ee_pose"], a["cup_pose"], a["nominal_grip_n"],
                            a["measured_grip_n"], a["grip_n"], a["both_contact"], a["force_mode"],
                            a["force_limited"])

    def carry(self) -> TrialRecord:
        """The ``cup_water`` record of the episode up to the end of the hold (grasp, lift, carry, pour)."""
        keys = ("t_s", "grip_n", "grip_cmd_n", "slip_m_s", "ee_z_m", "cup_z_m", "ee_pose", "cup_pose", "lifted",
                "both_contact", "S_p", "S_m", "mass_kg")
        return TrialRecord({k: self.arrays[k][: self.hold_end] for k in keys})


def run_episode(robot: Robot, task: TaskConfig, rtraj: Trajectory, policy: GripPolicy, plan: EpisodePlan,
                seed: int, camera: Any = None, progress: Callable[..., Iterable] | None = None,
                on_tick: Callable[[Tick], None] | None = None) -> EpisodeRecord:
    """Reset ``robot`` on ``task`` through an :class:`forcelfd.engine.Engine` (the policy's tactile sensor and
    ``camera`` read every tick) and execute ``rtraj`` with ``policy``'s grip: the approach
    (:class:`forcelfd.engine.MoveTo`, fingers open), then :class:`FollowTrajectory`; see the module doc.

    ``progress``: e.g. :meth:`forcelfd.runner.RunContext.progress`, to show the ticks as they run.
    ``on_tick``: an engine hook called with every tick (approach included), e.g. :func:`forcelfd.video.film`.

    Raises
    ------
    DataError
        If the policy produces a non-finite grip force (nothing is sent to the robot).
    """
    engine = Engine(robot, tactile=policy.tactile, camera=camera, on_tick=[] if on_tick is None else [on_tick])
    engine.reset(task, int(seed))
    engine.start_sensing(int(seed))
    policy.start(int(seed))
    dt = float(robot.control_dt_s)
    first = rtraj.pose[0]
    engine.run(MoveTo(first, plan.approach_s, dt, width_m=robot.open_width_m(task), name="approach",
                      extras=_IDLE))
    n_app = len(engine.ticks)
    follow = FollowTrajectory(rtraj, plan, policy, task, robot.open_width_m(task), dt, n_before=n_app)
    engine.run(follow, progress=progress, total=follow.clock.expected_ticks())
    arrays = record(engine.ticks)
    clock = follow.clock
    hold_end = clock.hold_end if clock.hold_end is not None else len(arrays["t_s"])
    gate = follow.gate
    if gate is not None:
        gate.pop("t0_s")
    return EpisodeRecord(arrays, n_app, hold_end, engine.liftoff_t_s, policy.name, gate, engine.rest_z_m)


_IDLE = {"nominal_grip_n": 0.0, "S_p": 0.0, "S_m": 0.0, "gain": 1.0, "clock_s": 0.0, "carrying": False}
"""The extras of a tick before the trajectory starts (the approach)."""


class FollowTrajectory:
    """The controller of an episode after the approach: the learned trajectory on its clock with the grip policy,
    the force-gated lift, the hold and the guarded place (the module doc). It reads only the percept (the
    fingertip sensors, the hand's pose, the receptors): its lift-off and set-down are the sensed ones of a
    :class:`CarryWatch`, and the hold lasts ``plan.hold_s`` after that sensed lift-off."""

    name = "trajectory"

    def __init__(self, rtraj: Trajectory, plan: EpisodePlan, policy: GripPolicy, task: TaskConfig, open_w: float,
                 dt: float, n_before: int = 0) -> None:
        self.plan, self.policy, self.dt = plan, policy, dt
        self.n_ticks = n_before  # ticks of the record so far (the approach's included): EpisodeRecord.hold_end
        self.clock = TrajectoryClock(rtraj, plan, dt)
        self.open_w = open_w
        self.release_w = 2.0 * (task.object.radius_m + plan.release_clearance_m)
        self.gated = plan.lift_force_tolerance is not None and policy.force_gated
        self.watch = CarryWatch(dt)
        self.grasp_pose: np.ndarray | None = None
        self.still_offset = np.zeros(6)
        self.gate: dict[str, Any] | None = None
        self.force_mode = self.held = self.stop = False
        self.floor_z: float | None = None  # once the cup is set down, the gripper lowers no further
        self._extras = dict(_IDLE)

    def command(self, percept: Percept) -> RobotCommand | None:
        clock, plan = self.clock, self.plan
        if self.stop or clock.done:
            return None
        pose, nominal = clock.desired()
        if plan.still_grasp and self.held:
            pose, self.grasp_pose, self.still_offset = _still_grasp(pose, self.grasp_pose, self.still_offset, clock)
        watch = self.watch
        if self.floor_z is None and watch.set_down_t_s is not None:
            self.floor_z = float(percept.ee_pose[2])
        if self.floor_z is not None and pose[2] < self.floor_z:
            pose = pose.copy()
            pose[2] = self.floor_z
        # selection of the grip subspace with hysteresis, as in pickplace; once the trajectory is over
        # the hand opens (a GMR tail need not reach zero force)
        self.force_mode = nominal >= (0.5 if self.force_mode else 1.0) * plan.contact_force_n and not clock.finished
        self.held |= self.force_mode
        policy = self.policy
        if self.force_mode:
            grip = policy.command(nominal, percept, watch.carrying)
            if not math.isfinite(grip):
                raise DataError(f"{policy.name} grip policy: non-finite grip force {grip!r} at t = {percept.t_s:.3f} s "
                                f"(nominal {nominal:.3f} N); nothing was sent to the robot")
            grip = min(max(grip, 0.0), plan.force_cap_n)
            cmd = RobotCommand(pose=pose, grip_force_n=grip)
        else:
            grip = 0.0
            cmd = RobotCommand(pose=pose, open_width_m=self.release_w if self.held else self.open_w)
        last = policy.last_
        self._extras = {"nominal_grip_n": nominal if self.force_mode else 0.0, "S_p": last["S_p"],
                        "S_m": last["S_m"], "gain": last["gain"], "clock_s": clock.t_s, "carrying": watch.carrying}
        return cmd

    def extras(self) -> dict[str, Any]:
        return self._extras

    def observe(self, percept: Percept) -> None:
        clock, plan = self.clock, self.plan
        self.watch.update(percept, lifting=clock.lift_released, descending=clock.descending)
        reached = True
        if self.gated and clock.at_lift:  # Lin et al.: hold the pose until the learned force is reached
            nominal = self._extras["nominal_grip_n"]
            reached = percept.grip_force_n >= (1.0 - plan.lift_force_tolerance) * nominal
            gate = self.gate = self.gate or {"target_n": nominal, "t0_s": float(percept.t_s)}
            gate.update(force_n=float(percept.grip_force_n), waited_s=float(percept.t_s) - gate["t0_s"],
                        timed_out=False)
            if not reached and gate["waited_s"] >= plan.force_gate_s - 1e-9:
                gate["timed_out"] = True
                self.stop = True
                return
        self.n_ticks += 1
        clock.tick(percept.t_s, self.watch.liftoff_t_s, self.n_ticks, self.policy.ready(percept.t_s) and reached,
                   can_time_out=not self.gated)


def _still_grasp(pose: np.ndarray, grasp_pose: np.ndarray | None, offset: np.ndarray, clock: TrajectoryClock
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose to command with the hand kept where it closed on the cup (``EpisodePlan.still_grasp``).

    Until the lift starts the hand stays at ``grasp_pose`` (the learned path's wobble there, about a
    millimetre down and sideways, would slide the fingertips over a cup the table holds); from the lift on the
    learned path resumes with the difference faded out over ``clock_ramp_s`` of trajectory time (minimum jerk),
    so the hand never jumps. Returns the pose, the grasp pose kept and that difference (6,)."""
    if clock.t_s <= clock.t_lift:
        grasp_pose = pose if grasp_pose is None else grasp_pose
        return grasp_pose, grasp_pose, grasp_pose - pose
    ramp = max(clock.plan.clock_ramp_s, clock.dt)
    s = min((clock.t_s - clock.t_lift) / ramp, 1.0)
    return pose + offset * (1.0 - minimum_jerk(s)), grasp_pose, offset


class TrajectoryClock:
    """The trajectory's clock: runs, slows to a stop at the top of the carry, holds, speeds up again."""

    def __init__(self, rtraj: Trajectory, plan: EpisodePlan, dt: float) -> None:
        self.rtraj, self.plan, self.dt = rtraj, plan, dt
        self.t_s, self.rate = 0.0, 1.0
        i_top = int(np.argmax(rtraj.pose[:, 2]))
        self.t_top = float(rtraj.t_s[i_top])
        # where the lift starts: the path first rises 2 mm above its lowest point before the top
        z = rtraj.pose[: i_top + 1, 2]
        low = int(np.argmin(z))
        rise = np.flatnonzero(z[low:] > z[low] + 0.002)
        self.t_lift = float(rtraj.t_s[low + rise[0]]) if rise.size else 0.0
        self._wait_t0: float | None = None
        self.lift_released = False
        self.t_end = float(rtraj.t_s[-1]) + plan.settle_s
        self.state = "run"  # run -> slow -> hold -> resume -> run
        self.hold_end: int | None = None

    @property
    def at_lift(self) -> bool:
        """Held where the lift starts, waiting for the policy (the path is at rest there)."""
        return not self.lift_released and self.t_s >= self.t_lift

    @property
    def descending(self) -> bool:
        """Past the top of the carry and its hold: the path goes down to the place."""
        return self.t_s > self.t_top and (self.plan.hold_s is None or self.hold_end is not None)

    @property
    def done(self) -> bool:
        """Past the trajectory and the settling time after it."""
        return self.t_s > self.t_end

    def expected_ticks(self) -> int:
        """Ticks the episode takes without waits: the trajectory, the settling and the hold (if any)."""
        return int(math.ceil(self.t_end / self.dt)) + int(math.ceil((self.plan.hold_s or 0.0) / self.dt))

    @property
    def finished(self) -> bool:
        """Past the trajectory's last sample."""
        return self.t_s > float(self.rtraj.t_s[-1])

    def desired(self) -> tuple[np.ndarray, float]:
        pose, force = self.rtraj.at(min(self.t_s, float(self.rtraj.t_s[-1])))
        return pose, max(float(force[0]), 0.0)

    def tick(self, t_now: float, liftoff: float | None, n_rows: int, ready: bool = True,
             can_time_out: bool = True) -> None:
        """Advance one tick at ``t_now`` (s); at the lift's start wait until ``ready`` (or, if
        ``can_time_out``, ``grasp_wait_s``)."""
        ramp = self.plan.clock_ramp_s
        step = self.dt / ramp if ramp > 0 else 1.0
        if self.at_lift:
            self._wait_t0 = t_now if self._wait_t0 is None else self._wait_t0
            if ready or (can_time_out and t_now - self._wait_t0 >= self.plan.grasp_wait_s):
                self.lift_released = True
            else:
                return
        if self.plan.hold_s is None:  # no hold extension: the trajectory's own clock
            self.t_s += self.dt
            return
        if self.state == "run" and self.hold_end is None and self.t_s >= self.t_top - 0.5 * ramp:
            self.state = "slow"
        if self.state == "slow":
            self.rate = max(0.0, self.rate - step)
            if self.rate == 0.0:
                self.state = "hold"
        if self.state == "hold":
            # hold until hold_s after lift-off (the pour's clock); without a lift-off there is nothing to hold
            if liftoff is None or t_now - liftoff >= self.plan.hold_s - 1e-9:
                self.state, self.hold_end = "resume", n_rows
        if self.state == "resume":
            self.rate = min(1.0, self.rate + step)
            if self.rate == 1.0:
                self.state = "run"
        self.t_s += self.rate * self.dt


class CarryWatch:
    """The carry as the robot's own sensors see it (no simulator truth): when the object came off the table
    and when it was set down again.

    Lifted off: the hand has risen ``liftoff_m`` above where the lift started with both fingertip sensors
    touching and the object sticking to them (their slip speed under ``stick_m_s``: fingers that slide up a cup
    the table still holds have not lifted it). Set down, on the way down (``descending``): the hand is back within
    ``liftoff_m`` of where it lifted the object from (the object about to stand where it stood), or the load the
    fingers carry (the fingertip sensors' summed tangential force, its mean over ``window_s``) falls below
    ``setdown_fraction`` of the largest it reached since the lift-off (at least ``min_load_n``): the table has
    taken the weight early, an object that slid down in the hand. Times in s, forces in N, heights in m.
    """

    def __init__(self, dt_s: float, liftoff_m: float = 0.002, setdown_fraction: float = 0.5, window_s: float = 0.05,
                 min_load_n: float = 0.3, stick_m_s: float = 0.005) -> None:
        self.liftoff_m, self.fraction, self.min_load_n = liftoff_m, setdown_fraction, min_load_n
        self.stick_m_s = stick_m_s
        self.n = max(1, int(round(window_s / dt_s)))
        self.lift_z: float | None = None
        self.liftoff_t_s: float | None = None
        self.set_down_t_s: float | None = None
        self._loads: list[float] = []
        self._peak = 0.0

    @property
    def carrying(self) -> bool:
        """Lifted off and not yet set down."""
        return self.liftoff_t_s is not None and self.set_down_t_s is None

    def update(self, percept: Percept, lifting: bool, descending: bool) -> None:
        """After a tick: ``lifting``: the planned lift has started; ``descending``: the planned path goes down
        to the place (a load drop before that, a pull on the object, is no set-down)."""
        z = float(percept.ee_pose[2])
        if not lifting:
            self.lift_z = z
            return
        if self.liftoff_t_s is None:
            if (self.lift_z is not None and z - self.lift_z >= self.liftoff_m and percept.touching
                    and percept.slip_velocity_m_s < self.stick_m_s):
                self.liftoff_t_s = float(percept.t_s)
            return
        if self.set_down_t_s is not None:
            return
        self._loads.append(sum(c.tangential_force_n for c in percept.contacts))
        load = sum(self._loads[-self.n:]) / min(self.n, len(self._loads))
        self._peak = max(self._peak, load)
        low = z - self.lift_z <= self.liftoff_m  # the hand back where it lifted the object from
        if descending and (low or (self._peak >= self.min_load_n and load < self.fraction * self._peak)):
            self.set_down_t_s = float(percept.t_s)


# --- metrics --------------------------------------------------------------------------------------


def judge_execution(run: ExecutionLog, execution: Execution, target_xy: np.ndarray, *, lift_m: float,
                    place_tolerance_m: float, grip_force_limit_n: float, task: TaskConfig,
                    rule: DropRule = DropRule()) -> dict[str, Any]:
    """Lifted, dropped, placed and force-tracking metrics of one execution (``pickplace``'s definitions).

    Placing is the core judge's (:func:`forcelfd.judge.judge_place` of ``execution``): lifted (rose
    ``lift_m``), ``dropped`` (the object left the hand or slid out of it in the air, ``drop_t_s``,
    ``drop_reason``), ``carry_slip_mm``, and ``placed``: lifted, not dropped, and at the end within
    ``place_tolerance_m`` of ``target_xy`` (2,) m (the task's place; ``place_error_m`` is measured from it,
    ``place_target_xy_m`` reports it), upright, on the table and released. Also whether the grip crushed the
    object (``crushed``, ``crush_t_s``: :meth:`forcelfd.task.TaskConfig.crush_metrics` of the true grip force)
    and ``crush_force_n`` (the object's crush limit, None without); ``grip_force_limit_n``: the robot's limit
    (N per finger), reported.
    """
    placing = judge_place(execution, task, target_xy, lift_m=lift_m, place_tolerance_m=place_tolerance_m, rule=rule)
    held = run.both_contact & run.force_mode
    err_true = run.true_grip_n[held] - run.desired_grip_n[held]
    err_meas = run.measured_grip_n[held] - run.desired_grip_n[held]
    peak = float(run.desired_grip_n.max()) if run.desired_grip_n.size else 0.0
    rms = float(np.sqrt(np.mean(err_true**2))) if err_true.size else None
    crush = {**task.crush_metrics(run.t_s, run.true_grip_n), "crush_force_n": task.object.crush_force_n}
    return {
        **placing,
        "tracking_force_rms_n": rms,
        "tracking_force_rms_sensor_n": float(np.sqrt(np.mean(err_meas**2))) if err_meas.size else None,
        "tracking_force_rms_pct_peak": 100.0 * rms / peak if rms is not None and peak > 0 else None,
        "peak_desired_grip_n": peak, "force_limit_hits": int(run.force_limited.sum()),
        "robot_sim_s": float(run.t_s[-1]) if run.t_s.size else 0.0,
        "grip_force_limit_n": grip_force_limit_n, **crush,
    }


def carry_xy(rtraj: Trajectory) -> np.ndarray:
    """Horizontal displacement (m) of the gripper between grasp (first force peak half-rise) and release."""
    f = rtraj.force_n[:, 0]
    on = np.flatnonzero(f >= 0.5 * f.max())
    if on.size == 0:
        return np.zeros(2)
    return rtraj.pose[on[-1], :2] - rtraj.pose[on[0], :2]


def lift_gate_metrics(rec: EpisodeRecord) -> dict[str, Any]:
    """The force-gated lift's metrics (``lift_gate_*``: target and reached force in N, wait in s, timed out);
    empty without a gate."""
    g = rec.lift_gate
    if g is None:
        return {}
    return {"lift_gate_target_n": g["target_n"], "lift_gate_force_n": g["force_n"], "lift_gate_wait_s": g["waited_s"],
            "lift_gate_timed_out": g["timed_out"]}


def episode_metrics(rec: EpisodeRecord, task: TaskConfig, *, placing: dict[str, Any], held: dict[str, Any],
                    grip_force_limit_n: float) -> dict[str, Any]:
    """Metrics of one episode: ``placing`` (:func:`judge_execution` of ``rec.execution_log()``), ``held``
    (``CupWaterExperiment.hold_metrics`` of ``rec.carry()``: its ``success`` and ``lifted`` are dropped,
    pickplace's ``lifted`` counts, and the drop is pickplace's judge's, of the whole execution, set-down
    included) and the episode's own, below.

    ``tracking_force_rms_n`` is the true grip force against the demonstrated (GMR) force over the
    force-controlled contact of the whole episode (pickplace's definition);
    ``tracking_force_rms_before_water_n`` the same up to the start of the pour (all of it without
    water). ``force_limit_breaches``: ticks whose measured grip force, held over 0.1 s (its running
    mean), exceeds the robot's limit: a squeeze beyond the limit; ``force_limit_spikes``: ticks whose
    raw measured force does (single-tick contact transients of the simulation, e.g. a stick-slip
    event or an impact, can exceed any commanded force); ``force_limit_hits``: ticks the robot clamped
    a command; ``max_grip_n``: the largest raw measured grip force (N).
    ``peak_force_ratio``: the largest true grip force of the episode (its 0.1 s running mean: a
    single-tick contact transient is no squeeze) over the analytic minimum for the cup with all its
    water. ``crushed`` / ``crush_t_s``: the object crushed over the whole episode (the true grip force
    against ``task.object.crush_force_n``, :meth:`forcelfd.task.TaskConfig.crush_metrics`), with a
    ``message`` when it was.
    """
    m = dict(placing)
    m.update({k: v for k, v in held.items()
              if k not in ("success", "lifted", "crushed", "crush_t_s", "message", "dropped", "drop_t_s")})
    m["dropped"] = bool(placing.get("dropped") or held.get("dropped"))  # out of the hand in the carry, or after
    m.update(lift_gate_metrics(rec))
    a = rec.arrays
    contact = a["both_contact"] & a["force_mode"]
    before = contact.copy()
    if task.water.mass_kg > 0 and rec.liftoff_t_s is not None:
        before &= a["t_s"] < rec.liftoff_t_s + task.water.start_s
    err = a["grip_n"][before] - a["nominal_grip_n"][before]
    m["tracking_force_rms_before_water_n"] = float(np.sqrt(np.mean(err**2))) if err.size else None
    held_n = _running_mean(a["t_s"], a["measured_grip_n"])
    m["force_limit_breaches"] = int((held_n > grip_force_limit_n).sum())
    m["force_limit_spikes"] = int((a["measured_grip_n"] > grip_force_limit_n).sum())
    m["max_held_grip_n"] = float(held_n.max()) if held_n.size else 0.0
    m["max_grip_n"] = float(a["measured_grip_n"].max())
    m["peak_force_ratio"] = float(_peak(a["t_s"], a["grip_n"]) / task.min_grip_force_n(with_water=True))
    m["max_grip_cmd_n"] = float(a["grip_cmd_n"].max())
    m["final_gain"] = float(a["gain"][-1])
    m.update(task.crush_metrics(a["t_s"], a["grip_n"]), crush_force_n=task.object.crush_force_n)
    if m["crushed"]:
        m["message"] = task.crush_message(m["crush_t_s"], _peak(a["t_s"], a["grip_n"]))
    m["policy"] = rec.policy
    return m


def _running_mean(t_s: np.ndarray, force_n: np.ndarray, window_s: float = 0.1) -> np.ndarray:
    """Running means of ``force_n`` over ``window_s`` (N), one per full window."""
    if force_n.size == 0:
        return force_n
    dt = float(np.median(np.diff(t_s))) if t_s.size > 1 else window_s
    n = max(1, min(force_n.size, int(round(window_s / dt))))
    return np.convolve(force_n, np.full(n, 1.0 / n), mode="valid")


def _peak(t_s: np.ndarray, force_n: np.ndarray, window_s: float = 0.1) -> float:
    """Largest running mean of ``force_n`` over ``window_s`` (N)."""
    held = _running_mean(t_s, force_n, window_s)
    return float(held.max()) if held.size else 0.0


def episode_message(m: dict[str, Any], task: TaskConfig, *, max_force_ratio: float, max_slip_mm: float) -> str:
    """Why an episode did not succeed (:func:`held_and_placed`), in one sentence: the first rule it broke."""
    if m.get("crushed"):
        return m.get("message") or task.crush_message(m.get("crush_t_s"))
    if m.get("lift_gate_timed_out"):
        return (f"the grip reached only {m['lift_gate_force_n']:.2f} N of the learned {m['lift_gate_target_n']:.2f} N "
                f"at the grasp, so the arm did not lift")
    if not m.get("lifted"):
        return "the cup was not lifted"
    if m.get("dropped"):
        when = f" at t = {m['drop_t_s']:.2f} s" if m.get("drop_t_s") is not None else ""
        why = f": it {m['drop_reason']}" if m.get("drop_reason") else ""
        return f"the cup was dropped{when}{why}"
    if not m.get("placed"):
        return (f"the cup was carried but not placed within the tolerance of the target ("
                f"{1000 * (m.get('place_error_m') or 0):.0f} mm away)")
    if m.get("force_limit_hits") or m.get("force_limit_breaches"):
        return (f"the grip met the robot's force limit ({m.get('force_limit_hits') or 0} clamped ticks, "
                f"{m.get('force_limit_breaches') or 0} held above it)")
    if m.get("slip_mm") is None or m["slip_mm"] >= max_slip_mm:
        return f"the cup slid {m.get('slip_mm') or 0:.1f} mm in the hand, the bound is {max_slip_mm:g} mm"
    ratios = {"before the water": m.get("hold_force_ratio"), "after the water": m.get("hold_force_after_water_ratio"),
              "at its peak": m.get("peak_force_ratio")}
    worst = max(((k, r) for k, r in ratios.items() if r is not None), key=lambda kv: kv[1], default=None)
    if worst is not None and worst[1] > max_force_ratio:
        return (f"the grip was not gentle: {worst[1]:.2f}x the least force that holds the cup {worst[0]}, the bound "
                f"is {max_force_ratio:g}x")
    return "the episode missed a target"


def held_and_placed(m: dict[str, Any], *, max_force_ratio: float, max_slip_mm: float) -> bool:
    """Success of an episode: lifted, carried through the pour without a drop, placed and released, the
    object not crushed, the slip under ``max_slip_mm``, no force-limit hit or breach, and a gentle grip: the hold force (before
    and after the water) and the episode's peak force at most ``max_force_ratio`` times the analytic
    minimum (the peak against the cup with all its water)."""
    ratios = [m.get("hold_force_ratio"), m.get("hold_force_after_water_ratio"), m.get("peak_force_ratio")]
    return bool(m.get("lifted") and m.get("placed") and not m.get("dropped") and not m.get("lift_gate_timed_out")
                and not m.get("crushed")
                and m.get("slip_mm") is not None and m["slip_mm"] < max_slip_mm
                and not m.get("force_limit_hits") and not m.get("force_limit_breaches")
                and all(r is None or r <= max_force_ratio for r in ratios))

