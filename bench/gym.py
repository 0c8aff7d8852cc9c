"""Benchmark: ``env.step`` of ``forcelfd/CupGrasp-v0`` per second, in one process and on several cores (the
vector env ``gymnasium.make_vec`` builds, and Gymnasium's ``AsyncVectorEnv``), against the robot backend's
``step``, the receptor model and bare physics stepping; a set of rows per robot backend.

Scene: the env's ``hold`` mode as ``gymnasium.make("forcelfd.gym:forcelfd/CupGrasp-v0", ...)`` makes it,
with a fixed cup (0.3 kg, friction 0.7, no water; the cup of ``bench/sim.py``) and a fixed open-loop
policy: action +1 for the ticks that raise the grip command from the experiment's ``start_force_n`` to
4 N, then 0 (the grip stays there; 0.1 s later the arm lifts the cup and holds it). Every measurement
starts from ``env.reset(seed=0)`` (env ``i`` of a vector env: seed ``i``), so each peer starts from
the same state each time, and runs ``--ticks`` control ticks (10 ms each); no episode ends within them
(checked, so a vector env's autoreset never runs inside a timed loop). Peers:

- ``env.step``: the environment's tick (the experiment's plan, the robot's step, the tactile sensor,
  the camera, the reward, the observation and info; ``make`` adds no wrappers to it: see :mod:`forcelfd.gym`);
- ``robot.step``: the backend's ``step`` alone, replaying the commands ``env.step`` sent it (recorded on an
  untimed run from the same reset): arm control, the grip loop, the physics and the robot's observation,
  without the env's planning, sensing and reward;
- ``receptors``: the tactile sensor's ``read`` alone (the soft fingertip's receptor model over its 24 receptors a
  tick: the compiled loop of ``sensors/receptor_kernel.py`` where numba is installed, else one vectorised numpy
  pass) on the contact states the env's ticks gave it; ``receptors, numpy``: the same with the numpy pass
  (``sensor.kernel=numpy``; a row only where the compiled loop runs); ``receptors, recorded``: the same ticks in
  one ``read_record`` call (one numpy pass over receptors and ticks), per tick;
- ``bare``: the backend's physics stepping alone on the same scene from the same reset, one call per control
  tick with the robot's substeps (PyBullet: ``stepSimulation``, the fingers holding the cup with their joint
  motors, the arm on its last motor commands: the ``bare`` peer of ``bench/sim.py``, shared through
  ``bench/bullet_floor.py``; MuJoCo: ``mj_step`` with the backend's substeps, the actuators as the last tick left
  them, ``bench/mujoco_floor.py``; another backend gives its own with a method ``bare_ticks(n_ticks)`` returning a
  function that steps ``n_ticks``, else the backend has no ``bare`` row and no ``vs bare`` ratios).

Each runs in one process (``processes`` 1) and in ``--workers`` processes at once (default: one per core):
``env.step (make_vec)`` through :class:`forcelfd.vector.CupGraspVectorEnv` (what ``gymnasium.make_vec`` builds
for this env: the first env in this process, one worker process per other env, the arrays of a step in shared
memory), ``env.step (AsyncVectorEnv)`` through Gymnasium's ``AsyncVectorEnv`` (one worker process per env;
observations in shared memory, commands, results and infos pickled through pipes), a batch of actions per call;
``robot.step`` and ``bare`` in the processes of the make_vec env, all at once (``CupGraspVectorEnv.call``).

Peers run interleaved, best of ``--repeats``, single-threaded numerics on every side (OMP, OpenBLAS
and MKL threads set to 1 before numpy loads; the workers inherit them). ``steps/s``: control ticks per
wall second, summed over the processes (the wall clock of this process around the whole run);
``us/step``: ``1e6 / steps/s``; ``vs bare``: ``steps/s`` against ``bare`` of the same backend with the same
number of processes (the fraction of the physics floor reached; its inverse is the slowdown over bare
physics); ``scaling``: ``steps/s`` against the same peer in one process (``env.step`` for the vector envs).
Resets are excluded from the step rates: each reset runs untimed before its measurement; the best reset time
is reported on its own line. The last line says how much CPU other processes took during the bench (from
``/proc/stat``): the ratios hold on a quiet machine.

Usage::

    python bench/gym.py [--quick] [--ticks 400] [--repeats 9] [--workers N] [--robots panda ...] [overrides ...]
"""

