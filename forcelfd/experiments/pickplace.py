"""The ``pickplace`` experiment: Lin et al. end to end, from nail images to a robot placing the cup.

Stages (figure 1 of the paper):

1. **Calibrate** the demonstrator's index finger and thumb at the calibration station with the
   configured force source (``sensor``; ``nail_gls``: three sets, fit on two, validate on one).
2. **Demonstrate**: a simulated human (:mod:`forcelfd.experiments.demonstrator`) picks and places
   the cup ``n_demos`` times, with the cup at ``demo_object_xy_m`` and the target ``demonstrator.transport_m``
   further along +x (the paper's single pose), or each trial's cup and target drawn, seeded, within
   ``demo_spread_m`` of those; each demonstration records its frames (the object at pick-up, the place
   target) in ``meta["frames"]``; two cameras track the fingertips at 30 fps and the force source
   estimates the fingertip forces from what it sees at the demonstration station. The learner
   never sees the true force; the FlexiForce sensors on the cup are read alongside.
3. **Learn**: the learner (``gmm_gmr``) fits ``[t, pose, force]`` and generates the desired
   motion + force trajectory with its covariances: a frame-conditioned learner
   (:class:`forcelfd.learner.FrameConditioned`, ``tp_gmm``) for the task's frames (``task.object``,
   ``task.place``), any other one as demonstrated (a world-frame model replays the demonstrated poses).
4. **Execute**: the trajectory, mapped into the robot's frame (:mod:`forcelfd.experiments.frames`),
   runs on the robot (``panda``) with hybrid motion/force control: position control of the
   gripper, a 1-D force loop on the grip whenever the desired force asks for contact. The cup is
   judged placed against the task's target (``task.place``, :meth:`TaskConfig.place_pose`). ``success``: lifted,
   placed, no force-limit hit, the force-gated lift not timed out, and the object not crushed (``crushed``,
   ``crush_t_s``: the execution's true grip force against ``task.object.crush_force_n``, with a ``message``).

Worlds. The demonstrator's table and the robot's share their coordinates up to ``frame_yaw_rad`` (a
rotation about the vertical through the robot's base): the task's poses, in the robot's table
coordinates, are the demonstrator's rotated by it; heights are anchored at the grasp (the demonstrated
grasp height lands on the robot's grasp pose). Demonstrations, their frames and the frames a
frame-conditioned learner is asked for are all in the demonstrator's coordinates.
5. **Report**: metrics, the paper's figures 5-12 and the data files.

Every plugin is built and checked against its protocol before the first stage
(:class:`forcelfd.sources.ForceSource`, :class:`forcelfd.learner.DemonstrationLearner`,
:class:`forcelfd.robot.Robot`). The stages are public methods (:meth:`PickPlaceExperiment.calibrate`,
:meth:`~PickPlaceExperiment.demonstrate`, :meth:`~PickPlaceExperiment.learn`,
:meth:`~PickPlaceExperiment.execute`, :meth:`~PickPlaceExperiment.judge`) and functions
(:func:`demo_metrics`, :func:`learning_metrics`) that ``combined`` and ``compare`` compose.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any

import numpy as np

from forcelfd.contracts import call, require
from forcelfd.errors import ConfigError, DataError
from forcelfd.experiments.demonstrator import FINGERS, DemonstratorConfig, perform, track_poses
from forcelfd.experiments.episode import (DemonstratedGrip, EpisodePlan, EpisodeRecord, ExecutionLog,
                                          judge_execution, lift_gate_metrics, run_episode)
from forcelfd.experiments.frames import demo_to_robot, rot_z
from forcelfd.io import write_json
from forcelfd.learner import (DemonstrationLearner, FrameConditioned, FramesFigure, MixtureView, SavableLearner,
                              TaskFrame, TrialsView, demo_frames)
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.robot import Robot, TableReach
from forcelfd.runner import RunContext, json_safe
from forcelfd.sources import CalibrationView, ForceMeasurement, ForceSource, SavableSource
from forcelfd.task import TaskConfig
from forcelfd.types import Demonstration, DemonstrationSet, Trajectory
from forcelfd.video import VideoRecorder, optional_recorder, require_renderable
from forcelfd.video import film as film_hook

log = logging.getLogger("forcelfd")

__all__ = ["PickPlaceExperiment", "DemoPlugins", "build_demonstration", "demo_metrics", "learning_metrics",
           "learned_force_rms", "check_demo_plugins", "ExecutionLog", "mean_frames"]


@dataclasses.dataclass
class DemoPlugins:
    """The plugins of learning from demonstration, built by name from the config and checked.

    ``source``: the demonstrator's force source; ``flex``: the thin-film sensors read alongside (None:
    none); ``learner``: the demonstration learner; ``robot``: the backend that executes.
    """

    source: ForceSource
    flex: ForceSource | None
    learner: DemonstrationLearner
    robot: Robot


def check_demo_plugins(pl: DemoPlugins, *, keys: dict[str, str], needed_by: str) -> DemoPlugins:
    """``pl`` if each plugin implements its protocol, else one ConfigError naming the config key (``keys``:
    field -> config path), the plugin and the missing methods."""
    require(pl.source, ForceSource, key=keys["source"], needed_by=needed_by, example="sensor=nail_gls")
    if pl.flex is not None:
        require(pl.flex, ForceSource, key=keys["flex"], needed_by=needed_by, example="name: flexiforce")
    require(pl.learner, DemonstrationLearner, key=keys["learner"], needed_by=needed_by, example="learner=gmm_gmr")
    if not isinstance(pl.robot, Robot):
        raise ConfigError(f"{keys['robot']}: plugin {type(pl.robot).__module__}.{type(pl.robot).__qualname__} is "
                          f"not a forcelfd.robot.Robot (reset, step, close, grasp_pose, open_width_m); {needed_by} "
                          f"needs one, e.g. robot=panda")
    return pl


def build_demonstration(t_frames: np.ndarray, poses: np.ndarray, measured: list[ForceMeasurement],
                        meta: dict, extras: dict[str, np.ndarray]) -> Demonstration:
    """A :class:`Demonstration` of the frames where every finger's force estimate is valid.

    Invalid frames (finger not found, saturated, badly registered) are dropped, never turned into a
    force of zero; the count is kept in ``meta["dropped_frames"]``.
    """
    valid = np.logical_and.reduce([m.valid for m in measured])
    if valid.sum() < 10:
        reasons = sorted({r for m in measured for r in m.reason if r})
        raise DataError(f"demonstration {meta.get('trial')}: only {int(valid.sum())} of {valid.size} frames have a "
                        f"valid force estimate for every finger (reasons: {', '.join(reasons) or 'none'})")
    force = np.stack([m.force_n[valid] for m in measured])
    return Demonstration(t_frames[valid], poses[:, valid], force, fingers=FINGERS,
                         meta={**meta, "dropped_frames": int((~valid).sum())},
                         extras={k: v[valid] for k, v in extras.items()})


def _resample(t_to: np.ndarray, t_from: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (T, d) from ``t_from`` onto ``t_to``."""
    return np.stack([np.interp(t_to, t_from, values[:, j]) for j in range(values.shape[1])], axis=1)


