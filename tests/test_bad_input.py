"""Reliability: a table of bad inputs across configs, files and API calls.

Each must fail early with a forcelfd error whose message names what was wrong (the key, the
value or the file), never a NaN sent on, a silent zero or a half-written file.
"""

import numpy as np
import pytest

from forcelfd import io, registry
from forcelfd.errors import ConfigError, DataError, FileFormatError, ForcelfdError
from forcelfd.robot import RobotCommand
from forcelfd.task import task_from_config
from forcelfd.types import Demonstration


def _task(**over):
    node = {"object": {"mass_kg": 0.2, "lateral_friction": 0.7}, "water": {"mass_kg": 0.1, "start_s": 12.0,
                                                                           "duration_s": 2.0}}
    for path, value in over.items():
        group, key = path.split(".")
        node[group][key] = value
    return task_from_config(node)


def _build(kind, **node):
    return registry.build(kind, node, path=kind)


def _demo(pose_shape=(2, 10, 6), nan=False):
    force = np.zeros((2, 10, 3))
    if nan:
        force[1, 4, 2] = np.nan
    return Demonstration(np.linspace(0, 1, 10), np.zeros(pose_shape), force)


def _saved_demos(tmp_path):
    from forcelfd.types import DemonstrationSet
    return io.save(tmp_path / "d.npz", DemonstrationSet((_demo(),)))


def _corrupt(tmp_path):
    p = _saved_demos(tmp_path)
    raw = bytearray(p.read_bytes())
    raw[40:4000] = b"\xff" * len(raw[40:4000])
    p.write_bytes(bytes(raw))
    return io.load(p, "demonstration_set")


def _truncated(tmp_path):
    p = _saved_demos(tmp_path)
    p.write_bytes(p.read_bytes()[:200])
    return io.load(p, "demonstration_set")


def _foreign(tmp_path):
    p = tmp_path / "foreign.npz"
    np.savez(p, weights=np.ones(3))
    return io.load(p, "demonstration_set")


def _newer(tmp_path):
    p = tmp_path / "m.npz"
    io.save_arrays(p, "gmm_regressor", {"x": np.ones(2)})
    with np.load(p) as z:
        arrays = dict(z)
    arrays["__schema__"] = np.array(7)
    np.savez(p, **arrays)
    from learners import GMMRegressor
    return GMMRegressor.load(p)


def _wrong_kind_model(tmp_path):
    from learners import GMMRegressor
    return GMMRegressor.load(_saved_demos(tmp_path))


def _predict_wrong_columns(tmp_path):
    from learners import GMMRegressor
    rng = np.random.default_rng(0)
    X = np.linspace(0, 1, 200)[:, None]
    model = GMMRegressor(n_components=2).fit(X, np.hstack([X, X**2]) + 0.01 * rng.normal(size=(200, 2)))
    return model.predict(np.zeros((5, 2)))


def _gmr_nan(tmp_path):
    from learners import GMMRegressor
    X = np.linspace(0, 1, 50)[:, None]
    Y = X.copy()
    Y[7] = np.nan
    return GMMRegressor(n_components=2).fit(X, Y)


def _gmr_k_too_large(tmp_path):
    from learners import GMMRegressor
    X = np.linspace(0, 1, 5)[:, None]
    return GMMRegressor(n_components=8).fit(X, X)


def _gls_empty(tmp_path):
    from sensors import GLSForceEstimator
    return GLSForceEstimator().fit(np.zeros((0, 30)), np.zeros((0, 3)))


def _nail_uncalibrated(tmp_path):
    src = _build("sensor", name="nail_gls")
    return src.measure("index", np.linspace(0, 1, 100), np.zeros((100, 3)), seed=0)


