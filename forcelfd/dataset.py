"""Demonstrations and robot runs in and out as LeRobot datasets: written as v3.0, read as v3.0 or v2.1.

    python -m forcelfd.dataset export outputs/2026-12-23/12-00-00 --out my_dataset   # a run (or a compare sweep)
    python -m forcelfd.dataset check my_dataset                                      # what a dataset holds
    python -m forcelfd +experiment=pickplace experiment.demonstrations=my_dataset/demonstrations

Layout written (LeRobot dataset v3.0, with pyarrow alone; ``pip install ".[datasets]"``): ``meta/info.json``
(codebase_version, fps, features with dtype, shape and names, the path templates, totals, splits),
``meta/stats.json`` (min, max, mean, std, count per feature), ``meta/tasks.parquet``,
``meta/episodes/chunk-000/file-000.parquet`` (one row per episode: length, tasks, ``dataset_from_index`` /
``dataset_to_index``, the file indices, and this project's episode metadata in ``forcelfd_meta``, JSON) and
``data/chunk-000/file-000.parquet`` (one row per frame: the features, ``timestamp``, ``frame_index``,
``episode_index``, ``index``, ``task_index``). Video is not written.

A run exports as ``<out>/demonstrations`` (the demonstrations it fitted, at their camera rate: pose and force per
finger, and the extras a run has, the true force and the thin-film reading) and ``<out>/execution`` (the robot's
saved execution, ``data/execution.npz``, at the control rate: poses, the commanded, measured and true grip per
finger). A compare sweep folder exports as one dataset, one episode per job, its policy, variant, condition and
seed in the episode's metadata.

Reading (:func:`load_demonstrations`) never executes anything from the files (JSON and parquet only) and fails
before any work, naming the file and the feature, on: a missing feature, a wrong shape, a non-finite value,
timestamps that do not increase within an episode, an unknown ``codebase_version``, an episode too short.

Features the reader maps to a :class:`forcelfd.types.Demonstration` (``experiment.demo_pose_feature``,
``experiment.demo_force_feature``):

- pose: 6 values per finger (x, y, z in m; roll, pitch, yaw in rad) or 7 (x, y, z; a quaternion x, y, z, w,
  converted to roll-pitch-yaw, the same convention as ``scipy``'s ``"xyz"`` extrinsic Euler angles);
- force: 3 values per finger (normal, shear x, shear y in N) or 1 (normal only; the shears read 0).

The fingers come from the feature's ``names`` (``<finger>.<axis>``), else from the sizes (``finger0``, ...).
The task frames ``tp_gmm`` needs come from the episode metadata (``forcelfd_meta.frames``) or from features named in
``experiment.demo_frame_features`` (``{object: <feature>, place: <feature>}``: the object frame at the first
frame, the place at the last; 3 values x, y, z, 4 with yaw, 6 a pose, 7 a position and quaternion).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.types import Demonstration, DemonstrationSet

__all__ = ["Episode", "write_dataset", "read_dataset", "load_demonstrations", "demonstration_episodes",
           "execution_episodes", "export_run", "POSE_FEATURE", "FORCE_FEATURE", "CODEBASE_VERSION", "main"]

CODEBASE_VERSION = "v3.0"
READS = ("v3.0", "v2.1")
POSE_FEATURE = "action.fingertip_pose"
"""The demonstrated fingertip poses: what a policy reproduces, so LeRobot tools see them as the action."""
FORCE_FEATURE = "action.fingertip_force"
"""The demonstrated fingertip forces (normal, shear x, shear y per finger, N)."""
TIME_FEATURE = "observation.t_s"
"""The frames' own time stamps (s, float64), so that a round trip keeps them to the bit (``timestamp`` is float32)."""
POSE_AXES = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad")
FORCE_AXES = ("normal_n", "shear_x_n", "shear_y_n")
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
META_KEY = "forcelfd_meta"


def _arrow():
    """pyarrow and its parquet module, or an error saying how to install them."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - the extra is installed in the tests
        raise ConfigError('LeRobot datasets need pyarrow: pip install ".[datasets]"') from exc
    return pa, pq


@dataclasses.dataclass
class Episode:
    """One episode of a dataset: per-frame ``features`` (name -> (T, d) float array), ``timestamp`` (T,) s from
    the episode's start, its ``task`` (a short text) and ``meta`` (JSON-safe, written as ``forcelfd_meta``)."""

    features: dict[str, np.ndarray]
    timestamp: np.ndarray
    task: str
    meta: dict = dataclasses.field(default_factory=dict)

    @property
    def length(self) -> int:
        return int(np.asarray(self.timestamp).shape[0])


