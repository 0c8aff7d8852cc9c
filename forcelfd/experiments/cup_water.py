"""The ``cup_water`` experiment: Tada, Hosoda & Asada end to end.

1. **Learning** (section IV-B). Each trial starts with the hand low on the cup, fingers not
   touching. The fingers close with a light force; once both touch, the grip force rises regardless
   of the motor network (``m = +1``) while the arm lifts at constant speed: exponentially (the same
   relative rate for any cup) until the camera sees the pick-up, then slowly, for longer than the
   fingers slid (the paper: more ticks of success than of failure, so ``w^v`` comes out positive).
   The fingers slide up the cup until the force is enough, then the cup rises with the hand.
   The soft fingertip and the camera are recorded; after the trial the learner
   replays it tick by tick (eqs. 1-7, ``m = +1`` while the force is raised). After the first trial the
   receptors are selected (designer rule or automatic) and the node transform is fitted. Trials
   repeat until the strain-vision weights converge.
2. **Hold after learning** (section IV-C), on the task with its water. The fingertips touch the cup
   at the beginning (the networks take over once both touch); from then on the grip force moves one
   increment per tick by the sign of the motor output, with ``v = 0`` and ``m = 0`` (the camera is
   recorded only), while eqs. 4-5 keep updating the weights. The arm lifts the cup once the network
   stops raising the grip and holds it for ``task.duration_s`` after lift-off; the robot pours the
   water ``task.water.start_s`` after lift-off. ``conf/experiment/cup_water.yaml`` runs the robot preset
   ``panda_reflex`` (``conf/robot/panda_reflex.yaml``: the grip loop at the control rate with its actuator lag
   compensated): the grip then follows each increment within a tick or two, where
   the 50 Hz loop behind a 25 ms actuator took about four; with that lag a 0.1 kg cup slid up to
   3.1-4.6 mm (seeds 0 and 1) at the pour's first impact (0.3 N, 30 % of its weight) before the reflex
   caught it (``bench/cup_water_grid.py robot=panda``).

Plugins come from the registry: ``ctx.build("robot")``, ``ctx.build("sensor")`` (the tactile
sensor), ``ctx.build("sensor", experiment.vision)`` (the camera, a second sensor) and
``ctx.build("learner")``, all built and checked against their protocols before the first stage
(:class:`forcelfd.robot.Robot`, :class:`forcelfd.sources.ReceptorArray`,
:class:`forcelfd.sources.VisionSensor`, :class:`forcelfd.learner.GripLearner`). The fingertip feels
:meth:`forcelfd.robot.Robot.felt_contacts` (the physical contact state, without the force sensor's noise).
Every trial runs on one :class:`forcelfd.engine.Engine` (the scene pours the water on its lift-off clock; the
engine reads the fingertip and the camera each tick once the hand is at the grasp).

Public stages, shared with ``combined``, ``compare`` and the Gymnasium environment:
:meth:`CupWaterExperiment.learn` (the learning lifts), :meth:`~CupWaterExperiment.hold` (the hold after
learning), :meth:`~CupWaterExperiment.hold_metrics` and its :meth:`~CupWaterExperiment.slip_reactions`; one
trial's pieces :meth:`~CupWaterExperiment.start_trial` (reset and approach, returning the trial's
:class:`TrialController`, which reads only the percept: what the sensors give), its
:meth:`~CupWaterExperiment.plan_tick` and the hold's end on the task's clock, :meth:`~CupWaterExperiment.hold_over`.
:meth:`~CupWaterExperiment.cached_learning` is :meth:`~CupWaterExperiment.learn` shared by a sweep's jobs
(``cache_dir``, :mod:`forcelfd.experiments.products`): the learning lifts use the empty cup, so the jobs of a
water sweep learn the same, and all but the first replay its recorded trials.

Metrics (DESIGN section 6): ``trials_to_converge``, ``hold_force_n`` (mean grip force over
``force_window_s`` before the pour), ``min_hold_force_n`` (m·g/(2μ)), ``hold_force_after_water_n``
(the last ``force_window_s`` of the hold), ``min_hold_force_after_water_n``, ``slip_mm`` (largest
slide of the cup relative to the hand after lift-off), ``dropped``. Reactions to a slip, all from the
**slip onset** (the first tick after the pour starts from which the true slip speed stays above
``slip_onset_m_s`` for at least ``slip_min_s``), in ms, null when nothing slips:

- ``slip_reaction_ms`` (the reflex latency, the number to compare with the human grip reflex of
  about 70 ms): onset to the first rise of the *true finger force*, i.e. the first tick at which the
  grip force stands ``reaction_rise_frac`` of its onset value above its lowest value since the onset
  (it may go on falling for a few ticks before the hand responds);
- ``slip_command_ms``: onset to the first grip *command* raised because the PVDF-vision node reported
  the slip (``S^p < 0``): the network's detection latency, one control tick when the PVDF fires at once;
- ``slip_force_rise_ms``: onset to the true grip force exceeding its maximum over the
  ``reaction_band_s`` before the onset (the grip is then tighter than before the slip, chatter
  included);
- ``slip_reaction_max_ms``: the largest ``slip_reaction_ms``-type latency over every slip onset after
  lift-off (a slip as above after at least ``reaction_band_s`` without one).

``crushed`` / ``crush_t_s``: the hold's true grip force stood above the object's crush limit
(``task.object.crush_force_n``) for longer than ``task.object.crush_window_s``
(:meth:`forcelfd.task.TaskConfig.crush_metrics`; a ``message`` says so).

``success``: converged within 5 trials, hold force 1.0-1.3x the minimum before and after the
water, no drop, not crushed, ``slip_mm`` < 3 and ``slip_reaction_ms`` < 60.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Iterable
from typing import Any, Literal

import numpy as np

from forcelfd.contracts import call, require
from forcelfd.engine import Approach, Engine, Percept, Tick, minimum_jerk, record
from forcelfd.errors import ConfigError
from forcelfd.experiments.products import cached, product_key
from forcelfd.io import load_arrays, save_arrays
from forcelfd.judge import DropRule, drop_verdict, slide_m
from forcelfd.learner import GripLearner
from forcelfd.params import param, to_plain
from forcelfd.registry import register
from forcelfd.robot import Robot, RobotCommand
from forcelfd.runner import RunContext
from forcelfd.sources import ReceptorArray, ReceptorNodes, VisionSensor
from forcelfd.task import G_M_S2, TaskConfig
from forcelfd.video import film as film_hook
from forcelfd.video import optional_recorder, require_renderable

__all__ = ["CupWaterExperiment", "TrialController", "HoldClock", "TrialRecord", "dry", "learn_from_trial", "trial_arrays",
           "trials_of",
           "replay_learning", "check_plugins",
           "check_robot", "hold_forces", "min_force_curve", "missed_targets"]

log = logging.getLogger("forcelfd")


@dataclasses.dataclass
class TrialRecord:
    """One trial, tick by tick (arrays of length T unless noted).

    Attributes: ``t_s`` (s since reset), ``volts`` (T, R) receptor outputs (V), ``vision`` (+1/0/-1),
    ``motor`` (m: +1 while the force is raised in learning, else 0), ``grip_cmd_n`` (desired grip
    force sent, N), ``grip_n`` (true mean normal force, N), ``slip_m_s`` (largest true slip speed),
    ``ee_z_m``, ``cup_z_m`` (heights, m), ``ee_pose``, ``cup_pose`` (T, 6; m, rad), ``lifted`` (bool), ``phase``
    (0 close, 1 lift, 2 hold), ``both_contact`` (both fingertips truly touch), ``mass_kg`` (object mass incl.
    water if reported, else 0), and for the hold the network outputs
    ``S_p``, ``S_s``, ``S_m`` and weights ``w_s`` (T, N), ``w_p`` (T, K).
    """

    arrays: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def liftoff_index(self) -> int | None:
        """First tick the object is off the table, None if never."""
        idx = np.flatnonzero(self.arrays["lifted"])
        return int(idx[0]) if idx.size else None


@register("experiment", "cup_water")
@dataclasses.dataclass
class CupWaterExperiment:
    """Tada et al. end to end: learn the minimum grip force from vision and touch, then hold while water is poured."""

    vision: dict = param({"name": "vision"}, doc="config node of the camera (a second sensor plugin)")
    max_trials: int = param(8, ge=2, le=50, doc="learning trials at most, stopping once the weights converge")
    start_force_n: float = param(0.3, gt=0.0, le=10.0, unit="N", doc="light grip the fingers close with")
    ramp_tau_s: float = param(1.0, gt=0.05, le=20.0, unit="s", doc="learning: the grip force grows as "
                              "start_force_n * exp(t / ramp_tau_s)")
    ramp_shape: Literal["exponential", "linear"] = param("exponential", doc="learning: the grip's rise before the "
                                                         "pick-up, exponential (ramp_tau_s) or linear (ramp_rate_n_s; "
                                                         "the paper raises it 'regardless of the motor output' and "
                                                         "gives no profile)")
    ramp_rate_n_s: float = param(1.5, gt=0.0, le=50.0, unit="N/s", doc="learning, ramp_shape linear: start_force_n "
                                 "+ ramp_rate_n_s * t (1.5 N/s: 0.3 N to the heaviest empty cup's 3.68 N in 2.3 s, "
                                 "the exponential's 2.5 s)")
    force_cap_n: float = param(10.0, gt=0.0, le=100.0, unit="N", doc="learning: the ramp never exceeds this")
    lift_speed_m_s: float = param(0.01, gt=0.0, le=0.2, unit="m/s", doc="learning: arm speed while lifting")
    ramp_after_pickup_per_s: float = param(0.1, ge=0.0, le=10.0, unit="1/s", doc="learning: after the camera "
                                           "saw the pick-up the force rises linearly by this fraction per second")
    lift_after_pickup_s: float = param(4.0, gt=0.0, le=20.0, unit="s", doc="learning: the lift goes on this "
                                       "long after the pick-up")
    learn_max_s: float = param(6.0, gt=0.1, le=60.0, unit="s", doc="learning: a lift ends after this long "
                               "even without a pick-up")
    touch_settle_s: float = param(0.2, ge=0.0, le=5.0, unit="s", doc="both fingers touching this long before "
                                  "the lift (learning) or before the network takes over (hold)")
    max_close_s: float = param(3.0, gt=0.0, le=20.0, unit="s", doc="give up closing after this long")
    hold_settle_s: float = param(4.0, ge=0.0, le=30.0, unit="s", doc="hold: the arm lifts once the network "
                                 "stops raising the grip (S^m <= 0), or after this long at most")
    hold_lift_m: float = param(0.05, gt=0.0, le=0.3, unit="m", doc="hold: lift height")
    hold_lift_s: float = param(1.0, gt=0.0, le=10.0, unit="s", doc="hold: lift duration (minimum jerk)")
    approach_s: float = param(1.0, gt=0.0, le=10.0, unit="s", doc="descent to the grasp pose, if needed")
    force_window_s: float = param(2.0, gt=0.0, le=60.0, unit="s", doc="averaging window of the hold forces")
    slip_onset_m_s: float = param(0.002, gt=0.0, le=1.0, unit="m/s", doc="slip speed that marks a slip onset")
    slip_min_s: float = param(0.02, ge=0.0, le=1.0, unit="s", doc="a slip onset needs the slip speed above "
                              "slip_onset_m_s this long (a one-tick contact jitter is no slip)")
    reaction_band_s: float = param(0.2, gt=0.0, le=5.0, unit="s", doc="window before a slip onset the force "
                                   "rise is measured against")
    reaction_rise_frac: float = param(0.02, gt=0.0, le=0.5, doc="a rise of the true grip force by this "
                                      "fraction of its value at the slip onset is the reaction")
    exclude_saturated: bool = param(True, doc="receptors that hit the amplifier's rails in the first learning "
                                    "lift are never selected (the project's reading; the paper says nothing)")
    node_scale: Literal["first", "each"] = param("first", doc="the receptor nodes' baseline and maximum from the "
                                                 "first learning lift (the project's reading) or refitted on each "
                                                 "lift (the hold uses the last); the paper: 'normalized by the "
                                                 "maximum value over time'")
    drop_m: float = param(0.02, gt=0.0, le=1.0, unit="m", doc="a slide this large relative to the hand, in the "
                          "air, is a drop (forcelfd.judge.DropRule)")
    figures: bool = param(True, doc="draw the figures (Tada et al. figs. 7, 8, 9)")
    cache_dir: str | None = param(None, doc="folder a sweep's jobs share the learning in: a job whose seed, cup "
                                  "(without its water), robot, sensors, learner and learning settings match one "
                                  "that learned replays its recorded trials instead (the same networks); null: "
                                  "every job learns, e.g. ${hydra:sweep.dir}/.products for a water sweep")
    video: bool = param(False, doc="record the hold after learning (from the fingers closing on the cup to the "
                        "end of the hold; not the learning lifts): figures/cup_water.mp4 (a fixed camera, the water "
                        "level, the grip forces on each frame) and figures/cup_water_keyframes.png; needs a robot "
                        "that renders (robot=panda: about 2 s of wall time per simulated second)")

    @property
    def drop_rule(self) -> DropRule:
        """The judge's drop rule of a hold: ``drop_m``, and the cup held in the air to the hold's end (there is no
        set-down: a cup that came down out of the hand onto the table was dropped)."""
        return DropRule(drop_m=self.drop_m, hold_to_end=True)

    @property
    def reading(self) -> dict[str, Any]:
        """The two readings of the learning the paper leaves open, as :func:`learn_from_trial`'s keywords."""
        return {"exclude_saturated": self.exclude_saturated, "node_scale": self.node_scale}

    def run(self, ctx: RunContext) -> dict[str, Any]:
        task = ctx.task()
        learn_task = dry(task)
        robot = ctx.build("robot")
        tactile = ctx.build("sensor")
        camera = _build_camera(ctx, self.vision)
        learner = ctx.build("learner")
        check_robot(robot)
        check_plugins(tactile, camera, learner)
        if self.video:
            require_renderable(robot, needed_by="cup_water")
        engine = Engine(robot, tactile=tactile, camera=camera)
        with robot:
            trials, nodes = self.cached_learning(ctx, engine, learner, learn_task)
            ctx.metrics.update(learning_trials=len(trials), trials_to_converge=learner.trials_to_converge_)
            with optional_recorder(ctx, self.video, "cup_water", robot, "cup_water: hold") as film:
                if film is not None:
                    engine.hooks.append(film_hook(film, task, skip=("approach",)))
                hold = self.hold(engine, learner, nodes, task, ctx.stream_seed("hold"))
            # the hold from the grasp on (the hold record's span, every tick with the fingertip and the camera read)
            execution = engine.execution([t for t in engine.ticks if t.phase != "approach"], hold_to_end=True)
        metrics = self.hold_metrics(task, learner, trials, hold)
        execution.save(ctx.path("data", "execution.npz"))
        if film is not None:
            metrics.update(film.metrics())
        self._save(ctx, tactile, learner, trials, hold, metrics)
        if self.figures:
            self._figures(ctx, tactile, learner, nodes, trials, hold, task)
        return metrics

    # --- learning -------------------------------------------------------------------------------

    def learn(self, engine: Engine, learner: GripLearner, task: TaskConfig, seed: int,
              progress: Callable[..., Iterable] | None = None) -> tuple[list[TrialRecord], ReceptorNodes]:
        """Learning lifts (section IV-B) on ``task`` (the empty cup) until ``learner`` converges, at most
        ``max_trials``, on ``engine`` (its robot, tactile sensor and camera); trial ``k`` resets with ``seed + k``.
        Returns the recorded trials and the receptor
        nodes fitted on the first (``progress``: e.g. :meth:`forcelfd.runner.RunContext.progress`)."""
        trials: list[TrialRecord] = []
        nodes = None
        ks = range(self.max_trials)
        for k in (progress(ks, desc="learning trials", total=self.max_trials) if progress else ks):
            rec = self.trial(engine, task, seed + k, learner=None)
            nodes = learn_from_trial(engine.tactile, learner, rec, nodes, **self.reading)
            trials.append(rec)
            log.info("learning trial %d: pick-up at %.3f N, weight change %.3g", k + 1,
                     _pickup_force(rec), learner.weight_change_[-1])
            if learner.converged_:
                break
        return trials, nodes

    def cached_learning(self, ctx: RunContext, engine: Engine, learner: GripLearner, task: TaskConfig
                        ) -> tuple[list[TrialRecord], ReceptorNodes]:
        """:meth:`learn` on ``task`` (the empty cup) with the run's learning seed; with ``cache_dir`` set, the
        trials of a job that learned the same are loaded and replayed into ``tactile`` and ``learner`` instead
        (:func:`learn_from_trial`: the same nodes and networks as the job that recorded them)."""
        seed = ctx.stream_seed("learning")

        def compute(path):
            trials, nodes = self.learn(engine, learner, task, seed, ctx.progress)
            if path is not None:
                save_arrays(path, "cup_water_learning_trials", trial_arrays(trials), {"n_trials": len(trials)})
            return trials, nodes

        def load(path):
            arrays, meta = load_arrays(path, "cup_water_learning_trials")
            trials = trials_of(arrays, int(meta["n_trials"]))
            return trials, replay_learning(engine.tactile, learner, trials, **self.reading)

        depends_on = {"seed": seed, "task": dataclasses.asdict(task), "robot": to_plain(ctx.cfg.robot),
                      "sensor": to_plain(ctx.cfg.sensor), "learner": to_plain(ctx.cfg.learner),
                      "experiment": {f.name: to_plain(getattr(self, f.name)) for f in dataclasses.fields(self)
                                     if f.name not in _NOT_IN_LEARNING}}
        return cached(self.cache_dir, product_key("cup_water_learning", depends_on), compute, load)

    # --- one trial: learning lift or hold after learning ----------------------------------------

    def start_trial(self, engine: Engine, task: TaskConfig, seed: int, learner: GripLearner | None = None,
                    nodes: ReceptorNodes | None = None, *, hold: bool | None = None,
                    grip_cap_n: float = math.inf) -> TrialController:
        """Reset ``engine`` for a trial on ``task`` and bring the open hand to the grasp of the task's declared
        object pose; sensing starts there. Returns the trial's controller (:class:`TrialController`: the hold after
        learning if ``hold`` (default: with a ``learner``, whose networks then drive the grip), else a learning
        lift; commands capped at ``grip_cap_n``, N)."""
        tick = engine.reset(task, int(seed))
        robot = engine.robot
        dt = float(robot.control_dt_s)
        grasp = np.asarray(robot.grasp_pose(task), dtype=np.float64)
        if task.object.shape == "box":  # the fingers close on its flat faces: the hand turns with the box's yaw
            grasp[5] += float(task.object.yaw_rad)
        width = float(tick.percept.finger_width_m) if tick.percept.finger_width_m > 0 else robot.open_width_m(task)
        engine.run(Approach(grasp, self.approach_s, dt, width))
        engine.start_sensing(int(seed))
        hold_cap_n = min(float(robot.grip_force_limit_n), grip_cap_n)
        hold = learner is not None if hold is None else bool(hold)
        return TrialController(self, grasp, hold, learner, nodes, dt, hold_cap_n, grip_cap_n, task.duration_s)

    def trial(self, engine: Engine, task: TaskConfig, seed: int, learner: GripLearner | None = None,
              nodes: ReceptorNodes | None = None) -> TrialRecord:
        """A learning lift (``learner`` None: the grip ramps regardless of the networks) or the hold after
        learning (the networks drive the grip) on ``engine.reset(task, seed)``: the approach, then the trial's
        controller until it is done or, in the hold, ``task.duration_s`` after lift-off (the task's clock, kept by
        the experimenter: :meth:`hold_over`). The engine's hooks see every tick, the approach included."""
        ctrl = self.start_trial(engine, task, seed, learner, nodes)
        first = len(engine.ticks)
        engine.run(ctrl, until=self.hold_over(ctrl, task) if learner is not None else None)
        return TrialRecord(record(engine.ticks[first:]))

    @staticmethod
    def hold_over(ctrl: TrialController, task: TaskConfig) -> HoldClock:
        """The hold's end on the task's clock (:class:`HoldClock`): ``task.duration_s`` after lift-off."""
        return HoldClock(ctrl, task.duration_s)

    def ramp_force_n(self, elapsed_s: float) -> float:
        """The learning ramp's grip (N) ``elapsed_s`` after the lift began, before the pick-up (uncapped)."""
        if self.ramp_shape == "linear":
            return self.start_force_n + self.ramp_rate_n_s * elapsed_s
        return self.start_force_n * math.exp(elapsed_s / self.ramp_tau_s)

    def plan_tick(self, state: dict, grasp: np.ndarray, top: np.ndarray, percept: Percept, hold: bool,
                  dt: float) -> tuple[np.ndarray | None, float]:
        """Pose (6,) and motor command (+1 while learning raises the grip, else 0) of the next tick, None as
        the pose once a learning lift is over; updates ``state`` (phase, timers, the learning ramp's grip in N).
        ``grasp``/``top``: the grasp and lift-top poses (6,); ``percept``: the last tick's sensors; ``hold``: after
        learning; ``dt``: the tick (s)."""
        both = percept.touching
        t_s = percept.t_s
        if state["phase"] == 0:  # close with a light force until both fingertips settle on the cup
            state["touch_s"] = state["touch_s"] + dt if both else 0.0
            state["close_s"] += dt
            if state["touch_s"] >= self.touch_settle_s or state["close_s"] >= self.max_close_s:
                state["phase"], state["t_phase"] = 1, t_s
            return grasp, 0.0
        elapsed = t_s - state["t_phase"]
        if not hold:  # learning: exponential ramp regardless of the network, constant-speed lift
            picked = state.get("t_pick")
            if elapsed >= self.learn_max_s or (picked is not None and t_s - picked >= self.lift_after_pickup_s):
                return None, 0.0
            pose = grasp.copy()
            pose[2] += self.lift_speed_m_s * elapsed
            if picked is None:
                state["grip"] = min(self.force_cap_n, self.ramp_force_n(elapsed))
                state["grip_pick"] = state["grip"]
            else:
                slow = state["grip_pick"] * (1.0 + self.ramp_after_pickup_per_s * (t_s - picked))
                state["grip"] = min(self.force_cap_n, slow)
            return pose, 1.0
        ready = state.get("t_ready")
        if state["t_lift"] is None and elapsed < self.hold_settle_s and (ready is None or t_s - ready < 0.1):
            return grasp, 0.0
        if state["t_lift"] is None:
            state["t_lift"] = t_s
        s = min((t_s - state["t_lift"]) / self.hold_lift_s, 1.0)
        state["phase"] = 1 if s < 1.0 else 2
        if s < 1.0:
            return grasp + minimum_jerk(s) * (top - grasp), 0.0
        pose = state.get("top_pose")  # the lift's end, held from then on: computed once, read-only
        if pose is None:
            pose = state["top_pose"] = grasp + minimum_jerk(1.0) * (top - grasp)
            pose.flags.writeable = False
        return pose, 0.0

    # --- hold after learning --------------------------------------------------------------------

    def hold(self, engine: Engine, learner: GripLearner, nodes: ReceptorNodes, task: TaskConfig, seed: int
             ) -> TrialRecord:
        """The hold after learning (section IV-C) on ``task`` with its water: the networks drive the grip."""
        learner.start_hold()
        return self.trial(engine, task, seed, learner=learner, nodes=nodes)

    # --- metrics --------------------------------------------------------------------------------

    def hold_metrics(self, task: TaskConfig, learner: GripLearner | None, trials: list[TrialRecord],
                     hold: TrialRecord) -> dict[str, Any]:
        """The metrics of the module doc for a hold record (``t_s``, ``grip_n``, ``grip_cmd_n``, ``slip_m_s``,
        ``ee_z_m``, ``cup_z_m``, ``ee_pose``, ``cup_pose``, ``lifted``, ``both_contact``, ``S_p``, ``mass_kg``) and
        its ``success`` (``dropped``: the judge's rule, :func:`forcelfd.judge.drop_verdict`); with
        ``learner`` (after ``trials``) the learning metrics too (``trials_to_converge``, ...)."""
        t, grip = hold["t_s"], hold["grip_n"]
        i_lift = hold.liftoff_index
        out: dict[str, Any] = {}
        if learner is not None:
            out.update(trials_to_converge=learner.trials_to_converge_, learning_trials=len(trials),
                       pickup_force_n=[_pickup_force(r) for r in trials],
                       selected_strain=[int(i) for i in learner.strain_idx_],
                       selected_pvdf=[int(i) for i in learner.pvdf_idx_])
        out.update({
            "min_hold_force_n": task.min_grip_force_n(with_water=False),
            "min_hold_force_after_water_n": task.min_grip_force_n(with_water=True),
        })
        crush = task.crush_metrics(t, grip)
        if crush["crushed"]:
            out["message"] = task.crush_message(crush["crush_t_s"], float(np.max(grip)))
        if i_lift is None:
            out.update(hold_force_n=None, hold_force_after_water_n=None, slip_mm=None, dropped=False,
                       lifted=False, slip_reaction_ms=None, slip_command_ms=None, slip_force_rise_ms=None,
                       slip_reaction_max_ms=None, **crush, success=False)
            out.setdefault("message", "the cup was not lifted")
            return out
        t_lift = float(t[i_lift])  # the lift-off (s since the trial's start)
        t_hold = t - t[i_lift]
        hold_n, after_n = hold_forces(t_hold, grip, task, self.force_window_s, t_lift)
        slide = slide_m(hold["ee_z_m"], hold["cup_z_m"], i_lift)
        verdict = drop_verdict(t, hold["ee_pose"], hold["cup_pose"], hold["both_contact"], t_lift,
                               float(hold["cup_z_m"][0]), task, self.drop_rule)
        dropped = bool(verdict["dropped"])
        react = self.slip_reactions(hold, t_hold, task, t_lift)
        out.update(
            lifted=True,
            hold_force_n=hold_n,
            hold_force_after_water_n=after_n,
            slip_mm=float(slide.max() * 1e3),
            dropped=dropped,
            drop_t_s=verdict["drop_t_s"],
            **crush,
            **react,
            slip_ticks_after_liftoff=int((hold["slip_m_s"][i_lift:] > self.slip_onset_m_s).sum()),
        )
        out["hold_force_ratio"] = _ratio(out["hold_force_n"], out["min_hold_force_n"])
        out["hold_force_after_water_ratio"] = _ratio(out["hold_force_after_water_n"],
                                                    out["min_hold_force_after_water_n"])
        missed = missed_targets(out)  # the targets; the paper converged in five trials
        out["success"] = not missed
        if missed and not out.get("message"):
            out["message"] = missed[0]
        return out

    def slip_reactions(self, hold: TrialRecord, t_hold: np.ndarray, task: TaskConfig, liftoff_t_s: float = 0.0
                       ) -> dict[str, float | None]:
        """The slip-reaction metrics (ms) of a hold's record (``t_hold``: its ticks' times since lift-off, s;
        ``liftoff_t_s``: the lift-off's time since the trial's start, s), as in the module doc; None where nothing
        slips or reacts."""
        t, slip = hold["t_s"], hold["slip_m_s"]
        out = dict.fromkeys(("slip_reaction_ms", "slip_command_ms", "slip_force_rise_ms", "slip_reaction_max_ms"))
        fast = _sustained(slip > self.slip_onset_m_s, max(1, int(round(self.slip_min_s / np.median(np.diff(t))))))
        onsets = _onsets(t, fast & (t_hold >= 0), self.reaction_band_s)
        latencies = [r for r in (self._force_reaction_ms(hold, i) for i in onsets) if r is not None]
        out["slip_reaction_max_ms"] = max(latencies) if latencies else None
        pour_s = task.water.start_after_liftoff_s(liftoff_t_s)
        first = np.flatnonzero(fast & (t_hold >= pour_s)) if task.water.mass_kg > 0 else []
        if len(first) == 0:
            return out
        i0 = int(first[0])
        cmd, grip = hold["grip_cmd_n"], hold["grip_n"]
        # grip_cmd_n[i] is the command sent at tick i, set from the network output of tick i - 1
        up = np.flatnonzero((np.diff(cmd) > 0) & (hold["S_p"][:-1] < 0)) + 1
        up = up[up > i0]
        out["slip_command_ms"] = float((t[up[0]] - t[i0]) * 1e3) if up.size else None
        out["slip_reaction_ms"] = self._force_reaction_ms(hold, i0)
        band = grip[(t >= t[i0] - self.reaction_band_s) & (t <= t[i0])].max()
        rise = np.flatnonzero(grip[i0:] > band)
        out["slip_force_rise_ms"] = float((t[i0 + rise[0]] - t[i0]) * 1e3) if rise.size else None
        return out

    def _force_reaction_ms(self, hold: TrialRecord, i0: int) -> float | None:
        """Slip onset at tick ``i0`` to the first rise of the true grip force (ms), None if it never rises.

        The rise is the force standing ``reaction_rise_frac`` of its onset value above its lowest
        value since the onset.
        """
        t, grip = hold["t_s"], hold["grip_n"][i0:]
        risen = np.flatnonzero(grip - np.minimum.accumulate(grip) > self.reaction_rise_frac * grip[0])
        return float((t[i0 + risen[0]] - t[i0]) * 1e3) if risen.size else None

    # --- files and figures ----------------------------------------------------------------------

    def _save(self, ctx: RunContext, tactile, learner, trials, hold, metrics) -> None:
        arrays = trial_arrays(trials)
        for k, h in enumerate(learner.history_):
            arrays.update({f"trial{k}.net.{key}": val for key, val in h.items()})
        meta = {"receptors": list(tactile.receptor_names),
                "selected_strain": metrics["selected_strain"], "selected_pvdf": metrics["selected_pvdf"]}
        save_arrays(ctx.path("data", "learning.npz"), "cup_water_learning", arrays, meta)
        save_arrays(ctx.path("data", "hold.npz"), "cup_water_hold", hold.arrays, meta)

    def _figures(self, ctx: RunContext, tactile, learner, nodes, trials, hold, task: TaskConfig) -> None:
        from forcelfd.plots import tactile as plots

        first = trials[0]
        ctx.save_figure(plots.receptor_outputs_figure(first["t_s"], first["volts"] - nodes.baseline_v,
                                                      tactile.is_strain, first["vision"],
                                                      learner.strain_idx_, learner.pvdf_idx_), "fig7_receptor_outputs")
        ctx.save_figure(plots.learning_figure(
            [r["t_s"] for r in trials], [r["vision"] for r in trials],
            [nodes.strain(r["volts"])[:, learner.strain_idx_] for r in trials],
            [nodes.pvdf(r["volts"])[:, learner.pvdf_idx_] for r in trials],
            *([h[key] for h in learner.history_] for key in ("w_s", "w_p", "S_m", "w_v"))), "fig8_learning")
        i_lift = hold.liftoff_index
        t0 = hold["t_s"][i_lift] if i_lift is not None else 0.0
        start = t0 + task.water.start_after_liftoff_s(t0)
        pour = (start, start + task.water.duration_s) if task.water.mass_kg > 0 and i_lift is not None else None
        volts = hold["volts"]
        ctx.save_figure(plots.after_learning_figure(
            hold["t_s"], hold["grip_n"], hold["grip_cmd_n"], min_force_curve(hold, task),
            nodes.strain(volts)[:, learner.strain_idx_], nodes.pvdf(volts)[:, learner.pvdf_idx_],
            hold["w_s"], hold["vision"], pour), "fig9_after_learning")