@register("experiment", "pickplace")
@dataclasses.dataclass
class PickPlaceExperiment:
    """Lin et al. end to end: nail-camera calibration, demonstrations, GMM/GMR, robot pick-and-place."""

    n_demos: int = param(3, ge=1, le=50, doc="demonstrated trials (the paper: 3)")
    camera_position_sd_m: float = param(0.001, ge=0.0, le=0.02, unit="m", doc="fingertip tracking noise per camera")
    camera_angle_sd_rad: float = param(0.01, ge=0.0, le=0.5, unit="rad", doc="orientation tracking noise per camera")
    n_cameras: int = param(2, ge=1, le=8, doc="cameras tracking the fingertips (averaged)")
    demonstrator: DemonstratorConfig = dataclasses.field(default_factory=DemonstratorConfig)
    flexiforce: dict = param({"name": "flexiforce"}, doc="thin-film sensor on the cup (a sensor node); {} = none")
    tare_s: float = param(0.3, ge=0.0, le=2.0, unit="s",
                          doc="each recording starts with the fingers free: the mean estimate over this window "
                              "is the force source's zero at this station, subtracted (0 = no tare)")
    approach_s: float = param(1.5, gt=0.0, le=10.0, unit="s", doc="move from the robot's start to the first pose")
    contact_force_n: float = param(0.25, gt=0.0, unit="N", doc="desired grip above which the grip is force-controlled")
    release_clearance_m: float = param(0.02, ge=0.0, le=0.1, unit="m",
                                       doc="finger gap from the cup on release (wider than on approach)")
    settle_s: float = param(0.5, ge=0.0, le=5.0, unit="s", doc="time after the trajectory before judging the place")
    frame_yaw_rad: float = param(0.0, ge=-3.1416, le=3.1416, unit="rad",
                                 doc="the demonstrator's table rotated about the vertical through the robot's base "
                                     "into the robot's (the task's poses are the robot's)")
    demo_object_xy_m: list[float] = param([0.5, 0.0], ge=-1.0, le=1.0, unit="m",
                                          doc="where the demonstrations' cup stands (robot's table coordinates); "
                                              "the target is demonstrator.transport_m further along +x")
    demo_spread_m: float = param(0.0, ge=0.0, le=0.2, unit="m",
                                 doc="each demonstration's cup and target drawn, seeded, uniformly within this "
                                     "radius of demo_object_xy_m and its target (0: the paper's single pose)")
    lift_fraction: float = param(0.5, gt=0.0, le=1.0, doc="'lifted' once the cup rose this share of the demo's lift")
    place_tolerance_m: float = param(0.02, gt=0.0, unit="m", doc="'placed' within this distance of the target")
    landing_m: float = param(0.005, ge=0.0, le=0.05, unit="m", doc="the executed path's heights within this band "
                             "over the grasp height are bent smoothly onto it (0 = a hard clamp, the paper's replay)")
    lift_force_tolerance: float = param(0.1, ge=0.0, le=1.0, doc="force-gated lift (Lin et al.): the arm holds its "
                                        "pose after the grasp until the measured grip is within this fraction of "
                                        "the learned force; 1 = no gate")
    force_gate_s: float = param(2.0, gt=0.0, le=30.0, unit="s", doc="the run ends, unsuccessful, if the grip has not "
                                "reached the learned force this long after the lift should have started")
    demonstrations: str | None = param(None, doc="a LeRobot dataset folder (v3.0 or v2.1) of recorded "
                                       "demonstrations: calibration and demonstration are skipped and the learner is "
                                       "fitted from it (forcelfd.dataset); null: the simulated demonstrator")
    demo_pose_feature: str = param("action.fingertip_pose", doc="the dataset's feature of the fingertip poses: 6 "
                                   "values per finger (x, y, z m; roll, pitch, yaw rad) or 7 (position, quaternion "
                                   "x, y, z, w)")
    demo_force_feature: str = param("action.fingertip_force", doc="the dataset's feature of the fingertip forces: 3 "
                                    "values per finger (normal, shear x, shear y N) or 1 (normal)")
    demo_frame_features: dict | None = param(None, doc="features the task frames come from, e.g. {object: "
                                             "observation.object_pose, place: observation.place_pose} (the object "
                                             "at the first frame, the place at the last); null: the episodes' metadata")
    figures: bool = param(True, doc="draw the figures")
    video: bool = param(False, doc="record the robot's execution: figures/pickplace.mp4 (a fixed camera, the "
                        "grip forces written on each frame) and figures/pickplace_keyframes.png; needs a robot "
                        "that renders (robot=panda: about 2 s of wall time per simulated second)")

    def __post_init__(self) -> None:
        if len(self.demo_object_xy_m) != 2:
            raise ConfigError(f"experiment.demo_object_xy_m: expected [x, y] in m, got {self.demo_object_xy_m!r}")

    # ------------------------------------------------------------------ stages
    def run(self, ctx: RunContext) -> dict:
        task = ctx.task()
        pl = self.build_plugins(ctx)
        self.check_reach(pl.robot, task)
        if self.video:
            require_renderable(pl.robot, needed_by="pickplace")
        metrics: dict[str, Any] = ctx.metrics  # filled stage by stage: a crash keeps what finished
        recorded = self.demonstrations is not None
        views = None
        stages = ctx.progress(["load", "learn", "execute"] if recorded else
                              ["calibrate", "demonstrate", "learn", "execute"], desc="pickplace")
        with pl.robot:
            for stage in stages:
                stages.set_postfix_str(stage)
                t0 = time.perf_counter()
                if stage == "calibrate":
                    metrics.update(calibration_metrics(self.calibrate(ctx, pl.source, pl.flex)))
                elif stage == "load":
                    demos = self.recorded_demonstrations(ctx, pl.learner)
                    metrics.update(demo_metrics(demos))
                elif stage == "demonstrate":
                    demos, views = self.demonstrate(ctx, task, pl.source, pl.flex)
                    metrics.update(demo_metrics(demos))
                elif stage == "learn":
                    traj = self.learn(ctx, pl.learner, demos, task)
                    metrics.update(learning_metrics(traj, demos))
                else:
                    with optional_recorder(ctx, self.video, "pickplace", pl.robot, "pickplace") as film:
                        run_log, judged = self.execute(ctx, task, pl.robot, traj, film=film)
                    metrics.update(judged)
                    if film is not None:
                        metrics.update(film.metrics())
                metrics[f"{stage}_wall_s"] = time.perf_counter() - t0
        metrics["success"] = bool(metrics.get("lifted") and metrics.get("placed") and not metrics.get("crushed")
                                  and not metrics.get("force_limit_hits") and not metrics.get("lift_gate_timed_out"))
        if not metrics["success"]:
            metrics["message"] = _failure_message(metrics, task)
            log.warning("pickplace: %s", metrics["message"])
        if self.figures:
            t0 = time.perf_counter()
            self._figures(ctx, pl.source, views, demos, pl.learner, traj, run_log, task)
            metrics["figures_wall_s"] = time.perf_counter() - t0
        return metrics

    def build_plugins(self, ctx: RunContext, *, source_node: Any = None, source_key: str = "sensor",
                      flex: bool = True, needed_by: str = "pickplace") -> DemoPlugins:
        """The force source (``sensor`` group, or ``source_node`` at ``source_key``), the thin-film sensors
        (``experiment.flexiforce``, when ``flex``), the learner and the robot, built and checked before any
        stage runs (so a bad parameter or a missing method stops the run at once)."""
        source = ctx.build("sensor", source_node, path=source_key)
        flex_s = ctx.build("sensor", self.flexiforce, path="experiment.flexiforce") if flex and self.flexiforce \
            else None
        pl = DemoPlugins(source, flex_s, ctx.build("learner"), ctx.build("robot"))
        return check_demo_plugins(pl, keys={"source": source_key, "flex": "experiment.flexiforce",
                                            "learner": "learner", "robot": "robot"}, needed_by=needed_by)

    def check_reach(self, robot: Robot, task: TaskConfig) -> None:
        """Stop, naming the key, if a robot that says where it reaches (:class:`forcelfd.robot.TableReach`) cannot
        reach the task's object (``task.object``), its target (``task.place``) or the demonstrated poses
        (``experiment.demo_object_xy_m`` and its target, ``experiment.demo_spread_m`` around them: what a
        world-frame learner replays). Called before the first stage."""
        if not isinstance(robot, TableReach):
            return
        robot.check_reach(task.object.xy_m, task.object.yaw_rad, key="task.object.xy_m")
        xy, yaw = self.place_target(task)
        key = "task.place.xy_m" if task.place.xy_m is not None else "task.place.xy_m (null: task.object.xy_m + the " \
            "demonstrated carry experiment.demonstrator.transport_m)"
        robot.check_reach(xy, yaw, key=key, yaw_key="task.place.yaw_rad")
        ring = [(0.0, 0.0)] + [(math.cos(a), math.sin(a)) for a in np.linspace(0.0, 2 * math.pi, 16, endpoint=False)]
        for centre, name in zip(self.demo_centres(), ("experiment.demo_object_xy_m", "its target")):
            for k, (c, s) in enumerate(ring):
                where = name if k == 0 else f"experiment.demo_spread_m = {self.demo_spread_m:g} m around {name}"
                robot.check_reach(centre + self.demo_spread_m * np.array([c, s]), 0.0, key=where,
                                  yaw_key="the demonstrations' yaw")
                if self.demo_spread_m == 0.0:
                    break

    def demo_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the demonstrations' cup stands and where it is set down without spread ((2,) m each, the robot's
        table coordinates): ``demo_object_xy_m`` and ``demonstrator.transport_m`` further along +x."""
        obj = np.asarray(self.demo_object_xy_m, dtype=np.float64)
        return obj, obj + np.array([self.demonstrator.transport_m, 0.0])

    def place_target(self, task: TaskConfig) -> tuple[np.ndarray, float]:
        """The task's place target ``(xy (2,) m, yaw rad)`` in the robot's table coordinates: ``task.place``, or
        the object's position and yaw moved on by the demonstrated carry (:meth:`TaskConfig.place_pose`)."""
        return task.place_pose(self.demonstrator.transport_m)

    def task_frames(self, task: TaskConfig) -> dict[str, TaskFrame]:
        """The task's frames in the demonstrator's coordinates (what a frame-conditioned learner is asked for):
        ``object`` (the cup's base at pick-up and its yaw) and ``place`` (the target on the table)."""
        place_xy, place_yaw = self.place_target(task)
        return {"object": self._demo_frame(task.object.xy_m, task.object.yaw_rad),
                "place": self._demo_frame(place_xy, place_yaw)}

    def _demo_frame(self, xy_robot, yaw_robot: float) -> TaskFrame:
        """A table pose of the robot's world as a frame of the demonstrator's (rotated back by ``frame_yaw_rad``)."""
        xy = rot_z(-self.frame_yaw_rad)[:2, :2] @ np.asarray(xy_robot, dtype=np.float64)
        return TaskFrame(np.array([xy[0], xy[1], 0.0]), float(yaw_robot) - self.frame_yaw_rad)

    def demo_poses(self, rng: np.random.Generator) -> list[dict[str, TaskFrame]]:
        """Each demonstration's frames (``object``, ``place``; the demonstrator's coordinates): the centres of
        :meth:`demo_centres`, each moved, with ``demo_spread_m`` > 0, uniformly within that disc (drawn from
        ``rng``, object then place per trial)."""
        out = []
        for _ in range(self.n_demos):
            poses = []
            for centre in self.demo_centres():
                if self.demo_spread_m > 0:
                    r = self.demo_spread_m * math.sqrt(rng.uniform())
                    a = rng.uniform(0.0, 2 * math.pi)
                    centre = centre + r * np.array([math.cos(a), math.sin(a)])
                poses.append(self._demo_frame(centre, 0.0))
            out.append(dict(zip(("object", "place"), poses)))
        return out

    def recorded_demonstrations(self, ctx: RunContext, learner: DemonstrationLearner | None = None
                                ) -> DemonstrationSet:
        """The demonstrations of the dataset ``demonstrations`` (its features ``demo_pose_feature`` and
        ``demo_force_feature``, the frames from ``demo_frame_features`` or the episodes' metadata), saved as
        ``data/demonstrations.npz``; a frame-conditioned ``learner`` needs every frame it names."""
        from forcelfd.dataset import load_demonstrations

        demos = load_demonstrations(self.demonstrations, pose_feature=self.demo_pose_feature,
                                    force_feature=self.demo_force_feature, frame_features=self.demo_frame_features)
        if isinstance(learner, FrameConditioned):
            for k, d in enumerate(demos):
                missing = [n for n in learner.frame_names if n not in demo_frames(d.meta)]
                if missing:
                    raise DataError(f"{self.demonstrations}: episode {k} records no {', '.join(missing)} frame, which "
                                    f"the learner needs; name the features it comes from in "
                                    f"experiment.demo_frame_features (e.g. {{object: observation.object_pose}})")
        ctx.save("demonstrations", demos)
        return demos

    def calibrate(self, ctx: RunContext, source: ForceSource, flex: ForceSource | None, key: str = "sensor") -> dict:
        """Calibrate the force source (and the thin-film sensors) per finger at the calibration station;
        returns the source's JSON-safe report (``rms_n``, ...), also saved in the run's data folder."""
        seed = ctx.stream_seed("calibration")
        report = call(source, "calibrate", key=key, expect=dict, fingers=FINGERS, seed=seed)
        if isinstance(source, SavableSource):  # cache the fitted per-finger models in the run folder
            source.save(ctx.path("data", "calibration", "models").parent)
        if flex is not None:
            call(flex, "calibrate", key="experiment.flexiforce", fingers=FINGERS, seed=seed)
        write_json(ctx.path("data", "calibration_report.json"), json_safe(report))
        return report

    def demonstrate(self, ctx: RunContext, task: TaskConfig, source: ForceSource, flex: ForceSource | None,
                    key: str = "sensor") -> tuple[DemonstrationSet, list[dict]]:
        """``n_demos`` trials of the simulated human on ``task``, their forces measured by ``source``.

        Returns the demonstrations (saved as ``data/demonstrations.npz``) and, per trial, what the figures
        show: ``{"true": the performed trial, "nail": [ForceMeasurement per finger], "flex": ... or None}``.
        """
        rng = ctx.rng("demonstrator")
        demo_poses = self.demo_poses(ctx.rng("demo_poses"))
        trials, views = [], []
        for i in ctx.progress(range(self.n_demos), desc="demonstrations", total=self.n_demos):
            frames = demo_poses[i]
            true = perform(task, self.demonstrator, rng, object_pose=_table_pose(frames["object"]),
                           place_pose=_table_pose(frames["place"]))
            seed = ctx.stream_seed(f"demo{i}")
            nail = [call(source, "measure", f, true.t_s, true.force_n[k], seed + k, key=key, expect=ForceMeasurement)
                    for k, f in enumerate(FINGERS)]
            t_frames = nail[0].t_s
            poses = track_poses(t_frames, true, ctx.rng(f"tracking{i}"), n_cameras=self.n_cameras,
                                position_sd_m=self.camera_position_sd_m, angle_sd_rad=self.camera_angle_sd_rad)
            measured = [_tared(m, self.tare_s) for m in [nail[0]] + [_on_frames(m, t_frames) for m in nail[1:]]]
            extras = {"true_force_n": np.stack([_resample(t_frames, true.t_s, true.force_n[k])
                                                for k in range(len(FINGERS))], axis=1)}
            flex_m = None
            if flex is not None:
                flex_m = [call(flex, "measure", f, true.t_s, true.force_n[k], seed + 100 + k, key="experiment.flexiforce",
                               expect=ForceMeasurement) for k, f in enumerate(FINGERS)]
                extras["flexiforce_n"] = np.stack([_resample(t_frames, m.t_s, np.nan_to_num(m.force_n))
                                                   for m in flex_m], axis=1)
            meta = {"object": task.object.name, "demonstrator": "simulated", "seed": int(ctx.seed), "trial": i,
                    "margin": true.margin, "frames": {name: f.to_meta() for name, f in frames.items()}}
            trials.append(build_demonstration(t_frames, poses, measured, meta, extras))
            views.append({"true": true, "nail": nail, "flex": flex_m})
        demos = DemonstrationSet(tuple(trials), meta={"task": "pickplace", "object": task.object.name})
        ctx.save("demonstrations", demos)
        return demos, views

    def learn(self, ctx: RunContext, learner: DemonstrationLearner, demos: DemonstrationSet,
              task: TaskConfig | None = None) -> Trajectory:
        """Fit ``learner`` on ``demos`` and generate the desired trajectory (demonstrator's frame); both saved.

        With a ``task`` and a frame-conditioned learner (:class:`forcelfd.learner.FrameConditioned`), the trajectory
        is generated for the task's frames (:meth:`task_frames`); otherwise as the learner learned it
        (``generate()``: a world-frame learner replays the demonstrated poses). ``meta["frames"]`` of the result
        names the frames it is for (the demonstrations' mean frames for the latter).
        """
        call(learner, "fit", demos, key="learner")
        traj = self.generate(learner, demos, task)
        ctx.save("trajectory_demo_frame", traj)
        if isinstance(learner, SavableLearner):
            learner.save(ctx.path("data", "learner.npz"))
        return traj

    def generate(self, learner: DemonstrationLearner, demos: DemonstrationSet, task: TaskConfig | None = None
                 ) -> Trajectory:
        """The fitted ``learner``'s trajectory for ``task`` (see :meth:`learn`), ``meta["frames"]`` set."""
        if task is not None and isinstance(learner, FrameConditioned):
            frames = self.task_frames(task)
            traj = call(learner, "generate_at", frames, key="learner", expect=Trajectory)
        else:
            frames = mean_frames(demos)
            traj = call(learner, "generate", key="learner", expect=Trajectory)
        return dataclasses.replace(traj, meta={**traj.meta, "frames": {n: f.to_meta() for n, f in frames.items()}})

    # ------------------------------------------------------------------ robot
    def execute(self, ctx: RunContext, task: TaskConfig, robot: Robot, traj: Trajectory,
                film: VideoRecorder | None = None) -> tuple[ExecutionLog, dict]:
        """Map ``traj`` into the robot's frame and run it with the demonstrated grip; the log and its judging
        (``film``: record the episode into it; the caller closes it, see :func:`forcelfd.video.optional_recorder`).

        One execution path with ``combined`` and ``compare`` (:func:`forcelfd.experiments.episode.run_episode`):
        an approach with the fingers open, then the trajectory on its own clock (no hold extension) with the
        grip force-controlled, with hysteresis, while the desired force asks for contact, the opening
        position-controlled otherwise, and the hand opening once the trajectory is over.
        """
        seed = ctx.stream_seed("robot")
        rtraj = self.to_robot_frame(traj, np.asarray(robot.grasp_pose(task), dtype=float))
        ctx.save("trajectory_robot_frame", rtraj)
        plan = EpisodePlan(self.approach_s, self.contact_force_n, self.release_clearance_m, self.settle_s,
                           hold_s=None, force_cap_n=math.inf, lift_force_tolerance=self.lift_gate_tolerance(),
                           force_gate_s=self.force_gate_s)
        rec = run_episode(robot, task, rtraj, DemonstratedGrip(), plan, seed, progress=ctx.progress,
                          on_tick=None if film is None else film_hook(film, task))
        target = self.place_target(task)[0]
        judged = {**self.judge(rec, target, robot.grip_force_limit_n, task), **lift_gate_metrics(rec)}
        self.execution(rec, task, target).save(ctx.path("data", "execution.npz"))
        return rec.execution_log(), judged

    def lift_gate_tolerance(self) -> float | None:
        """The plan's ``lift_force_tolerance``: None (no gate) when ``lift_force_tolerance`` is 1."""
        return None if self.lift_force_tolerance >= 1.0 else self.lift_force_tolerance

    def to_robot_frame(self, traj: Trajectory, grasp: np.ndarray, *, above_first: bool = False) -> Trajectory:
        """``traj`` (demonstrator's coordinates) in the robot's world: positions turned by ``frame_yaw_rad`` about
        the vertical through the base (the tables share their coordinates), heights anchored so that the
        demonstrated grasp height lands on ``grasp`` (the backend's grasp pose, (6,)), and the gripper never
        below it; with ``above_first`` never below the trajectory's first pose either. The gripper keeps the
        grasp's orientation, turned by the trajectory's change of yaw from its start plus the yaw of the object
        frame the trajectory is for (``meta["frames"]["object"]``, 0 without)."""
        anchor = np.array([0.0, 0.0, float(grasp[2]) - self.demonstrator.grasp_height_m])
        z_min = float(grasp[2])
        if above_first:
            z_min = max(z_min, float(traj.pose[0, 2] + anchor[2]))
        start_yaw = float(((traj.meta or {}).get("frames") or {}).get("object", {}).get("yaw_rad", 0.0))
        return demo_to_robot(traj, cup_base_m=anchor, gripper_rpy_rad=grasp[3:], frame_yaw_rad=self.frame_yaw_rad,
                             z_min_m=z_min, landing_m=self.landing_m, start_yaw_rad=start_yaw)

    def judge(self, rec: EpisodeRecord, target_xy: np.ndarray, limit_n: float, task: TaskConfig) -> dict:
        """Lifted, dropped, placed (against ``target_xy`` (2,) m, the task's place: :meth:`place_target`) and
        force-tracking metrics of one episode (``limit_n``: the robot's grip limit, N), and whether the grip crushed
        the object (``crushed``, ``crush_t_s``); see :func:`forcelfd.experiments.episode.judge_execution`."""
        return judge_execution(rec.execution_log(), self.execution(rec, task, target_xy), target_xy,
                               lift_m=self.lift_m, place_tolerance_m=self.place_tolerance_m,
                               grip_force_limit_n=limit_n, task=task)

    @property
    def lift_m(self) -> float:
        """The rise (m) that counts as lifted: ``lift_fraction`` of the demonstrated lift."""
        return self.lift_fraction * self.demonstrator.lift_height_m

    def execution(self, rec: EpisodeRecord, task: TaskConfig, target_xy: np.ndarray):
        """``rec``'s saved execution with what judging its place again needs (target, lift and tolerance, m)."""
        return rec.execution(task, place_target_xy_m=[float(v) for v in np.asarray(target_xy).reshape(2)],
                             lift_m=self.lift_m, place_tolerance_m=self.place_tolerance_m)

    # ------------------------------------------------------------------ figures
    def _figures(self, ctx: RunContext, source: ForceSource, views: list[dict] | None, demos: DemonstrationSet,
                 learner: DemonstrationLearner, traj: Trajectory, run: ExecutionLog, task: TaskConfig | None = None
                 ) -> None:
        from forcelfd.plots import gmm as gplots
        from forcelfd.plots import nail as nplots
        from forcelfd.plots import pickplace as pplots

        # recorded demonstrations (views None): no calibration, no simulated trial to show
        if views is not None and isinstance(source, CalibrationView) and source.calibration_:
            ctx.save_figure(nplots.segmentation_figure(source.segmentation_steps(FINGERS[0]),
                                                       title=f"{FINGERS[0]} finger"), "fig05_segmentation")
            ctx.save_figure(nplots.gls_validation_figure(source.calibration_), "fig06_gls_validation")
        if views is not None:
            v = views[0]
            truth = {f: (v["true"].t_s, v["true"].force_n[k]) for k, f in enumerate(FINGERS)}
            ctx.save_figure(nplots.nail_force_figure(dict(zip(FINGERS, v["nail"])), truth), "fig07_nail_force")
            if v["flex"]:
                ctx.save_figure(nplots.flexiforce_figure(dict(zip(FINGERS, v["flex"])), truth), "fig08_flexiforce")
        finger = "index" if "index" in demos.fingers else demos.fingers[0]
        ctx.save_figure(gplots.demonstrations_figure(demos, finger), "fig09_demonstrations")
        if isinstance(learner, TrialsView):
            trials = learner.training_trials()
            if isinstance(learner, MixtureView):
                mix = learner.mixture()
                ctx.save_figure(gplots.gmm_figure(trials, mix.weights, mix.means, mix.covariances,
                                                  title=_gmm_title(traj, len(trials), mix.weights.size)), "fig10_gmm")
            ctx.save_figure(gplots.gmr_figure(trials, traj), "fig11_gmr")
        ctx.save_figure(pplots.execution_figure(run), "fig12_robot_execution")
        if isinstance(learner, FramesFigure):  # a frame-conditioned learner's view of its frames
            frames = self.task_frames(task) if task is not None and isinstance(learner, FrameConditioned) else None
            name = str((traj.meta or {}).get("learner") or "learner")
            ctx.save_figure(learner.frames_figure(frames), f"{name}_frames")