# --- writing ---------------------------------------------------------------------------------------


def write_dataset(root: str | Path, episodes: Sequence[Episode], *, fps: float, names: Mapping[str, list[str]],
                  robot_type: str = "panda") -> Path:
    """Write ``episodes`` as a LeRobot v3.0 dataset at ``root`` (a new or empty folder); ``names``: per feature,
    the names of its values (with units). Returns ``root``."""
    pa, pq = _arrow()
    root = Path(root)
    if not episodes:
        raise DataError("write_dataset: no episodes to write")
    if root.exists() and any(root.iterdir()):
        raise DataError(f"{root}: the folder exists and is not empty; export into a new folder")
    keys = list(episodes[0].features)
    for k, ep in enumerate(episodes):
        if list(ep.features) != keys:
            raise DataError(f"episode {k}: features {sorted(ep.features)}, the first episode's {sorted(keys)}")
    tasks = list(dict.fromkeys(ep.task for ep in episodes))
    columns: dict[str, list] = {k: [] for k in (*keys, "timestamp", "frame_index", "episode_index", "index",
                                                "task_index")}
    rows, start = [], 0
    for e, ep in enumerate(episodes):
        n = ep.length
        for k in keys:
            columns[k].append(np.asarray(ep.features[k], dtype=np.float64).reshape(n, -1))
        columns["timestamp"].append(np.asarray(ep.timestamp, dtype=np.float32))
        columns["frame_index"].append(np.arange(n, dtype=np.int64))
        columns["episode_index"].append(np.full(n, e, dtype=np.int64))
        columns["index"].append(np.arange(start, start + n, dtype=np.int64))
        columns["task_index"].append(np.full(n, tasks.index(ep.task), dtype=np.int64))
        rows.append({"episode_index": e, "tasks": [ep.task], "length": n, "dataset_from_index": start,
                     "dataset_to_index": start + n, "data/chunk_index": 0, "data/file_index": 0,
                     "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                     META_KEY: json.dumps(ep.meta, allow_nan=False)})
        start += n
    data = {k: np.concatenate(v) for k, v in columns.items()}
    arrays = {}
    for k, v in data.items():
        arrays[k] = (pa.FixedSizeListArray.from_arrays(pa.array(v.ravel()), v.shape[1]) if v.ndim == 2
                     else pa.array(v))
    (root / "data" / "chunk-000").mkdir(parents=True)
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    pq.write_table(pa.table(arrays), root / "data" / "chunk-000" / "file-000.parquet")
    pq.write_table(pa.Table.from_pylist(rows), root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    pq.write_table(pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks)}),
                   root / "meta" / "tasks.parquet")
    features = {k: {"dtype": "float64", "shape": [int(data[k].shape[1])], "names": list(names.get(k) or [])}
                for k in keys}
    features.update({"timestamp": {"dtype": "float32", "shape": [1], "names": None},
                     **{k: {"dtype": "int64", "shape": [1], "names": None}
                        for k in ("frame_index", "episode_index", "index", "task_index")}})
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": robot_type, "total_episodes": len(episodes),
            "total_frames": start, "total_tasks": len(tasks), "chunks_size": 1000, "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 500, "fps": int(round(fps)), "splits": {"train": f"0:{len(episodes)}"},
            "data_path": DATA_PATH, "video_path": None, "features": features}
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=2) + "\n")
    stats = {k: _stats(data[k].reshape(start, -1)) for k in data}
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    return root


def _stats(v: np.ndarray) -> dict[str, list]:
    v = v.astype(np.float64)
    return {"min": v.min(0).tolist(), "max": v.max(0).tolist(), "mean": v.mean(0).tolist(),
            "std": v.std(0).tolist(), "count": [int(v.shape[0])]}


def _finger_names(fingers: Sequence[str], axes: Sequence[str]) -> list[str]:
    return [f"{f}.{a}" for f in fingers for a in axes]