class HoldClock:
    """The task's clock of a trial: the experimenter's stopwatch (simulator truth; no controller reads it).

    Called with each tick, it starts at the first tick of the lift phase with the cup off the table
    (``liftoff_t_s``, s) and says whether the hold is over: ``duration_s`` after that.
    """

    def __init__(self, ctrl: TrialController, duration_s: float) -> None:
        self.ctrl, self.duration_s = ctrl, float(duration_s)
        self.liftoff_t_s: float | None = None

    def __call__(self, tick: Tick) -> bool:
        if self.liftoff_t_s is None and tick.obs.object_lifted and self.ctrl.state["phase"] >= 1:
            self.liftoff_t_s = tick.t_s
        return self.liftoff_t_s is not None and tick.t_s >= self.liftoff_t_s + self.duration_s - 1e-9


class TrialController:
    """One ``cup_water`` trial after the approach, as an engine controller: it reads only the percept.

    A learning lift (``hold`` false: the grip ramps regardless of the networks, the arm lifts at constant
    speed, :meth:`CupWaterExperiment.plan_tick`) or the hold after learning (``hold``: with a ``learner``, the
    networks step on each tick's receptor outputs and move the grip, never above ``hold_cap_n``; without one,
    someone else sets ``state["grip"]``, e.g. a Gymnasium policy). ``state``: the trial's state (``grip``
    command in N, ``phase`` 0 close / 1 lift / 2 hold, timers); ``grip_cap_n`` caps every command (N; the
    Gymnasium environment's ``max_grip_n``). The hold gives up, never lifted, as long after its lift started as a
    hold would have taken. Each tick's extras are the :class:`TrialRecord` columns it knows.
    """

    name = "trial"

    def __init__(self, exp: CupWaterExperiment, grasp: np.ndarray, hold: bool, learner: GripLearner | None,
                 nodes: ReceptorNodes | None, dt_s: float, hold_cap_n: float, grip_cap_n: float,
                 hold_s: float) -> None:
        self.exp, self.grasp, self.hold, self.learner, self.nodes, self.dt = exp, grasp, hold, learner, nodes, dt_s
        self.top = grasp.copy()
        self.top[2] += exp.hold_lift_m
        self.hold_cap_n, self.grip_cap_n, self.hold_s = hold_cap_n, grip_cap_n, hold_s
        self.state: dict[str, Any] = {"grip": exp.start_force_n, "touch_s": 0.0, "close_s": 0.0, "phase": 0,
                                      "t_lift": None}
        self._row: dict[str, Any] = {}

    def command(self, percept: Percept) -> RobotCommand | None:
        st, exp = self.state, self.exp
        if self.hold and st["t_lift"] is not None and percept.t_s - st["t_lift"] > exp.hold_lift_s + self.hold_s + 5.0:
            return None  # never lifted off: stop after as long as a hold would have taken
        pose, motor = exp.plan_tick(st, self.grasp, self.top, percept, self.hold, self.dt)
        if pose is None:
            return None
        st["grip"] = min(st["grip"], self.grip_cap_n)
        self._row = {"motor": motor, "phase": st["phase"]}
        return RobotCommand.motion(pose, st["grip"])

    def observe(self, percept: Percept) -> None:
        st, learner = self.state, self.learner
        if percept.vision == 1 and st["phase"] >= 1 and st.get("t_pick") is None:
            st["t_pick"] = percept.t_s
        if learner is None:
            return
        if st["phase"] >= 1:
            volts = percept.receptors_v
            s_m = learner.step(self.nodes.strain(volts), self.nodes.pvdf(volts), 0.0, 0.0)
            self._row.update(S_p=learner.last_["S_p"], S_s=learner.last_["S_s"], S_m=s_m,
                             w_s=learner.w_s_.copy(), w_p=learner.w_p_.copy())
            # never above the robot's limit: a command past it only winds the networks' state up
            st["grip"] = min(learner.grip_force(st["grip"], s_m), self.hold_cap_n)
            if s_m <= 0 and st.get("t_ready") is None:
                st["t_ready"] = percept.t_s
        else:
            self._row.update(S_p=0.0, S_s=0.0, S_m=0.0, w_s=learner.w_s_.copy(), w_p=learner.w_p_.copy())

    def extras(self) -> dict[str, Any]:
        return self._row


