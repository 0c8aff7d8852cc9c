"""Core data types: plain, validated dataclasses over numpy arrays.

Units are in the field names or docs: seconds (s), metres (m), radians (rad),
newtons (N), kilograms (kg). Poses are 6-D: position (m) then orientation as
roll-pitch-yaw (rad). Forces are 3-D: normal, shear x, shear y (N).

Plugins talk to each other only through these types.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from forcelfd.errors import DataError

__all__ = ["Demonstration", "DemonstrationSet", "ContactState", "Trajectory", "all_in_contact", "as_array", "unchecked"]

POSE_DIM = 6


_new = object.__new__


def unchecked(cls, **fields):
    """An instance of the frozen dataclass ``cls`` with every field given, built without ``__post_init__``'s checks
    or the per-field ``__setattr__``: for values their producer has already checked, made every tick (the same
    object the constructor gives for them)."""
    obj = _new(cls)
    obj.__dict__.update(fields)
    return obj

FORCE_DIM = 3


def as_array(name: str, value: Any, shape: tuple[int | None, ...], *, finite: bool = True) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` (``None`` = any length); errors name ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name}: expected numbers, got {type(value).__name__} ({exc})") from None
    if arr.shape != shape and (arr.ndim != len(shape) or any(s is not None and a != s
                                                             for a, s in zip(arr.shape, shape))):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise DataError(f"{name}: expected shape {want}, got {arr.shape}")
    if finite and not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise DataError(f"{name}: non-finite value {float(arr[tuple(bad)])!r} at index {tuple(int(i) for i in bad)}")
    return arr


def _check_time(name: str, t: np.ndarray) -> None:
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise DataError(f"{name}: time stamps must increase strictly; t[{i}]={t[i]} >= t[{i + 1}]={t[i + 1]}")


def _check_meta(meta: dict) -> dict:
    try:
        json.dumps(meta)
    except TypeError as exc:
        raise DataError(f"metadata must be JSON-serialisable (str, int, float, bool, lists): {exc}") from None
    return dict(meta)


@dataclasses.dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstrated trial.

    Attributes
    ----------
    t_s : ndarray, shape (T,)
        Time stamps (s), strictly increasing.
    pose : ndarray, shape (n_fingers, T, 6)
        Fingertip pose per tracked finger: position (m), roll-pitch-yaw (rad).
    force_n : ndarray, shape (n_fingers, T, 3)
        Fingertip force per finger (N): normal, shear x, shear y.
    fingers : tuple of str
        Names of the tracked fingers (``("index", "thumb")``).
    meta : dict
        JSON-serialisable metadata: ``object``, ``demonstrator``, ``seed``, ...
    extras : dict of str to ndarray
        Optional per-sample channels of length T along the first axis
        (true force, FlexiForce readings, validity masks, ...).
    """

    t_s: np.ndarray
    pose: np.ndarray
    force_n: np.ndarray
    fingers: tuple[str, ...] = ("index", "thumb")
    meta: dict = dataclasses.field(default_factory=dict)
    extras: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        fingers = tuple(str(f) for f in self.fingers)
        if not fingers or len(set(fingers)) != len(fingers):
            raise DataError(f"fingers: expected distinct finger names, got {fingers!r}")
        t = as_array("t_s", self.t_s, (None,))
        if t.size < 2:
            raise DataError(f"t_s: a demonstration needs at least 2 samples, got {t.size}")
        _check_time("t_s", t)
        n, T = len(fingers), t.size
        set_ = object.__setattr__
        set_(self, "fingers", fingers)
        set_(self, "t_s", t)
        set_(self, "pose", as_array("pose", self.pose, (n, T, POSE_DIM)))
        set_(self, "force_n", as_array("force_n", self.force_n, (n, T, FORCE_DIM)))
        set_(self, "meta", _check_meta(self.meta))
        extras = {}
        for key, val in dict(self.extras).items():
            arr = np.asarray(val)
            if arr.ndim == 0 or arr.shape[0] != T or arr.dtype == object:
                raise DataError(f"extras[{key!r}]: expected an array of length {T} along axis 0, got shape "
                                f"{arr.shape} dtype {arr.dtype}")
            extras[str(key)] = arr
        set_(self, "extras", extras)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def finger(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(pose (T, 6), force_n (T, 3))`` of one finger."""
        if name not in self.fingers:
            raise DataError(f"finger {name!r} not in this demonstration; it has {list(self.fingers)}")
        i = self.fingers.index(name)
        return self.pose[i], self.force_n[i]


@dataclasses.dataclass(frozen=True, eq=False)
class DemonstrationSet:
    """Several trials of the same task, possibly of different lengths, with the same fingers."""

    trials: tuple[Demonstration, ...]
    meta: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        trials = tuple(self.trials)
        if not trials:
            raise DataError("trials: a demonstration set needs at least one trial")
        for i, tr in enumerate(trials):
            if not isinstance(tr, Demonstration):
                raise DataError(f"trials[{i}]: expected a Demonstration, got {type(tr).__name__}")
            if tr.fingers != trials[0].fingers:
                raise DataError(f"trials[{i}]: fingers {tr.fingers} differ from trials[0] {trials[0].fingers}")
        object.__setattr__(self, "trials", trials)
        object.__setattr__(self, "meta", _check_meta(self.meta))

    def __len__(self) -> int:
        return len(self.trials)

    def __iter__(self) -> Iterator[Demonstration]:
        return iter(self.trials)

    def __getitem__(self, i: int) -> Demonstration:
        return self.trials[i]

    @property
    def fingers(self) -> tuple[str, ...]:
        return self.trials[0].fingers


@dataclasses.dataclass(frozen=True)
class ContactState:
    """What one fingertip feels in one control tick (produced by a robot backend).

    Attributes
    ----------
    t_s : float
        Time of the tick (s).
    normal_force_n : float
        Contact force along the finger's closing direction (N), >= 0.
    tangential_force_n : float
        Magnitude of the friction force in the contact plane (N), >= 0.
    slip_velocity_m_s : float
        Speed of the object relative to the fingertip in the contact plane (m/s), >= 0.
    in_contact : bool
        Whether the fingertip touches the object.
    finger : str
        Which fingertip.
    contact_point_m : ndarray, shape (3,)
        Mean contact location in the fingertip frame (m); zeros when not in contact.
    """

    t_s: float
    normal_force_n: float
    tangential_force_n: float
    slip_velocity_m_s: float
    in_contact: bool
    finger: str = "left"
    contact_point_m: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name in ("t_s", "normal_force_n", "tangential_force_n", "slip_velocity_m_s"):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise DataError(f"ContactState.{name}: expected a number, got {v!r}") from None
            if not np.isfinite(v):
                raise DataError(f"ContactState.{name}: non-finite value {v!r}")
            if name != "t_s" and v < 0:
                raise DataError(f"ContactState.{name}: expected >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "in_contact", bool(self.in_contact))
        object.__setattr__(self, "contact_point_m",
                           as_array("ContactState.contact_point_m", self.contact_point_m, (3,)))

    @classmethod
    def trusted(cls, t_s: float, normal_force_n: float, tangential_force_n: float, slip_velocity_m_s: float,
                in_contact: bool, finger: str, contact_point_m: np.ndarray) -> ContactState:
        """A ContactState from values its producer has already checked, without validation (for backends).

        The caller guarantees what :meth:`__post_init__` would enforce: floats, finite, forces and slip
        >= 0 (N, m/s), ``in_contact`` a bool, ``contact_point_m`` a float64 array of shape (3,) (m).
        Users build the checked way, ``ContactState(...)``.
        """
        obj = _new(cls)  # unchecked's object, without its keyword round trip: four of these a tick
        obj.__dict__.update(t_s=t_s, normal_force_n=normal_force_n, tangential_force_n=tangential_force_n,
                            slip_velocity_m_s=slip_velocity_m_s, in_contact=in_contact, finger=finger,
                            contact_point_m=contact_point_m)
        return obj


def all_in_contact(contacts: Sequence[ContactState]) -> bool:
    """Whether there are contact states and every one is in contact (a loop: read several times a tick)."""
    for c in contacts:
        if not c.in_contact:
            return False
    return bool(contacts)


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """A desired motion + force trajectory with covariances (e.g. from GMR).

    Attributes
    ----------
    t_s : ndarray, shape (T,)
        Time stamps (s), strictly increasing.
    pose : ndarray, shape (T, 6)
        Desired pose: position (m), roll-pitch-yaw (rad).
    force_n : ndarray, shape (T, 3)
        Desired force (N): normal, shear x, shear y.
    pose_cov : ndarray, shape (T, 6, 6)
        Covariance of the pose (m², rad²).
    force_cov : ndarray, shape (T, 3, 3)
        Covariance of the force (N²).
    meta : dict
        JSON-serialisable metadata (learner, frame, ...).
    """

    t_s: np.ndarray
    pose: np.ndarray
    force_n: np.ndarray
    pose_cov: np.ndarray | None = None
    force_cov: np.ndarray | None = None
    meta: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        t = as_array("t_s", self.t_s, (None,))
        if t.size < 1:
            raise DataError("t_s: a trajectory needs at least one sample")
        _check_time("t_s", t)
        T = t.size
        set_ = object.__setattr__
        set_(self, "t_s", t)
        set_(self, "pose", as_array("pose", self.pose, (T, POSE_DIM)))
        set_(self, "force_n", as_array("force_n", self.force_n, (T, FORCE_DIM)))
        pc = np.zeros((T, POSE_DIM, POSE_DIM)) if self.pose_cov is None else self.pose_cov
        fc = np.zeros((T, FORCE_DIM, FORCE_DIM)) if self.force_cov is None else self.force_cov
        set_(self, "pose_cov", as_array("pose_cov", pc, (T, POSE_DIM, POSE_DIM)))
        set_(self, "force_cov", as_array("force_cov", fc, (T, FORCE_DIM, FORCE_DIM)))
        set_(self, "meta", _check_meta(self.meta))

    def __len__(self) -> int:
        return int(self.t_s.size)

    def at(self, t_s: float | Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired ``(pose, force_n)`` at time(s) ``t_s`` by linear interpolation, clamped at the ends."""
        tq = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        pose = np.stack([np.interp(tq, self.t_s, self.pose[:, j]) for j in range(POSE_DIM)], axis=-1)
        force = np.stack([np.interp(tq, self.t_s, self.force_n[:, j]) for j in range(FORCE_DIM)], axis=-1)
        if np.ndim(t_s) == 0:
            return pose[0], force[0]
        return pose, force
