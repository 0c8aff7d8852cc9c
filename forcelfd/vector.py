"""``forcelfd/CupGrasp-v0`` on several cores: :class:`CupGraspVectorEnv`, what ``gymnasium.make_vec`` builds.

    import gymnasium as gym
    import forcelfd.gym  # noqa: F401  registers forcelfd/CupGrasp-v0 and this vector env
    envs = gym.make_vec("forcelfd/CupGrasp-v0", num_envs=2, overrides=["task.duration_s=6"])
    obs, info = envs.reset(seed=0)            # env i: seed + i
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

Each env runs in a process of its own, the first in the calling process, so ``num_envs`` envs step in
``num_envs`` processes at once (one per core: two envs on a two-core machine). A step moves no Python objects
between the processes: the actions, observations, rewards, flags and the numeric per-tick ``info`` (the keys
of :data:`forcelfd.gym.STEP_INFO`) live in one block of shared memory, and each worker is told to step and
says it has stepped through a semaphore each way (a count in shared memory: no system call), which the other side
tries a while before it sleeps on a pipe of its own that wakes it. Only what an episode's end or a reset adds to
``info`` (``outcome``, ``episode``, ``task``, ``closing``) is pickled, once per episode, through a pipe.

Gymnasium's own :class:`gymnasium.vector.AsyncVectorEnv` (``make_vec(..., vectorization_mode="async")``) works
too, but pays for every step with pickled commands and results through ``multiprocessing`` pipes, the
per-key merging of each env's ``info`` and a copy of the observations, all in the process that waits; on a
two-core machine that costs more than the second core gives (``python bench/gym.py``).

``info`` follows Gymnasium's vector convention: each key an array over the envs, with the mask ``_key`` of the
envs that have it. Autoreset: ``autoreset_mode="NextStep"`` (Gymnasium's default: the step after an episode's
end resets that env, with reward 0) or ``"SameStep"`` (the ending step returns the reset's observation and
puts the last one and its info in ``info["final_obs"]`` and ``info["final_info"]``, as Stable-Baselines3
expects).
"""

from __future__ import annotations

import functools
import gc
import multiprocessing as mp
import operator
import os
import pickle
import select
import struct
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from forcelfd.gym import STEP_INFO, CupGraspEnv

__all__ = ["CupGraspVectorEnv"]

_HEADER = struct.Struct("<cI")  # a message: its kind (1 byte) and the length of what follows (bytes)
_STEP, _RESET, _CALL, _CLOSE = b"s", b"r", b"c", b"q"
_DONE, _EXTRA, _VALUE, _ERROR = b"d", b"x", b"v", b"!"
_BARE = {kind: _HEADER.pack(kind, 0) for kind in (_STEP, _RESET, _CALL, _CLOSE, _DONE, _EXTRA, _VALUE, _ERROR)}
_IN_BLOCK = {_STEP: 1, _DONE: 2}  # the messages without a payload that the block carries alone (0: in the pipe)
_OF_CODE = {code: kind for kind, code in _IN_BLOCK.items()}
_NAP_S = 0.05  # a sleeping side looks this often at its semaphore and whether the other process still lives
_STEP_KEYS = tuple(k for k, _ in STEP_INFO)
_KINDS = {float: np.float64, int: np.int64, bool: np.bool_}
_KEYS_OF = {kind: tuple(k for k, t in STEP_INFO if t is kind) for kind in _KINDS}   # the per-tick keys by type
_MASK_KEYS = tuple(f"_{k}" for k in _STEP_KEYS)
_STEP_KEYS_BY_KIND = tuple(k for kind in _KINDS for k in _KEYS_OF[kind])  # the info rows' keys, as results() lays them
_RESULT_ROWS = 64  # steps whose result arrays are made at once (_Shared.results)


