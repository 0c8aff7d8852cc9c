"""``python -m forcelfd.plugins``: list the installed plugins, and check one against its protocol.

    python -m forcelfd.plugins                   # kind, name, source, protocol, description
    python -m forcelfd.plugins --kind learner
    python -m forcelfd.plugins --check promp     # fit and generate on synthetic demonstrations, say what fails

The listing builds each plugin with its defaults and says which protocol of its kind it implements, or what it
lacks (``lacks generate()``). ``--check`` runs a plugin through its protocol on synthetic data: fit and
generate for a demonstration learner, the learning and the hold for a grip learner, calibrate and measure for a
force source, reset and read for a tactile sensor or a camera, the conformance subset for a robot (reset, steps,
the grasp pose, the force limit), the hooks for a disturbance.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable

import numpy as np

from forcelfd import registry
from forcelfd.contracts import missing_members
from forcelfd.learner import DemonstrationLearner, GripLearner
from forcelfd.robot import Robot, RobotCommand, RobotObservation
from forcelfd.runner import format_table
from forcelfd.scene import Disturbance, WorldState
from forcelfd.sources import ForceMeasurement, ForceSource, ReceptorArray, VisionSensor
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState, Demonstration, DemonstrationSet, Trajectory

__all__ = ["main", "plugin_rows", "protocol_status", "check_plugin", "PROTOCOLS"]

PROTOCOLS: dict[str, tuple[type, ...]] = {
    "sensor": (ForceSource, ReceptorArray, VisionSensor),
    "learner": (DemonstrationLearner, GripLearner),
    "robot": (Robot,),
    "disturbance": (Disturbance,),
}
"""The protocols a plugin of each kind may implement (one is enough)."""


def protocol_status(kind: str, name: str) -> tuple[bool, str]:
    """``(ok, text)``: the protocol the plugin built with its defaults implements, or what it lacks."""
    try:
        plugin = registry.build(kind, {"name": name})
    except Exception as exc:  # noqa: BLE001 -- the listing reports it instead of failing
        return False, f"cannot build: {exc}"
    if kind == "experiment":
        return (True, "run()") if callable(getattr(plugin, "run", None)) else (False, "lacks run()")
    protocols = PROTOCOLS.get(kind)
    if not protocols:
        return True, ""
    if kind in ("robot", "disturbance"):
        proto = protocols[0]
        return (True, proto.__name__) if isinstance(plugin, proto) else (False, f"not a {proto.__name__}")
    gaps = {p: missing_members(plugin, p) for p in protocols}
    ok = [p.__name__ for p, m in gaps.items() if not m]
    if ok:  # the first that fits: the most specific (a receptor array is also read like a camera)
        return True, ok[0]
    proto, missing = min(gaps.items(), key=lambda kv: len(kv[1]))
    return False, f"lacks {', '.join(m + '()' for m in missing)} ({proto.__name__})"


def plugin_rows(kind: str | None = None) -> list[dict[str, str]]:
    """One row per registered plugin, optionally of one kind: kind, name, source, protocol, description."""
    rows = []
    for s in registry.specs(kind):
        ok, text = protocol_status(s.kind, s.name)
        rows.append({"kind": s.kind, "name": s.name, "source": s.source,
                     "protocol": text if ok else f"FAILS: {text}", "description": s.description})
    return rows


# --- checks on synthetic data --------------------------------------------------------------------


def _demos(n: int = 3) -> DemonstrationSet:
    """Synthetic pick-and-place demonstrations at 30 fps: a lift and a carry, a force bump while held."""
    trials = []
    for k in range(n):
        t = np.arange(0.005, 6.0 + 0.1 * k, 1 / 30)
        s = np.clip((t - 1.0) / 4.0, 0, 1)
        pose = np.zeros((2, t.size, 6))
        pose[:, :, 0] = 0.15 * s
        pose[:, :, 2] = 0.1 * np.sin(np.pi * s)
        pose[0, :, 1], pose[1, :, 1] = 0.03, -0.03
        force = np.zeros((2, t.size, 3))
        force[:, :, 0] = 1.5 * np.sin(np.pi * np.clip((t - 0.5) / 5.0, 0, 1)) + 0.01 * k
        frames = {"object": {"position_m": [0.0, 0.0, 0.0], "yaw_rad": 0.0},
                  "place": {"position_m": [0.15, 0.0, 0.0], "yaw_rad": 0.0}}
        trials.append(Demonstration(t, pose, force, meta={"trial": k, "frames": frames}))
    return DemonstrationSet(tuple(trials))


def _contacts(t: float, f: float) -> tuple[ContactState, ...]:
    return tuple(ContactState(t, f, 0.3 * f, 0.0, f > 0, name) for name in ("left", "right"))


def _check_learner(plugin) -> list[str]:
    out = []
    if isinstance(plugin, DemonstrationLearner) and not missing_members(plugin, DemonstrationLearner):
        demos = _demos()
        plugin.fit(demos)
        out.append("fit(demonstrations): ok")
        traj = plugin.generate()
        if not isinstance(traj, Trajectory):
            raise AssertionError(f"generate() returned a {type(traj).__name__}, expected a forcelfd.types.Trajectory")
        span = max(d.duration_s for d in demos)
        if traj.t_s[-1] - traj.t_s[0] < 0.5 * span:
            raise AssertionError(f"generate() covers {traj.t_s[-1] - traj.t_s[0]:.2f} s of demonstrations "
                                 f"lasting up to {span:.2f} s")
        out.append(f"generate(): a Trajectory of {traj.t_s.size} samples over {traj.t_s[-1]:.2f} s, finite")
        return out
    rng = np.random.default_rng(0)
    T, R = 200, 24
    volts = np.cumsum(rng.normal(0, 0.1, (T, R)), axis=0)  # V: a few volts, as a fingertip's over a lift
    vision = np.where(np.arange(T) > 100, 1.0, -1.0)
    is_strain = np.arange(R) % 2 == 0
    plugin.select_receptors(volts, is_strain, vision)
    nodes = volts / max(np.abs(volts).max(), 1e-9)  # the node transform's output: (T, R), every receptor
    s = np.where(is_strain, nodes, 0.0)
    p = ((np.abs(nodes) > 0.4) & ~is_strain).astype(float)  # PVDF nodes fire (1) or not (0)
    plugin.partial_fit(s, p, vision, np.ones(T))
    out.append("select_receptors, partial_fit: ok")
    plugin.start_hold()
    s_m = plugin.step(s[-1], p[-1], 0.0, 0.0)
    f = plugin.grip_force(1.0, s_m)
    if not (math.isfinite(s_m) and math.isfinite(f) and f >= 0):
        raise AssertionError(f"step / grip_force gave S^m = {s_m!r}, a grip of {f!r} N (expected finite, >= 0)")
    out.append(f"start_hold, step, grip_force: S^m {s_m:+.3g}, grip 1 N -> {f:.3g} N")
    return out


def _check_sensor(plugin) -> list[str]:
    if not missing_members(plugin, ForceSource):
        report = plugin.calibrate(fingers=("index", "thumb"), seed=0)
        t = np.arange(0.0, 3.0, 0.001)
        force = np.zeros((t.size, 3))
        force[:, 0] = 4.0 * np.sin(np.pi * t / 3.0)
        m = plugin.measure("index", t, force, 0)
        if not isinstance(m, ForceMeasurement):
            raise AssertionError(f"measure() returned a {type(m).__name__}, expected a ForceMeasurement")
        rms = float(np.sqrt(np.nanmean((m.force_n[m.valid, 0] - np.interp(m.t_s[m.valid], t, force[:, 0])) ** 2)))
        return [f"calibrate: report {sorted(report)[:4]}", f"measure: {m.t_s.size} samples, {int(m.valid.sum())} "
                f"valid, normal-force RMS {rms:.3f} N on a 0-4 N ramp"]
    if not missing_members(plugin, ReceptorArray):
        plugin.reset(0)
        volts = np.array([plugin.read(_contacts(0.01 * k, 0.1 * k)) for k in range(1, 60)])
        if volts.shape != (59, plugin.n_receptors) or not np.all(np.isfinite(volts)):
            raise AssertionError(f"read() gave {volts.shape} values, expected {plugin.n_receptors} finite per tick")
        plugin.fit_nodes(volts)
        return [f"reset, read: {plugin.n_receptors} receptors a tick, finite", "fit_nodes: ok"]
    plugin.reset(0)
    states = []
    for k in range(1, 60):
        z = 0.1 + 0.001 * k
        obs = RobotObservation(t_s=0.01 * k, contacts=_contacts(0.01 * k, 2.0), ee_pose=np.array([0.5, 0, z, 0, 0, 0]),
                               object_pose=np.array([0.5, 0, z - 0.05, 0, 0, 0]), object_velocity_m_s=np.zeros(3),
                               grip_force_cmd_n=2.0)
        states.append(plugin.read(obs))
    if not set(states) <= {-1, 0, 1}:
        raise AssertionError(f"read() returned {sorted(set(states))}, expected +1, 0 or -1")
    return [f"reset, read: states {sorted(set(states))}"]


def _check_robot(plugin) -> list[str]:
    task = TaskConfig()
    with plugin:
        obs = plugin.reset(task, 0)
        grasp = np.asarray(plugin.grasp_pose(task), dtype=float)
        if grasp.shape != (6,):
            raise AssertionError(f"grasp_pose(task) has shape {grasp.shape}, expected (6,)")
        for _ in range(20):
            obs = plugin.step(RobotCommand(pose=grasp, open_width_m=plugin.open_width_m(task)))
        limit = plugin.grip_force_limit_n
        for _ in range(20):
            obs = plugin.step(RobotCommand(pose=grasp, grip_force_n=2.0 * limit if math.isfinite(limit) else 5.0))
        if math.isfinite(limit) and obs.grip_force_cmd_n > limit + 1e-9:
            raise AssertionError(f"commanded {obs.grip_force_cmd_n:g} N, above the limit {limit:g} N")
    return [f"reset, grasp_pose, step: t = {obs.t_s:.2f} s after 40 ticks of {plugin.control_dt_s:g} s",
            "the grip-force limit held; the full suite: tests/robots/test_conformance.py"]


def _check_disturbance(plugin) -> list[str]:
    plugin.reset(TaskConfig(), 0)
    world = WorldState(1.0, 0.5, np.array([0.5, 0, 0.1, 0, 0, 0]), np.zeros(3), np.zeros(6), True)
    load = plugin.load(world)
    contacts = plugin.contacts(1.0, _contacts(1.0, 2.0))
    volts = plugin.receptors(1.0, np.zeros(24))
    state = plugin.vision(1.0, 1)
    if len(contacts) != 2 or np.shape(volts) != (24,) or state not in (-1, 0, 1):
        raise AssertionError("a hook returned the wrong kind of value")
    return [f"reset, load: fill {load.fill_kg:g} kg, {len(load.forces)} forces; contacts, receptors, vision: ok"]


CHECKS: dict[str, Callable] = {"learner": _check_learner, "sensor": _check_sensor, "robot": _check_robot,
                               "disturbance": _check_disturbance}


def check_plugin(name: str, kind: str | None = None) -> tuple[bool, list[str]]:
    """Run plugin ``name`` (of ``kind``, or the one kind that has the name) through its protocol on synthetic data:
    ``(passed, lines)``."""
    kinds = [k for k in registry.kinds() if name in registry.names(k)] if kind is None else [kind]
    if not kinds or name not in registry.names(kinds[0]):
        raise SystemExit(f"forcelfd.plugins: no plugin {name!r}{f' of kind {kind}' if kind else ''}; "
                         f"python -m forcelfd.plugins lists them")
    if len(kinds) > 1:
        raise SystemExit(f"forcelfd.plugins: {name!r} is a plugin of kinds {', '.join(kinds)}; add --kind")
    kind = kinds[0]
    ok, status = protocol_status(kind, name)
    lines = [f"{kind} {name}: {'implements ' + status if ok else status}"]
    if not ok or kind not in CHECKS:
        return ok, lines
    plugin = registry.build(kind, {"name": name})
    cls = f"{type(plugin).__module__}.{type(plugin).__qualname__}"
    try:
        lines += [f"  ok    {line}" for line in CHECKS[kind](plugin)]
    except Exception as exc:  # noqa: BLE001 -- what fails is the report
        lines.append(f"  FAIL  {cls}: {type(exc).__name__}: {exc}")
        return False, lines
    return True, lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m forcelfd.plugins", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kind", help="only plugins of this kind (sensor, learner, robot, experiment, ...)")
    parser.add_argument("--check", metavar="NAME", help="run plugin NAME through its protocol on synthetic data")
    args = parser.parse_args(argv)
    registry.discover()
    if args.kind is not None and args.kind not in registry.kinds():
        print(f"unknown plugin kind {args.kind!r}; known kinds: {', '.join(registry.kinds())}", file=sys.stderr)
        return 2
    if args.check:
        ok, lines = check_plugin(args.check, args.kind)
        print("\n".join(lines))
        return 0 if ok else 1
    print(format_table(plugin_rows(args.kind), ["kind", "name", "source", "protocol", "description"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
