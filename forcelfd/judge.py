"""The judge: what happened to the object, decided from a run's saved execution (simulator truth).

Controllers never read what this module reads (true poses, true contacts); the judge and the metrics do.
Every experiment and the Gymnasium environment judge drops, slips and crushes by the rules here, and every
robot run saves its execution (:class:`Execution`, ``data/execution.npz``) so anyone can judge it again::

    python -m forcelfd.judge outputs/2026-12-23/12-00-00/data/execution.npz

Rules (:class:`DropRule`), over the ticks after lift-off (the object risen with both fingertips on it):

- **in the air**: the object's lowest point (its base, or the rim of a tilted object) stands more than
  ``above_table_m`` above the table top.
- **dropped**: while in the air, the object left the hand (no tick with both fingertips touching for
  ``lost_s``), or slid more than ``drop_m`` relative to the fingers (the change of the hand-object height
  gap since lift-off: the direction gravity pulls it out of the hand) while off the table or at the tick
  it lands (within ``table_contact_m``: an object that slides out and falls the last centimetres lands
  far below where the hand holds it). For a task that holds the object to its end, with no set-down
  (``hold_to_end``: cup_water's hold, the Gymnasium environment's), also when the object is not in the air
  between both fingertips at the end: it came down out of the hand too slowly, or from too low, for the rules
  above (a cup lifted 17 mm that slides 17 mm onto the table when the water comes).
- **placed** (:func:`judge_place`): lifted, not dropped, and at the end within the place tolerance of the
  target, upright, on the table and released.
- **crushed**: :meth:`forcelfd.task.TaskConfig.crush_metrics` of the true grip force.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forcelfd.errors import DataError
from forcelfd.io import load_arrays, save_arrays
from forcelfd.params import param
from forcelfd.task import TaskConfig, task_from_config

__all__ = ["DropRule", "Execution", "EXECUTION_KIND", "NOT_HELD_AT_END", "slide_m", "object_bottom_m", "judge_drop",
           "drop_verdict", "DropMonitor", "CrushMonitor", "judge_place", "judge_file"]

EXECUTION_KIND = "execution"
"""The file kind of a saved execution (``data/execution.npz``)."""


@dataclasses.dataclass(frozen=True)
class DropRule:
    """When an object counts as dropped (m, s)."""

    drop_m: float = param(0.02, gt=0.0, le=1.0, unit="m", doc="a slide this large relative to the fingers, in "
                          "the air, is a drop")
    above_table_m: float = param(0.01, gt=0.0, le=0.5, unit="m", doc="the object's lowest point this high above "
                                 "the table top is in the air")
    table_contact_m: float = param(0.002, gt=0.0, le=0.05, unit="m", doc="the object's lowest point this near "
                                   "the table top stands on it (its touchdown ends a carry)")
    lost_s: float = param(0.05, gt=0.0, le=5.0, unit="s", doc="both fingertips off the object this long, in the "
                          "air, is a drop (a one-tick contact flicker is not)")
    hold_to_end: bool = param(False, doc="the task holds the object in the air to its end (no set-down): an object "
                              "not in the air between both fingertips at the end was dropped")


@dataclasses.dataclass(frozen=True, eq=False)
class Execution:
    """What a robot did, tick by tick (arrays of length T; F fingertips), in world coordinates.

    ``t_s`` (T,) s since reset; ``ee_pose``, ``object_pose``, ``desired_pose`` (T, 6) m and rad (roll, pitch,
    yaw); ``grip_cmd_n`` (T, F) the grip force sent per finger (N, 0 while the fingers are position-controlled);
    ``grip_measured_n`` (T, F) the fingertip sensors' normal force (N, noise included); ``grip_true_n`` (T, F)
    the true normal force (N); ``in_contact`` (T, F) true contact per fingertip; ``force_mode`` (T,) grip
    force-controlled; ``object_mass_kg`` (T,) with its water. ``meta``: ``rest_z_m`` (the object's centre
    standing on the table, m), ``liftoff_t_s`` (None if never), the task (its config, for judging again).
    """

    t_s: np.ndarray
    ee_pose: np.ndarray
    object_pose: np.ndarray
    desired_pose: np.ndarray
    grip_cmd_n: np.ndarray
    grip_measured_n: np.ndarray
    grip_true_n: np.ndarray
    in_contact: np.ndarray
    force_mode: np.ndarray
    object_mass_kg: np.ndarray
    meta: dict = dataclasses.field(default_factory=dict)
    extras: dict = dataclasses.field(default_factory=dict)
    """More per-tick channels where the run read them: ``receptors_v`` (T, R) the tactile sensor's outputs (V),
    ``vision`` (T,) the camera's state."""

    def __post_init__(self) -> None:
        n = np.asarray(self.t_s).shape[0]
        for f in dataclasses.fields(self):
            if f.name in ("meta", "extras"):
                continue
            arr = np.asarray(getattr(self, f.name))
            if arr.shape[:1] != (n,):
                raise DataError(f"Execution.{f.name}: expected {n} ticks (the length of t_s), got shape {arr.shape}")
            object.__setattr__(self, f.name, arr)
        extras = {str(k): np.asarray(v) for k, v in dict(self.extras).items()}
        for k, v in extras.items():
            if v.shape[:1] != (n,):
                raise DataError(f"Execution.extras[{k!r}]: expected {n} ticks, got shape {v.shape}")
        object.__setattr__(self, "extras", extras)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("meta", "extras")}
        return {**out, **{f"extra.{k}": v for k, v in self.extras.items()}}

    def save(self, path) -> Path:
        """Write as a forcelfd file of kind ``execution`` (atomic, no pickles)."""
        return save_arrays(path, EXECUTION_KIND, self.arrays(), self.meta)

    @classmethod
    def load(cls, path) -> Execution:
        arrays, meta = load_arrays(path, EXECUTION_KIND)
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in ("meta", "extras") and f.name not in arrays]
        if missing:
            raise DataError(f"{path}: an execution file without {', '.join(missing)}")
        extras = {k[len("extra."):]: v for k, v in arrays.items() if k.startswith("extra.")}
        return cls(**{k: arrays[k] for k in arrays if k in {f.name for f in dataclasses.fields(cls)}}, meta=meta,
                   extras=extras)

    @property
    def liftoff_index(self) -> int | None:
        """First tick at or after ``meta['liftoff_t_s']``, None if the object never lifted off."""
        t = self.meta.get("liftoff_t_s")
        return None if t is None else int(np.searchsorted(self.t_s, float(t) - 1e-9))