class CupGraspVectorEnv(VectorEnv):
    """``num_envs`` copies of ``forcelfd/CupGrasp-v0`` stepping in parallel processes (see the module doc).

    Parameters
    ----------
    num_envs : int
        Envs, one process each (the first is the calling process).
    autoreset_mode : ``"NextStep"`` or ``"SameStep"``
        When an env that ended starts its next episode (see the module doc).
    env_fn : callable, optional
        A picklable function of no arguments that builds one env (e.g. a wrapped :class:`CupGraspEnv`); default
        ``CupGraspEnv(**env_kwargs)``.
    context : str, optional
        The ``multiprocessing`` start method of the workers (default: the platform's).
    spin_s : float
        How long (s) each side of a step waits awake for the other's semaphore before it sleeps on its wake-up
        pipe (a wake-up costs tens of microseconds); 0 when there are more envs than cores. Default 1 ms: the envs'
        ticks differ by more than 0.2 ms now and then (an IK solve, a camera frame); two processes' steps per
        second over one's, three interleaved pairs of best-of-9 runs: 1.72-1.76x with 1 ms, 1.69-1.73x with
        0.2 ms (``bench/gym.py``'s best-of-5 row varies more than that between runs, 1.53-1.68x either way).
    **env_kwargs
        :class:`forcelfd.gym.CupGraspEnv`'s keyword arguments (``overrides``, ``mass_kg``, ...).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, *, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 env_fn: Callable[[], gymnasium.Env] | None = None, context: str | None = None,
                 spin_s: float = 1e-3, **env_kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"CupGraspVectorEnv: num_envs must be an int >= 1, got {num_envs!r}")
        mode = AutoresetMode(autoreset_mode)
        if mode == AutoresetMode.DISABLED:
            raise ValueError("CupGraspVectorEnv: autoreset_mode must be 'NextStep' or 'SameStep'")
        env_kwargs.pop("max_episode_steps", None)  # make_vec's: the episode ends by the task's clock
        if env_fn is not None and env_kwargs:
            raise ValueError(f"CupGraspVectorEnv: pass env_fn or the env's keyword arguments, not both (got "
                             f"{sorted(env_kwargs)})")
        make = env_fn if env_fn is not None else functools.partial(CupGraspEnv, **env_kwargs)
        self.num_envs = num_envs
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = None
        self._workers: list[_Worker] = []
        self._local: _Stepper | None = None
        self.closed = False
        env = None
        try:
            env = make()
            self.single_observation_space = env.observation_space
            self.single_action_space = env.action_space
            self.observation_space = batch_space(self.single_observation_space, num_envs)
            self.action_space = batch_space(self.single_action_space, num_envs)
            ctx = mp.get_context(context)
            self._mem = _Shared(num_envs, self.single_observation_space, self.single_action_space, ctx)
            self._local = _Stepper(env, self._mem, 0, mode)
            spin = spin_s if num_envs <= (os.cpu_count() or 1) else 0.0  # more envs than cores: no one waits awake
            self._workers = [_Worker(ctx, make, self._mem, i, mode, spin) for i in range(1, num_envs)]
        except BaseException:
            if self._local is None and env is not None:  # built, not yet held by a stepper that close() reaches
                env.close()
            self.close()
            raise

    # --- Gymnasium's vector API ---------------------------------------------------------------------------

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every env (env i with ``seed + i``, or ``seed[i]``); the observations and info, batched."""
        seeds = _seeds(seed, self.num_envs)
        for w, s in zip(self._workers, seeds[1:]):
            w.send(_RESET, pickle.dumps((s, options)))
        infos = self._answers(lambda: self._local.reset(seeds[0], options))
        return self._mem.observations(), self._merge(infos)

    def step(self, actions):
        """One tick of every env with ``actions`` (``num_envs`` actions); ``(obs, rewards, terminated, truncated,
        info)``, batched (a fresh copy each step)."""
        mem = self._mem
        if getattr(actions, "shape", None) != mem.action.shape:
            a = np.asarray(actions, dtype=mem.action.dtype)
            if a.shape != mem.action.shape:
                raise ValueError(f"CupGraspVectorEnv.step: expected actions of shape {mem.action.shape}, got "
                                 f"{a.shape}")
            actions = a
        mem.action[...] = actions
        for w in self._workers:
            w.send(_STEP)
        infos: list[Any] = [None] * self.num_envs
        error: BaseException | None = None
        try:  # this process's env, then the step's arrays while a worker may still step
            infos[0] = self._local.step()
        except Exception as exc:
            error = exc
        raw, (obs, reward, terminated, truncated, info) = mem.results()
        self._collect(infos, error)
        raw[...] = mem.result_bytes  # every env has written: the step's results into the arrays, one copy
        return obs, reward, terminated, truncated, self._merge(infos, info)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``getattr(env, name)(*args, **kwargs)`` in every env at once (an attribute's value if not callable)."""
        msg = pickle.dumps((name, args, kwargs))
        for w in self._workers:
            w.send(_CALL, msg)
        return tuple(self._answers(lambda: _call(self._local.env, name, args, kwargs)))

    def _answers(self, local: Callable[[], Any]) -> list[Any]:
        """``local()`` here while the workers do what they were sent, then their answers: every env's, in order.
        All are collected before the first error is raised, so the next command starts in step."""
        out: list[Any] = [None] * self.num_envs
        error: BaseException | None = None
        try:
            out[0] = local()
        except Exception as exc:
            error = exc
        return self._collect(out, error)

    def _collect(self, out: list[Any], error: BaseException | None) -> list[Any]:
        """The workers' answers into ``out[1:]`` after this process's part (``error``: its exception, or None); every
        answer is read before the first error is raised, so the next command starts in step."""
        for i, w in enumerate(self._workers, start=1):
            try:
                out[i] = w.result()
            except Exception as exc:
                error = error or exc
        if error is not None:
            raise error
        return out

    @property
    def worker_processes(self) -> tuple[Any, ...]:
        """The worker processes (``multiprocessing.Process``) of envs 1 to ``num_envs - 1``; env 0 steps in this one."""
        return tuple(w.process for w in self._workers)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of every env."""
        return self.call(name)

    def close_extras(self, **kwargs: Any) -> None:
        for w in self._workers:
            w.stop()
        self._workers = []
        local = getattr(self, "_local", None)
        if local is not None:
            local.env.close()
            self._local = None

    def __del__(self) -> None:
        """An env dropped without ``close()`` still ends its workers."""
        if not getattr(self, "closed", True):
            try:
                self.close()
            except Exception:  # the interpreter is shutting down
                pass

    def _add_info(self, vector_infos: dict[str, Any], env_info: dict[str, Any], env_num: int) -> dict[str, Any]:
        """Gymnasium's, except that a key's read-only mask (the per-tick keys' shared one) is copied before it is
        marked, and an array whose shape differs from another env's (a reset's closing record of another length)
        makes that key an object array of each env's own array, where Gymnasium's would fail."""
        for key, value in env_info.items():
            mask = vector_infos.get(f"_{key}")
            if mask is not None and not mask.flags.writeable:
                vector_infos[f"_{key}"] = mask = mask.copy()
            batch = vector_infos.get(key)
            if (isinstance(value, np.ndarray) and isinstance(batch, np.ndarray) and batch.dtype != object
                    and batch.shape[1:] != value.shape):
                ragged = np.empty(self.num_envs, dtype=object)
                ragged[:] = [batch[i] if has else None for i, has in enumerate(mask)]
                vector_infos[key] = ragged
        return super()._add_info(vector_infos, env_info, env_num)

    def _merge(self, infos: list[dict[str, Any]], out: dict[str, Any] | None = None) -> dict[str, Any]:
        """Every env's ``infos`` (empty ones skipped) added to ``out`` (a new dict by default) as Gymnasium's
        vector info."""
        out = {} if out is None else out
        for i, info in enumerate(infos):
            if info:
                self._add_info(out, info, i)
        return out


# --- the shared block ------------------------------------------------------------------------------------

_NOT_RESULTS = frozenset({"action", "sent_code", "answer_code", "asleep"})


class _Shared:
    """The shared memory of a vector env: per env its action, observation, reward, flags and step info."""

    def __init__(self, n: int, obs_space, action_space, ctx) -> None:
        fields = [("action", action_space.dtype, (n, *action_space.shape))]
        self.obs_keys = list(obs_space.spaces)
        for key in self.obs_keys:
            sub = obs_space[key]
            fields.append((f"obs.{key}", sub.dtype, (n, *sub.shape)))
        fields += [("reward", np.float64, (n,)), ("terminated", np.bool_, (n,)), ("truncated", np.bool_, (n,)),
                   *((f"info.{kind.__name__}", dtype, (len(_KEYS_OF[kind]), n)) for kind, dtype in _KINDS.items()),
                   ("sent_code", np.int64, (n,)), ("answer_code", np.int64, (n,)),  # per worker, the _IN_BLOCK
                   # code of the last command and answer (0: it is in the pipe), and whether the worker (column 0)
                   # or the parent (column 1) sleeps on its wake-up pipe
                   ("asleep", np.int64, (n, 2))]
        self.fields, size = [], 0
        for name, dtype, shape in fields:
            dtype = np.dtype(dtype)
            size = -(-size // 8) * 8  # every field 8-byte aligned
            self.fields.append((name, dtype, shape, size))
            size += dtype.itemsize * int(np.prod(shape))
        self.buffer = ctx.RawArray("b", max(size, 1))
        self._views()

    def _views(self) -> None:
        base = np.frombuffer(self.buffer, dtype=np.uint8)
        self.views = {name: base[off:off + dtype.itemsize * int(np.prod(shape))].view(dtype).reshape(shape)
                      for name, dtype, shape, off in self.fields}
        self.action, self.reward = self.views["action"], self.views["reward"]
        self.terminated, self.truncated = self.views["terminated"], self.views["truncated"]
        self.info = {kind: self.views[f"info.{kind.__name__}"] for kind in _KINDS}  # (keys, n) per type
        self.obs = {key: self.views[f"obs.{key}"] for key in self.obs_keys}
        self.sent_code, self.answer_code = self.views["sent_code"], self.views["answer_code"]
        self.worker_asleep, self.parent_asleep = self.views["asleep"][:, 0], self.views["asleep"][:, 1]
        self.every_env = np.ones(self.action.shape[0], dtype=np.bool_)  # the per-tick keys' mask: read-only, shared
        self.every_env.flags.writeable = False
        # the results' fields lie side by side after the action: one range of bytes (results())
        results = [f for f in self.fields if f[0] not in _NOT_RESULTS]
        lo = min(off for *_, off in results)
        hi = max(off + dtype.itemsize * int(np.prod(shape)) for _, dtype, shape, off in results)
        self.result_bytes = base[lo:hi]
        self.result_fields = [(name, dtype, shape, off - lo) for name, dtype, shape, off in results]
        self._rows: list = []  # results() rows made ahead, the next one last

    def __getstate__(self):
        return {"fields": self.fields, "buffer": self.buffer, "obs_keys": self.obs_keys}

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        self._views()

    def observations(self) -> dict[str, np.ndarray]:
        return {key: view.copy() for key, view in self.obs.items()}

    def results(self) -> tuple[np.ndarray, tuple]:
        """A fresh buffer the size of the block's results (observations, rewards, flags, per-tick info) and the
        step's return values as views of it: ``(obs, reward, terminated, truncated, info)`` with Gymnasium's vector
        info of the per-tick keys. Filled by one copy of :attr:`result_bytes` once every env has written; taken
        before that, while a worker may still be stepping. The buffers, their views and the dicts of them are made
        :data:`_RESULT_ROWS` steps at a time (rows of one array: a view each costs ~0.1 us that way, against ~0.5 us
        made one by one, and the dicts are built in one loop), so the arrays of one step keep those of its batch
        alive (about 28 kB for two envs)."""
        if not self._rows:
            self._rows = self._make_rows(_RESULT_ROWS)
        return self._rows.pop()

    def _make_rows(self, n: int) -> list[tuple[np.ndarray, tuple]]:
        """``n`` steps' fresh results, the last first: each ``(raw, (obs, reward, terminated, truncated, info))``,
        ``raw`` the row's bytes and the rest :meth:`results`' return values as views of it."""
        size = self.result_bytes.shape[0]
        width = -(-size // 8) * 8  # rows 8-byte aligned, as the fields are within them
        block = np.empty((n, width), dtype=np.uint8)
        f = {name: np.ndarray((n, *shape), dtype, block, off, (width, *np.empty(shape, dtype).strides))
             for name, dtype, shape, off in self.result_fields}
        obs = [dict(zip(self.obs_keys, views)) for views in zip(*(list(f[f"obs.{key}"]) for key in self.obs_keys))]
        info_columns = []
        for kind in _KINDS:  # (n, keys, n_envs): one column of (n_envs,) rows per key
            per_key = f[f"info.{kind.__name__}"]
            info_columns += [list(per_key[:, j]) for j in range(per_key.shape[1])]
        masks = dict.fromkeys(_MASK_KEYS, self.every_env)
        infos = [{**masks, **dict(zip(_STEP_KEYS_BY_KIND, views))} for views in zip(*info_columns)]
        rows = list(zip(list(block[:, :size]), zip(obs, list(f["reward"]), list(f["terminated"]), list(f["truncated"]),
                                                   infos)))
        rows.reverse()
        return rows


# --- one env's stepping, in whichever process holds it ----------------------------------------------------


class _Stepper:
    """One env of a vector env, writing its results into row ``i`` of the shared block."""

    def __init__(self, env: gymnasium.Env, mem: _Shared, i: int, mode: AutoresetMode) -> None:
        self.env, self.mem, self.i, self.mode = env, mem, i, mode
        self.ended = False
        self._obs = [mem.obs[key][i:i + 1] for key in mem.obs_keys]  # views (1, ...) of the rows
        # per type, the column of this env's per-tick info and the function that takes its keys' values from an info
        self._info_cols = [(block[:, i], operator.itemgetter(*_KEYS_OF[kind])) for kind, block in mem.info.items()]

    def reset(self, seed: int | None, options: dict[str, Any] | None) -> dict[str, Any]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.ended = False
        self._write(obs, 0.0, False, False)
        return info

    def step(self) -> dict[str, Any]:
        """One step (or, after an episode's end with ``NextStep``, the reset); the ``info`` keys beyond the
        per-tick ones (those this step's results in the shared block do not hold)."""
        mem, i = self.mem, self.i
        if self.ended and self.mode == AutoresetMode.NEXT_STEP:
            obs, info = self.env.reset()
            self.ended = False
            self._write(obs, 0.0, False, False)
            return self._rest(info)
        # a copy: the block's row changes at the next step, and a wrapper may keep the action it was given
        obs, reward, terminated, truncated, info = self.env.step(mem.action[i].copy())
        if (terminated or truncated) and self.mode == AutoresetMode.SAME_STEP:
            final = {"final_obs": obs, "final_info": info}
            obs, info = self.env.reset()
            self._write(obs, reward, terminated, truncated)
            return {**final, **self._rest(info)}
        self.ended = bool(terminated or truncated)
        self._write(obs, reward, terminated, truncated)
        return self._rest(info)

    def _write(self, obs: dict[str, Any], reward: float, terminated: bool, truncated: bool) -> None:
        mem, i = self.mem, self.i
        for view, key in zip(self._obs, mem.obs_keys):
            view[...] = obs[key]
        mem.reward[i], mem.terminated[i], mem.truncated[i] = reward, terminated, truncated

    def _rest(self, info: dict[str, Any]) -> dict[str, Any]:
        """Writes the per-tick info into the shared block; returns the other keys (an env without all the per-tick
        keys: its whole info, with zeros in the block)."""
        try:
            for column, values_of in self._info_cols:
                column[:] = values_of(info)
        except KeyError:
            for column, _ in self._info_cols:
                column[:] = 0
            return dict(info)
        if len(info) == len(_STEP_KEYS):
            return {}
        return {k: v for k, v in info.items() if k not in _STEP_INFO_SET}


_STEP_INFO_SET = frozenset(_STEP_KEYS)


def _call(env: gymnasium.Env, name: str, args: tuple, kwargs: dict) -> Any:
    attr = getattr(env, name)
    return attr(*args, **kwargs) if callable(attr) else attr


# --- a worker process ------------------------------------------------------------------------------------


class _Channel:
    """One direction of the messages between the parent and a worker (commands to it, answers from it).

    A message without a payload (a step, a step's answer) moves through the shared block alone: the sender writes its
    code (``codes[i]``, :data:`_IN_BLOCK`) and releases the semaphore. A release orders the writes before it for the
    process that acquires it (the actions, the results), on any processor, and makes no system call. A message with a
    payload (a reset, a call, an episode's extra info, an error) goes through the channel's pipe, written before the
    release. The receiver tries the semaphore for ``spin_s`` awake; then it says it sleeps (``asleep[i]``) and sleeps
    on the channel's wake-up pipe, which the sender writes a byte to after a release that finds it asleep (a sleeping
    receiver also tries the semaphore every :data:`_NAP_S`, so a wake-up lost between the two processes' views of the
    block costs at most that)."""

    def __init__(self, ctx, mem: _Shared, i: int, codes: str, asleep: str) -> None:
        self.mem, self.i, self.codes, self.asleep = mem, i, codes, asleep  # the block's fields, by name (picklable)
        self.sem = ctx.Semaphore(0)
        self.data_r, self.data_w = ctx.Pipe(duplex=False)
        self.wake_r, self.wake_w = ctx.Pipe(duplex=False)

    def sender(self) -> _Channel:
        """This process sends on it: the receiving ends closed (a forked process holds them too)."""
        self.data_r.close()
        self.wake_r.close()
        return self

    def receiver(self) -> _Channel:
        """This process receives on it: the sending ends closed, the wake-up pipe read without blocking."""
        self.data_w.close()
        self.wake_w.close()
        os.set_blocking(self.wake_r.fileno(), False)
        return self

    def close(self) -> None:
        for conn in (self.data_r, self.data_w, self.wake_r, self.wake_w):
            conn.close()

    def send(self, kind: bytes, payload: bytes = b"") -> None:
        """The message ``kind`` (with ``payload``); BrokenPipeError if the receiving process is gone."""
        mem, i = self.mem, self.i
        code = 0 if payload else _IN_BLOCK.get(kind, 0)
        if not code:
            _write(self.data_w.fileno(), kind, payload)  # before the release: a receiver that acquires it finds it
        getattr(mem, self.codes)[i] = code
        self.sem.release()
        if getattr(mem, self.asleep)[i]:
            try:
                os.write(self.wake_w.fileno(), b"w")
            except BrokenPipeError:  # the receiver is gone: its sender finds that out when it waits on it
                pass

    def receive(self, spin_s: float, alive: Callable[[], bool]) -> tuple[bytes, bytes] | None:
        """The next message ``(kind, payload)``; None once ``alive()`` no longer holds (the sending process is gone)
        or its pipe ended."""
        if not self._acquire(spin_s, alive):
            return None
        code = int(getattr(self.mem, self.codes)[self.i])
        return (_OF_CODE[code], b"") if code else _read(self.data_r.fileno())

    def _acquire(self, spin_s: float, alive: Callable[[], bool]) -> bool:
        try_it = self.sem.acquire
        if try_it(False):
            return True
        if spin_s > 0:
            clock = time.perf_counter
            deadline = clock() + spin_s
            while clock() < deadline:
                if try_it(False):
                    return True
        asleep, woken = getattr(self.mem, self.asleep), self.wake_r.fileno()
        asleep[self.i] = 1
        try:
            while not try_it(False):
                if select.select([woken], [], [], _NAP_S)[0]:
                    if not _drain(woken):  # the end of the pipe: the sending process closed it, it is gone
                        return try_it(False)
                elif not alive():
                    return try_it(False)  # a release just before the end still counts
            return True
        finally:
            asleep[self.i] = 0


class _Worker:
    """A worker process of one env and its two channels (:class:`_Channel`): commands to it, answers from it."""

    def __init__(self, ctx, make: Callable[[], gymnasium.Env], mem: _Shared, i: int, mode: AutoresetMode,
                 spin_s: float) -> None:
        self.i, self.spin_s = i, spin_s
        commands = _Channel(ctx, mem, i, "sent_code", "worker_asleep")
        answers = _Channel(ctx, mem, i, "answer_code", "parent_asleep")
        self.process = ctx.Process(target=_work, args=(make, mem, i, mode.value, commands, answers, spin_s,
                                                       os.getpid()),
                                   daemon=True, name=f"CupGraspVectorEnv-{i}")
        self.process.start()
        self.commands, self.answers = commands.sender(), answers.receiver()
        self.result()  # the env is built

    def send(self, kind: bytes, payload: bytes = b"") -> None:
        try:
            self.commands.send(kind, payload)
        except BrokenPipeError:
            raise RuntimeError(f"CupGraspVectorEnv: env {self.i}'s worker process ended (exit code "
                               f"{self.process.exitcode})") from None

    def result(self) -> Any:
        """The worker's answer: None for a step with nothing more to say, else the unpickled value (its error
        raised here)."""
        kind, payload = self.answers.receive(self.spin_s, self.process.is_alive) or (b"", b"")
        if kind == _ERROR:
            name, text = pickle.loads(payload)
            raise RuntimeError(f"CupGraspVectorEnv: env {self.i} (its worker process) failed: {name}\n{text}")
        if kind == _DONE:
            return None
        if not kind:
            raise RuntimeError(f"CupGraspVectorEnv: env {self.i}'s worker process ended (exit code "
                               f"{self.process.exitcode})")
        return pickle.loads(payload)

    def stop(self) -> None:
        try:
            self.send(_CLOSE)
        except (OSError, ValueError, RuntimeError):  # a worker already gone
            pass
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.terminate()
        self.commands.close()
        self.answers.close()


def _drain(fd: int) -> bool:
    """Read what a non-blocking wake-up pipe holds (its bytes only say "try the semaphore"); False at its end (no
    process holds its other end any more)."""
    try:
        while True:
            if not os.read(fd, 4096):
                return False
    except BlockingIOError:
        return True


def _work(make, mem: _Shared, i: int, mode: str, commands: _Channel, answers: _Channel, spin_s: float,
          parent_pid: int) -> None:
    """A worker's loop: build the env, then answer commands until told to stop (or the parent is gone)."""
    commands, answers = commands.receiver(), answers.sender()
    stepper = None

    def parent_alive() -> bool:
        return os.getppid() == parent_pid  # else orphaned: the parent died without closing us

    try:
        stepper = _Stepper(make(), mem, i, AutoresetMode(mode))
        # what the worker holds now (its env, the modules, a forked worker's copy of the parent's objects) lives as
        # long as it does: out of the garbage collector's full passes, which would walk it every few thousand ticks
        gc.freeze()
        answers.send(_VALUE, pickle.dumps(None))
        while (message := commands.receive(spin_s, parent_alive)) is not None:
            kind, payload = message
            try:
                if kind == _STEP:
                    extra = stepper.step()
                    if extra:
                        answers.send(_EXTRA, pickle.dumps(extra))
                    else:
                        answers.send(_DONE)
                elif kind == _RESET:
                    answers.send(_VALUE, pickle.dumps(stepper.reset(*pickle.loads(payload))))
                elif kind == _CALL:
                    name, args, kwargs = pickle.loads(payload)
                    answers.send(_VALUE, pickle.dumps(_call(stepper.env, name, args, kwargs)))
                elif kind in (_CLOSE, b""):
                    break
            except Exception as exc:  # the main process raises it, naming this env
                answers.send(_ERROR, pickle.dumps((f"{type(exc).__name__}: {exc}", traceback.format_exc())))
    except (KeyboardInterrupt, BrokenPipeError):
        pass
    except Exception as exc:  # building the env failed
        try:
            answers.send(_ERROR, pickle.dumps((f"{type(exc).__name__}: {exc}", traceback.format_exc())))
        except OSError:
            pass
    finally:
        if stepper is not None:
            stepper.env.close()
        sys.stdout.flush()


def _write(fd: int, kind: bytes, payload: bytes = b"") -> None:
    if not payload:  # a header alone: one write of a few bytes, whole (pipes write up to PIPE_BUF at once)
        os.write(fd, _BARE[kind])
        return
    data = memoryview(_HEADER.pack(kind, len(payload)) + payload)
    while data:
        data = data[os.write(fd, data):]


def _read(fd: int) -> tuple[bytes, bytes]:
    header = os.read(fd, _HEADER.size)
    if len(header) != _HEADER.size:  # the pipe closed, or (never for a header alone) a part of it came
        header += _read_exactly(fd, _HEADER.size - len(header)) if header else b""
        if not header:
            return b"", b""
    kind, size = _HEADER.unpack(header)
    return kind, _read_exactly(fd, size) if size else b""


def _read_exactly(fd: int, n: int) -> bytes:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, n - got)
        if not chunk:
            if got:
                raise EOFError("CupGraspVectorEnv: a worker's pipe closed mid-message")
            return b""
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _seeds(seed, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"CupGraspVectorEnv.reset: expected {n} seeds, got {len(seeds)}")
    return seeds