def demonstration_episodes(demos: DemonstrationSet) -> tuple[list[Episode], dict[str, list[str]], float]:
    """The demonstrations as episodes (pose and force per finger, the extras), the features' names, the fps."""
    fingers = demos.fingers
    names = {TIME_FEATURE: ["t_s"], POSE_FEATURE: _finger_names(fingers, POSE_AXES),
             FORCE_FEATURE: _finger_names(fingers, FORCE_AXES)}
    episodes = []
    for d in demos:
        T = d.n_samples
        feats = {TIME_FEATURE: d.t_s[:, None], POSE_FEATURE: d.pose.transpose(1, 0, 2).reshape(T, -1),
                 FORCE_FEATURE: d.force_n.transpose(1, 0, 2).reshape(T, -1)}
        for key, val in d.extras.items():
            arr = np.asarray(val, dtype=np.float64).reshape(T, -1)
            name = f"observation.{key}"
            feats[name] = arr
            per_finger = arr.shape[1] == 3 * len(fingers) and key.endswith("_n")
            names[name] = _finger_names(fingers, FORCE_AXES) if per_finger else [f"{key}[{i}]" for i in
                                                                                   range(arr.shape[1])]
        episodes.append(Episode(feats, d.t_s - d.t_s[0], "demonstrate: pick and place the cup",
                                {**d.meta, "fingers": list(fingers)}))
    dt = float(np.median(np.concatenate([np.diff(d.t_s) for d in demos])))
    return episodes, names, 1.0 / dt


def execution_episodes(executions: Sequence[tuple[Any, dict]]) -> tuple[list[Episode], dict[str, list[str]], float]:
    """Saved executions (:class:`forcelfd.judge.Execution`, each with its episode metadata) as episodes, the
    features' names (from the first execution) and the fps."""
    episodes = []
    for run, meta in executions:
        feats = {TIME_FEATURE: run.t_s[:, None], "observation.ee_pose": run.ee_pose,
                 "observation.object_pose": run.object_pose, "action.pose": run.desired_pose,
                 "action.grip_force": run.grip_cmd_n, "observation.grip_force_measured": run.grip_measured_n,
                 "observation.grip_force_true": run.grip_true_n,
                 "observation.in_contact": run.in_contact.astype(np.float64),
                 "action.force_mode": run.force_mode.astype(np.float64)[:, None],
                 "observation.object_mass": run.object_mass_kg[:, None],
                 **{f"observation.{k}": np.asarray(v, dtype=np.float64).reshape(len(run.t_s), -1)
                    for k, v in run.extras.items()}}
        episodes.append(Episode(feats, run.t_s - run.t_s[0], "execute: pick and place the cup",
                                {**run.meta, **meta}))
    first = executions[0][0]
    fingers = [f"finger{k}" for k in range(first.grip_true_n.shape[1])]
    receptors = np.asarray(first.extras.get("receptors_v", np.zeros((1, 0)))).reshape(len(first.t_s), -1).shape[1]
    names = {TIME_FEATURE: ["t_s"], "observation.ee_pose": list(POSE_AXES),
             "observation.object_pose": list(POSE_AXES), "action.pose": list(POSE_AXES),
             "action.grip_force": [f"{f}.cmd_n" for f in fingers],
             "observation.grip_force_measured": [f"{f}.normal_n" for f in fingers],
             "observation.grip_force_true": [f"{f}.normal_n" for f in fingers],
             "observation.in_contact": [f"{f}.in_contact" for f in fingers],
             "action.force_mode": ["force_mode"], "observation.object_mass": ["mass_kg"],
             "observation.receptors_v": [f"receptor{i}_v" for i in range(receptors)],
             "observation.vision": ["state_+1_0_-1"]}
    return episodes, names, 1.0 / float(np.median(np.diff(first.t_s)))