_NOT_IN_LEARNING = frozenset({"cache_dir", "figures", "video", "hold_settle_s", "hold_lift_m", "hold_lift_s",
                               "force_window_s", "slip_onset_m_s", "slip_min_s", "reaction_band_s",
                               "reaction_rise_frac", "drop_m"})
"""The experiment's settings the learning lifts do not read (the hold's, the metrics', the outputs')."""


def trial_arrays(trials: list[TrialRecord], columns: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """The trials' columns (all, or those named in ``columns``) as one flat mapping, ``trial<k>.<column>`` (for a
    file)."""
    keep = None if columns is None else set(columns)
    return {f"trial{k}.{key}": val for k, rec in enumerate(trials) for key, val in rec.arrays.items()
            if keep is None or key in keep}


def trials_of(arrays: dict[str, np.ndarray], n_trials: int) -> list[TrialRecord]:
    """The ``n_trials`` trials of :func:`trial_arrays`' mapping (other keys, e.g. ``trial0.net.*``, are left out)."""
    trials = []
    for k in range(n_trials):
        prefix = f"trial{k}."
        trials.append(TrialRecord({key[len(prefix):]: val for key, val in arrays.items()
                                   if key.startswith(prefix) and "." not in key[len(prefix):]}))
    return trials


def dry(task: TaskConfig) -> TaskConfig:
    """``task`` without water and without its other disturbances (the learning lifts, and the demonstrations, use
    the empty cup, undisturbed: the disturbances are the held task's)."""
    return dataclasses.replace(task, water=dataclasses.replace(task.water, mass_kg=0.0), disturbances=[])


def learn_from_trial(tactile, learner, rec: TrialRecord, nodes=None, *, exclude_saturated: bool = True,
                     node_scale: str = "first"):
    """Learn from one recorded learning lift (section IV-B); returns the receptor nodes.

    On the first trial (``nodes`` None) the node transform is fitted on it and the receptors are
    selected (those that hit the rails excluded unless ``exclude_saturated`` is False); with ``node_scale``
    ``"each"`` the node transform is fitted again on every later trial (its own baseline and maximum), with
    ``"first"`` the first trial's is kept. Then the trial is replayed through the networks. Replaying the
    recorded trials of a run in order, with the same two settings, gives the same learner as the run.
    """
    if node_scale not in ("first", "each"):
        raise ConfigError(f"cup_water: node_scale={node_scale!r}, expected 'first' or 'each'")
    if nodes is None:
        nodes = call(tactile, "fit_nodes", rec["volts"], key="sensor")
        exclude = call(tactile, "saturated", rec["volts"], key="sensor") if exclude_saturated else None
        call(learner, "select_receptors", rec["volts"] - nodes.baseline_v, tactile.is_strain, rec["vision"],
             exclude=exclude, key="learner")
    elif node_scale == "each":
        nodes = call(tactile, "fit_nodes", rec["volts"], key="sensor")
    call(learner, "partial_fit", nodes.strain(rec["volts"]), nodes.pvdf(rec["volts"]), rec["vision"], rec["motor"],
         key="learner")
    return nodes


def replay_learning(tactile, learner, trials: list[TrialRecord], **reading) -> ReceptorNodes:
    """The receptor nodes of recorded learning ``trials``, ``tactile`` and ``learner`` trained on them one by one
    (:func:`learn_from_trial`, ``reading``: its ``exclude_saturated`` and ``node_scale``): the same state as the
    run that recorded them."""
    nodes = None
    for rec in trials:
        nodes = learn_from_trial(tactile, learner, rec, nodes, **reading)
    return nodes


def _build_camera(ctx: RunContext, node: Any):
    """The camera from the experiment's ``vision`` node, as a second sensor plugin."""
    node = to_plain(node)
    if not isinstance(node, dict) or "name" not in node:
        raise ConfigError(f"experiment.vision: expected a sensor config node with a 'name', got {node!r}")
    return ctx.build("sensor", node)


def check_plugins(tactile: Any, camera: Any, learner: Any, *, keys: tuple[str, str, str] = (
        "sensor", "experiment.vision", "learner"), needed_by: str = "cup_water") -> None:
    """Fail with one ConfigError naming the config key, the plugin and what it lacks unless the plugins can
    run the learning and the hold: a receptor array, a vision sensor and a grip learner (``keys``: their
    config paths)."""
    require(tactile, ReceptorArray, key=keys[0], needed_by=needed_by, example="name: soft_fingertip")
    require(camera, VisionSensor, key=keys[1], needed_by=needed_by, example="name: vision")
    require(learner, GripLearner, key=keys[2], needed_by=needed_by, example="name: hebbian")


def check_robot(robot: Any, key: str = "robot") -> None:
    """Fail with a ConfigError unless ``robot`` implements :class:`forcelfd.robot.Robot`."""
    if not isinstance(robot, Robot):
        raise ConfigError(f"{key}: plugin {type(robot).__module__}.{type(robot).__qualname__} is not a "
                          f"forcelfd.robot.Robot (reset, step, close, grasp_pose, open_width_m), e.g. robot=panda")


def _pickup_force(rec: TrialRecord) -> float | None:
    """True grip force at the first tick the camera reported success (N)."""
    idx = np.flatnonzero(rec["vision"] == 1)
    return float(rec["grip_n"][idx[0]]) if idx.size else None


def _sustained(flag: np.ndarray, n: int) -> np.ndarray:
    """True at ticks that start or continue a run of at least ``n`` true ticks of ``flag``."""
    if n <= 1 or flag.size < n:
        return flag.copy() if n <= 1 else np.zeros_like(flag)
    starts = np.convolve(flag.astype(int), np.ones(n, dtype=int), mode="valid") == n  # run of n from i
    out = np.zeros_like(flag)
    for k in range(n):  # n is a few ticks: mark the n ticks of every qualifying window
        out[k:k + starts.size] |= starts
    return out


def _onsets(t_s: np.ndarray, fast: np.ndarray, quiet_s: float) -> np.ndarray:
    """Ticks where ``fast`` turns true after at least ``quiet_s`` of false (the first true tick counts too)."""
    idx = np.flatnonzero(fast)
    if idx.size == 0:
        return idx
    gap = np.diff(t_s[idx], prepend=-np.inf)
    return idx[gap > quiet_s]


def hold_forces(t_hold_s: np.ndarray, grip_n: np.ndarray, task: TaskConfig, window_s: float,
                liftoff_t_s: float = 0.0) -> tuple[float | None, float]:
    """Mean grip force (N) over ``window_s`` before the pour (None if the hold ends first) and over the last
    ``window_s`` of the hold; ``t_hold_s``: time since lift-off (s), ``grip_n``: the grip force then (N),
    ``liftoff_t_s``: the lift-off's time since the trial's start (s; for a pour on the trial's clock)."""
    pour = task.water.start_after_liftoff_s(liftoff_t_s) if task.water.mass_kg > 0 else t_hold_s[-1]
    before = (t_hold_s >= pour - window_s) & (t_hold_s < pour)
    after = t_hold_s >= t_hold_s[-1] - window_s
    return (float(grip_n[before].mean()) if before.any() else None), float(grip_n[after].mean())


def _ratio(value: float | None, reference: float) -> float | None:
    return None if value is None else float(value / reference)


def min_force_curve(hold: TrialRecord, task: TaskConfig) -> np.ndarray:
    """Analytic minimum grip force over the hold from the reported mass (N), or the empty cup's."""
    mass = np.where(hold["mass_kg"] > 0, hold["mass_kg"], task.object.mass_kg)
    return mass * G_M_S2 / (2 * task.object.lateral_friction)


def missed_targets(m: dict[str, Any]) -> list[str]:
    """The targets a judged hold missed, in the module doc's order (``success``: none), each as a sentence: the
    weights converged within 5 trials, no drop, not crushed, the hold force 1.0-1.3x the least before and after the
    water (where measured), slip under 3 mm, the reaction under 60 ms (where something slipped)."""
    out = []
    if m.get("trials_to_converge") is None or m["trials_to_converge"] > 5:
        out.append(f"the weights did not converge within 5 learning trials ({m.get('learning_trials')} run)")
    if m.get("dropped"):
        out.append(f"the cup was dropped at t = {m['drop_t_s']:.2f} s" if m.get("drop_t_s") is not None
                   else "the cup was dropped")
    if m.get("crushed"):
        out.append(f"the cup was crushed at t = {m['crush_t_s']:.2f} s")
    for key, when in (("hold_force_ratio", "before"), ("hold_force_after_water_ratio", "after")):
        r = m.get(key)
        if r is not None and not 1.0 <= r <= 1.3:
            out.append(f"the hold force {when} the water was {r:.2f}x the least that holds the cup, the bounds are "
                       f"1.0-1.3x")
    if m["slip_mm"] >= 3.0:
        out.append(f"the cup slid {m['slip_mm']:.1f} mm in the hand, the bound is 3 mm")
    if m.get("slip_reaction_ms") is not None and m["slip_reaction_ms"] >= 60.0:
        out.append(f"the grip reacted to the slip after {m['slip_reaction_ms']:.0f} ms, the bound is 60 ms")
    return out
