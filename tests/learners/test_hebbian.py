"""The Hebbian sensor and motor networks (Tada et al. eqs. 1-7), on hand-computed ticks and synthetic lifts."""

import numpy as np
import pytest
import yaml

from helpers import REPO
from forcelfd import registry
from forcelfd.errors import ConfigError, DataError
from learners.hebbian import HebbianGraspLearner

IS_STRAIN = np.array([True, True, True, True, False, False, False])
GAINS = np.array([1.0, 0.6, -0.8, 0.02])  # three responsive strain gauges, one dead one
PICKUP_N = 1.5
DT = 0.01


def synthetic_lift(seed=0, ramp_tau_s=1.0, pickup_n=PICKUP_N, delay_s=0.06):
    """A learning lift: volts (T, 7) with zero baseline, vision (T,), force (T,) in N.

    The grip force rises as 0.3 N * exp(t / ramp_tau_s) from t = 0.2 s; the camera reports failure
    (-1) until the force reaches ``pickup_n`` (plus its delay), success (+1) after. Strain gauges
    follow the force; PVDF film 4 fires while the fingers slide, film 5 at the touch only, film 6 is
    noise.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0, 4.2, DT)
    lift = t >= 0.2
    force = np.where(lift, 0.3 * np.exp((t - 0.2) / ramp_tau_s), 0.0)
    force = np.minimum(force, 8.0)
    t_pick = 0.2 + ramp_tau_s * np.log(pickup_n / 0.3)
    vision = np.where(~lift, 0, np.where(t < t_pick + delay_s, -1, 1)).astype(float)
    volts = np.zeros((t.size, 7))
    volts[:, :4] = force[:, None] * GAINS * 0.6 + 0.005 * rng.standard_normal((t.size, 4))
    sliding = lift & (t < t_pick)
    volts[:, 4] = np.where(sliding, 2.0 * (rng.random(t.size) < 0.5), 0.0) + 0.02 * rng.standard_normal(t.size)
    volts[:, 5] = np.where(np.abs(t - 0.2) < 0.015, 3.0, 0.0)
    volts[:, 6] = 0.05 * rng.standard_normal(t.size)
    return volts, vision, force


def nodes(volts, scale, threshold=0.3):
    s = volts / scale
    return s, (np.abs(s) > threshold).astype(float)


def fitted(n_trials=8, **params):
    learner = HebbianGraspLearner(**params)
    volts, vision, _ = synthetic_lift(0)
    learner.select_receptors(volts, IS_STRAIN, vision)
    scale = np.abs(volts).max(axis=0)
    for k in range(n_trials):
        volts, vision, _ = synthetic_lift(k)
        s, p = nodes(volts, scale)
        learner.partial_fit(s, p, vision)
        if learner.converged_:
            break
    return learner, scale


def test_registered_and_yaml_lists_every_parameter():
    learner = registry.build("learner", {"name": "hebbian"})
    assert isinstance(learner, HebbianGraspLearner)
    conf = yaml.safe_load((REPO / "conf/learner/hebbian.yaml").read_text())
    assert conf.pop("name") == "hebbian"
    assert conf == {p.name: p.default for p in registry.get("learner", "hebbian").parameters()}


def test_one_tick_matches_hand_computation():
    learner = HebbianGraspLearner(alpha=0.1, beta=0.2, gamma=0.3, n_pvdf=1)
    volts, vision, _ = synthetic_lift()
    learner.select_receptors(volts[:, [0, 1, 4]], np.array([True, True, False]), vision)
    assert learner.strain_idx_.tolist() == [0] or learner.strain_idx_.tolist() == [0, 1]
    learner.strain_idx_, learner.pvdf_idx_ = np.array([0, 1]), np.array([2])
    learner.reset_weights()
    learner.w_s_ = np.array([0.5, -0.25])
    learner.w_p_ = np.array([-0.4])
    learner.w_v_ = 2.0
    learner.s_a_ = np.array([0.8, 0.6])
    s_m = learner.step(np.array([0.6, 0.2, 0.0]), np.array([0.0, 0.0, 1.0]), v=-1, m=1)
    # S^p = 1 * -0.4 + -1 = -1.4;  S^s = 0.6*0.5 + 0.2*-0.25 + S^p = -1.15;  S^a = 0.8*0.5 + 0.6*-0.25 = 0.25
    # S^m = (1 - -1.15) * 2 + 1 = 5.3
    assert learner.last_["S_p"] == pytest.approx(-1.4)
    assert learner.last_["S_s"] == pytest.approx(-1.15)
    assert learner.last_["S_a"] == pytest.approx(0.25)
    assert s_m == pytest.approx(5.3)
    # dw^p = 0.1 * 1 * -1;  dw^s = 0.2 * s * -1.4 * (1 - 0.25);  dw^v = 0.3 * -1.15 * 1
    np.testing.assert_allclose(learner.w_p_, [-0.5])
    np.testing.assert_allclose(learner.w_s_, [0.5 - 0.21 * 0.6, -0.25 - 0.21 * 0.2])
    assert learner.w_v_ == pytest.approx(2.0 - 0.345)
    up = learner.grip_step_n + learner.grip_step_frac * 1.0
    assert learner.grip_force(1.0, s_m) == pytest.approx(1.0 + up)
    assert learner.grip_force(1.0, -0.1) == pytest.approx(1.0 - learner.grip_down_ratio * up)
    assert learner.grip_force(1.0, 0.0) == 1.0


def test_grip_increments_scale_with_the_force_and_release_slowly():
    """The increase is mostly relative (the same few per cent per tick for a light and a heavy cup), the
    decrease a fraction of it; a fixed increment is the special case grip_step_frac = 0, ratio 1."""
    learner = HebbianGraspLearner(grip_step_n=0.005, grip_step_frac=0.09, grip_down_ratio=0.06)
    light, heavy = learner.grip_force(0.5, 1.0) / 0.5 - 1.0, learner.grip_force(5.0, 1.0) / 5.0 - 1.0
    assert light == pytest.approx(0.1) and heavy == pytest.approx(0.091)
    assert 1.0 - learner.grip_force(2.0, -1.0) / 2.0 == pytest.approx(0.06 * (0.005 / 2.0 + 0.09))
    assert learner.grip_force(0.0, 1.0) == pytest.approx(0.005)  # starts from nothing
    assert learner.grip_force(0.001, -1.0) >= 0.0
    fixed = HebbianGraspLearner(grip_step_n=0.04, grip_step_frac=0.0, grip_down_ratio=1.0)
    assert fixed.grip_force(1.0, 2.0) == pytest.approx(1.04) and fixed.grip_force(1.0, -2.0) == pytest.approx(0.96)
    assert fixed.grip_force(0.02, -1.0) == 0.0



def test_relative_rule_is_the_default_and_ignores_sign_step_n():
    """grip_rule relative (the default) is the rule above, whatever sign_step_n says."""
    assert HebbianGraspLearner().grip_rule == "relative"
    a, b = HebbianGraspLearner(), HebbianGraspLearner(grip_rule="relative", sign_step_n=1.0)
    for current, s_m in ((0.0, 1.0), (0.3, 0.2), (2.0, -1.0), (5.0, 3.0), (1.0, 0.0), (0.001, -1.0)):
        assert a.grip_force(current, s_m) == b.grip_force(current, s_m)
        up = 0.005 + 0.09 * current
        expected = current + (up if s_m > 0 else -0.06 * up if s_m < 0 else 0.0)
        assert a.grip_force(current, s_m) == max(0.0, expected)


def test_sign_rule_steps_a_fixed_amount_by_the_sign_of_s_m():
    """The paper's rule: up or down by sign_step_n whatever the force or |S^m|, nothing at S^m = 0, never below 0."""
    learner = HebbianGraspLearner(grip_rule="sign")
    assert learner.sign_step_n == pytest.approx(0.035)
    for current in (0.3, 1.0, 5.0):
        for s_m in (1e-6, 0.4, 7.0):
            assert learner.grip_force(current, s_m) == pytest.approx(current + 0.035)
            assert learner.grip_force(current, -s_m) == pytest.approx(current - 0.035)
        assert learner.grip_force(current, 0.0) == current
    assert learner.grip_force(0.02, -1.0) == 0.0
    assert HebbianGraspLearner(grip_rule="sign", sign_step_n=0.1).grip_force(1.0, 1.0) == pytest.approx(1.1)