def export_run(run_dir: str | Path, out: str | Path) -> list[Path]:
    """Export a run folder (its demonstrations and its execution) or a compare sweep folder (every job's execution,
    one episode each) as LeRobot datasets under ``out``; returns the datasets written."""
    from forcelfd import io
    from forcelfd.judge import Execution

    run_dir, out = Path(run_dir), Path(out)
    if not run_dir.is_dir():
        raise DataError(f"{run_dir}: no such run folder")
    written = []
    demos_file = run_dir / "data" / "demonstrations.npz"
    if demos_file.is_file():
        episodes, names, fps = demonstration_episodes(io.load(demos_file, "demonstration_set"))
        written.append(write_dataset(out / "demonstrations", episodes, fps=fps, names=names))
    execution = run_dir / "data" / "execution.npz"
    if execution.is_file():
        episodes, names, fps = execution_episodes([(Execution.load(execution), {})])
        written.append(write_dataset(out / "execution", episodes, fps=fps, names=names))
    jobs = sorted((p for p in run_dir.glob("*/metrics.json") if (p.parent / "data" / "execution.npz").is_file()),
                  key=lambda p: (len(p.parent.name), p.parent.name))
    if jobs and not written:  # a sweep folder: one episode per job
        runs = []
        for m in jobs:
            metrics = json.loads(m.read_text())
            keep = {k: metrics.get(k) for k in ("policy", "variant", "condition", "seed", "success", "dropped",
                                                "placed") if k in metrics}
            runs.append((Execution.load(m.parent / "data" / "execution.npz"), {"job": m.parent.name, **keep}))
        episodes, names, fps = execution_episodes(runs)
        written.append(write_dataset(out, episodes, fps=fps, names=names))
    if not written:
        raise DataError(f"{run_dir}: neither data/demonstrations.npz nor data/execution.npz, nor a sweep of jobs "
                        f"with them: nothing to export")
    return written


# --- reading ---------------------------------------------------------------------------------------


def read_dataset(root: str | Path) -> tuple[dict, list[Episode]]:
    """``(info, episodes)`` of a LeRobot dataset (v3.0 or v2.1) at ``root``; every feature of the data files is
    read as float64 (T, d). Fails naming the file on a missing or foreign layout."""
    _, pq = _arrow()
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise FileFormatError(f"{info_path}: no such file; a LeRobot dataset has meta/info.json")
    try:
        info = json.loads(info_path.read_text())
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{info_path}: not JSON ({exc})") from None
    version = str(info.get("codebase_version"))
    if version not in READS:
        raise FileFormatError(f"{info_path}: codebase_version {version!r}; forcelfd reads {', '.join(READS)}")
    if version == "v3.0":
        files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
        metas = _episode_rows_v3(root)
    else:
        files = sorted((root / "data").glob("chunk-*/episode_*.parquet"))
        metas = _jsonl(root / "meta" / "episodes.jsonl")
    if not files:
        raise FileFormatError(f"{root / 'data'}: no data parquet files for a {version} dataset")
    tables = [(f, pq.read_table(f)) for f in files]
    by_episode: dict[int, list[dict[str, np.ndarray]]] = {}
    for f, table in tables:
        if "episode_index" not in table.column_names:
            raise FileFormatError(f"{f}: no episode_index column")
        cols = {name: _column(f, table, name) for name in table.column_names}
        ep = cols["episode_index"].reshape(-1).astype(np.int64)
        for e in np.unique(ep):
            by_episode.setdefault(int(e), []).append({k: v[ep == e] for k, v in cols.items()})
    meta_of = {int(m.get("episode_index", k)): m for k, m in enumerate(metas)}
    episodes = []
    for e in sorted(by_episode):
        parts = by_episode[e]
        cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        order = np.argsort(cols["frame_index"].reshape(-1), kind="stable") if "frame_index" in cols else None
        if order is not None:
            cols = {k: v[order] for k, v in cols.items()}
        raw = meta_of.get(e, {})
        meta = json.loads(raw[META_KEY]) if isinstance(raw.get(META_KEY), str) else {}
        task = (raw.get("tasks") or [""])[0] if isinstance(raw.get("tasks"), list) else str(raw.get("tasks", ""))
        ts = cols.pop("timestamp", None)
        feats = {k: v for k, v in cols.items() if k not in ("frame_index", "episode_index", "index", "task_index")}
        episodes.append(Episode(feats, np.zeros(0) if ts is None else ts.reshape(-1), task,
                                {**meta, "episode_index": e, **{k: v for k, v in raw.items() if k != META_KEY
                                                                and _json_scalar(v)}}))
    return info, episodes


