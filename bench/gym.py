"""Benchmark: ``env.step`` of ``forcelfd/CupGrasp-v0`` per second, in one process and through
``gymnasium.vector.AsyncVectorEnv``, against the robot backend's ``step`` and bare ``stepSimulation``.

Scene: the env's ``hold`` mode as ``gymnasium.make("forcelfd.gym:forcelfd/CupGrasp-v0", ...)`` makes it,
with a fixed cup (0.3 kg, friction 0.7, no water; the cup of ``bench/sim.py``) and a fixed open-loop
policy: action +1 for the ticks that raise the grip command from the experiment's ``start_force_n`` to
4 N, then 0 (the grip stays there; 0.1 s later the arm lifts the cup and holds it). Every measurement
starts from ``env.reset(seed=0)`` (env ``i`` of the vector env: seed ``i``), so each peer starts from
the same state each time, and runs ``--ticks`` control ticks (10 ms each); no episode ends within them
(checked, so the vector env's autoreset never runs inside a timed loop). Peers:

- ``env.step``: the environment's tick (the experiment's plan, the robot's step, the tactile sensor,
  the camera, the reward, the observation and info, the Gymnasium wrappers of ``make``);
- ``robot.step (panda)``: ``PandaRobot.step`` alone, replaying the commands ``env.step`` sent it
  (recorded on an untimed run from the same reset): arm control, the grip loop, the physics and the
  robot's observation, without the env's planning, sensing and reward;
- ``bare``: ``stepSimulation`` alone on the same scene from the same reset (the cup on the table between
  the closed fingers) at the same physics rate, one call per control tick with the robot's substeps,
  the fingers holding the cup with their joint motors, the arm on its last motor commands (the ``bare``
  peer of ``bench/sim.py``, shared through ``bench/bullet_floor.py``): the physics floor.

Each runs in one process (``processes`` 1) and in ``--workers`` processes at once (default: one per
core): ``env.step`` through ``AsyncVectorEnv`` (one env per worker process, a batch of actions per
call, observations through shared memory), the two other peers in the same worker processes through
``AsyncVectorEnv.call`` (one call runs all the ticks in every worker).

Peers run interleaved, best of ``--repeats``, single-threaded numerics on every side (OMP, OpenBLAS
and MKL threads set to 1 before numpy loads; the workers inherit them). ``steps/s``: control ticks per
wall second, summed over the processes (the wall clock of this process around the whole run);
``us/step``: ``1e6 / steps/s``; ``vs bare``: ``steps/s`` against ``bare`` with the same number of
processes (the fraction of the physics floor reached; its inverse is the slowdown over bare physics);
``scaling``: ``steps/s`` against the same peer in one process. Resets are excluded from the step rates:
each reset runs untimed before its measurement; the best reset time is reported on its own line.

Usage::

    python bench/gym.py [--quick] [--ticks 400] [--repeats 5] [--workers N]
"""

from __future__ import annotations

import os
import time

_T0 = time.perf_counter()

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402

from bullet_floor import bare_ticks  # noqa: E402  (bench/bullet_floor.py)

ENV = "forcelfd.gym:forcelfd/CupGrasp-v0"
CUP = {"mass_kg": 0.3, "lateral_friction": 0.7, "water_kg": 0.0}
GRIP_N = 4.0   # N, the grip command the policy raises to (bench/sim.py's grip)
SEED = 0
PEERS = ("env.step", "robot.step (panda)", "bare")