def test_sign_step_reaches_the_heaviest_empty_cup_in_about_a_second():
    """The default step: from the 0.3 N closing force to a 0.3 kg cup's m g / (2 mu) at mu = 0.4 (3.68 N)
    within the paper's ~1 s of rise (fig. 7), i.e. 100 ticks at 100 Hz, and not much sooner."""
    learner = HebbianGraspLearner(grip_rule="sign")
    need = 0.3 * 9.81 / (2 * 0.4)
    f, ticks = 0.3, 0
    while f < need:
        f, ticks = learner.grip_force(f, 1.0), ticks + 1
    assert 90 <= ticks <= 100


def test_paper_preset_lists_valid_parameters():
    conf = yaml.safe_load((REPO / "conf/learner/hebbian_paper.yaml").read_text())
    assert conf.pop("defaults") == ["hebbian", "_self_"]
    assert conf == {"grip_rule": "sign", "sign_step_n": 0.035, "strain_threshold_v": 1.5, "hold_pickup": "learned"}
    learner = registry.build("learner", {"name": "hebbian", **conf})
    assert learner.grip_rule == "sign" and learner.hold_pickup == "learned"

def test_designer_and_auto_selection_and_ablations():
    volts, vision, _ = synthetic_lift()
    designer = HebbianGraspLearner().select_receptors(volts, IS_STRAIN, vision)
    # strain gauges whose maximum exceeds 0.8 V (0.6 V/N * 8 N * gain): gauges 0, 1 and 2 (not the dead 3);
    # the film that responds most while sliding: 4 (not the touch-only film 5, nor the noise of film 6)
    assert designer.strain_idx_.tolist() == [0, 1, 2] and designer.pvdf_idx_.tolist() == [4]
    assert designer.w_s_.tolist() == [0.0] * 3 and designer.w_p_.tolist() == [0.0] and designer.w_v_ == 0.0
    auto = HebbianGraspLearner(selection="auto", n_strain=2).select_receptors(volts, IS_STRAIN, vision)
    assert auto.strain_idx_.size == 2 and set(auto.strain_idx_) <= {0, 1, 2} and auto.pvdf_idx_.tolist() == [4]
    strain_only = HebbianGraspLearner(receptors="strain").select_receptors(volts, IS_STRAIN, vision)
    pvdf_only = HebbianGraspLearner(receptors="pvdf").select_receptors(volts, IS_STRAIN, vision)
    assert strain_only.pvdf_idx_.size == 0 and strain_only.strain_idx_.size == 3
    assert pvdf_only.strain_idx_.size == 0 and pvdf_only.pvdf_idx_.tolist() == [4]