from __future__ import annotations

import os
import time

_T0 = time.perf_counter()

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import functools  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402

from bullet_floor import bare_ticks  # noqa: E402  (bench/bullet_floor.py)
from forcelfd import registry  # noqa: E402
from forcelfd.vector import CupGraspVectorEnv  # noqa: E402

ENV = "forcelfd.gym:forcelfd/CupGrasp-v0"
CUP = {"mass_kg": 0.3, "lateral_friction": 0.7, "water_kg": 0.0}
GRIP_N = 4.0   # N, the grip command the policy raises to (bench/sim.py's grip)
SEED = 0
PEERS = ("env.step", "robot.step", "receptors", "receptors, numpy", "receptors, recorded", "bare")
"""The peers in one process."""
BARE_SCALING_OK = 0.95
"""Bare physics on N processes at least this fraction of N times one process's rate: N whole cores (else a warning)."""
VECTOR_PEERS = ("env.step", "robot.step", "bare")
"""The peers in the processes of the make_vec env (the AsyncVectorEnv side runs env.step only)."""


class BenchEnv(gymnasium.Wrapper):
    """The env as ``gymnasium.make`` gives it, with the bench's peers as methods (a vector env's ``call`` runs
    them in its processes). Each measurement must follow a ``reset(seed=...)``."""

    def bench_actions(self, n_ticks: int) -> np.ndarray:
        """The fixed policy's actions (n_ticks, 1): +1 until the grip command reaches ``GRIP_N``, then 0."""
        base = self.unwrapped
        rise = int(round((GRIP_N - base.experiment.start_force_n) / base.params.max_step_n))
        acts = np.zeros((n_ticks, 1), dtype=np.float32)
        acts[:rise] = 1.0
        return acts

    def bench_record(self, actions: np.ndarray) -> dict[str, Any]:
        """Run the policy once (untimed, after a reset), recording the robot's commands and the contact states
        the tactile sensor read, for their peers."""
        self._acts = [a for a in np.asarray(actions, dtype=np.float32)]
        base = self.unwrapped
        ticks: list = []  # each tick's command and what was felt, as the engine hands its ticks to its hooks
        base.engine.hooks.append(ticks.append)
        try:
            for k, a in enumerate(self._acts):
                _, _, terminated, truncated, info = self.env.step(a)
                if terminated or truncated:
                    raise RuntimeError(f"bench/gym.py: the episode ended at tick {k + 1} ({info['outcome']!r}) "
                                       f"before the {len(self._acts)} ticks to measure; ask for fewer --ticks")
        finally:
            base.engine.hooks.remove(ticks.append)
        self._cmds = [t.command for t in ticks]
        self._felt = [t.felt for t in ticks]
        self._sensing_seed = base.engine.seed
        tactile = base.tactile
        compiled = getattr(tactile, "compiled", False)  # the soft fingertip's read through its compiled loop
        self._numpy_tactile = dataclasses.replace(tactile, kernel="numpy") if compiled else None
        F = getattr(tactile, "n_fingertips", 1)
        used = [c[:F] for c in self._felt]
        self._record = {"t_s": np.array([c[0].t_s for c in used]),
                        "normal_n": np.array([[x.normal_force_n for x in c] for c in used]),
                        "tangential_n": np.array([[x.tangential_force_n for x in c] for c in used]),
                        "slip_m_s": np.array([[x.slip_velocity_m_s for x in c] for c in used]),
                        "in_contact": np.array([[x.in_contact for x in c] for c in used], dtype=bool),
                        "contact_point_m": np.array([[x.contact_point_m for x in c] for c in used])}
        return {"phase": info["phase"], "held": info["held"], "grip_n": info["grip_n"],
                "min_grip_n": info["min_grip_n"], "t_s": info["t_s"],
                "receptors": getattr(tactile, "read_record", None) is not None, "compiled": compiled}

    def bench_run(self, peer: str) -> int:
        """Run ``peer`` for the recorded ticks; returns the number of episodes that ended (0 expected)."""
        base = self.unwrapped
        if peer == "env.step":
            step, ends = self.env.step, 0
            for a in self._acts:
                _, _, terminated, truncated, _ = step(a)
                ends += terminated or truncated
            return ends
        robot = base.robot
        if peer == "robot.step":
            step = robot.step
            for c in self._cmds:
                step(c)
            return 0
        if peer in ("receptors", "receptors, numpy"):  # the env's sensor, or its copy with the numpy pass
            tactile = base.tactile if peer == "receptors" else self._numpy_tactile
            tactile.reset(self._sensing_seed)
            read = tactile.read
            for c in self._felt:
                read(c)
            return 0
        if peer == "receptors, recorded":
            base.tactile.reset(self._sensing_seed)
            base.tactile.read_record(**self._record)
            return 0
        if peer == "bare":
            bare_stepper(robot, len(self._acts))()
            return 0
        raise ValueError(f"bench/gym.py: unknown peer {peer!r}; expected one of {list(PEERS)}")

    def bench_has_bare(self) -> bool:
        return bare_stepper(self.unwrapped.robot, 1) is not None