def _gmm_title(traj: Trajectory, n_trials: int, n_components: int) -> str:
    """Fig. 10's title: the mixture and the signal its learner fitted (``traj.meta["finger"]``: a finger's, or the
    two fingers' mean by default, where Lin et al. fit the index finger's)."""
    finger = str((traj.meta or {}).get("finger") or "mean")
    signal = ("the two fingers' mean force and midpoint pose" if finger == "mean"
              else f"the {finger} finger's force and pose")
    return f"GMM of {n_trials} demonstrations, K = {n_components}\nover {signal} (learner.finger={finger})"


def _failure_message(m: dict, task) -> str:
    """Why a run did not succeed, in one sentence a user can act on."""
    need = task.min_grip_force_n()
    limit = m.get("grip_force_limit_n")
    if m.get("crushed"):
        return task.crush_message(m.get("crush_t_s"))
    if m.get("lift_gate_timed_out"):
        return (f"the grip reached only {m['lift_gate_force_n']:.2f} N of the learned {m['lift_gate_target_n']:.2f} N "
                f"per finger in {m['lift_gate_wait_s']:.1f} s at the grasp, so the arm did not lift "
                f"(experiment.lift_force_tolerance, experiment.force_gate_s)")
    if m.get("force_limit_hits"):
        return (f"the grip hit the robot's force limit of {limit:g} N per finger in {m['force_limit_hits']} ticks; "
                f"this cup ({task.object.mass_kg:g} kg, friction {task.object.lateral_friction:g}) needs at least "
                f"{need:.2f} N per finger to be held")
    if not m.get("lifted"):
        return (f"the cup was not lifted (rose {1000 * m.get('cup_rise_max_m', 0):.0f} mm); the learned grip peaked at "
                f"{m.get('peak_desired_grip_n', 0):.2f} N per finger against the {need:.2f} N the cup needs")
    if m.get("dropped"):
        return (f"the cup was dropped at t = {m['drop_t_s']:.2f} s: it {m['drop_reason']} ("
                f"{m['carry_slip_mm']:.0f} mm relative to the fingers); the learned grip of "
                f"{m.get('peak_desired_grip_n', 0):.2f} N per finger at its peak, {need:.2f} N holds it")
    target = m.get("place_target_xy_m") or [float("nan")] * 2
    return (f"the cup was lifted but not placed upright and released within experiment.place_tolerance_m of the "
            f"target task.place [{target[0]:.3f}, {target[1]:.3f}] m (it stood {m.get('place_error_m', 0) * 1000:.0f} "
            f"mm away)")


