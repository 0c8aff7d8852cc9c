"""The ``combined`` experiment: the force learned from demonstration as the nominal grip, Hebbian slip
adaptation on top, while the robot carries the cup and water is poured in.

1. **Demonstrate** (as ``pickplace``, through its own functions): calibrate the nail camera
   (``demo_sensor``), record the simulated human's pick-and-place of the empty cup, fit GMM/GMR
   (the ``learner`` group) and map the trajectory into the robot's frame.
2. **Learn the grasp** (as ``cup_water``, through its own functions): learning lifts with the soft
   fingertip (``tactile``) and the camera (``vision``) until the strain-vision weights of the
   Hebbian networks (``grasp_learner``) converge.
3. **Execute**: the GMR trajectory on the robot with the hold extension of
   :mod:`forcelfd.experiments.episode`: at the top of the carry the gripper holds the cup until
   ``task.duration_s`` after lift-off while the robot pours ``task.water`` in (``task.water.start_s``
   after lift-off). The grip is the demonstrated force times a gain ``>= 1`` that the networks adapt
   while the cup is carried (after learning: ``v = m = 0``, touch alone), frozen for place and release.
4. **Baselines** (``baselines``): the same episode, same seed, with the grip of one parent alone:
   ``lfd`` (the demonstrated force: too little once the water comes, the cup slips out) and
   ``hebbian`` (the networks alone: they hold the cup but ignore the demonstrated profile through
   grasp, lift, place and release).

Metrics: those of ``cup_water`` over the carry (``trials_to_converge``, ``hold_force_n``,
``min_hold_force_n``, ``hold_force_after_water_n``, ``min_hold_force_after_water_n``, ``slip_mm``,
``dropped``, ``slip_reaction_ms``, ...), those of ``pickplace`` for the execution
(``tracking_force_rms_n``: true grip vs the demonstrated force while force-controlled in contact,
``lifted``, ``placed``, ``force_limit_hits``), the demonstration's (``gls_rms_n``,
``gmr_force_rms_n``), ``tracking_force_rms_before_water_n`` and per baseline ``<policy>_<key>``.
``success``: converged within five trials, lifted, carried through the pour without a drop, placed
and released, not crushed (``crushed``, ``crush_t_s``: the episode's true grip force against
``task.object.crush_force_n``, with a ``message``), slip < ``max_slip_mm``, no force-limit hit, hold
forces at most ``max_force_ratio`` times the analytic minimum.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from typing import Any

import numpy as np

from forcelfd import registry
from forcelfd.engine import Engine
from forcelfd.errors import ConfigError
from forcelfd.experiments.cup_water import TrialRecord, check_plugins, dry, min_force_curve
from forcelfd.experiments.episode import (POLICIES, CombinedGrip, DemonstratedGrip, EpisodePlan, EpisodeRecord,
                                          FixedGrip, GripPolicy, HebbianGrip, episode_metrics,
                                          episode_message, held_and_placed, run_episode)
from forcelfd.experiments.pickplace import calibration_metrics, demo_metrics, learning_metrics
from forcelfd.io import save_arrays
from forcelfd.learner import DemonstrationLearner, GripLearner, TrialsView
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.robot import Robot
from forcelfd.runner import RunContext
from forcelfd.sources import ForceSource, ReceptorArray, ReceptorNodes, VisionSensor
from forcelfd.task import TaskConfig
from forcelfd.types import DemonstrationSet, Trajectory
from forcelfd.video import film as film_hook
from forcelfd.video import optional_recorder, require_renderable

__all__ = ["CombinedExperiment", "Plugins", "BASELINE_KEYS"]

log = logging.getLogger("forcelfd")

BASELINE_KEYS = ("success", "lifted", "placed", "dropped", "crushed", "slip_mm", "hold_force_after_water_ratio",
                 "tracking_force_rms_n", "tracking_force_rms_before_water_n", "force_limit_hits")
"""Metrics reported for each baseline episode, as ``<policy>_<key>``."""


@dataclasses.dataclass
class Plugins:
    """The plugins of a combined run, built by name from the config."""

    robot: Robot
    demo_sensor: ForceSource
    demo_learner: DemonstrationLearner
    tactile: ReceptorArray
    camera: VisionSensor
    grasp_learner: GripLearner


@register("experiment", "combined")
@dataclasses.dataclass
class CombinedExperiment:
    """GMR force from demonstration as the nominal grip, Hebbian slip adaptation on top, water poured while carried."""

    demo_sensor: dict = param({"name": "nail_gls"}, doc="force source of the demonstrations (a sensor node)")
    tactile: dict = param({"name": "soft_fingertip"}, doc="tactile sensor on the robot's finger (a sensor node)")
    vision: dict = param({"name": "vision"}, doc="slip-state camera of the learning trials (a sensor node)")
    grasp_learner: dict = param({"name": "hebbian"}, doc="Hebbian grasp learner (a learner node); the "
                                "demonstration's learner is the learner group")
    pickplace: dict = param({}, doc="parameters of the pickplace experiment used for the demonstrations, the "
                            "trajectory's execution and the judging (its flexiforce and figures are not used)")
    cup_water: dict = param({}, doc="parameters of the cup_water experiment used for the learning trials and the "
                            "hold metrics (its vision and figures are not used)")
    clock_ramp_s: float = param(0.5, ge=0.0, le=5.0, unit="s", doc="the trajectory's clock slows to the hold at "
                                "the top of the carry, and speeds up after it, over this long")
    force_cap_fraction: float = param(0.75, gt=0.0, le=1.0, doc="no grip command above this fraction of the "
                                      "robot's grip_force_limit_n: the margin for contact transients (a "
                                      "stick-slip event reads up to 1.3x the held grip for one tick)")
    still_grasp: bool = param(True, doc="between closing on the cup and the lift the hand stays where it closed "
                              "(the GMR mean's millimetre wobble there slides the fingertips over the standing cup, "
                              "a real slip the Hebbian networks answer by raising the grip); every policy alike")
    max_force_ratio: float = param(1.6, ge=1.0, le=100.0, doc="success: hold forces at most this many times "
                                   "the analytic minimum")
    max_slip_mm: float = param(3.0, gt=0.0, le=100.0, unit="mm", doc="success: slip of the cup while held below this")
    fixed_grip_n: float = param(3.0, gt=0.0, le=100.0, unit="N", doc="grip of the fixed policy (a baseline)")
    baselines: list[str] = param(["lfd", "hebbian"], doc="policies also run on the same episode for comparison "
                                 "(fixed, lfd, hebbian); [] = none")
    figures: bool = param(True, doc="draw the figures")
    video: bool = param(False, doc="record the combined episode (not the learning lifts nor the baselines): "
                        "figures/combined.mp4 (a fixed camera, the water level, the grip forces on each frame) and "
                        "figures/combined_keyframes.png; needs a robot that renders (robot=panda: about 2 s of "
                        "wall time per simulated second)")

    def __post_init__(self) -> None:
        self.pp_ = _nested("pickplace", self.pickplace)
        self.cw_ = _nested("cup_water", self.cup_water)
        bad = [b for b in self.baselines if b not in POLICIES or b == "combined"]
        if bad:
            raise ConfigError(f"experiment.baselines: unknown baseline {bad[0]!r}; choose from fixed, lfd, hebbian")

    # ------------------------------------------------------------------ run
    def run(self, ctx: RunContext) -> dict[str, Any]:
        task = ctx.task()
        pl = self.build_plugins(ctx)
        self.pp_.check_reach(pl.robot, task)
        if self.video:
            require_renderable(pl.robot, needed_by="combined")
        plan = self.plan(task, pl.robot)
        metrics: dict[str, Any] = ctx.metrics  # filled stage by stage: a crash keeps what finished
        with pl.robot:
            t0 = time.perf_counter()
            traj, demo_m, demos = self.demonstrate(ctx, task, pl)
            metrics.update(demo_m)
            metrics["demonstrate_wall_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            trials, nodes = self.learn_grasp(ctx, task, pl)
            metrics["learn_wall_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            seed = ctx.stream_seed("robot")
            rtraj = self.robot_trajectory(pl.robot, task, traj)
            episodes = {}
            for name in ("combined", *self.baselines):
                policy = self.make_policy(name, pl, nodes)
                with optional_recorder(ctx, self.video and name == "combined", "combined", pl.robot,
                                       "combined") as film:
                    episodes[name] = run_episode(pl.robot, task, rtraj, policy, plan, seed,
                                                 camera=pl.camera if name == "combined" else None,
                                                 on_tick=None if film is None else film_hook(film, task))
                if film is not None:
                    metrics.update(film.metrics())
                m = self.judge(episodes[name], task, pl, policy, trials)
                if name == "combined":
                    metrics.update(m)
                else:
                    metrics.update({f"{name}_{k}": m.get(k) for k in BASELINE_KEYS})
            metrics["execute_wall_s"] = time.perf_counter() - t0
        metrics["success"] = bool(metrics["success"] and metrics.get("trials_to_converge") is not None
                                  and metrics["trials_to_converge"] <= 5)
        if not metrics["success"] and not metrics.get("message"):
            metrics["message"] = "the Hebbian networks did not converge within 5 learning trials"
        ctx.save("trajectory_robot_frame", rtraj)
        self.pp_.execution(episodes["combined"], task, self.pp_.place_target(task)[0]).save(
            ctx.path("data", "execution.npz"))
        for name, rec in episodes.items():
            save_arrays(ctx.path("data", f"episode_{name}.npz"), "combined_episode", rec.arrays,
                        {"policy": name, "hold_end": rec.hold_end, "n_approach": rec.n_approach,
                         "liftoff_t_s": rec.liftoff_t_s})
        if self.figures:
            self._figures(ctx, task, pl, traj, episodes, plan)
        return metrics

    # ------------------------------------------------------------------ stages (shared with compare)
    def plan(self, task: TaskConfig, robot: Robot) -> EpisodePlan:
        """The episode plan: pickplace's execution settings (its force-gated lift included), a hold of
        ``task.duration_s`` (at most cup_water's ``hold_settle_s`` of waiting before the Hebbian policy lifts),
        commands capped at ``force_cap_fraction`` of the robot's grip-force limit."""
        pp = self.pp_
        return EpisodePlan(pp.approach_s, pp.contact_force_n, pp.release_clearance_m, pp.settle_s, task.duration_s,
                           self.clock_ramp_s, self.force_cap_fraction * float(robot.grip_force_limit_n),
                           self.cw_.hold_settle_s, pp.lift_gate_tolerance(), pp.force_gate_s, self.still_grasp)

    def build_plugins(self, ctx: RunContext) -> Plugins:
        """The robot (``robot`` group), the demonstration's force source and learner, the fingertip,
        the camera and the Hebbian learner, each built by name from its config node and checked against
        its protocol before any stage runs."""
        demo = self.pp_.build_plugins(ctx, source_node=self.demo_sensor, source_key="experiment.demo_sensor",
                                      flex=False, needed_by="combined")
        tactile = ctx.build("sensor", self.tactile, path="experiment.tactile")
        camera = ctx.build("sensor", self.vision, path="experiment.vision")
        grasp_learner = ctx.build("learner", self.grasp_learner, path="experiment.grasp_learner")
        check_plugins(tactile, camera, grasp_learner, keys=("experiment.tactile", "experiment.vision",
                                                            "experiment.grasp_learner"), needed_by="combined")
        return Plugins(demo.robot, demo.source, demo.learner, tactile, camera, grasp_learner)

    def demonstrate(self, ctx: RunContext, task: TaskConfig, pl: Plugins
                    ) -> tuple[Trajectory, dict, DemonstrationSet]:
        """Calibrate, demonstrate the empty cup and learn the trajectory (pickplace's stages; with
        ``experiment.pickplace.demonstrations``, the recorded demonstrations of that dataset instead).

        Returns the trajectory (demonstrator's frame), its metrics and the demonstrations.
        """
        if self.pp_.demonstrations is not None:  # a dataset of recorded demonstrations: no calibration
            demos, report = self.pp_.recorded_demonstrations(ctx, pl.demo_learner), None
        else:
            report = self.pp_.calibrate(ctx, pl.demo_sensor, None, key="experiment.demo_sensor")
            demos, _ = self.pp_.demonstrate(ctx, dry(task), pl.demo_sensor, None, key="experiment.demo_sensor")
        traj = self.pp_.learn(ctx, pl.demo_learner, demos, task)
        metrics = {**(calibration_metrics(report) if report is not None else {}), **demo_metrics(demos),
                   **learning_metrics(traj, demos)}
        return traj, metrics, demos

    def learn_grasp(self, ctx: RunContext, task: TaskConfig, pl: Plugins) -> tuple[list[TrialRecord], ReceptorNodes]:
        """cup_water's learning lifts on the empty cup until the Hebbian networks converge."""
        return self.cw_.learn(Engine(pl.robot, tactile=pl.tactile, camera=pl.camera), pl.grasp_learner, dry(task),
                              ctx.stream_seed("learning"), ctx.progress)

    def robot_trajectory(self, robot: Robot, task: TaskConfig, traj: Trajectory) -> Trajectory:
        """``traj`` in the robot's frame for ``task``'s cup where the task declares it (``robot.grasp_pose(task)``).

        As in ``pickplace``, with one more constraint: the gripper never goes below the trajectory's
        first pose (the grasp, where it closes on the cup standing on the table), so it does not drag
        the closing fingers down the cup where GMR's blend dips a millimetre during the grasp.
        """
        return self.pp_.to_robot_frame(traj, np.asarray(robot.grasp_pose(task), dtype=float), above_first=True)

    def make_policy(self, name: str, pl: Plugins, nodes: ReceptorNodes | None) -> GripPolicy:
        """A fresh grip policy ``name``; the Hebbian ones get their own copy of the learned networks."""
        if name == "fixed":
            return FixedGrip(self.fixed_grip_n)
        if name == "lfd":
            return DemonstratedGrip()
        cls = {"hebbian": HebbianGrip, "combined": CombinedGrip}.get(name)
        if cls is None:
            raise ConfigError(f"policy {name!r}: unknown; choose from {', '.join(POLICIES)}")
        return cls(copy.deepcopy(pl.grasp_learner), nodes, pl.tactile, self.cw_.start_force_n,
                   self.cw_.touch_settle_s, float(pl.robot.control_dt_s))

    def judge(self, rec: EpisodeRecord, task: TaskConfig, pl: Plugins, policy: GripPolicy,
              trials: list[TrialRecord] | None) -> dict[str, Any]:
        """An episode's metrics (pickplace's judge of the execution, cup_water's hold metrics of the carry,
        :func:`forcelfd.experiments.episode.episode_metrics`) and its success (``held_and_placed``)."""
        learner = policy.learner if isinstance(policy, HebbianGrip) else None
        limit = float(pl.robot.grip_force_limit_n)
        placing = self.pp_.judge(rec, self.pp_.place_target(task)[0], limit, task)
        held = self.cw_.hold_metrics(task, learner, trials or [], rec.carry())
        m = episode_metrics(rec, task, placing=placing, held=held, grip_force_limit_n=limit)
        m["success"] = held_and_placed(m, max_force_ratio=self.max_force_ratio, max_slip_mm=self.max_slip_mm)
        if not m["success"]:
            m["message"] = episode_message(m, task, max_force_ratio=self.max_force_ratio, max_slip_mm=self.max_slip_mm)
        return m

    # ------------------------------------------------------------------ figures
    def _figures(self, ctx: RunContext, task: TaskConfig, pl: Plugins, traj: Trajectory,
                 episodes: dict[str, EpisodeRecord], plan: EpisodePlan) -> None:
        from forcelfd.plots import compare as cplots
        from forcelfd.plots import gmm as gplots
        from forcelfd.plots import pickplace as pplots

        if isinstance(pl.demo_learner, TrialsView):
            ctx.save_figure(gplots.gmr_figure(pl.demo_learner.training_trials(), traj), "fig11_gmr")
        ctx.save_figure(pplots.execution_figure(episodes["combined"].execution_log()), "fig12_robot_execution")
        curves = {name: (rec["t_s"], rec["grip_n"]) for name, rec in episodes.items()}
        rec = episodes["combined"]
        pour = None
        if task.water.mass_kg > 0 and rec.liftoff_t_s is not None:
            t0 = rec.liftoff_t_s + task.water.start_s
            pour = (t0, t0 + task.water.duration_s)
        min_force = min_force_curve(rec, task)
        ctx.save_figure(cplots.episode_grip_figure(curves, (rec["t_s"], rec["nominal_grip_n"]),
                                                   (rec["t_s"], min_force), pour,
                                                   plan.force_cap_n),
                        "fig_combined_grip")


def _nested(name: str, node: Any) -> Any:
    """A parent experiment's parameters, validated by its own schema (errors name ``experiment.<name>``)."""
    values = dict(node or {})
    values.pop("name", None)
    return registry.build("experiment", {"name": name, **values}, path=f"experiment.{name}")