def _bullet_bare(robot, n_ticks: int):
    scene = robot.scene
    return bare_ticks(scene.cid, scene.robot, robot.physics_hz, robot.arm_hz, n_ticks)


def _mujoco_bare(robot, n_ticks: int):
    import mujoco_floor  # bench/mujoco_floor.py (needs mujoco: imported only for that backend)

    return mujoco_floor.bare_ticks(robot, n_ticks)


FLOORS = {"panda": _bullet_bare, "mujoco_panda": _mujoco_bare}
"""The bare stepping of the backends this bench knows, by registered name (bench/bullet_floor.py,
bench/mujoco_floor.py)."""


def bare_stepper(robot, n_ticks: int):
    """The backend's bare stepping of ``n_ticks`` ticks (a function), or None if the bench knows none: the floor of
    the registered backend ``robot`` is an instance of (:data:`FLOORS`), else the robot's own ``bare_ticks``."""
    for name, floor in FLOORS.items():
        target = registry.get("robot", name).target if name in registry.names("robot") else None
        if isinstance(target, type) and isinstance(robot, target):
            return floor(robot, n_ticks)
    own = getattr(robot, "bare_ticks", None)
    return own(n_ticks) if callable(own) else None


def make_env(overrides: Sequence[str] = ()) -> BenchEnv:
    """``gymnasium.make`` of the env with the bench's cup (without importing forcelfd.gym first)."""
    return BenchEnv(gymnasium.make(ENV, overrides=list(overrides), **CUP))


def robot_overrides(name: str, overrides: Sequence[str]) -> list[str]:
    """The env's overrides for robot backend ``name``: the experiment's own robot preset for its backend
    (cup_water's ``panda_reflex`` for ``panda``), else ``robot=<name>``."""
    from forcelfd.gym import compose_config

    default = compose_config(list(overrides)).robot.name
    return list(overrides) if name == default else [*overrides, f"robot={name}"]


class _InProcess:
    processes, label = 1, "1"

    def __init__(self, env: BenchEnv) -> None:
        self.env = env

    def reset(self) -> None:
        self.env.reset(seed=SEED)

    def record(self, actions: np.ndarray) -> dict[str, Any]:
        return self.env.bench_record(actions)

    def run(self, peer: str) -> int:
        return self.env.bench_run(peer)


class _Vector:
    """A vector env's side: ``make_vec``'s (env.step, and the other peers in its processes through ``call``) or
    Gymnasium's ``AsyncVectorEnv`` (env.step only)."""

    def __init__(self, vec, name: str) -> None:
        self.vec, self.name, self.processes = vec, name, vec.num_envs
        self.label = f"{vec.num_envs}" if vec.num_envs > 1 else f"1 ({name})"  # apart from the in-process side

    def reset(self) -> None:
        self.vec.reset(seed=SEED)

    def record(self, actions: np.ndarray) -> dict[str, Any]:
        out = self.vec.call("bench_record", actions)
        self.batch = [np.repeat(a[None], self.processes, axis=0) for a in actions]
        return out[0]

    def run(self, peer: str) -> int:
        if peer != "env.step":
            return sum(self.vec.call("bench_run", peer))
        step, flags = self.vec.step, []
        keep = flags.append  # the flags counted after the loop: no numpy call per step beside the step's own
        for a in self.batch:
            _, _, terminated, truncated, _ = step(a)
            keep(terminated)
            keep(truncated)
        return int(np.sum(flags))