def _column(path: Path, table, name: str) -> np.ndarray:
    """A column as a float64 (T, d) array (or (T,) for scalars)."""
    col = table.column(name).combine_chunks()
    import pyarrow as pa

    try:
        if pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type):
            flat = col.flatten().to_numpy(zero_copy_only=False)
            return np.asarray(flat, dtype=np.float64).reshape(len(col), -1)
        return np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.float64)
    except (TypeError, ValueError, pa.ArrowInvalid) as exc:
        raise FileFormatError(f"{path}: column {name!r} is not numeric ({col.type}): {exc}") from None


def _episode_rows_v3(root: Path) -> list[dict]:
    _, pq = _arrow()
    rows = []
    for f in sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet")):
        rows.extend(pq.read_table(f).to_pylist())
    return rows


def _jsonl(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    out = []
    for k, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise FileFormatError(f"{path} line {k}: not JSON ({exc})") from None
    return out


def _json_scalar(v) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def load_demonstrations(root: str | Path, *, pose_feature: str = POSE_FEATURE, force_feature: str = FORCE_FEATURE,
                        frame_features: Mapping[str, str] | None = None, min_samples: int = 10,
                        key: str = "experiment.demonstrations") -> DemonstrationSet:
    """The demonstrations of the LeRobot dataset at ``root`` (see the module doc for the features it maps and
    their conversions). ``min_samples``: the fewest frames an episode may have (the learner's need). ``key``: the
    config path errors name."""
    root = Path(root)
    info, episodes = read_dataset(root)
    data_file = root / "data"
    features = info.get("features", {})
    for name in (pose_feature, force_feature, *(frame_features or {}).values()):
        if name not in features:
            known = ", ".join(k for k in features if k not in ("timestamp", "frame_index", "episode_index", "index",
                                                               "task_index"))
            raise DataError(f"{root / 'meta' / 'info.json'}: no feature {name!r} ({key}); the dataset has {known}")
    pose_dim = _dim(features, pose_feature, root)
    force_dim = _dim(features, force_feature, root)
    n_f, pose_kind, force_kind = _layout(pose_dim, force_dim, pose_feature, force_feature, root)
    fingers = _fingers(features[force_feature].get("names") if force_kind == 3 else None, n_f) \
        or _fingers(features[pose_feature].get("names"), n_f, 7 if pose_kind == "quat" else 6) \
        or tuple(f"finger{k}" for k in range(n_f))
    trials = []
    for ep in episodes:
        where = f"{data_file} episode {ep.meta.get('episode_index')}"
        for name in (pose_feature, force_feature):
            if name not in ep.features:
                raise DataError(f"{where}: no column {name!r} ({key})")
            v = ep.features[name]
            if not np.all(np.isfinite(v)):
                bad = np.argwhere(~np.isfinite(v))[0]
                raise DataError(f"{where}: {name} has a non-finite value at frame {bad[0]}, value {bad[1]}")
        t = ep.features[TIME_FEATURE].reshape(-1) if TIME_FEATURE in ep.features else ep.timestamp.astype(np.float64)
        if t.size < min_samples:
            raise DataError(f"{where}: {t.size} frames, fewer than the {min_samples} the learner needs")
        if not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise DataError(f"{where}: timestamps do not increase at frame {k + 1} ({t[k]!r} then {t[k + 1]!r} s)")
        T = t.size
        pose = ep.features[pose_feature].reshape(T, n_f, -1)
        if pose_kind == "quat":
            pose = np.concatenate([pose[..., :3], _quat_to_rpy(pose[..., 3:])], axis=-1)
        force = ep.features[force_feature].reshape(T, n_f, -1)
        if force_kind == 1:
            force = np.concatenate([force, np.zeros((T, n_f, 2))], axis=-1)
        meta = {k: v for k, v in ep.meta.items() if k not in ("fingers",)}
        if frame_features:
            meta["frames"] = {name: _frame(ep.features[feat], 0 if name == "object" else -1, feat, where)
                              for name, feat in frame_features.items()}
        extras = {k: ep.features[f"observation.{k}"].reshape(T, n_f, -1) for k in ("true_force_n", "flexiforce_n")
                  if ep.features.get(f"observation.{k}", np.zeros((T, 0))).shape[1] == 3 * n_f}
        meta.setdefault("source", str(root))
        trials.append(Demonstration(t, pose.transpose(1, 0, 2), force.transpose(1, 0, 2), fingers=fingers,
                                    meta=_json_safe(meta), extras=extras))
    if not trials:
        raise DataError(f"{root}: the dataset has no episodes")
    return DemonstrationSet(tuple(trials), meta={"task": "pickplace", "source": str(root)})


def _dim(features: Mapping, name: str, root: Path) -> int:
    shape = features[name].get("shape")
    if not isinstance(shape, list) or len(shape) != 1 or not isinstance(shape[0], int):
        raise DataError(f"{root / 'meta' / 'info.json'}: feature {name!r} has shape {shape!r}; expected [n] values "
                        f"per frame")
    return int(shape[0])


def _layout(pose_dim: int, force_dim: int, pose_name: str, force_name: str, root: Path) -> tuple[int, str, int]:
    """``(fingers, "rpy" or "quat", force values per finger)`` from the features' sizes."""
    for force_kind in (3, 1):
        if force_dim % force_kind:
            continue
        n = force_dim // force_kind
        if n and pose_dim == 6 * n:
            return n, "rpy", force_kind
        if n and pose_dim == 7 * n:
            return n, "quat", force_kind
    raise DataError(f"{root / 'meta' / 'info.json'}: {pose_name} has {pose_dim} values and {force_name} "
                    f"{force_dim}: expected 6 (x, y, z, roll, pitch, yaw) or 7 (x, y, z, qx, qy, qz, qw) pose "
                    f"values per finger and 3 (normal, shear x, shear y) or 1 (normal) force values per finger")


def _fingers(names, n_f: int, per: int = 3) -> tuple[str, ...] | None:
    if not isinstance(names, list) or len(names) != n_f * per or not all(isinstance(x, str) for x in names):
        return None
    fingers = tuple(dict.fromkeys(x.split(".", 1)[0] for x in names if "." in x))
    return fingers if len(fingers) == n_f else None


def _quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of unit quaternions ``q`` (..., 4) as (x, y, z, w)."""
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def _frame(values: np.ndarray, row: int, name: str, where: str) -> dict:
    v = np.asarray(values, dtype=np.float64)[row]
    if v.size == 3:
        pos, yaw = v, 0.0
    elif v.size == 4:
        pos, yaw = v[:3], v[3]
    elif v.size == 6:
        pos, yaw = v[:3], v[5]
    elif v.size == 7:
        pos, yaw = v[:3], float(_quat_to_rpy(v[3:])[2])
    else:
        raise DataError(f"{where}: frame feature {name!r} has {v.size} values; expected 3 (x, y, z), 4 (and yaw), "
                        f"6 (a pose) or 7 (a position and quaternion)")
    return {"position_m": [float(p) for p in pos], "yaw_rad": float(yaw)}


def _json_safe(meta: dict) -> dict:
    return json.loads(json.dumps(meta, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


# --- command line ----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m forcelfd.dataset",
                                     description="Demonstrations and robot runs as LeRobot datasets.")
    sub = parser.add_subparsers(dest="cmd", required=True)
    ex = sub.add_parser("export", help="export a run folder (or a compare sweep folder) as LeRobot v3.0 datasets")
    ex.add_argument("run", help="the run folder (outputs/...) or a compare sweep folder")
    ex.add_argument("--out", required=True, help="a new folder for the datasets")
    ck = sub.add_parser("check", help="read a dataset's demonstrations and say what it holds")
    ck.add_argument("dataset")
    ck.add_argument("--pose-feature", default=POSE_FEATURE)
    ck.add_argument("--force-feature", default=FORCE_FEATURE)
    args = parser.parse_args(argv)
    try:
        if args.cmd == "export":
            for path in export_run(args.run, args.out):
                info = json.loads((path / "meta" / "info.json").read_text())
                print(f"{path}: {info['total_episodes']} episodes, {info['total_frames']} frames at {info['fps']} "
                      f"fps; features {', '.join(k for k in info['features'] if '.' in k)}")
        else:
            demos = load_demonstrations(args.dataset, pose_feature=args.pose_feature,
                                        force_feature=args.force_feature, key="--pose-feature/--force-feature")
            print(f"{args.dataset}: {len(demos)} demonstrations of fingers {', '.join(demos.fingers)}, "
                  f"{sum(d.n_samples for d in demos)} frames, {min(d.duration_s for d in demos):.2f}-"
                  f"{max(d.duration_s for d in demos):.2f} s each")
    except (DataError, FileFormatError, ConfigError) as exc:
        print(f"forcelfd.dataset: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