def calibration_metrics(report: dict) -> dict:
    """The run's metrics of a force source's calibration report (``gls_rms_n``: held-out RMS, N, ...)."""
    out = {"gls_rms_n": report.get("rms_n"), "gls_rms_normal_n": report.get("rms_normal_n"),
           "gls_rms_normal_pct_range": report.get("rms_normal_pct_range")}
    if report.get("rms_over_oracle") is not None:
        out["gls_rms_over_oracle"] = report["rms_over_oracle"]
    out["gls_lag_tau_s"] = report.get("lag_tau_s")
    return out


def demo_metrics(demos: DemonstrationSet) -> dict:
    """Error of the demonstrations' estimated normal force against the true one (N), the frames dropped,
    and the thin-film sensors' error when they were read."""
    out = {"demo_dropped_frames": int(sum(d.meta.get("dropped_frames", 0) for d in demos)),
           "demo_trials": len(demos)}
    if not all("true_force_n" in d.extras for d in demos):  # recorded demonstrations: no true force to compare
        return {"demo_force_rms_n": None, **out, "demo_source": str(demos.meta.get("source", ""))}
    est = np.concatenate([d.force_n[:, :, 0].ravel() for d in demos])
    true = np.concatenate([d.extras["true_force_n"][:, :, 0].T.ravel() for d in demos])
    out = {"demo_force_rms_n": float(np.sqrt(np.mean((est - true) ** 2))), **out}
    if "flexiforce_n" in demos[0].extras:
        flex = np.concatenate([d.extras["flexiforce_n"][:, :, 0].T.ravel() for d in demos])
        out["flexiforce_rms_n"] = float(np.sqrt(np.mean((flex - true) ** 2)))
    return out