def measure(ticks: int, repeats: int, workers: int = 0, overrides: Sequence[str] = (),
            robot: str | None = None) -> tuple[list[dict], dict]:
    """The bench's rows of one robot backend (``robot``: its registered name, default the env's own) in one
    process and, with ``workers`` >= 1, in ``workers`` processes: dicts of ``peer``, ``processes`` (a label),
    ``n_processes``, ``steps_per_s``, ``us_per_step``, ``vs_bare`` (None without a bare peer) and ``scaling``; and
    ``{"reset_s": {side: best reset wall s}, "last_tick": the recorded run's last info}``."""
    overrides = robot_overrides(robot, overrides) if robot is not None else list(overrides)
    make = functools.partial(make_env, tuple(overrides))
    vecs: list[_Vector] = []
    env = None
    try:
        if workers:  # Gymnasium's first: its workers start from a process without a physics client
            vecs.append(_Vector(gymnasium.vector.AsyncVectorEnv([make] * workers), "AsyncVectorEnv"))
            vecs.append(_Vector(CupGraspVectorEnv(workers, env_fn=make), "make_vec"))
        env = make()
        sides: list[Any] = [_InProcess(env), *vecs]
        actions = env.bench_actions(ticks)
        last = {}
        for side in sides:  # untimed: record the robot's commands and the sensor's input (and warm every side up)
            side.reset()
            last[side] = side.record(actions)
        has_bare = env.bench_has_bare()
        peers = {sides[0]: [pr for pr in PEERS if (pr != "bare" or has_bare)
                            and (not pr.startswith("receptors") or last[sides[0]]["receptors"])
                            and (pr != "receptors, numpy" or last[sides[0]]["compiled"])]}
        for side in vecs:
            peers[side] = ["env.step"] if side.name == "AsyncVectorEnv" else \
                [pr for pr in VECTOR_PEERS if pr != "bare" or has_bare]
        best = {(peer, s): math.inf for s in sides for peer in peers[s]}
        reset_s = {s: math.inf for s in sides}
        for _ in range(repeats):
            for side in sides:
                for peer in peers[side]:
                    t0 = time.perf_counter()
                    side.reset()
                    t1 = time.perf_counter()
                    ends = side.run(peer)
                    t2 = time.perf_counter()
                    if ends:
                        raise RuntimeError(f"bench/gym.py: {ends} episode(s) ended in a timed run of {peer!r}")
                    reset_s[side] = min(reset_s[side], t1 - t0)
                    best[peer, side] = min(best[peer, side], t2 - t1)
    finally:
        if env is not None:
            env.close()
        for v in vecs:
            v.vec.close()
    backend = robot or env.unwrapped.cfg.robot.name
    rows = []
    bare = {s: best[("bare", s)] for s in sides if ("bare", s) in best}
    vec_bare = next((bare[s] for s in vecs if s in bare), None)  # make_vec's: AsyncVectorEnv runs no bare peer
    one = {peer: ticks / wall for (peer, s), wall in best.items() if s is sides[0]}
    for (peer, side), wall in best.items():
        rate = side.processes * ticks / wall
        name = peer if peer != "env.step" or not isinstance(side, _Vector) else f"env.step ({side.name})"
        if peer == "robot.step":
            name = f"robot.step ({backend})"
        base_bare = bare.get(side, vec_bare if isinstance(side, _Vector) else None)
        rows.append({"robot": backend, "peer": name, "processes": side.label, "n_processes": side.processes,
                     "steps_per_s": rate,
                     "us_per_step": 1e6 / rate, "vs_bare": None if base_bare is None else base_bare / wall,
                     "scaling": rate / one[peer]})
    return rows, {"reset_s": {s.label if not isinstance(s, _Vector) else f"{s.processes} ({s.name})": v
                              for s, v in reset_s.items()}, "last_tick": last[sides[0]]}


