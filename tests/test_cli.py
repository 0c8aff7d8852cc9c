"""The command line: Hydra app, help, multirun, plugin listing, third-party plugins."""

import json
import re
import time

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


def test_no_experiment_prints_help_not_traceback(app, tmp_path):
    code, out, err = app(f"hydra.run.dir={tmp_path}")
    assert code == 2
    assert "Choose an experiment with +experiment=NAME" in out and "check" in out
    assert "Traceback" not in out + err


def test_run_writes_metrics_and_cfg(app, tmp_path):
    out_dir = tmp_path / "run"
    t0 = time.perf_counter()
    code, out, err = app("+experiment=check", "experiment.kinds=[]", "seed=3", f"hydra.run.dir={out_dir}")
    elapsed_s = time.perf_counter() - t0
    assert code == 0, err
    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert metrics["experiment"] == "check" and metrics["seed"] == 3 and metrics["success"] is True
    assert 0 < metrics["wall_s"] < elapsed_s  # the experiment's own time, within the app's
    assert (out_dir / ".hydra" / "config.yaml").is_file()
    assert "task_min_grip_force_n" in out  # the summary table


def test_failure_is_one_clear_paragraph(app, tmp_path):
    out_dir = tmp_path / "run"
    code, out, err = app("+experiment=check", "experiment.kinds=[sensor]", "sensor.name=no_such_sensor",
                         f"hydra.run.dir={out_dir}")
    assert code == 1
    assert "unknown sensor plugin 'no_such_sensor'" in err and "Known sensor plugins" in err
    assert "Traceback" not in out + err
    assert "Traceback" in (out_dir / "traceback.txt").read_text()
    assert json.loads((out_dir / "metrics.json").read_text())["success"] is False


def test_bad_task_value_names_key_value_and_range(app, tmp_path):
    code, _, err = app("+experiment=check", "experiment.kinds=[]", "task.object.mass_kg=-0.2",
                       f"hydra.run.dir={tmp_path / 'run'}")
    assert code == 1
    assert "task.object.mass_kg: got -0.2 kg, expected a value in (0, 10] kg" in err


TINY_MULTIRUN = ["-m", "+experiment=check", "experiment.kinds=[]", "seed=0,1"]


KILLER = """
import os, signal, sys
import forcelfd.app as app
run = app.run_experiment

def killed_at_seed_2(cfg, run_dir, **kw):
    if int(cfg.seed) == 2:
        os.kill(os.getpid(), signal.SIGKILL)  # the sweep killed part way, in its third job
    return run(cfg, run_dir, **kw)

app.run_experiment = killed_at_seed_2
sys.argv = ["forcelfd", *sys.argv[1:]]
app.main()
"""


def test_a_sweep_killed_part_way_resumes_when_run_again_into_its_folder(app, tmp_path):
    """A sweep SIGKILLed in its third job (Hydra's basic launcher, the jobs in one process), run again into the same
    folder: the jobs that completed with the same config are skipped, the rest run, a file another tool left
    half-written is no completed run; ``resume=false`` runs every job again."""
    import signal

    sweep = tmp_path / "sweep"
    args = ["-m", "+experiment=check", "experiment.kinds=[]", "seed=0,1,2,3", "hydra/launcher=basic",
            f"hydra.sweep.dir={sweep}"]
    killed = run_cli(["-c", KILLER, *args], cwd=tmp_path)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    first = {p.parent.name: p.read_text() for p in sweep.glob("*/metrics.json")}
    assert sorted(first) == ["0", "1"] and not (sweep / "3").exists()  # job 2 died, job 3 never began
    assert sorted(json.loads(m)["seed"] for m in first.values()) == [0, 1]
    (sweep / "1" / "metrics.json").write_text(first["1"][:40])  # half a file
    code, out, err = app(*args)
    assert code == 0, err
    assert out.count("completed before with this config, skipped") == 1 and f"{sweep / '0'}: completed" in out
    again = {p.parent.name: p.read_text() for p in sweep.glob("*/metrics.json")}
    assert sorted(again) == ["0", "1", "2", "3"] and again["0"] == first["0"]  # skipped: untouched
    assert sorted(json.loads(m)["seed"] for m in again.values()) == [0, 1, 2, 3]
    code, out, _ = app(*args, "resume=false")  # everything again
    assert code == 0 and "skipped" not in out


def test_a_run_completed_with_another_config_is_not_skipped(compose, tmp_path):
    from forcelfd.runner import completed_run, config_digest, run_experiment

    cfg = compose(["+experiment=check", "experiment.kinds=[]"])
    run_experiment(cfg, tmp_path, progress=False)
    assert completed_run(cfg, tmp_path)["config_sha256"] == config_digest(cfg)
    assert completed_run(compose(["+experiment=check", "experiment.kinds=[]", "task.object.mass_kg=0.25"]),
                         tmp_path) is None
    assert config_digest(compose(["+experiment=check", "experiment.kinds=[]", "resume=false"])) == config_digest(cfg)