CASES = [
    # --- configs ------------------------------------------------------------------------------
    ("unknown plugin", lambda tp: _build("sensor", name="nail_gsl"), ConfigError, "Did you mean 'nail_gls'"),
    ("unknown robot", lambda tp: _build("robot", name="ur5"), ConfigError, "Known robot plugins: mujoco_panda, panda"),
    ("mistyped key", lambda tp: _build("sensor", name="nail_gls", image_size=64), ConfigError,
     "sensor.image_size: unknown parameter. Did you mean 'image_size_px'"),
    ("negative mass", lambda tp: _task(**{"object.mass_kg": -0.2}), ConfigError, "task.object.mass_kg: got -0.2 kg"),
    ("zero friction", lambda tp: _task(**{"object.lateral_friction": 0.0}), ConfigError,
     "task.object.lateral_friction: got 0.0"),
    ("water past the end", lambda tp: _task(**{"water.start_s": 15.0}), ConfigError,
     "the pour ends at start_s + duration_s = 17 s, past the end of the hold"),
    ("negative water", lambda tp: _task(**{"water.mass_kg": -0.1}), ConfigError, "task.water.mass_kg: got -0.1 kg"),
    ("K < 1", lambda tp: _build("learner", name="gmm_gmr", n_components=0), ConfigError,
     "learner.n_components: got 0, expected a value in [1, inf)"),
    ("K unknown word", lambda tp: _build("learner", name="gmm_gmr", n_components="aic"), ConfigError,
     "learner.n_components: got 'aic'"),
    ("negative learning rate", lambda tp: _build("learner", name="hebbian", alpha=-0.1), ConfigError,
     "learner.alpha: got -0.1"),
    ("string for a rate", lambda tp: _build("robot", name="panda", physics_hz="fast"), ConfigError,
     "robot.physics_hz: got 'fast' (str), expected float"),
    ("hand rate not dividing arm rate", lambda tp: _build("robot", name="panda", hand_hz=30.0), ConfigError,
     "robot.hand_hz: got 30 Hz"),
    ("bool for an int", lambda tp: _build("sensor", name="nail_gls", image_size_px=True), ConfigError,
     "sensor.image_size_px: got True (bool)"),
    # --- API calls ------------------------------------------------------------------------------
    ("NaN in a demonstration", lambda tp: _demo(nan=True), DataError, "force_n: non-finite value nan at index (1, 4, 2)"),
    ("wrong pose shape", lambda tp: _demo(pose_shape=(2, 10, 5)), DataError, "pose: expected shape (2, 10, 6)"),
    ("NaN command", lambda tp: RobotCommand(pose=[0.5, 0, np.nan, 0, 0, 0]), DataError,
     "non-finite commands are rejected"),
    ("negative grip command", lambda tp: RobotCommand(pose=np.zeros(6), grip_force_n=-1.0), DataError,
     "grip_force_n: expected a finite force >= 0 N, got -1.0"),
    ("NaN grip of a controller's command", lambda tp: RobotCommand.motion(np.zeros(6), float("nan")), DataError,
     "grip_force_n: expected a finite force >= 0 N, got nan"),
    ("bad pose of a controller's command", lambda tp: RobotCommand.motion(np.zeros(5), 1.0), DataError,
     "RobotCommand.pose (non-finite commands are rejected): expected shape (6), got (5,)"),
    ("NaN in GMR training data", _gmr_nan, ValueError, "NaN"),
    ("K larger than the samples", _gmr_k_too_large, ValueError, "n_components"),
    ("wrong input columns at predict", _predict_wrong_columns, ValueError, "2 features"),
    ("empty calibration set", _gls_empty, ValueError, "empty calibration set"),
    ("uncalibrated finger", _nail_uncalibrated, ForcelfdError, "finger 'index' is not calibrated"),
    # --- files ----------------------------------------------------------------------------------
    ("corrupt file", _corrupt, FileFormatError, "d.npz: corrupt or truncated"),
    ("truncated file", _truncated, FileFormatError, "d.npz: corrupt or truncated"),
    ("foreign file", _foreign, FileFormatError, "foreign.npz: not a forcelfd file"),
    ("newer schema", _newer, FileFormatError, "written with schema 7, newer than this forcelfd reads"),
    ("model file of another kind", _wrong_kind_model, FileFormatError, "holds a 'demonstration_set'"),
]


