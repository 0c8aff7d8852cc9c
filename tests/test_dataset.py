"""Demonstrations and robot runs in and out as LeRobot datasets (forcelfd.dataset): the round trip, a real
validator, another tool's dataset mapped through the config, and bad datasets refused before any work."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from forcelfd import io, registry  # noqa: E402
from forcelfd.dataset import (FORCE_FEATURE, POSE_FEATURE, demonstration_episodes, export_run,  # noqa: E402
                              load_demonstrations, main, write_dataset)
from forcelfd.errors import DataError, FileFormatError  # noqa: E402
from forcelfd.experiments.demonstrator import DemonstratorConfig, perform, track_poses  # noqa: E402
from forcelfd.judge import Execution  # noqa: E402
from forcelfd.task import TaskConfig  # noqa: E402
from forcelfd.types import Demonstration, DemonstrationSet  # noqa: E402

OBJECT, PLACE = (0.5, 0.0), (0.65, 0.0)


def _demos(n=3, seed=0) -> DemonstrationSet:
    """Simulated demonstrations at the task's default poses, their force the true one (no camera to calibrate),
    at 30 fps, each with its frames and the true force as an extra."""
    rng = np.random.default_rng(seed)
    trials = []
    for k in range(n):
        true = perform(TaskConfig(), DemonstratorConfig(), rng, object_pose=(*OBJECT, 0.0), place_pose=(*PLACE, 0.0))
        t = np.arange(0.005, true.t_s[-1], 1 / 30)
        pose = track_poses(t, true, rng)
        force = np.stack([np.stack([np.interp(t, true.t_s, true.force_n[f, :, j]) for j in range(3)], axis=1)
                          for f in range(2)])
        frames = {"object": {"position_m": [*OBJECT, 0.0], "yaw_rad": 0.0},
                  "place": {"position_m": [*PLACE, 0.0], "yaw_rad": 0.0}}
        trials.append(Demonstration(t, pose, force, meta={"trial": k, "frames": frames},
                                    extras={"true_force_n": force.transpose(1, 0, 2)}))
    return DemonstrationSet(tuple(trials))


def _write(tmp_path, demos, name="ds"):
    episodes, names, fps = demonstration_episodes(demos)
    return write_dataset(tmp_path / name, episodes, fps=fps, names=names)


def _fitted(demos):
    learner = registry.build("learner", {"name": "gmm_gmr"})
    learner.fit(demos)
    return learner.generate()


def test_export_import_fit_gives_the_same_learner(tmp_path):
    demos = _demos()
    back = load_demonstrations(_write(tmp_path, demos))
    assert back.fingers == demos.fingers and len(back) == len(demos)
    for a, b in zip(demos, back):
        np.testing.assert_array_equal(a.t_s, b.t_s)  # float64 stamps kept to the bit (timestamp is float32)
        np.testing.assert_array_equal(a.pose, b.pose)
        np.testing.assert_array_equal(a.force_n, b.force_n)
        np.testing.assert_array_equal(a.extras["true_force_n"], b.extras["true_force_n"])
        assert b.meta["frames"] == a.meta["frames"]
    x, y = _fitted(demos), _fitted(back)
    np.testing.assert_allclose(y.pose, x.pose, atol=1e-12, rtol=0)
    np.testing.assert_allclose(y.force_n, x.force_n, atol=1e-12, rtol=0)


def test_an_exported_run_passes_lerobot_doctor_and_lists_its_features(tmp_path, capsys):
    from lerobot_doctor.dataset_loader import load_local
    from lerobot_doctor.runner import Severity, run_checks

    run = tmp_path / "run"
    io.save(run / "data" / "demonstrations.npz", _demos(2))
    n = 200
    t = 0.01 * np.arange(1, n + 1)
    pose = np.tile([0.5, 0.0, 0.1, math.pi, 0.0, 0.0], (n, 1)) + np.linspace(0, 0.05, n)[:, None] * [0, 0, 1, 0, 0, 0]
    grip = np.linspace(0.0, 3.0, n)[:, None].repeat(2, axis=1)
    Execution(t_s=t, ee_pose=pose, object_pose=pose - [0, 0, 0.05, math.pi, 0, 0], desired_pose=pose,
              grip_cmd_n=grip, grip_measured_n=grip + 0.01, grip_true_n=grip, in_contact=grip > 0.5,
              force_mode=np.ones(n, bool), object_mass_kg=np.full(n, 0.2),
              meta={"rest_z_m": 0.05, "liftoff_t_s": 1.0},
              extras={"receptors_v": np.sin(np.outer(t, np.arange(1, 25))), "vision": np.sign(np.sin(3 * t))}
              ).save(run / "data" / "execution.npz")
    assert main(["export", str(run), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "demonstrations: 2 episodes" in out and "execution: 1 episodes" in out
    for sub in ("demonstrations", "execution"):
        root = tmp_path / "out" / sub
        info = json.loads((root / "meta" / "info.json").read_text())
        assert info["codebase_version"] == "v3.0" and info["fps"] == (30 if sub == "demonstrations" else 100)
        assert all(k in json.loads((root / "meta" / "stats.json").read_text()) for k in info["features"])
        report = run_checks(load_local(root))
        fails = [(r.name, m.message) for r in report.results for m in r.messages if m.severity == Severity.FAIL]
        assert not fails, fails
    execution = json.loads((tmp_path / "out" / "execution" / "meta" / "info.json").read_text())["features"]
    assert execution["observation.receptors_v"]["shape"] == [24] and execution["observation.vision"]["shape"] == [1]
    assert execution["action.grip_force"]["names"] == ["finger0.cmd_n", "finger1.cmd_n"]
    info = json.loads((tmp_path / "out" / "demonstrations" / "meta" / "info.json").read_text())
    assert info["features"][POSE_FEATURE]["names"][:3] == ["index.x_m", "index.y_m", "index.z_m"]
    assert info["features"][FORCE_FEATURE]["names"][3:6] == ["thumb.normal_n", "thumb.shear_x_n", "thumb.shear_y_n"]
    assert main(["export", str(run), "--out", str(tmp_path / "out")]) == 1  # never into a folder that holds one
    assert "not empty" in capsys.readouterr().err


def _other_tools_dataset(root, demos):
    """``demos`` as another tool would write them, with pyarrow alone, in the v2.1 layout: a 7-value pose per finger
    (position and quaternion x, y, z, w) in ``observation.state``, the normal force alone in
    ``observation.gripper_force``, the object and the place as features of their own, and no forcelfd metadata."""
    from scipy.spatial.transform import Rotation

    (root / "meta").mkdir(parents=True)
    (root / "data" / "chunk-000").mkdir(parents=True)
    index, episodes = 0, []
    for e, d in enumerate(demos):
        T = d.n_samples
        quat = Rotation.from_euler("xyz", d.pose[:, :, 3:].reshape(-1, 3)).as_quat().reshape(2, T, 4)
        state = np.concatenate([d.pose[:, :, :3], quat], axis=2).transpose(1, 0, 2).reshape(T, 14)
        cols = {"observation.state": state, "observation.gripper_force": d.force_n[:, :, 0].T,
                "observation.cup_xyz": np.tile([*OBJECT, 0.0], (T, 1)), "observation.goal_xyz": np.tile([*PLACE, 0.0],
                                                                                                      (T, 1))}
        table = {k: pa.FixedSizeListArray.from_arrays(pa.array(v.astype(np.float32).ravel()), v.shape[1])
                 for k, v in cols.items()}
        table.update(timestamp=pa.array((d.t_s - d.t_s[0]).astype(np.float32)), frame_index=pa.array(np.arange(T)),
                     episode_index=pa.array(np.full(T, e)), index=pa.array(np.arange(index, index + T)),
                     task_index=pa.array(np.zeros(T, np.int64)))
        pq.write_table(pa.table(table), root / "data" / "chunk-000" / f"episode_{e:06d}.parquet")
        episodes.append({"episode_index": e, "tasks": ["pick the cup"], "length": T})
        index += T
    (root / "meta" / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in episodes))
    (root / "meta" / "tasks.jsonl").write_text(json.dumps({"task_index": 0, "task": "pick the cup"}) + "\n")
    feats = {"observation.state": [14], "observation.gripper_force": [2], "observation.cup_xyz": [3],
             "observation.goal_xyz": [3]}
    info = {"codebase_version": "v2.1", "fps": 30, "total_episodes": len(demos), "total_frames": index,
            "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
            "features": {k: {"dtype": "float32", "shape": s, "names": None} for k, s in feats.items()}}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    return root


OTHER_TOOL = ["experiment.demo_pose_feature=observation.state", "experiment.demo_force_feature=observation.gripper_force",
              "experiment.demo_frame_features={object: observation.cup_xyz, place: observation.goal_xyz}"]


def test_another_tools_dataset_maps_through_the_config(tmp_path):
    demos = _demos(2)
    root = _other_tools_dataset(tmp_path / "other", demos)
    back = load_demonstrations(root, pose_feature="observation.state", force_feature="observation.gripper_force",
                               frame_features={"object": "observation.cup_xyz", "place": "observation.goal_xyz"})
    assert back.fingers == ("finger0", "finger1")  # no names: the sizes say two fingers
    for a, b in zip(demos, back):
        np.testing.assert_allclose(b.pose, a.pose, atol=1e-5)  # float32, and the quaternions back to roll-pitch-yaw
        np.testing.assert_allclose(b.force_n[:, :, 0], a.force_n[:, :, 0], atol=1e-5)
        assert not b.force_n[:, :, 1:].any()  # the normal force alone: the shears read 0
        assert b.meta["frames"]["place"]["position_m"] == pytest.approx([*PLACE, 0.0])


@pytest.mark.slow
@pytest.mark.xdist_group("dataset_pickplace")
def test_pickplace_with_tp_gmm_runs_from_another_tools_dataset_to_lifted_and_placed(tmp_path, compose):
    from forcelfd.runner import run_experiment

    root = _other_tools_dataset(tmp_path / "other", _demos(3))
    cfg = compose(["+experiment=pickplace", "learner=tp_gmm", f"experiment.demonstrations={root}", *OTHER_TOOL,
                   "experiment.figures=false"])
    m = run_experiment(cfg, tmp_path / "run", progress=False)
    assert m["lifted"] and m["placed"] and not m["dropped"], m.get("message")
    assert m["demo_trials"] == 3 and m["demo_force_rms_n"] is None and "gls_rms_n" not in m  # no calibration ran
    assert (tmp_path / "run" / "data" / "demonstrations.npz").is_file()


def _corrupt(tmp_path, edit, name):
    root = _write(tmp_path, _demos(2), name)
    data = root / "data" / "chunk-000" / "file-000.parquet"
    info = root / "meta" / "info.json"
    edit(root, data, info)
    return root


def _edit_info(fn):
    def edit(root, data, info):
        node = json.loads(info.read_text())
        fn(node)
        info.write_text(json.dumps(node))
    return edit


def _edit_column(column, fn):
    def edit(root, data, info):
        table = pq.read_table(data)
        values = fn(np.asarray(table.column(column).combine_chunks().flatten().to_numpy(zero_copy_only=False)))
        width = table.column(column).type.list_size if pa.types.is_fixed_size_list(table.column(column).type) else 0
        arr = pa.FixedSizeListArray.from_arrays(pa.array(values), width) if width else pa.array(values)
        pq.write_table(table.set_column(table.column_names.index(column), column, arr), data)
    return edit


@pytest.mark.parametrize("edit, match", [
    (_edit_info(lambda n: n.update(codebase_version="v1.6")), r"info\.json: codebase_version 'v1\.6'"),
    (_edit_info(lambda n: n["features"].pop(POSE_FEATURE)), r"no feature 'action\.fingertip_pose'"),
    (_edit_info(lambda n: n["features"][POSE_FEATURE].update(shape=[10])), r"action\.fingertip_pose has 10 values"),
    (_edit_column(FORCE_FEATURE, lambda v: np.where(np.arange(v.size) == 40, np.nan, v)),
     r"episode 0: action\.fingertip_force has a non-finite value at frame 6"),
    (_edit_column("observation.t_s", lambda v: np.where(np.arange(v.size) == 5, v[3], v)),
     r"episode 0: timestamps do not increase at frame 5"),
])
def test_a_bad_dataset_fails_before_any_work_naming_the_file_and_the_feature(tmp_path, edit, match):
    root = _corrupt(tmp_path, edit, "bad")
    with pytest.raises((DataError, FileFormatError), match=match):
        load_demonstrations(root)


def test_too_short_an_episode_or_no_dataset_at_all_is_refused(tmp_path):
    root = _write(tmp_path, _demos(2))
    with pytest.raises(DataError, match=r"episode 0: \d+ frames, fewer than the 100000 the learner needs"):
        load_demonstrations(root, min_samples=100000)
    with pytest.raises(FileFormatError, match=r"meta/info\.json: no such file"):
        load_demonstrations(tmp_path / "nothing")


def test_a_compare_sweep_exports_as_one_dataset_one_episode_per_job(tmp_path):
    n = 50
    t = 0.01 * np.arange(1, n + 1)
    pose = np.tile([0.5, 0.0, 0.1, math.pi, 0.0, 0.0], (n, 1))
    for k, policy in enumerate(("fixed", "combined")):
        job = tmp_path / "sweep" / str(k)
        Execution(t_s=t, ee_pose=pose, object_pose=pose, desired_pose=pose, grip_cmd_n=np.ones((n, 2)),
                  grip_measured_n=np.ones((n, 2)), grip_true_n=np.ones((n, 2)), in_contact=np.ones((n, 2), bool),
                  force_mode=np.ones(n, bool), object_mass_kg=np.full(n, 0.2)).save(job / "data" / "execution.npz")
        (job / "metrics.json").write_text(json.dumps({"policy": policy, "condition": "nominal", "seed": 0,
                                                      "variant": "", "success": True}))
    (written,) = export_run(tmp_path / "sweep", tmp_path / "ds")
    rows = pq.read_table(written / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [json.loads(r["forcelfd_meta"])["policy"] for r in rows] == ["fixed", "combined"]
    assert json.loads((written / "meta" / "info.json").read_text())["total_episodes"] == 2


def test_reading_and_writing_need_no_torch(tmp_path):
    import subprocess
    import sys

    root = _write(tmp_path, _demos(2))
    code = ("import sys; from forcelfd.dataset import load_demonstrations, write_dataset, demonstration_episodes; "
            f"d = load_demonstrations({str(root)!r}); e, n, f = demonstration_episodes(d); "
            f"write_dataset({str(tmp_path / 'again')!r}, e, fps=f, names=n); "
            "assert 'torch' not in sys.modules, 'torch imported'; print(len(d))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "2", out.stderr[-2000:]