def test_tiny_multirun_joblib_launcher(tmp_path):
    """The joblib launcher's worker process, from the command in a fresh interpreter: one worker runs both jobs
    (jobs that share a sweep's products at once: tests/experiments/test_compare.py's
    test_products_are_computed_once_by_jobs_that_start_together)."""
    sweep = tmp_path / "sweep"
    r = run_cli(["-m", "forcelfd", *TINY_MULTIRUN, "hydra/launcher=joblib", "hydra.launcher.n_jobs=1",
                 f"hydra.sweep.dir={sweep}"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(json.loads(p.read_text())["seed"] for p in sweep.glob("*/metrics.json")) == [0, 1]


def test_cfg_job_prints_composed_config(app):
    code, out, _ = app("+experiment=check", "--cfg", "job")
    assert code == 0 and "experiment:" in out and "mass_kg: 0.2" in out


def test_plugin_listing(capsys):
    """In process, through ``forcelfd.plugins.main`` (what ``python -m forcelfd.plugins`` calls; that command in
    a fresh interpreter is the tutorials' and the broken plugin's, below)."""
    from forcelfd.plugins import main

    assert main([]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0].split()
    assert header == ["kind", "name", "source", "protocol", "description"]
    assert re.search(r"^experiment\s+check\s+built-in\s+run\(\)\s+Build every configured plugin", out, re.M)
    assert re.search(r"^learner\s+gmm_gmr\s+built-in\s+DemonstrationLearner\s", out, re.M)
    assert "FAILS" not in out
    assert main(["--kind", "experiment"]) == 0
    assert all(line.startswith(("experiment", "kind", "-")) for line in capsys.readouterr().out.splitlines())
    assert main(["--kind", "nope"]) == 2 and "unknown plugin kind 'nope'" in capsys.readouterr().err


@pytest.mark.xdist_group("plugin_site")
def test_broken_third_party_plugin_warns_and_app_survives(plugin_listing):
    """A package whose entry point fails to import, beside the installed tutorials (conftest's plugin_site)."""
    r = plugin_listing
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
@pytest.mark.xdist_group("plugin_site")
def test_readme_plugin_tutorial_installs_and_registers(plugin_site, plugin_listing, tmp_path):
    """The example installed for real (conftest's plugin_site, one pip run with the learner tutorial's) and
    listed by ``python -m forcelfd.plugins`` (one listing of all the installed plugins)."""
    example = REPO / "examples" / "forcelfd-loadcell"
    for rel in ("pyproject.toml", "forcelfd_loadcell/__init__.py", "forcelfd_loadcell/conf/sensor/loadcell.yaml"):
        assert _readme_block(rel) == (example / rel).read_text(), f"README's {rel} differs from the example"
    r = plugin_listing
    assert re.search(r"^sensor\s+loadcell\s+forcelfd-loadcell\s+ForceSource\s+Load cell on the object", r.stdout,
                     re.M), r.stdout
    env = {"PYTHONPATH": str(plugin_site[0])}
    out = tmp_path / "run"
    r = run_cli(["-m", "forcelfd", "+experiment=check", "experiment.kinds=[sensor]", "sensor=loadcell",
                 "sensor.noise_n=0.1", f"hydra.run.dir={out}"], cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "metrics.json").read_text())["sensor_plugin"] == "loadcell"


def test_a_mistyped_override_gets_a_did_you_mean_in_one_line_and_nothing_is_written(app, tmp_path):
    code, out, err = app("+experiment=pickplace", "learner.n_componets=3")
    assert code == 1
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines == [lines[0]] and lines[0].startswith("forcelfd: learner.n_componets: no such key; did you mean "
                                                      "learner.n_components?")
    assert "+learner.n_componets=3" in lines[0]  # how to add a new key on purpose
    assert not (tmp_path / "outputs").exists()
    code, _, err = app("+experiment=check", "experiment.kinds=[learner]", "+learner.n_componets=3")  # on purpose:
    assert code == 1 and "n_componets" in err  # forcelfd's validation of the learner's parameters still says no


def test_a_plugin_that_fails_its_protocol_is_flagged_and_checked_naming_what_fails(capsys):
    """The listing flags a learner without generate(); ``--check`` runs one that generates NaN and names its class."""
    import dataclasses

    from forcelfd import registry
    from forcelfd.plugins import main
    from helpers import nan_learner

    @registry.register("learner", "half_done")
    @dataclasses.dataclass
    class HalfDone:
        """A learner that cannot generate."""

        def fit(self, demos):
            return self

    try:
        with nan_learner():
            assert main(["--kind", "learner"]) == 0
            out = capsys.readouterr().out
            assert re.search(r"^learner\s+half_done\s+\S+\s+FAILS: lacks generate\(\) \(DemonstrationLearner\)",
                             out, re.M)
            assert main(["--check", "half_done"]) == 1
            assert "lacks generate()" in capsys.readouterr().out
            assert main(["--check", "nan_out"]) == 1
            out = capsys.readouterr().out
            assert "FAIL" in out and "NanOut" in out and "non-finite" in out
            assert main(["--check", "gmm_gmr"]) == 0 and "generate(): a Trajectory" in capsys.readouterr().out
    finally:
        registry.unregister("learner", "half_done")
