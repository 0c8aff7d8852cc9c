"""Shared fixtures: Hydra composition of the project's configs (plain helpers live in ``tests/helpers.py``)."""

from __future__ import annotations

import os

# One BLAS/OpenMP thread per process, set before numpy loads (and inherited by the CLI subprocesses and the
# launchers' workers): the suite runs on two xdist workers, and each worker's numpy, scipy, scikit-learn and
# torch spinning up their own two threads on a two-core machine oversubscribes it (small solves took ~7 ms
# instead of microseconds). The bench scripts run single-threaded the same way (tests/helpers.load_bench).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import matplotlib  # noqa: E402
import pytest  # noqa: E402

matplotlib.use("Agg")


@pytest.fixture
def compose():
    """Compose the project's config with Hydra's compose API: ``compose(["+experiment=x", ...])``
    (:func:`helpers.compose_config`)."""
    from helpers import compose_config

    return compose_config


@pytest.fixture
def app(monkeypatch, capfd, tmp_path):
    """``app(*args) -> (exit code, stdout, stderr)``: ``python -m forcelfd <args>`` in this process, through the
    console entry point ``forcelfd.app.main`` (what ``python -m forcelfd`` runs) with ``sys.argv`` set, from
    ``tmp_path``; the exit code from its ``sys.exit`` (0 when it returns). The command in a fresh interpreter
    (tests/helpers.py's ``run_cli``): tests/test_cli.py's joblib multirun, tests/test_bad_input.py's bad seed,
    the joblib sweeps and the tutorials."""
    import logging
    import sys

    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import main

    monkeypatch.chdir(tmp_path)
    root = logging.getLogger()

    def run(*args):
        monkeypatch.setattr(sys, "argv", ["forcelfd", *args])
        handlers, level = root.handlers[:], root.level
        code = 0
        capfd.readouterr()
        try:
            main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        finally:  # Hydra's job logging: its handlers (console, the run's log file) go with the run
            for handler in root.handlers:
                if handler not in handlers:
                    handler.close()
            root.handlers[:] = handlers
            root.setLevel(level)
            GlobalHydra.instance().clear()
        out, err = capfd.readouterr()
        return code, out, err

    return run


@pytest.fixture(scope="session")
def shared_run(tmp_path_factory):
    """``shared_run(overrides) -> (metrics, run folder)``: the project's config composed from ``overrides`` and
    run once per test process, for tests in several modules that judge the same run (e.g. a test of the run's
    results and the determinism test that repeats it). The tests that share a run carry the same
    ``@pytest.mark.xdist_group`` mark, so that xdist (``--dist loadgroup``, pyproject's addopts) runs them in one
    worker and the run is made once. Each call gets its own copy of the metrics; treat the folder as read-only."""
    import copy

    from helpers import config_runner

    runner = config_runner(tmp_path_factory, [])
    done = {}

    def run(overrides):
        key = tuple(overrides)
        if key not in done:
            done[key] = runner(list(overrides), "shared")
        metrics, out = done[key]
        return copy.deepcopy(metrics), out

    return run


@pytest.fixture(scope="session")
def plugin_site(tmp_path_factory):
    """The README's two plugin tutorials installed for real (``pip install --target``, one pip run for
    examples/forcelfd-loadcell and examples/forcelfd-promp), and beside them a third-party plugin that fails to
    import: ``(site, broken)``, two folders for ``PYTHONPATH``. Shared by tests/test_cli.py and
    tests/test_promp_tutorial.py (xdist group ``plugin_site``)."""
    import subprocess
    import sys

    from helpers import REPO

    root = tmp_path_factory.mktemp("plugin_site")
    site = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(REPO / "examples" / "forcelfd-loadcell"),
                    str(REPO / "examples" / "forcelfd-promp")], check=True, capture_output=True, cwd=root)
    broken = root / "broken"
    dist = broken / "broken_plugin-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[forcelfd.plugins]\nbroken = broken_plugin\n")
    (broken / "broken_plugin.py").write_text("raise ImportError('needs libfoo')\n")
    return site, broken


@pytest.fixture(scope="session")
def plugin_listing(plugin_site):
    """``python -m forcelfd.plugins`` (a fresh interpreter) with the installed tutorials and the broken plugin on
    ``PYTHONPATH``: the CompletedProcess, one run for the tests that read its listing and its warnings."""
    import os

    from helpers import run_cli

    site, broken = plugin_site
    return run_cli(["-m", "forcelfd.plugins"], cwd=site.parent, env={"PYTHONPATH": f"{site}{os.pathsep}{broken}"})