class _MachineLoad:
    """The CPU other processes used while this bench ran (cores, from /proc/stat), or None off Linux."""

    def __init__(self) -> None:
        self.start = self._busy(), time.perf_counter(), self._ours()

    @staticmethod
    def _busy() -> float | None:
        try:
            with open("/proc/stat") as f:
                v = [int(x) for x in f.readline().split()[1:]]
        except OSError:
            return None
        return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")

    @staticmethod
    def _ours() -> float:
        own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    def others(self) -> float | None:
        busy0, t0, ours0 = self.start
        busy1 = self._busy()
        if busy0 is None or busy1 is None:
            return None
        ours = self._ours() - ours0
        return max(busy1 - busy0 - ours, 0.0) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=None, help="control ticks per measurement (default 400, quick 100)")
    ap.add_argument("--repeats", type=int, default=None, help="best of this many runs (default 9, quick 2)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="envs (one process each) of the vector envs; 0: one process only (default: one per core)")
    ap.add_argument("--robots", nargs="+", default=None, metavar="NAME",
                    help="robot backends to measure (registered names; default: every registered one)")
    ap.add_argument("--quick", action="store_true", help="a short run: 100 ticks, best of 2")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the env's config, e.g. robot.physics_hz=600")
    args = ap.parse_args()
    ticks = args.ticks or (100 if args.quick else 400)
    repeats = args.repeats or (2 if args.quick else 9)  # a shared host's quiet spells: 9 catch them better than 5
    if ticks < 1 or repeats < 1 or args.workers < 0:
        ap.error("--ticks and --repeats must be >= 1, --workers >= 0")
    registry.discover()
    robots = args.robots or registry.names("robot")
    unknown = sorted(set(robots) - set(registry.names("robot")))
    if unknown:
        ap.error(f"--robots: unknown robot backend {unknown[0]!r}; registered: {registry.names('robot')}")
    load = _MachineLoad()
    results = [(name, *measure(ticks, repeats, args.workers, args.overrides, robot=name)) for name in robots]
    others = load.others()
    print(f"# python {platform.python_version()}, gymnasium {gymnasium.__version__}, pybullet {p.getAPIVersion()}, "
          f"{platform.machine()}, {os.cpu_count()} cpus, best of {repeats}, {ticks} ticks (10 ms) per run "
          f"from reset(seed={SEED}); cup 0.3 kg, mu 0.7, no water; grip command to {GRIP_N:g} N")
    for name, _, extra in results:
        last = extra["last_tick"]
        print(f"# {name}: last tick (t = {last['t_s']:.2f} s): phase {last['phase']} (2 = holding), cup "
              f"{'held' if last['held'] else 'NOT held'}, true grip {last['grip_n']:.2f} N "
              f"(least {last['min_grip_n']:.2f} N)" + (f"; overrides {' '.join(args.overrides)}" if args.overrides else ""))
    w = max([9, *(len(r["processes"]) for _, rows, _ in results for r in rows)])  # "1 (make_vec)" with one worker
    print(f"{'robot':<13} {'peer':<28} {'processes':>{w}} {'steps/s':>9} {'us/step':>9} {'vs bare':>8} {'scaling':>8}")
    for name, rows, _ in results:
        for r in rows:
            vs = "-" if r["vs_bare"] is None else f"{r['vs_bare']:.2f}"
            print(f"{r['robot']:<13} {r['peer']:<28} {r['processes']:>{w}} {r['steps_per_s']:>9.1f} "
                  f"{r['us_per_step']:>9.1f} {vs:>8} {r['scaling']:>8.2f}")
    print()
    for name, _, extra in results:
        print(f"env.reset ({name}; untimed in the rates; approach, closing, first observation): "
              + ", ".join(f"{s * 1e3:.0f} ms ({n} process{'' if n == '1' else 'es, all envs at once'})"
                          for n, s in extra["reset_s"].items()))
    if others is not None:
        print(f"other processes on this machine used {others:.2f} cores on average during the bench "
              f"({'quiet' if others < 0.05 else 'NOT quiet: the ratios are not those of a quiet machine'})")
    for name, rows, _ in results:  # what this machine's load counters cannot see: cores its host took back
        for r in rows:
            n = r["n_processes"]
            if r["peer"] == "bare" and n > 1 and r["scaling"] < BARE_SCALING_OK * n:
                print(f"{name}: bare physics on {n} processes ran {r['scaling']:.2f}x one process's rate (below "
                      f"{BARE_SCALING_OK:.0%} of {n}x): the machine did not give this bench {n} whole cores, so the "
                      f"scaling column does not hold; run it again")
    print(f"wall time of the whole bench: {time.perf_counter() - _T0:.1f} s")


if __name__ == "__main__":
    main()
