import json
import zipfile

import numpy as np
import pytest

from forcelfd import io
from forcelfd.errors import DataError, FileFormatError
from forcelfd.types import ContactState, Demonstration, DemonstrationSet, Trajectory


def demo(T=20, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return Demonstration(np.linspace(0, 1, T), rng.normal(size=(2, T, 6)), rng.normal(size=(2, T, 3)),
                         meta={"object": "cup", "seed": seed}, **kw)


def demo_set():
    return DemonstrationSet((demo(20, 0, extras={"true_force_n": np.ones((20, 2, 3))}), demo(31, 1)),
                            meta={"task": "pickplace"})


def traj(T=15):
    rng = np.random.default_rng(2)
    a = rng.normal(size=(T, 6, 6))
    return Trajectory(np.arange(T) * 0.1, rng.normal(size=(T, 6)), rng.normal(size=(T, 3)),
                      a @ a.transpose(0, 2, 1), np.tile(np.eye(3), (T, 1, 1)), meta={"learner": "gmm_gmr"})


@pytest.mark.parametrize("make, pattern", [
    (lambda: Demonstration(np.linspace(0, 1, 5), np.zeros((2, 4, 6)), np.zeros((2, 5, 3))),
     r"pose: expected shape \(2, 5, 6\), got \(2, 4, 6\)"),
    (lambda: Demonstration(np.linspace(0, 1, 5), np.zeros((2, 5, 6)), np.full((2, 5, 3), np.nan)),
     r"force_n: non-finite value nan at index \(0, 0, 0\)"),
    (lambda: Demonstration(np.array([0, 1, 1.0]), np.zeros((2, 3, 6)), np.zeros((2, 3, 3))),
     r"t_s: time stamps must increase strictly"),
    (lambda: Demonstration(np.linspace(0, 1, 3), np.zeros((1, 3, 6)), np.zeros((1, 3, 3)), fingers=("a", "a")),
     "distinct finger names"),
    (lambda: Demonstration(np.linspace(0, 1, 3), np.zeros((2, 3, 6)), np.zeros((2, 3, 3)),
                           extras={"x": np.zeros(4)}), r"extras\['x'\]"),
    (lambda: Demonstration(np.linspace(0, 1, 3), np.zeros((2, 3, 6)), np.zeros((2, 3, 3)),
                           meta={"f": object()}), "JSON-serialisable"),
    (lambda: DemonstrationSet(()), "at least one trial"),
    (lambda: ContactState(0.0, -1.0, 0.0, 0.0, True), r"normal_force_n: expected >= 0"),
    (lambda: ContactState(0.0, 1.0, float("inf"), 0.0, True), r"tangential_force_n: non-finite"),
    (lambda: Trajectory(np.arange(3.0), np.zeros((3, 6)), np.zeros((3, 2))), r"force_n: expected shape \(3, 3\)"),
])
def test_types_validate_on_construction(make, pattern):
    with pytest.raises(DataError, match=pattern):
        make()


def test_demonstration_set_round_trip(tmp_path):
    ds = demo_set()
    path = io.save(tmp_path / "demos.npz", ds)
    back = io.load(path, "demonstration_set")
    assert len(back) == 2 and back.fingers == ("index", "thumb") and back.meta == {"task": "pickplace"}
    for a, b in zip(ds, back):
        np.testing.assert_array_equal(a.t_s, b.t_s)
        np.testing.assert_array_equal(a.pose, b.pose)
        np.testing.assert_array_equal(a.force_n, b.force_n)
        assert a.meta == b.meta and a.extras.keys() == b.extras.keys()
    np.testing.assert_array_equal(back[0].extras["true_force_n"], ds[0].extras["true_force_n"])


def test_trajectory_round_trip_and_interpolation(tmp_path):
    tr = traj()
    back = io.load(io.save(tmp_path / "traj.npz", tr), "trajectory")
    np.testing.assert_array_equal(back.pose_cov, tr.pose_cov)
    assert back.meta == {"learner": "gmm_gmr"}
    pose, force = back.at(0.05)
    np.testing.assert_allclose(force, (tr.force_n[0] + tr.force_n[1]) / 2)
    pose, force = back.at([-1.0, 100.0])
    np.testing.assert_allclose(force, tr.force_n[[0, -1]])


def _write_npz(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("damage, pattern", [
    ("missing", "no such file"),
    ("truncated", "corrupt or truncated"),
    ("garbage", "corrupt or truncated"),
    ("foreign", "not a forcelfd file"),
    ("npy", "not a forcelfd file"),
    ("wrong_kind", "holds a 'trajectory', expected a 'demonstration_set'"),
    ("newer", "schema 99, newer than this forcelfd reads"),
    ("pickle", "corrupt or truncated"),
    ("damaged_body", "damaged demonstration_set file"),
])
def test_bad_files_fail_clearly_naming_the_file(tmp_path, damage, pattern):
    path = tmp_path / "demos.npz"
    if damage == "truncated":
        io.save(path, demo_set())
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00not a zip file at all" * 10)
    elif damage == "foreign":
        _write_npz(path, x=np.arange(3))
    elif damage == "npy":
        with open(path, "wb") as f:
            np.save(f, np.arange(3))
    elif damage == "wrong_kind":
        io.save(path, traj())
    elif damage == "newer":
        io.save(path, demo_set())
        with np.load(path) as z:
            arrays = dict(z)
        arrays["__schema__"] = np.array(99)
        _write_npz(path, **arrays)
    elif damage == "pickle":
        _write_npz(path, __format__=np.array("forcelfd"), x=np.array([{"a": 1}], dtype=object))
    elif damage == "damaged_body":
        io.save(path, demo_set())
        with np.load(path) as z:
            arrays = {k: v for k, v in z.items() if k != "trial1.pose"}
        _write_npz(path, **arrays)
    with pytest.raises(FileFormatError, match=pattern) as err:
        io.load(path, "demonstration_set")
    assert str(path) in str(err.value)


def test_atomic_write_keeps_old_file_when_writer_fails(tmp_path):
    path = tmp_path / "m.npz"
    io.save_arrays(path, "thing", {"x": np.arange(3)})

    def boom(f):
        f.write(b"partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        io.atomic_write(path, boom)
    arrays, _ = io.load_arrays(path, "thing")
    np.testing.assert_array_equal(arrays["x"], np.arange(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


def test_save_refuses_object_arrays_and_reserved_names(tmp_path):
    with pytest.raises(DataError, match="dtype object"):
        io.save_arrays(tmp_path / "a.npz", "thing", {"x": np.array([None, 1], dtype=object)})
    with pytest.raises(DataError, match="reserved"):
        io.save_arrays(tmp_path / "a.npz", "thing", {"__kind__": np.arange(2)})


def test_file_has_no_pickles_and_a_header(tmp_path):
    path = io.save(tmp_path / "d.npz", demo_set())
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    assert "__format__.npy" in names and "__schema__.npy" in names
    with np.load(path, allow_pickle=False) as z:  # would raise on any object array
        assert json.loads(str(z["__meta__"]))["fingers"] == ["index", "thumb"]


def test_write_json_is_atomic_and_strict(tmp_path):
    path = io.write_json(tmp_path / "metrics.json", {"a": 1.5})
    assert json.loads(path.read_text()) == {"a": 1.5}
    with pytest.raises(ValueError):
        io.write_json(path, {"a": float("nan")})
    assert json.loads(path.read_text()) == {"a": 1.5}


def test_written_files_get_the_usual_permissions(tmp_path):
    import os
    import stat

    path = io.write_json(tmp_path / "metrics.json", {"a": 1})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