class BenchEnv(gymnasium.Wrapper):
    """The env as ``gymnasium.make`` gives it, with the bench's peers as methods (``AsyncVectorEnv.call``
    runs them in the worker processes). Each measurement must follow a ``reset(seed=...)``."""

    def bench_actions(self, n_ticks: int) -> np.ndarray:
        """The fixed policy's actions (n_ticks, 1): +1 until the grip command reaches ``GRIP_N``, then 0."""
        base = self.unwrapped
        rise = int(round((GRIP_N - base.experiment.start_force_n) / base.params.max_step_n))
        acts = np.zeros((n_ticks, 1), dtype=np.float32)
        acts[:rise] = 1.0
        return acts

    def bench_record(self, actions: np.ndarray) -> dict[str, Any]:
        """Run the policy once (untimed, after a reset), recording the robot's commands for its peer."""
        self._acts = [a for a in np.asarray(actions, dtype=np.float32)]
        robot = self.unwrapped.robot
        cmds, real = [], robot.step

        def record(cmd):
            cmds.append(cmd)
            return real(cmd)

        robot.step = record
        try:
            for k, a in enumerate(self._acts):
                _, _, terminated, truncated, info = self.env.step(a)
                if terminated or truncated:
                    raise RuntimeError(f"bench/gym.py: the episode ended at tick {k + 1} ({info['outcome']!r}) "
                                       f"before the {len(self._acts)} ticks to measure; ask for fewer --ticks")
        finally:
            del robot.step
        self._cmds = cmds
        return {"phase": info["phase"], "held": info["held"], "grip_n": info["grip_n"],
                "min_grip_n": info["min_grip_n"], "t_s": info["t_s"]}

    def bench_run(self, peer: str) -> int:
        """Run ``peer`` for the recorded ticks; returns the number of episodes that ended (0 expected)."""
        if peer == "env.step":
            step, ends = self.env.step, 0
            for a in self._acts:
                _, _, terminated, truncated, _ = step(a)
                ends += terminated or truncated
            return ends
        robot = self.unwrapped.robot
        if peer == "robot.step (panda)":
            step = robot.step
            for c in self._cmds:
                step(c)
            return 0
        if peer == "bare":
            bare_ticks(robot.scene.cid, robot.scene.robot, robot.physics_hz, robot.arm_hz, len(self._acts))()
            return 0
        raise ValueError(f"bench/gym.py: unknown peer {peer!r}; expected one of {list(PEERS)}")


def make_env(overrides: Sequence[str] = ()) -> BenchEnv:
    """``gymnasium.make`` of the env with the bench's cup (without importing forcelfd.gym first)."""
    return BenchEnv(gymnasium.make(ENV, overrides=list(overrides), **CUP))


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
    def __init__(self, vec: gymnasium.vector.AsyncVectorEnv) -> None:
        self.vec, self.processes = vec, vec.num_envs
        self.label = f"{vec.num_envs}" if vec.num_envs > 1 else "1 (vector)"

    def reset(self) -> None:
        self.vec.reset(seed=SEED)

    def record(self, actions: np.ndarray) -> dict[str, Any]:
        out = self.vec.call("bench_record", actions)
        self.batch = [np.repeat(a[None], self.processes, axis=0) for a in actions]
        return out[0]

    def run(self, peer: str) -> int:
        if peer != "env.step":
            return sum(self.vec.call("bench_run", peer))
        step, ends = self.vec.step, 0
        for a in self.batch:
            _, _, terminated, truncated, _ = step(a)
            ends += int(np.sum(terminated | truncated))
        return ends