def slide_m(ee_z_m: np.ndarray, object_z_m: np.ndarray, i0: int) -> np.ndarray:
    """How far the object has slid relative to the hand since tick ``i0`` (m, >= 0), per tick from ``i0``: the
    change of the hand-object height gap."""
    gap = np.asarray(ee_z_m, dtype=np.float64) - np.asarray(object_z_m, dtype=np.float64)
    return np.abs(gap[i0:] - gap[i0])


def object_bottom_m(object_pose: np.ndarray, task: TaskConfig) -> np.ndarray:
    """Height (m) of the object's lowest point per tick: its base, or the rim of a tilted object."""
    pose = np.atleast_2d(np.asarray(object_pose, dtype=np.float64))
    cos_tilt = np.clip(np.cos(pose[:, 3]) * np.cos(pose[:, 4]), -1.0, 1.0)
    sin_tilt = np.sqrt(1.0 - cos_tilt**2)
    obj = task.object
    return pose[:, 2] - 0.5 * obj.height_m * np.abs(cos_tilt) - obj.half_extent_m * sin_tilt


def judge_drop(run: Execution, task: TaskConfig, rule: DropRule = DropRule(), *, end: int | None = None
               ) -> dict[str, Any]:
    """``dropped`` (bool), ``drop_t_s`` (s, None), ``drop_reason`` ("left the fingers in the air", "slid out of
    the hand", :data:`NOT_HELD_AT_END`, None) and ``carry_slip_mm`` (the largest slide relative to the fingers
    while carried, mm; None if never lifted) over the ticks from lift-off to ``end`` (exclusive; all by default):
    :func:`drop_verdict` of the execution."""
    return drop_verdict(run.t_s, run.ee_pose, run.object_pose, run.in_contact, run.meta.get("liftoff_t_s"),
                        float(run.meta.get("rest_z_m", run.object_pose[0, 2])), task, rule, end=end)