def learning_metrics(traj: Trajectory, demos: DemonstrationSet) -> dict:
    """``learned_force_rms_n`` / ``learned_force_rms_vs_true_n``: the learned mean force against the demonstrated
    (estimated / true) one (N, :func:`learned_force_rms`), whatever the learner (``gmr_force_rms_n`` and
    ``gmr_force_rms_vs_true_n`` are the same numbers under their old names); ``learner``: its name;
    ``n_components`` only where the learner reports one."""
    with_truth = all("true_force_n" in d.extras for d in demos)
    rms = learned_force_rms(traj, demos, "force_n")
    rms_true = learned_force_rms(traj, demos, "true") if with_truth else None
    out = {"learner": str((traj.meta or {}).get("learner") or ""), "learned_force_rms_n": rms,
           "learned_force_rms_vs_true_n": rms_true,
           "gmr_force_rms_n": rms, "gmr_force_rms_vs_true_n": rms_true}  # the old names, kept as aliases
    if (traj.meta or {}).get("n_components") is not None:  # a mixture's; other learners have none
        out["n_components"] = traj.meta["n_components"]
    return out


def mean_frames(demos: DemonstrationSet) -> dict[str, TaskFrame]:
    """The mean of the demonstrations' frames (``meta["frames"]``: origin and yaw per name; names every trial has)."""
    per = [demo_frames(d.meta) for d in demos]
    names = [n for n in (per[0] if per else {}) if all(n in f for f in per)]
    return {n: TaskFrame(np.mean([f[n].position_m for f in per], axis=0), float(np.mean([f[n].yaw_rad for f in per])))
            for n in names}