def test_learning_converges_to_the_pickup_strain_with_finite_weights():
    learner, scale = fitted(beta=0.01)
    assert learner.converged_ and learner.trials_to_converge_ <= 5  # the paper: five trials
    assert all(np.isfinite(h["w_s"]).all() and np.isfinite(h["w_p"]).all() for h in learner.history_)
    assert learner.history_[0]["w_s"][0].tolist() == [0.0] * 3 or np.abs(learner.history_[0]["w_s"][0]).max() < 1e-3
    assert learner.w_p_[0] < 0 and learner.w_v_ > 0  # PVDF fires with failure; force raised with success
    volts, vision, force = synthetic_lift(99)
    s, p = nodes(volts, scale)
    pick = int(np.flatnonzero(vision == 1)[0])
    assert learner.s_a_ @ learner.w_s_ == pytest.approx(1.0, abs=0.05)  # S^a -> 1, eq. 5

    # after learning (v = 0, m = 0): grip up below the learned force, down above it, up while slipping
    def motor(force_n, slipping):
        i = int(np.argmin(np.abs(force - force_n)))
        p_i = np.zeros(7)
        p_i[4] = float(slipping)
        return learner.forward(s[i, learner.strain_idx_], p_i[learner.pvdf_idx_], 0.0, 0.0)[3]

    f_learned = force[pick]
    assert motor(0.8 * f_learned, False) > 0 > motor(1.2 * f_learned, False)
    assert motor(1.2 * f_learned, True) > 0