def drop_verdict(t_s, ee_pose, object_pose, in_contact, liftoff_t_s: float | None, rest_z_m: float,
                 task: TaskConfig, rule: DropRule = DropRule(), *, end: int | None = None) -> dict[str, Any]:
    """The drop rule of the module doc on arrays: tick times ``t_s`` (T,) s, hand and object poses (T, 6) m and
    rad, ``in_contact`` (T, F) or (T,) the true contact of the fingertips (all of them), the lift-off time (s,
    None if never) and ``rest_z_m``, the object's centre standing on the table (m). ``hold_to_end`` judges the last
    tick considered (``end`` - 1) as the task's end."""
    t_all = np.asarray(t_s, dtype=np.float64)
    out: dict[str, Any] = {"dropped": False, "drop_t_s": None, "drop_reason": None, "carry_slip_mm": None}
    stop = len(t_all) if end is None else min(int(end), len(t_all))
    i0 = None if liftoff_t_s is None else int(np.searchsorted(t_all, float(liftoff_t_s) - 1e-9))
    if i0 is None or i0 >= stop:
        return out
    t = t_all[i0:stop]
    pose = np.asarray(object_pose, dtype=np.float64)[i0:stop]
    table_z = float(rest_z_m) - 0.5 * task.object.height_m
    height = object_bottom_m(pose, task) - table_z
    air = height > rule.above_table_m
    # the touchdown (the first tick back on the table) shows how far the object fell out of the hand
    off = height > rule.table_contact_m
    carried = off | np.concatenate([[False], off[:-1] & ~off[1:]])
    slide = slide_m(np.asarray(ee_pose, dtype=np.float64)[i0:stop, 2], pose[:, 2], 0)
    out["carry_slip_mm"] = float(slide[carried].max() * 1e3) if carried.any() else 0.0
    contact = np.asarray(in_contact, dtype=bool)[i0:stop]
    held = contact.all(axis=1) if contact.ndim == 2 else contact
    # the time each tick's run without a hold started: the last tick with both fingertips on the object
    since = np.maximum.accumulate(np.where(held, t, -np.inf))
    since[np.isneginf(since)] = t[0]
    lost = air & ~held & (t - since >= rule.lost_s - 1e-9)
    slid = carried & (slide > rule.drop_m)
    hit = np.flatnonzero(lost | slid)
    if hit.size:
        k = int(hit[0])
        reason = "slid out of the hand" if slid[k] else "left the fingers in the air"
        out.update(dropped=True, drop_t_s=float(t[k]), drop_reason=reason)
    elif rule.hold_to_end and not (air[-1] and held[-1]):
        ok = np.flatnonzero(air & held)  # the end of the last stretch the object was held in the air
        k = int(ok[-1]) + 1 if ok.size else 0
        out.update(dropped=True, drop_t_s=float(t[k]), drop_reason=NOT_HELD_AT_END)
    return out


NOT_HELD_AT_END = "was not held in the air at the end"
"""The drop reason of :attr:`DropRule.hold_to_end`."""


