"""Benchmark: the ``panda`` backend's control and sensing against bare ``stepSimulation`` (and ``mujoco_panda``'s
against bare ``mj_step``, ``bench/mujoco_floor.py``, in the same table).

Scene: the Panda holding a 0.3 kg cup lifted off the table (two fingertip contacts, the arm's
servos and gravity compensation active). From the same saved state each peer advances the same
simulated time with the same engine settings (physics rate, substeps, solver iterations):

- ``control, hold``: ``robot.step()`` with a fixed pose target (grip loop, sensing, observation; the IK runs
  until its solutions settle, ``robot.ik_settle_rad``, then the servos hold);
- ``control, hold, IK every tick``: as ``control, hold`` with ``robot.ik_settle_rad=0`` (a solve every tick);
- ``control, move``: ``robot.step()`` with a new pose each tick (inverse kinematics every tick);
- ``control, move, 1-it. IK``: as ``control, move`` with ``robot.ik_iterations=1 robot.ik_damping=0.06``
  (one solve at a lower damping, which leaves the per-tick error of the default five: the last table);
- ``control, hold, tick mean``: as ``control, hold`` with ``force_reading="tick_mean"`` (one
  ``stepSimulation`` call per physics step and a force read after each) instead of the default
  ``last_step`` (one call per tick, the last step's contacts only);
- ``bare``: ``stepSimulation()`` alone, one call per control tick with the same substeps, the
  fingers held by their joint motors so the cup stays in the hand;
- ``bare, 1 call/step``: ``stepSimulation()`` once per physics step (no substeps);
- ``floor: engine reads``: ``bare`` plus the engine calls any per-tick sensing needs (joint torques,
  contact points, link states, the cup's pose and velocity) without any arithmetic on them;
- ``floor: + core types``: that plus building the observation the core's robot contract returns
  (a ``RobotObservation`` with two ``ContactState``), from constants, with the unchecked constructors
  the backend uses for its own values (``trusted``). The two floors bound what any Python
  implementation of this contract can reach against ``bare``;
- ``floor: + arm command``: that plus the engine calls of this backend's arm control law each tick, as
  ``robot.step`` makes them (inverse kinematics of the held pose, ``ik_iterations`` iterations at
  ``ik_damping``, the gravity torques of its solution, the arm's position servos): the least a control tick costs
  with this controller, so ``control`` minus this peer is the backend's own Python;
- ``floor: + arm command, move``: as that along the poses of ``control, move`` (the IK follows a moving
  target and the arm moves with it): the least a moving tick of this controller costs.

Peers run interleaved, best of ``--repeats``, single-threaded; wall time (simulated seconds per wall
second) and this process's CPU time (steadier on a shared machine) are both reported, each ratio
against ``bare``; ``vs floor`` is the wall time per tick against ``floor: + core types`` at the same
physics rate (for the control rows: the cost of control over that of sensing alone). ``in-loop`` is
the share of a control tick spent in ``stepSimulation``, timed call by call inside the control loop
itself: the ratio to bare stepping without drift between runs. Every peer starts from the held state's
:meth:`~robots.panda.PandaRobot.snapshot` (the engine's state, the controller's, its servo targets).
Also reported: the CPU cost per control tick of the inverse kinematics call (with the robot's
iterations, damping and residual threshold), of the contact sensing pass, and of a held tick without
its physics (``robot.step`` with ``stepSimulation`` a no-op: all of the backend's Python and its other
engine calls), and the end-effector error one tick's IK solve leaves along a slow and a fast move,
with the robot's settings and with those of the ``1-it. IK`` row, from the same state.

Usage::

    python bench/sim.py [--physics-hz 240 300] [--seconds 2] [--repeats 5] [--solver-iterations 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402
import pybullet_data  # noqa: E402

from bullet_floor import bare_ticks  # noqa: E402  (bench/bullet_floor.py)
from forcelfd import registry  # noqa: E402
from forcelfd.robot import RobotCommand, RobotObservation  # noqa: E402
from forcelfd.task import ObjectConfig, TaskConfig  # noqa: E402
from forcelfd.types import ContactState  # noqa: E402
from robots import bullet_scene as bs  # noqa: E402
from robots.control import substep_schedule  # noqa: E402
from robots.panda import ik_damping_kwargs  # noqa: E402


FAST_IK = {"ik_iterations": 1, "ik_damping": 0.06}
"""The robot settings of the ``1-it. IK`` row: one solve at a lower damping."""


def held_robot(physics_hz: float, solver_iterations: int):
    """A robot holding the cup 5 cm above the table, and its snapshot there."""
    robot = registry.build("robot", {"name": "panda", "start": "around", "physics_hz": physics_hz,
                                     "solver_iterations": solver_iterations})
    task = TaskConfig(object=ObjectConfig(mass_kg=0.3, lateral_friction=0.7))
    log = robot.grasp_and_lift(task, 0, grip_force_n=4.0, lift_height_m=0.05, lift_s=0.5, settle_s=0.3, hold_s=0.3)
    if not log.lifted:
        raise RuntimeError("bench/sim.py: the cup was not lifted; the scene to measure is wrong")
    return robot, robot.snapshot()


def timed(fn: Callable[[], None], clock: Callable[[], float] = time.perf_counter) -> float:
    t0 = clock()
    fn()
    return clock() - t0


def measure(physics_hz: float, seconds: float, repeats: int, solver_iterations: int) -> tuple[list, dict]:
    robot, held = held_robot(physics_hz, solver_iterations)
    sc = robot.scene
    cid = sc.cid
    n_ticks = int(round(seconds * robot.arm_hz))
    top = robot.grasp_pose() + np.array([0, 0, 0.05, 0, 0, 0])
    hold_cmds = [RobotCommand(pose=top, grip_force_n=4.0)] * n_ticks
    wave = 0.03 * np.sin(2 * np.pi * np.arange(n_ticks) / n_ticks)
    move_cmds = [RobotCommand(pose=top + np.array([0, w, 0, 0, 0, 0]), grip_force_n=4.0) for w in wave]
    substeps = int(round(physics_hz / robot.arm_hz)) if abs(physics_hz / robot.arm_hz % 1) < 1e-9 else None

    step_simulation = p.stepSimulation
    physics_s = [0.0]

    def timed_step(**kwargs) -> None:  # the physics part of a tick, timed inside the same loop
        t0 = time.perf_counter()
        step_simulation(**kwargs)
        physics_s[0] += time.perf_counter() - t0

    def control(cmds, **settings):
        """``robot.step`` over ``cmds`` with the robot's ``settings`` (its attributes, e.g. ``ik_iterations``)
        changed for the run."""
        def run():
            physics_s[0] = 0.0
            p.stepSimulation = timed_step  # the robot calls pybullet.stepSimulation: its calls are timed
            default = {k: getattr(robot, k) for k in settings}
            for k, v in settings.items():
                setattr(robot, k, v)
            try:
                t0 = time.perf_counter()
                for c in cmds:
                    robot.step(c)
                total = time.perf_counter() - t0
            finally:
                for k, v in default.items():
                    setattr(robot, k, v)
                p.stepSimulation = step_simulation
            run.share = physics_s[0] / total
        return run

    def bare(per_tick: bool):  # the fingers hold the cup with their joint motors: no Python per step
        stepper = bare_ticks(cid, sc.robot, physics_hz, robot.arm_hz, n_ticks, per_tick=per_tick and bool(substeps))

        def run():
            run.elapsed = stepper()
        return run

    def floor(observe: bool, command: bool = False, cmds: list[RobotCommand] = hold_cmds):
        """Bare stepping plus what any per-tick sensing must ask the engine (the joint torques, the
        contact points, the link states, the cup's pose and velocity), no arithmetic; with ``observe``
        also the core's observation types built from constants: the least a tick of this contract costs;
        with ``command`` also the engine calls of the arm's control law, as the robot makes them (inverse
        kinematics of each tick's pose in ``cmds``, gravity torques of its solution, the joints' position
        servos): the least a tick of this controller costs, holding or (with the moving ``cmds``) moving."""
        robot.restore(held)
        obs_args = robot.step(hold_cmds[0])  # a real observation to copy the fields of
        contact = obs_args.contacts
        fields = [f.name for f in dataclasses.fields(contact[0])]
        obs_fields = {f.name: getattr(obs_args, f.name) for f in dataclasses.fields(obs_args)}
        new_contact, new_obs = ContactState.trusted, RobotObservation.trusted  # as the backend builds them

        schedule = substep_schedule(physics_hz, robot.arm_hz, n_ticks).tolist()  # as the control clock
        targets = [(c.pose[:3].tolist(), p.getQuaternionFromEuler(c.pose[3:].tolist())) for c in cmds]
        kp, zeros, ones, iters = (robot.arm_position_gain,) * 7, (0.0,) * 9, (1.0,) * 7, robot.ik_iterations
        damping = ik_damping_kwargs(robot.ik_damping)

        def arm_command(target: list[float], quat: tuple) -> list[float]:
            q = p.calculateInverseKinematics(sc.robot, bs.EE_LINK, target, quat, maxNumIterations=iters,
                                             residualThreshold=1e-10, physicsClientId=cid, **damping)[:7]
            tau = p.calculateInverseDynamics(sc.robot, [*q, 0.0, 0.0], zeros, zeros, physicsClientId=cid)[:7]
            p.setJointMotorControlArray(sc.robot, bs.ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q,
                                        targetVelocities=zeros[:7], forces=bs.ARM_EFFORT_NM, positionGains=kp,
                                        velocityGains=ones, physicsClientId=cid)
            return [*tau, -4.0, -4.0]

        def run():
            torques = [0.0] * 7 + [-4.0, -4.0]
            p.setJointMotorControlArray(sc.robot, bs.FINGER_JOINTS, p.VELOCITY_CONTROL, forces=[0.0, 0.0],
                                        physicsClientId=cid)
            step, motors, contacts, links = p.stepSimulation, p.setJointMotorControlArray, p.getContactPoints, \
                p.getLinkStates
            base, vel, rob, cup = p.getBasePositionAndOrientation, p.getBaseVelocity, sc.robot, sc.cup
            engine, current = p.setPhysicsEngineParameter, 0
            t0, c0 = time.perf_counter(), time.process_time()
            for n, (target, quat) in zip(schedule, targets):
                if n != current:
                    engine(fixedTimeStep=n / physics_hz, numSubSteps=n, physicsClientId=cid)
                    current = n
                if command:
                    torques = arm_command(target, quat)
                motors(rob, bs.MOVABLE_JOINTS, p.TORQUE_CONTROL, forces=torques, physicsClientId=cid)
                step(physicsClientId=cid)
                contacts(rob, cup, physicsClientId=cid)
                links(rob, bs.SENSED_LINKS, computeLinkVelocity=1, physicsClientId=cid)
                base(cup, physicsClientId=cid)
                vel(cup, physicsClientId=cid)
                if observe:
                    cs = tuple(new_contact(*(getattr(c, k) for k in fields)) for c in contact)
                    new_obs(**{**obs_fields, "contacts": cs, "ee_pose": np.array(obs_args.ee_pose),
                               "object_pose": np.array(obs_args.object_pose)})
            run.elapsed = (time.perf_counter() - t0, time.process_time() - c0)
        return run

    peers = {"control, hold": control(hold_cmds), "control, hold, IK every tick": control(hold_cmds, ik_settle_rad=0.0),
             "control, move": control(move_cmds), "control, move, 1-it. IK": control(move_cmds, **FAST_IK),
             "control, hold, tick mean": control(hold_cmds, force_reading="tick_mean")}
    if substeps:
        peers["bare"] = bare(True)
    peers["floor: engine reads"] = floor(False)
    peers["floor: + core types"] = floor(True)
    peers["floor: + arm command"] = floor(True, command=True)
    peers["floor: + arm command, move"] = floor(True, command=True, cmds=move_cmds)
    peers["bare, 1 call/step"] = bare(False)
    best = {name: np.array([np.inf, np.inf]) for name in peers}  # (wall s, cpu s)
    share = {name: 0.0 for name in peers}
    for _ in range(repeats):
        for name, fn in peers.items():
            robot.restore(held)  # the held state, its servo targets, finger drive and the engine's substeps
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            got = getattr(fn, "elapsed", (time.perf_counter() - t0, time.process_time() - c0))
            best[name] = np.minimum(best[name], got)
            share[name] = max(share[name], getattr(fn, "share", 1.0))
    # per-tick costs of the pieces, in the held state
    robot.restore(held)
    for c in hold_cmds[:5]:
        robot.step(c)
    quat = p.getQuaternionFromEuler(top[3:])
    n = 2000
    cpu = time.process_time
    damping = ik_damping_kwargs(robot.ik_damping)
    ik = min(timed(lambda: [p.calculateInverseKinematics(sc.robot, bs.EE_LINK, list(top[:3]), quat,
                                                         maxNumIterations=robot.ik_iterations, residualThreshold=1e-10,
                                                         physicsClientId=cid, **damping)  # as the robot calls it
                            for _ in range(n)], cpu) for _ in range(repeats)) / n
    sense = min(timed(lambda: [robot.sense() for _ in range(n)], cpu) for _ in range(repeats)) / n
    p.stepSimulation = lambda **kwargs: None  # the held tick without its physics: the state stays as it is
    try:
        tick = min(timed(lambda: [robot.step(hold_cmds[0]) for _ in range(n)], cpu) for _ in range(repeats)) / n
    finally:
        p.stepSimulation = step_simulation
    robot.close()
    rows = []
    ref = best.get("bare", best["bare, 1 call/step"])
    floor_wall = best["floor: + core types"][0]
    for name, (wall, cpu) in best.items():
        rows.append((f"{physics_hz:g}", name, seconds / wall, wall / n_ticks * 1e6, ref[0] / wall,
                     cpu / n_ticks * 1e6, ref[1] / cpu, share[name], wall / floor_wall))
    return rows, {"ik_us": ik * 1e6, "sense_us": sense * 1e6, "tick_us": tick * 1e6}


def ik_errors(physics_hz: float, solver_iterations: int) -> list[tuple[str, float, float, float, float]]:
    """Per-tick end-effector error (mm) of one IK solve with the robot's settings and with ``FAST_IK``, from
    the same state, against the target, along a slow and a fast move.

    Both solutions are put through forward kinematics on a second, empty client; the arm follows the
    solutions of the robot's settings. Returns ``(move, robot median, robot max, fast median, fast max)``.
    """
    robot, held = held_robot(physics_hz, solver_iterations)
    sc = robot.scene
    cid = sc.cid
    shadow = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=shadow)
    arm = p.loadURDF("franka_panda/panda.urdf", [0, 0, 0], useFixedBase=True, physicsClientId=shadow)

    def ee_of(q) -> np.ndarray:
        for j, v in zip(bs.ARM_JOINTS, q[:7]):
            p.resetJointState(arm, j, v, physicsClientId=shadow)
        return np.array(p.getLinkState(arm, bs.EE_LINK, computeForwardKinematics=1, physicsClientId=shadow)[4])

    top = robot.grasp_pose() + np.array([0, 0, 0.05, 0, 0, 0])
    settings = [(robot.ik_iterations, ik_damping_kwargs(robot.ik_damping)),
                (FAST_IK["ik_iterations"], ik_damping_kwargs(FAST_IK["ik_damping"]))]
    rows = []
    for name, amp_m, period in (("slow: 3 cm, 2 s", 0.03, 200), ("fast: 15 cm, 1 s", 0.15, 100)):
        robot.restore(held)
        err = []
        for k in range(200):
            pose = top + np.array([0, amp_m * np.sin(2 * np.pi * k / period), 0, 0, 0, 0])
            target, quat = pose[:3].tolist(), p.getQuaternionFromEuler(pose[3:].tolist())
            err.append([np.linalg.norm(ee_of(p.calculateInverseKinematics(
                sc.robot, bs.EE_LINK, target, quat, maxNumIterations=iters, residualThreshold=1e-10,
                physicsClientId=cid, **damping)) - pose[:3]) * 1e3 for iters, damping in settings])
            robot.step(RobotCommand(pose=pose, grip_force_n=4.0))
        e = np.array(err)
        rows.append((name, float(np.median(e[:, 0])), float(e[:, 0].max()), float(np.median(e[:, 1])),
                     float(e[:, 1].max())))
    p.disconnect(shadow)
    robot.close()
    return rows


def _print_rows(rows: list[tuple]) -> None:
    for r in rows:
        print(f"{r[0]:>10}  {r[1]:<30} {r[2]:>11.1f} {r[3]:>8.1f} {r[4]:>8.2f} {r[5]:>11.1f} {r[6]:>11.2f} "
              f"{r[7]:>8.2f} {r[8]:>8.2f}")


def _has_mujoco() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("(no mujoco_panda rows: pip install \".[mujoco]\")")
        return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--physics-hz", type=float, nargs="+", default=[240.0, 300.0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per measurement")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--solver-iterations", type=int, default=10)
    ap.add_argument("--no-mujoco", action="store_true", help="leave out the mujoco_panda rows")
    args = ap.parse_args()
    print(f"# python {platform.python_version()}, pybullet {p.getAPIVersion()}, {platform.machine()}, "
          f"{os.cpu_count()} cpus, solver iterations {args.solver_iterations}, best of {args.repeats}, "
          f"{args.seconds:g} s simulated per run, control tick 0.01 s")
    print(f"{'physics Hz':>10}  {'peer':<30} {'x real time':>11} {'us/tick':>8} {'vs bare':>8} "
          f"{'cpu us/tick':>11} {'cpu vs bare':>11} {'in-loop':>8} {'vs floor':>8}")
    costs, control = [], {}
    for hz in args.physics_hz:
        rows, cost = measure(hz, args.seconds, args.repeats, args.solver_iterations)
        costs.append((hz, cost))
        control[f"panda at {hz:g} Hz"] = next(r for r in rows if r[1] == "control, hold")
        _print_rows(rows)
    if not args.no_mujoco and _has_mujoco():
        import mujoco_floor  # bench/mujoco_floor.py

        rows = mujoco_floor.measure(args.seconds, args.repeats)
        control[f"mujoco_panda at {rows[0][0]} Hz"] = next(r for r in rows if r[1] == "mujoco: control, hold")
        _print_rows(rows)
    print()
    print("control tick (hold), x real time: " + ", ".join(f"{k} {r[2]:.0f}x ({r[3]:.0f} us)"
                                                           for k, r in control.items()))
    print()
    print(f"{'physics Hz':>10}  {'IK call':>8} {'sensing':>8} {'no physics':>10}   (cpu us per control tick; "
          f"no physics = a held robot.step with stepSimulation a no-op: all but the physics)")
    for hz, c in costs:
        print(f"{hz:>10g}  {c['ik_us']:>8.1f} {c['sense_us']:>8.1f} {c['tick_us']:>10.1f}")
    print()
    print(f"{'move':<18} {'robot IK mm':>14} {'1-it. IK mm':>17}   (end-effector error of one tick's solve, "
          f"median / max; robot: its ik_iterations and ik_damping; 1-it.: {FAST_IK['ik_iterations']} at "
          f"{FAST_IK['ik_damping']})")
    for name, own_med, own_max, def_med, def_max in ik_errors(args.physics_hz[0], args.solver_iterations):
        print(f"{name:<18} {own_med:>6.3f} / {own_max:<6.3f} {def_med:>7.3f} / {def_max:<7.3f}")


if __name__ == "__main__":
    main()