@pytest.mark.parametrize("what, call, error, needle", CASES, ids=[c[0] for c in CASES])
def test_bad_input_fails_clearly(tmp_path, what, call, error, needle):
    with pytest.raises(error) as info:
        call(tmp_path)
    message = str(info.value)
    assert needle in message, f"{what}: message does not name the problem: {message!r}"
    assert len(message) < 1200 and "Traceback" not in message


def test_table_covers_at_least_twenty_cases():
    assert len(CASES) >= 20


# --- a run's config: checked before any stage runs ---------------------------------------------------


class _FitOnly:
    """A demonstration learner that forgot generate()."""

    def fit(self, demos):
        return self


@pytest.fixture
def fit_only_learner():
    registry.register("learner", "fit_only_test")(_FitOnly)
    yield "fit_only_test"
    registry.unregister("learner", "fit_only_test")


RUN_CASES = [
    # (what, overrides, error, needle)
    ("seed not a number", ["+experiment=pickplace", "seed=minus_one"], ForcelfdError,
     "seed: got 'minus_one', expected an integer >= 0"),
    ("negative seed", ["+experiment=pickplace", "seed=-1"], ForcelfdError, "seed: got -1, expected an integer >= 0"),
    ("fractional seed", ["+experiment=cup_water", "seed=1.5"], ConfigError, "seed: got 1.5"),
    ("K = 0 before calibration", ["+experiment=pickplace", "learner.n_components=0"], ForcelfdError,
     "learner.n_components"),
    ("a learner without generate", ["+experiment=pickplace", "~learner", "+learner.name=fit_only_test"], ForcelfdError,
     "learner: plugin test_bad_input._FitOnly lacks generate()"),
    ("a grip learner as the demonstration learner", ["+experiment=combined", "learner=hebbian"], ForcelfdError,
     "learner: plugin learners.hebbian.HebbianGraspLearner lacks generate()"),
    ("a demonstration learner as the grip learner", ["+experiment=cup_water", "learner=gmm_gmr"], ForcelfdError,
     "learner: plugin learners.gmm_gmr.GMMGMRLearner lacks"),
    ("a bad robot parameter", ["+experiment=pickplace", "robot.hand_hz=33"], ForcelfdError, "robot.hand_hz: got 33"),
    ("a bad flexiforce parameter", ["+experiment=pickplace", "+experiment.flexiforce.gain=2"], ForcelfdError,
     "experiment.flexiforce.gain: unknown parameter"),
    ("an object out of the robot's reach", ["+experiment=pickplace", "task.object.xy_m=[0.9,0.0]"], ForcelfdError,
     "task.object.xy_m: got [0.9, 0] m (0.900 m from the base, bearing 0 deg), out of the robot's reach"),
    ("a target out of the robot's reach", ["+experiment=pickplace", "task.place.xy_m=[0.3,0.4]"], ForcelfdError,
     "task.place.xy_m: got [0.3, 0.4] m (0.500 m from the base, bearing 53 deg)"),
    ("an object position of one number", ["+experiment=pickplace", "task.object.xy_m=[0.5]"], ForcelfdError,
     "task.object.xy_m: expected [x, y] in m, got [0.5]"),
    ("a yaw the wrist cannot turn to", ["+experiment=pickplace", "task.object.yaw_rad=2.0"], ForcelfdError,
     "task.object.yaw_rad: got 2 rad, out of the robot's reach"),
    ("a yaw beyond a turn", ["+experiment=combined", "task.place.yaw_rad=7"], ForcelfdError,
     "task.place.yaw_rad: got 7.0 rad, expected a value in [-3.14159, 3.14159] rad"),
    ("a negative demonstration spread", ["+experiment=pickplace", "experiment.demo_spread_m=-0.05"], ForcelfdError,
     "experiment.demo_spread_m: got -0.05 m, expected a value in [0, 0.2] m"),
    ("demonstrations spread out of reach", ["+experiment=pickplace", "experiment.demo_spread_m=0.15"], ForcelfdError,
     "experiment.demo_spread_m = 0.15 m around its target: got [0.8, 0] m"),
    ("the removed robot.cup_xy_m", ["+experiment=pickplace", "robot.cup_xy_m=[0.45,0.0]"], ForcelfdError,
     "robot.cup_xy_m: got [0.45, 0.0]; the cup's position moved to the task: set task.object.xy_m"),
    ("an unknown object key", ["+experiment=pickplace", "+task.object.colour=red"], ForcelfdError,
     "task.object.colour: unknown parameter"),
]