class DropMonitor:
    """:func:`drop_verdict`'s rule tick by tick, for a judge that must decide as the run goes (the Gymnasium
    environment's termination): after each :meth:`update`, ``dropped``, ``drop_t_s``, ``drop_reason`` and
    ``carry_slip_mm`` equal :func:`judge_drop` of the ticks so far (:meth:`finish` at the task's end, for the
    rule's ``hold_to_end``)."""

    def __init__(self, task: TaskConfig, rest_z_m: float, rule: DropRule = DropRule()) -> None:
        self.task, self.rule = task, rule
        self.table_z = float(rest_z_m) - 0.5 * task.object.height_m
        self.dropped, self.drop_t_s, self.drop_reason = False, None, None
        self.carry_slip_mm: float | None = None
        self._gap0: float | None = None
        self._off = False
        self._since: float | None = None
        self._unheld_since: float | None = None  # the first tick of the current stretch not held in the air

    def update(self, t_s: float, ee_pose, object_pose, in_contact, liftoff_t_s: float | None) -> bool:
        """One tick (s; poses (6,) m, rad; ``in_contact`` per fingertip, true contact); returns ``dropped``."""
        if liftoff_t_s is None or t_s < liftoff_t_s - 1e-9:
            return self.dropped
        gap = float(ee_pose[2]) - float(object_pose[2])
        first = self._gap0 is None
        if first:
            self._gap0, self.carry_slip_mm = gap, 0.0
        height = self._bottom_m(object_pose) - self.table_z
        air, off = height > self.rule.above_table_m, height > self.rule.table_contact_m
        carried = off or (not first and self._off and not off)
        self._off = off
        slide = abs(gap - self._gap0)
        if carried:
            self.carry_slip_mm = max(self.carry_slip_mm, slide * 1e3)
        held = all(in_contact)
        if held or self._since is None:
            self._since = t_s
        if air and held:
            self._unheld_since = None
        elif self._unheld_since is None:
            self._unheld_since = t_s
        if self.dropped:
            return True
        lost = air and not held and t_s - self._since >= self.rule.lost_s - 1e-9
        slid = carried and slide > self.rule.drop_m
        if lost or slid:
            self.dropped, self.drop_t_s = True, float(t_s)
            self.drop_reason = "slid out of the hand" if slid else "left the fingers in the air"
        return self.dropped

    def finish(self) -> bool:
        """The task's end (after its last :meth:`update`): with the rule's ``hold_to_end``, an object lifted and
        not held in the air now was dropped, at the first tick of its last stretch not held; returns ``dropped``
        (then equal to :func:`judge_drop` of the whole run)."""
        if self.rule.hold_to_end and not self.dropped and self._gap0 is not None and self._unheld_since is not None:
            self.dropped, self.drop_t_s, self.drop_reason = True, float(self._unheld_since), NOT_HELD_AT_END
        return self.dropped

    def _bottom_m(self, pose) -> float:
        """:func:`object_bottom_m` of one pose (6,), the same floats: numpy's cosines, the rest on floats."""
        cr, cp = np.cos(np.asarray(pose, dtype=np.float64)[3:5]).tolist()
        cos_tilt = min(max(cr * cp, -1.0), 1.0)
        sin_tilt = math.sqrt(1.0 - cos_tilt * cos_tilt)
        obj = self.task.object
        return float(pose[2]) - 0.5 * obj.height_m * abs(cos_tilt) - obj.half_extent_m * sin_tilt


class CrushMonitor:
    """:meth:`forcelfd.task.TaskConfig.crush_metrics` tick by tick: after each :meth:`update`, ``crushed`` and
    ``crush_t_s`` equal ``task.crush_metrics`` of the ticks so far (the true grip force per finger above
    ``task.object.crush_force_n`` for ``task.object.crush_window_s``), for ticks ``dt_s`` (s) apart."""

    def __init__(self, task: TaskConfig, dt_s: float) -> None:
        self.limit_n, self.window_s, self.dt_s = task.object.crush_force_n, task.object.crush_window_s, float(dt_s)
        self.crushed, self.crush_t_s = False, None
        self._since: float | None = None  # the last tick at or below the limit (one tick before the first)

    def update(self, t_s: float, grip_n: float) -> bool:
        """One tick: ``t_s`` (s) and the true grip force (N per finger); returns ``crushed``."""
        if self.limit_n is None or self.crushed:
            return self.crushed
        if self._since is None:
            self._since = t_s - self.dt_s
        if grip_n <= self.limit_n:
            self._since = t_s
        elif t_s - self._since >= self.window_s - 1e-9:
            self.crushed, self.crush_t_s = True, float(t_s)
        return self.crushed