def _table_pose(frame: TaskFrame) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a frame on the table."""
    return float(frame.position_m[0]), float(frame.position_m[1]), frame.yaw_rad


def _on_frames(m: ForceMeasurement, t_frames: np.ndarray) -> ForceMeasurement:
    """``m`` on the frame times of the first finger's camera (same clock: usually identical)."""
    if m.t_s.shape == t_frames.shape and np.allclose(m.t_s, t_frames):
        return m
    idx = np.clip(np.searchsorted(m.t_s, t_frames), 0, m.t_s.size - 1)
    return ForceMeasurement(t_frames, m.force_n[idx], m.valid[idx], tuple(m.reason[i] for i in idx),
                            None if m.force_cov is None else m.force_cov[idx])


def _tared(m: ForceMeasurement, tare_s: float) -> ForceMeasurement:
    """``m`` with its mean over the first ``tare_s`` seconds (fingers free: true force 0) subtracted."""
    window = m.valid & (m.t_s - m.t_s[0] < tare_s)
    if tare_s <= 0 or not window.any():
        return m
    zero = m.force_n[window].mean(axis=0)
    return dataclasses.replace(m, force_n=m.force_n - zero)


def learned_force_rms(traj: Trajectory, demos: DemonstrationSet, which: str) -> float:
    """RMS (N) of the learned mean normal force against the mean over trials of the demonstrated one.

    ``which="force_n"``: the force the learner saw (estimated, mean of the fingers); ``"true"``: the
    true force. Each trial is taken from its own start and resampled onto the GMR's time stamps.
    """
    curves = []
    for d in demos:
        t = d.t_s - d.t_s[0]
        f = d.force_n[:, :, 0].mean(0) if which == "force_n" else d.extras["true_force_n"][:, :, 0].mean(1)
        curves.append(np.interp(traj.t_s, t, f))
    mean = np.mean(curves, axis=0)
    return float(np.sqrt(np.mean((traj.force_n[:, 0] - mean) ** 2)))
