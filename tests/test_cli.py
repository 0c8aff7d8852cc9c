"""The command line: Hydra app, help, multirun, plugin listing, third-party plugins."""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import REPO, run_cli
from forcelfd.app import experiment_overlays


def test_every_experiment_overlay_composes(compose):
    names = experiment_overlays()
    assert "check" in names
    for name in names:
        cfg = compose([f"+experiment={name}"])
        # an overlay runs the experiment of its name, or is a preset of one (cup_water_paper runs cup_water)
        assert cfg.experiment.name == name or name.startswith(f"{cfg.experiment.name}_"), name
        for group in ("sensor", "learner", "robot", "task"):
            assert "name" in cfg[group], f"{name}: group {group} has no plugin name"
        assert isinstance(cfg.seed, int)


def test_promised_override_paths_exist(compose):
    cfg = compose(["+experiment=check", "seed=7", "task.object.mass_kg=0.3", "task.object.lateral_friction=0.5",
                   "task.object.radius_m=0.025", "task.water.mass_kg=0", "task.water.start_s=3",
                   "task.water.duration_s=1", "learner.n_components=6"])
    assert cfg.seed == 7 and cfg.task.object.mass_kg == 0.3 and cfg.learner.n_components == 6


def test_experiment_not_in_defaults(compose):
    assert compose([]).get("experiment") is None


def test_no_experiment_prints_help_not_traceback(tmp_path):
    r = run_cli(["-m", "forcelfd", f"hydra.run.dir={tmp_path}"], cwd=tmp_path)
    assert r.returncode == 2
    assert "Choose an experiment with +experiment=NAME" in r.stdout and "check" in r.stdout
    assert "Traceback" not in r.stdout + r.stderr


def test_run_writes_metrics_and_cfg(tmp_path):
    out = tmp_path / "run"
    t0 = time.perf_counter()
    r = run_cli(["-m", "forcelfd", "+experiment=check", "experiment.kinds=[]", "seed=3", f"hydra.run.dir={out}"],
                cwd=tmp_path)
    elapsed_s = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["experiment"] == "check" and metrics["seed"] == 3 and metrics["success"] is True
    assert 0 < metrics["wall_s"] < elapsed_s  # the experiment's own time, within the process's
    assert (out / ".hydra" / "config.yaml").is_file()
    assert "task_min_grip_force_n" in r.stdout  # the summary table


def test_failure_is_one_clear_paragraph(tmp_path):
    out = tmp_path / "run"
    r = run_cli(["-m", "forcelfd", "+experiment=check", "experiment.kinds=[sensor]", "sensor.name=no_such_sensor",
                 f"hydra.run.dir={out}"], cwd=tmp_path)
    assert r.returncode == 1
    assert "unknown sensor plugin 'no_such_sensor'" in r.stderr and "Known sensor plugins" in r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert "Traceback" in (out / "traceback.txt").read_text()
    assert json.loads((out / "metrics.json").read_text())["success"] is False


def test_bad_task_value_names_key_value_and_range(tmp_path):
    r = run_cli(["-m", "forcelfd", "+experiment=check", "experiment.kinds=[]", "task.object.mass_kg=-0.2",
                 f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path)
    assert r.returncode == 1
    assert "task.object.mass_kg: got -0.2 kg, expected a value in (0, 10] kg" in r.stderr


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_tiny_multirun(tmp_path, launcher):
    sweep = tmp_path / "sweep"
    r = run_cli(["-m", "forcelfd", "-m", "+experiment=check", "experiment.kinds=[]", "seed=0,1",
                 f"hydra/launcher={launcher}", f"hydra.sweep.dir={sweep}"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    seeds = sorted(json.loads(p.read_text())["seed"] for p in sweep.glob("*/metrics.json"))
    assert seeds == [0, 1]


def test_cfg_job_prints_composed_config(tmp_path):
    r = run_cli(["-m", "forcelfd", "+experiment=check", "--cfg", "job"], cwd=tmp_path)
    assert r.returncode == 0 and "experiment:" in r.stdout and "mass_kg: 0.2" in r.stdout


def test_plugin_listing(tmp_path):
    r = run_cli(["-m", "forcelfd.plugins"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    header = r.stdout.splitlines()[0].split()
    assert header == ["kind", "name", "source", "description"]
    assert re.search(r"^experiment\s+check\s+built-in\s+Build every configured plugin", r.stdout, re.M)
    r = run_cli(["-m", "forcelfd.plugins", "--kind", "experiment"], cwd=tmp_path)
    assert all(line.startswith(("experiment", "kind", "-")) for line in r.stdout.splitlines())
    r = run_cli(["-m", "forcelfd.plugins", "--kind", "nope"], cwd=tmp_path)
    assert r.returncode == 2 and "unknown plugin kind 'nope'" in r.stderr


def test_broken_third_party_plugin_warns_and_app_survives(tmp_path):
    site = tmp_path / "site"
    dist = site / "broken_plugin-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[forcelfd.plugins]\nbroken = broken_plugin\n")
    (site / "broken_plugin.py").write_text("raise ImportError('needs libfoo')\n")
    r = run_cli(["-m", "forcelfd.plugins"], cwd=tmp_path, env={"PYTHONPATH": str(site)})
    assert r.returncode == 0
    assert "broken-plugin" in r.stderr and "needs libfoo" in r.stderr
    assert "check" in r.stdout


def _readme_block(name: str) -> str:
    """The fenced code block that follows the README line naming ``name``."""
    text = (REPO / "README.md").read_text()
    m = re.search(rf"`{re.escape(name)}`[^\n]*:\n\n```[a-z]*\n(.*?)```", text, re.S)
    assert m, f"README has no code block for {name}"
    return m.group(1)


@pytest.mark.slow
def test_readme_plugin_tutorial_installs_and_registers(tmp_path):
    example = REPO / "examples" / "forcelfd-loadcell"
    for rel in ("pyproject.toml", "forcelfd_loadcell/__init__.py", "forcelfd_loadcell/conf/sensor/loadcell.yaml"):
        assert _readme_block(rel) == (example / rel).read_text(), f"README's {rel} differs from the example"
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(example)], check=True, capture_output=True, cwd=tmp_path)
    env = {"PYTHONPATH": str(target)}
    r = run_cli(["-m", "forcelfd.plugins", "--kind", "sensor"], cwd=tmp_path, env=env)
    assert re.search(r"^sensor\s+loadcell\s+forcelfd-loadcell\s+Load cell on the object", r.stdout, re.M), r.stdout
    out = tmp_path / "run"
    r = run_cli(["-m", "forcelfd", "+experiment=check", "experiment.kinds=[sensor]", "sensor=loadcell",
                 "sensor.noise_n=0.1", f"hydra.run.dir={out}"], cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "metrics.json").read_text())["sensor_plugin"] == "loadcell"