def measure(ticks: int, repeats: int, workers: int = 0, overrides: Sequence[str] = ()) -> tuple[list[dict], dict]:
    """The bench's rows (``peer``, ``processes``, ``steps_per_s``, ``us_per_step``, ``vs_bare``, ``scaling``)
    in one process and, with ``workers`` >= 1, through an ``AsyncVectorEnv`` of ``workers`` envs; and
    ``{"reset_s": {processes label: best reset wall s}, "last_tick": the recorded run's last info}``;
    ``processes`` is a label: the number of processes, ``"1 (vector)"`` for a vector env of one worker."""
    vec = None
    if workers:  # made first: the workers start from a process without a physics client
        vec = gymnasium.vector.AsyncVectorEnv([functools.partial(make_env, tuple(overrides))] * workers)
    env = make_env(overrides)
    try:
        sides = [_InProcess(env)] + ([_Vector(vec)] if vec is not None else [])
        actions = env.bench_actions(ticks)
        last = {}
        for side in sides:  # untimed: record the robot's commands (and warm every side up)
            side.reset()
            last[side.label] = side.record(actions)
        best = {(peer, s): math.inf for s in sides for peer in PEERS}
        reset_s = {s.label: math.inf for s in sides}
        for _ in range(repeats):
            for side in sides:
                for peer in PEERS:
                    t0 = time.perf_counter()
                    side.reset()
                    t1 = time.perf_counter()
                    ends = side.run(peer)
                    t2 = time.perf_counter()
                    if ends:
                        raise RuntimeError(f"bench/gym.py: {ends} episode(s) ended in a timed run of {peer!r}")
                    reset_s[side.label] = min(reset_s[side.label], t1 - t0)
                    best[peer, side] = min(best[peer, side], t2 - t1)
    finally:
        env.close()
        if vec is not None:
            vec.close()
    rows = []
    for (peer, side), wall in best.items():
        rate = side.processes * ticks / wall
        rows.append({"peer": peer, "processes": side.label, "steps_per_s": rate, "us_per_step": 1e6 / rate,
                     "vs_bare": best["bare", side] / wall, "scaling": rate / (ticks / best[peer, sides[0]])})
    return rows, {"reset_s": reset_s, "last_tick": last["1"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=None, help="control ticks per measurement (default 400, quick 100)")
    ap.add_argument("--repeats", type=int, default=None, help="best of this many runs (default 5, quick 2)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="envs (one process each) of the AsyncVectorEnv; 0: one process only (default: one per core)")
    ap.add_argument("--quick", action="store_true", help="a short run: 100 ticks, best of 2")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the env's config, e.g. robot.physics_hz=600")
    args = ap.parse_args()
    ticks = args.ticks or (100 if args.quick else 400)
    repeats = args.repeats or (2 if args.quick else 5)
    if ticks < 1 or repeats < 1 or args.workers < 0:
        ap.error("--ticks and --repeats must be >= 1, --workers >= 0")
    rows, extra = measure(ticks, repeats, args.workers, args.overrides)
    last = extra["last_tick"]
    print(f"# python {platform.python_version()}, gymnasium {gymnasium.__version__}, pybullet {p.getAPIVersion()}, "
          f"{platform.machine()}, {os.cpu_count()} cpus, best of {repeats}, {ticks} ticks (10 ms) per run "
          f"from reset(seed={SEED}); cup 0.3 kg, mu 0.7, no water; grip command to {GRIP_N:g} N")
    print(f"# last tick (t = {last['t_s']:.2f} s): phase {last['phase']} (2 = holding), cup "
          f"{'held' if last['held'] else 'NOT held'}, true grip {last['grip_n']:.2f} N "
          f"(least {last['min_grip_n']:.2f} N)"
          + (f"; overrides {' '.join(args.overrides)}" if args.overrides else ""))
    print(f"{'peer':<20} {'processes':>9} {'steps/s':>9} {'us/step':>9} {'vs bare':>8} {'scaling':>8}")
    for r in rows:
        print(f"{r['peer']:<20} {r['processes']:>9} {r['steps_per_s']:>9.1f} {r['us_per_step']:>9.1f} "
              f"{r['vs_bare']:>8.2f} {r['scaling']:>8.2f}")
    print()
    print("env.reset (untimed in the rates; approach, closing, first observation): "
          + ", ".join(f"{s * 1e3:.0f} ms ({n} process{'' if n == '1' else 'es, all envs at once'})"
                      for n, s in extra["reset_s"].items()))
    print(f"wall time of the whole bench: {time.perf_counter() - _T0:.1f} s")


if __name__ == "__main__":
    main()