def test_pickup_instant_is_latched_as_it_happens():
    learner, _ = fitted(n_trials=1, beta=0.01)
    first = learner.history_[0]
    pick = int(first["pickup_tick"])
    assert pick > 0 and np.all(first["S_a"][:pick] == 0.0)  # no pick-up seen yet: s^a = 0
    assert first["S_a"][-1] > 0.5


def test_after_learning_slip_raises_the_learned_grip():
    learner, scale = fitted(beta=0.01)
    volts, vision, force = synthetic_lift(7)
    s, p = nodes(volts, scale)
    i = int(np.flatnonzero(vision == 1)[0]) + 20
    learner.start_hold()
    with pytest.raises(DataError, match="after learning v and m are 0"):
        learner.step(s[i], p[i], v=1)
    quiet = np.zeros(7)
    w0 = learner.w_s_.copy()
    learner.step(s[i], quiet)
    np.testing.assert_array_equal(learner.w_s_, w0)  # holding without slip: no change
    gain0 = s[i, learner.strain_idx_] @ learner.w_s_
    slipping = quiet.copy()
    slipping[4] = 1.0
    for _ in range(30):
        assert learner.step(s[i], slipping) > 0  # S^p < 0 drives the grip up
    gain = s[i, learner.strain_idx_] @ learner.w_s_
    assert gain < 0.95 * gain0  # the strain-vision node now needs more force to reach d = 1
    kept = fitted(beta=0.01, hold_pickup="learned")[0]
    kept.start_hold()
    before = s[i, kept.strain_idx_] @ kept.w_s_
    for _ in range(30):
        kept.step(s[i], slipping)
    # with the learned s^a, S^a is ~1 and eq. 5 barely moves the weights
    assert abs(s[i, kept.strain_idx_] @ kept.w_s_ - before) < 0.2 * abs(gain - gain0)


def test_designer_picks_the_pvdf_film_whose_node_follows_the_slip_not_the_loudest():
    """A film with a large gain whose maximum is at the touch has more volts while sliding than the film
    that fires with every slip, but a smaller node (volts over its own maximum): the latter is chosen."""
    volts, vision, _ = synthetic_lift()
    loud = volts.copy()
    touch = np.abs(np.arange(len(volts)) * DT - 0.2) < 0.015
    loud[:, 5] = 1.5 * np.abs(volts[:, 4]) + np.where(touch, 30.0, 0.0)  # slip and, far louder, the touch
    sliding = vision == -1
    assert np.abs(loud[sliding, 5]).mean() > 1.4 * np.abs(loud[sliding, 4]).mean()  # more volts while sliding
    assert HebbianGraspLearner().select_receptors(loud, IS_STRAIN, vision).pvdf_idx_.tolist() == [4]


def test_excluded_receptors_are_never_selected():
    volts, vision, _ = synthetic_lift()
    exclude = np.zeros(7, bool)
    exclude[[0, 4]] = True
    learner = HebbianGraspLearner().select_receptors(volts, IS_STRAIN, vision, exclude=exclude)
    assert 0 not in learner.strain_idx_ and 4 not in learner.pvdf_idx_