@pytest.mark.parametrize("what, overrides, error, needle", RUN_CASES, ids=[c[0] for c in RUN_CASES])
def test_bad_run_config_fails_before_any_stage(compose, tmp_path, fit_only_learner, what, overrides, error, needle):
    from forcelfd.runner import run_experiment

    with pytest.raises(error) as info:
        run_experiment(compose(overrides), tmp_path / "run", progress=False)
    message = str(info.value)
    assert needle in message, f"{what}: message does not name the problem: {message!r}"
    assert "Traceback" not in message
    # nothing ran: no calibration, no demonstration, no learning trial was written
    assert not (tmp_path / "run" / "data").exists(), f"{what}: a stage ran before the check"


def test_the_command_line_prints_one_line_for_a_bad_seed(tmp_path):
    from helpers import run_cli

    r = run_cli(["-m", "forcelfd", "+experiment=pickplace", "seed=minus_one", f"hydra.run.dir={tmp_path}"],
                cwd=tmp_path)
    assert r.returncode == 1
    assert "forcelfd: seed: got 'minus_one', expected an integer >= 0" in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_a_plugins_bad_output_is_reported_naming_the_plugin_its_class_the_method_and_the_key(compose, tmp_path):
    """A learner whose trajectory is NaN, or who returns no trajectory at all, fails the pickplace stage naming
    itself (learner, its registered name and class, generate()), not as a bare array error."""
    import numpy as np

    from forcelfd import registry
    from forcelfd.errors import PluginError
    from forcelfd.runner import RunContext
    from forcelfd.types import Demonstration, DemonstrationSet
    from helpers import nan_learner

    t = np.linspace(0.0, 5.0, 60)
    demos = DemonstrationSet((Demonstration(t, np.zeros((2, 60, 6)), np.ones((2, 60, 3))),))
    cfg = compose(["+experiment=pickplace"])
    exp = registry.build("experiment", cfg.experiment, path="experiment")
    ctx = RunContext(cfg=cfg, run_dir=tmp_path, seed=0, progress_enabled=False)
    with nan_learner() as NanOut:
        with pytest.raises(PluginError, match=r"^learner \(nan_out: .*NanOut\)\.generate\(\): DataError: .*non-finite"):
            exp.learn(ctx, NanOut(), demos)
        NanOut.generate = lambda self, t_s=None: {"t_s": [0, 1]}
        with pytest.raises(PluginError, match=r"\.generate\(\) returned a builtins\.dict, expected a "
                                              r"forcelfd\.types\.Trajectory"):
            exp.learn(ctx, NanOut(), demos)


def test_a_run_that_crashes_keeps_the_metrics_of_the_stages_that_finished(compose, tmp_path, monkeypatch):
    """The failure schema of metrics.json: success false, error and message, and what the finished stages
    measured (here the calibration and the demonstrations, before the learner's generate() failed)."""
    import json

    import numpy as np

    from forcelfd.runner import RunFailed, run_experiment
    from forcelfd.types import Trajectory
    from learners.gmm_gmr import GMMGMRLearner

    def broken(self, t_s=None):
        t = np.linspace(0.0, 6.0, 50)
        return Trajectory(t, np.full((50, 6), np.nan), np.zeros((50, 3)))

    monkeypatch.setattr(GMMGMRLearner, "generate", broken)
    with pytest.raises(RunFailed, match=r"learner \(gmm_gmr: learners\.gmm_gmr\.GMMGMRLearner\)\.generate\(\)"):
        run_experiment(compose(["+experiment=pickplace", "experiment.n_demos=2", "sensor=flexiforce",
                                "experiment.figures=false"]), tmp_path,
                       progress=False)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["success"] is False and m["message"] == m["error"] and "generate()" in m["message"]
    assert m["demo_trials"] == 2 and m["gls_rms_n"] is not None  # the calibration and demonstrations had finished
    assert "lifted" not in m  # the execution never ran
