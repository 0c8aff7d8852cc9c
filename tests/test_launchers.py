"""Sweeps beyond one machine: the Slurm launcher config (hydra-submitit-launcher) and a tiny sweep through
submitit's local executor; the compare sweep's own launcher (joblib, two workers)."""

import json

import pytest

from helpers import run_cli


def test_slurm_launcher_config_composes_for_the_compare_sweep(compose):
    cfg = compose(["+experiment=compare", "hydra/launcher=slurm", "hydra.launcher.partition=cpu",
                   "hydra.launcher.timeout_min=20"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert launcher.partition == "cpu" and launcher.timeout_min == 20
    assert launcher.cpus_per_task == 1 and launcher.mem_gb == 4 and launcher.max_num_timeout == 0
    assert "OMP_NUM_THREADS=1" in launcher.setup[0]
    # the sweep itself is untouched: same grid, same summary callback
    assert cfg.hydra.sweeper.params["experiment.policy"] == "fixed,lfd,hebbian,combined"
    assert cfg.hydra.callbacks.compare_summary._target_ == "forcelfd.experiments.compare.SummaryCallback"
    assert "n_jobs" not in launcher  # compare's two joblib workers do not leak into the Slurm config


def test_compare_runs_on_joblib_with_two_workers(compose):
    cfg = compose(["+experiment=compare"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 2
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"


@pytest.mark.slow
def test_tiny_sweep_through_submitit_local_executor(tmp_path):
    sweep = tmp_path / "sweep"
    r = run_cli(["-m", "forcelfd", "-m", "+experiment=check", "experiment.kinds=[]", "seed=0,1",
                 "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=2", f"hydra.sweep.dir={sweep}"],
                cwd=tmp_path, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    seeds = sorted(json.loads((sweep / str(i) / "metrics.json").read_text())["seed"] for i in (0, 1))
    assert seeds == [0, 1]
    assert any((sweep / ".submitit").rglob("*_result.pkl"))  # the jobs ran as submitit jobs