def test_fit_restarts_from_zero_and_is_deterministic():
    a, scale = fitted()
    trials = []
    for k in range(a.n_trials_):
        volts, vision, _ = synthetic_lift(k)
        trials.append((*nodes(volts, scale), vision))
    b = HebbianGraspLearner().select_receptors(*synthetic_lift(0)[:1], IS_STRAIN, synthetic_lift(0)[1])
    b.fit(trials)
    b.fit(trials)
    np.testing.assert_array_equal(a.w_s_, b.w_s_)
    assert a.w_v_ == b.w_v_ and b.n_trials_ == a.n_trials_


def test_bad_config_fails_clearly():
    with pytest.raises(ConfigError, match=r"learner\.beta: got -0\.1"):
        registry.build("learner", {"name": "hebbian", "beta": -0.1})
    with pytest.raises(ConfigError, match=r"learner\.n_pvdf: got 0"):
        registry.build("learner", {"name": "hebbian", "n_pvdf": 0})
    with pytest.raises(ConfigError, match=r"learner\.strain_threshold_v: got 0"):
        registry.build("learner", {"name": "hebbian", "strain_threshold_v": 0})
    with pytest.raises(ConfigError, match=r"learner\.strain_threshold_v: got 80"):
        registry.build("learner", {"name": "hebbian", "strain_threshold_v": 80})
    with pytest.raises(ConfigError, match=r"learner\.selection"):
        registry.build("learner", {"name": "hebbian", "selection": "random"})
    with pytest.raises(ConfigError, match=r"learner\.grip_rule"):
        registry.build("learner", {"name": "hebbian", "grip_rule": "fixed"})
    with pytest.raises(ConfigError, match=r"learner\.sign_step_n: got 0"):
        registry.build("learner", {"name": "hebbian", "sign_step_n": 0})


def test_bad_input_fails_clearly():
    volts, vision, _ = synthetic_lift()
    learner = HebbianGraspLearner()
    with pytest.raises(DataError, match="call select_receptors"):
        learner.partial_fit(volts, volts, vision)
    with pytest.raises(DataError, match="no strain gauge's maximum output exceeds strain_threshold_v = 9"):
        HebbianGraspLearner(strain_threshold_v=9.0).select_receptors(volts, IS_STRAIN, vision)
    learner.select_receptors(volts, IS_STRAIN, vision)
    s, p = nodes(volts, np.abs(volts).max(axis=0))
    with pytest.raises(DataError, match=r"expected -1, 0 or \+1 per tick, got 0\.5"):
        learner.partial_fit(s, p, np.full(len(s), 0.5))
    with pytest.raises(DataError, match="expected 0 or 1"):
        learner.partial_fit(s, s, vision)
    with pytest.raises(DataError, match=r"expected shape \(n, 7\)"):
        learner.partial_fit(s[:, :5], p[:, :5], vision)
    # one online step: the same checks on its nodes and states, whatever type they come in
    for bad, message in ((0.5, r"hebbian.step v: expected -1, 0 or \+1 per tick, got 0\.5"),
                         (np.float64(2.0), r"hebbian.step v: expected -1, 0 or \+1 per tick, got 2\.0"),
                         (float("nan"), "hebbian.step v: non-finite value nan"),
                         ("up", "hebbian.step v: expected numbers")):
        with pytest.raises(DataError, match=message):
            learner.step(s[0], p[0], v=bad)
    with pytest.raises(DataError, match=r"hebbian.step m: expected -1, 0 or \+1 per tick, got 3\.0"):
        learner.step(s[0], p[0], m=3)
    with pytest.raises(DataError, match="hebbian PVDF nodes p: expected 0 or 1, got 0.5"):
        learner.step(s[0], np.full_like(p[0], 0.5))
    diverging = HebbianGraspLearner(beta=10.0, alpha=10.0).select_receptors(volts, IS_STRAIN, vision)
    with pytest.raises(DataError, match="diverged"):
        for _ in range(20):
            diverging.partial_fit(s * 50, p, vision)
