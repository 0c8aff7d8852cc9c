"""The README's learner tutorial: the ProMP package in examples/forcelfd-promp, by unit and by real install."""

import importlib.util
import json
import re
import sys

import numpy as np
import pytest

from helpers import REPO, run_cli
from forcelfd.errors import ConfigError, DataError
from forcelfd.learner import DemonstrationLearner, SavableLearner, TrialsView
from forcelfd.registry import build, unregister
from forcelfd.types import Demonstration, DemonstrationSet

EXAMPLE = REPO / "examples" / "forcelfd-promp"
FILES = ("pyproject.toml", "forcelfd_promp/__init__.py", "forcelfd_promp/conf/learner/promp.yaml")


@pytest.fixture(scope="module")
def promp():
    """The tutorial's module, loaded from its file (it registers learner ``promp`` until the module ends)."""
    spec = importlib.util.spec_from_file_location("forcelfd_promp", EXAMPLE / "forcelfd_promp" / "__init__.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["forcelfd_promp"] = module
    spec.loader.exec_module(module)
    yield module
    unregister("learner", "promp")
    sys.modules.pop("forcelfd_promp", None)


def _truth(z):
    """A smooth known signal (T, 9) over the phase: reach, lift, carry; grip, hold, release."""
    s = np.sin(np.pi * z)
    pose = np.stack([0.15 * z, 0.01 * s, 0.05 + 0.1 * s**2, 0.1 * s, -0.05 * s, np.pi - 0.2 * s], axis=1)
    force = np.stack([2.0 * s**2, 0.3 * s, -0.1 * s], axis=1)
    return pose, force


def _demo(duration_s, rate_hz, rng, pose_sd=1e-3, force_sd=0.05, force_gain=1.0):
    """Two fingers around the signal's midpoint (their yaws straddle +-pi), with noise."""
    t = 10.0 + np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)  # the trial starts at 10 s
    pose, force = _truth((t - t[0]) / (t[-1] - t[0]))
    force = force * force_gain
    offset = np.array([0.0, 0.03, 0.0, 0.0, 0.0, 0.1])  # fingers either side of the midpoint
    fingers = np.stack([pose + offset, pose - offset])
    fingers[:, :, 3:] = np.angle(np.exp(1j * fingers[:, :, 3:]))  # wrapped into (-pi, pi]
    fingers = fingers + rng.normal(0.0, pose_sd, fingers.shape)
    forces = np.stack([force, force]) + rng.normal(0.0, force_sd, (2, *force.shape))
    return Demonstration(t, fingers, forces)


def test_reproduces_a_known_trajectory_from_noisy_demonstrations_of_different_durations(promp):
    rng = np.random.default_rng(0)
    demos = DemonstrationSet(tuple(_demo(d, r, rng) for d, r in ((4.5, 30), (5.0, 50), (5.5, 40))))
    learner = promp.ProMP().fit(demos)
    traj = learner.generate()
    assert len(traj) == learner.n_out and traj.t_s[0] == 0.0 and traj.t_s[-1] == pytest.approx(5.0)
    pose, force = _truth(traj.t_s / 5.0)
    err = traj.pose - pose
    err[:, 3:] = np.angle(np.exp(1j * err[:, 3:]))  # orientations compared modulo a turn
    assert np.abs(err[:, :3]).max() < 3e-3  # m
    assert np.abs(err[:, 3:]).max() < 1e-2  # rad
    assert np.abs(traj.force_n - force).max() < 0.1  # N
    assert np.abs(np.diff(traj.pose[:, 5])).max() < 0.01  # yaw unwrapped: no jump of a turn near +-pi
    assert traj.meta == {"learner": "promp", "n_basis": 20, "n_trials": 3, "duration_s": pytest.approx(5.0),
                         "time_origin": "trial start"}
    trials = learner.training_trials()
    assert [t[-1] for t, _ in trials] == pytest.approx([4.5, 5.0, 5.5])
    assert all(y.shape == (learner.trial_samples, 9) for _, y in trials)