def judge_place(run: Execution, task: TaskConfig, target_xy: np.ndarray, *, lift_m: float, place_tolerance_m: float,
                rule: DropRule = DropRule()) -> dict[str, Any]:
    """Lifted (rose ``lift_m``), dropped (:func:`judge_drop`) and placed: lifted, not dropped, and at the end
    within ``place_tolerance_m`` of ``target_xy`` (2,) m, upright, on the table and released."""
    rest_z = float(run.meta.get("rest_z_m", run.object_pose[0, 2]))
    rise = run.object_pose[:, 2] - rest_z
    lifted = bool(rise.max() >= lift_m)
    last = run.object_pose[-1]
    target = np.asarray(target_xy, dtype=np.float64).reshape(2)
    place_err = float(np.linalg.norm(last[:2] - target))
    upright = bool(np.hypot(last[3], last[4]) < 0.2)
    on_table = bool(abs(last[2] - rest_z) < 0.01)
    released = bool(not np.asarray(run.in_contact[-1], dtype=bool).all())
    drop = judge_drop(run, task, rule)
    placed = bool(lifted and not drop["dropped"] and place_err <= place_tolerance_m and upright and on_table
                  and released)
    return {"lifted": lifted, "placed": placed, **drop, "place_error_m": place_err,
            "place_target_xy_m": [float(v) for v in target], "cup_rise_max_m": float(rise.max())}


def judge_file(path, rule: DropRule = DropRule()) -> dict[str, Any]:
    """Judge a saved execution again (its task from the file's meta): drop, carry slip, crush, and the place
    when the file names its target (``place_target_xy_m``, ``lift_m``, ``place_tolerance_m``); a file whose meta
    says ``hold_to_end`` (a hold with no set-down, cup_water's) is judged with that rule."""
    run = Execution.load(path)
    if "task" not in run.meta:
        raise DataError(f"{path}: the execution names no task (meta['task']); it cannot be judged")
    task = task_from_config(run.meta["task"])
    if run.meta.get("hold_to_end"):
        rule = dataclasses.replace(rule, hold_to_end=True)
    out = judge_drop(run, task, rule)
    if run.meta.get("place_target_xy_m") is not None:
        out.update(judge_place(run, task, run.meta["place_target_xy_m"], lift_m=float(run.meta["lift_m"]),
                               place_tolerance_m=float(run.meta["place_tolerance_m"]), rule=rule))
    out.update(task.crush_metrics(run.t_s, run.grip_true_n.mean(axis=1)))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m forcelfd.judge",
                                     description="Judge a saved robot execution (data/execution.npz) again.")
    parser.add_argument("execution", help="path of a data/execution.npz")
    parser.add_argument("--drop-m", type=float, default=DropRule.drop_m, help="slide that is a drop (m)")
    parser.add_argument("--lost-s", type=float, default=DropRule.lost_s, help="both fingertips off this long (s)")
    parser.add_argument("--hold-to-end", action="store_true", help="the task holds the object to its end (no "
                        "set-down): not held in the air at the end is a drop (a file's meta may say so itself)")
    args = parser.parse_args(argv)
    rule = DropRule(drop_m=args.drop_m, lost_s=args.lost_s, hold_to_end=args.hold_to_end)
    try:
        verdict = judge_file(args.execution, rule)
    except Exception as exc:  # noqa: BLE001  one line for the user, not a traceback
        print(f"forcelfd.judge: {exc}", file=sys.stderr)
        return 1
    width = max(map(len, verdict))
    for k, v in verdict.items():
        v = f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else v
        print(f"{k:<{width}}  {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