def test_covariance_is_larger_where_the_demonstrations_disagree(promp):
    rng = np.random.default_rng(1)
    demos = DemonstrationSet(tuple(_demo(5.0, 50, rng, force_gain=g) for g in (0.6, 1.0, 1.4, 0.8)))
    traj = promp.ProMP().fit(demos).generate()
    var = traj.force_cov[:, 0, 0]  # the grips differ by a gain: most at the peak, least at grasp and release
    mid, ends = var[len(var) // 2], var[[5, -5]]
    assert mid > 20 * ends.max()
    assert np.sqrt(mid) == pytest.approx(np.std([1.2, 2.0, 2.8, 1.6], ddof=1), rel=0.1)  # N
    assert np.all(np.linalg.eigvalsh(traj.pose_cov) > 0) and np.all(np.linalg.eigvalsh(traj.force_cov) > 0)


def test_one_demonstration_has_the_regulariser_as_its_covariance(promp):
    demos = DemonstrationSet((_demo(5.0, 50, np.random.default_rng(2)),))
    learner = promp.ProMP(cov_reg=1e-4).fit(demos)
    np.testing.assert_array_equal(learner.cov_w_, 1e-4 * np.eye(9 * learner.n_basis))


def test_save_load_round_trip_generates_the_same_trajectory(promp, tmp_path):
    rng = np.random.default_rng(3)
    demos = DemonstrationSet(tuple(_demo(d, 40, rng) for d in (4.0, 5.0)))
    learner = promp.ProMP(n_basis=12, width=0.8).fit(demos)
    path = learner.save(tmp_path / "promp.npz")
    loaded = promp.ProMP.load(path)
    assert (loaded.n_basis, loaded.width) == (12, 0.8)
    t = np.linspace(-0.5, 6.0, 77)  # beyond both ends too: the phase is clamped to [0, 1]
    for a, b in ((learner.generate(), loaded.generate()), (learner.generate(t), loaded.generate(t))):
        for field in ("t_s", "pose", "force_n", "pose_cov", "force_cov"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert a.meta == b.meta
    for (ta, ya), (tb, yb) in zip(learner.training_trials(), loaded.training_trials()):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ya, yb)


def test_clear_errors(promp, tmp_path):
    learner = promp.ProMP()
    with pytest.raises(DataError, match=r"promp: call fit\(demos\) before generate\(\)"):
        learner.generate()
    with pytest.raises(DataError, match=r"before save\(\)"):
        learner.save(tmp_path / "x.npz")
    with pytest.raises(DataError, match="expected a forcelfd.types.DemonstrationSet, got list"):
        learner.fit([])
    with pytest.raises(ConfigError, match=r"learner.trial_samples: got 10, expected at least n_basis \(30\)"):
        build("learner", {"name": "promp", "n_basis": 30, "trial_samples": 10})
    with pytest.raises(ConfigError, match=r"learner.n_basis: got 1, expected a value in \[2, inf\)"):
        build("learner", {"name": "promp", "n_basis": 1})
    fitted = learner.fit(DemonstrationSet((_demo(5.0, 50, np.random.default_rng(4)),)))
    with pytest.raises(DataError, match=r"t_s must be a finite 1-D array"):
        fitted.generate(np.array([0.0, np.nan]))


def test_follows_the_core_protocols(promp):
    learner = build("learner", {"name": "promp"})
    assert isinstance(learner, promp.ProMP) and learner.n_basis == 20
    assert isinstance(learner, DemonstrationLearner)
    assert isinstance(learner, SavableLearner) and isinstance(learner, TrialsView)


def test_imports_only_the_core_and_numpy():
    source = (EXAMPLE / "forcelfd_promp" / "__init__.py").read_text()
    imported = set(re.findall(r"^(?:from|import) ([\w.]+)", source, re.M))
    assert imported <= {"__future__", "dataclasses", "numpy", "forcelfd.errors", "forcelfd.io", "forcelfd.params",
                        "forcelfd.registry", "forcelfd.types", "forcelfd.learner"}, imported


def _readme_section_block(name: str) -> str:
    """The fenced code block after the line naming ``name`` in the README's learner tutorial."""
    text = (REPO / "README.md").read_text()
    section = re.search(r"^## Write your own learner plugin\n(.*?)(?=^## )", text, re.S | re.M)
    assert section, "README has no section '## Write your own learner plugin'"
    m = re.search(rf"`{re.escape(name)}`[^\n]*:\n\n```[a-z]*\n(.*?)```", section.group(1), re.S)
    assert m, f"README's learner tutorial has no code block for {name}"
    return m.group(1)


def test_readme_shows_the_package_files_verbatim_and_the_module_in_excerpt():
    """The short files whole; of the module, lines taken in order from the example (its ``...`` lines say what is
    left out), so the README cannot drift from the package that the tests install."""
    text = (REPO / "README.md").read_text()
    headings = re.findall(r"^## .*$", text, re.M)
    assert headings.index("## Write your own learner plugin") == headings.index("## Write your own sensor plugin") + 1
    module = "forcelfd_promp/__init__.py"
    for rel in FILES:
        if rel != module:
            assert _readme_section_block(rel) == (EXAMPLE / rel).read_text(), f"README's {rel} differs from the example"
    source = (EXAMPLE / module).read_text().splitlines()
    shown = [line for line in _readme_section_block(module).splitlines() if line.strip() and "..." not in line]
    assert len(shown) >= 30 and "    def generate(self, t_s=None) -> Trajectory:" in shown
    k = 0
    for line in shown:  # every line of the excerpt, in the file's order
        k = source.index(line, k) + 1


@pytest.mark.slow
@pytest.mark.xdist_group("plugin_site")
def test_tutorial_installs_lists_and_picks_and_places(plugin_site, plugin_listing, tmp_path):
    """Installed for real (conftest's plugin_site, one pip run with the sensor tutorial's), listed by
    ``python -m forcelfd.plugins`` (one listing of all the installed plugins), and run from the command line."""
    r = plugin_listing
    assert re.search(r"^learner\s+promp\s+forcelfd-promp\s+DemonstrationLearner\s+ProMP learner", r.stdout, re.M), \
        r.stdout + r.stderr
    env = {"PYTHONPATH": str(plugin_site[0])}
    out = tmp_path / "run"
    # the demonstrations measured by the thin-film sensor (no nail camera to calibrate or image: the learner is what
    # this judges); the learner gets three, as by default
    r = run_cli(["-m", "forcelfd", "+experiment=pickplace", "learner=promp", "experiment.figures=false",
                 "sensor=flexiforce", f"hydra.run.dir={out}"], cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["lifted"] and metrics["placed"] and metrics["success"], metrics
    from forcelfd.io import load
    traj = load(out / "data" / "trajectory_demo_frame.npz", "trajectory")
    assert traj.meta["learner"] == "promp" and traj.meta["n_trials"] == 3
