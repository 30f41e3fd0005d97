"""Gait features and classification on synthetic footfall sequences."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.analysis import gait as G
from cpgrl_jax.robots.spec import LEG_NAMES

DT = 0.002  # s
PERIOD = 250  # samples per stride (0.5 s, 2 Hz)

# Touchdown phase of each leg in cycles, keyed by name so the test does not rely on the leg order.
PATTERNS = {
    "walk": ({"FL": 0.0, "FR": 0.5, "HL": 0.75, "HR": 0.25}, 0.75),
    "trot": ({"FL": 0.0, "FR": 0.5, "HL": 0.5, "HR": 0.0}, 0.5),
    "pace": ({"FL": 0.0, "FR": 0.5, "HL": 0.0, "HR": 0.5}, 0.5),
    "bound": ({"FL": 0.0, "FR": 0.0, "HL": 0.5, "HR": 0.5}, 0.4),
    "pronk": ({"FL": 0.0, "FR": 0.0, "HL": 0.0, "HR": 0.0}, 0.4),
}


def footfalls(phases, duty, n_strides=6, period=PERIOD, shift=0.12):
    """(T, 4) contacts: leg i touches down at samples (k + phase_i + shift) * period."""
    t = np.arange(n_strides * period)[:, None]
    offsets = np.round((np.array([phases[n] for n in LEG_NAMES]) + shift) * period).astype(int)
    return np.mod(t - offsets[None, :], period) < int(round(duty * period))


def label(contacts, **kw):
    return G.GAITS[int(G.classify_gait(jnp.asarray(contacts), DT, **kw))]


@pytest.mark.parametrize("name", sorted(PATTERNS))
def test_each_gait_gets_its_label(name):
    phases, duty = PATTERNS[name]
    assert label(footfalls(phases, duty)) == name


@pytest.mark.parametrize("name", sorted(PATTERNS))
def test_label_robust_to_jitter_within_tolerance(name):
    phases, duty = PATTERNS[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    jittered = {k: v + rng.uniform(-0.06, 0.06) for k, v in phases.items()}
    assert label(footfalls(jittered, duty)) == name


def test_phase_tolerance_matters():
    phases = {"FL": 0.0, "FR": 0.5, "HL": 0.4, "HR": 0.1}  # a loose trot, 0.1 cycle off
    assert label(footfalls(phases, 0.5)) == "trot"
    assert label(footfalls(phases, 0.5), phase_tol=0.05) == "other"
    with pytest.raises(ValueError, match="phase_tol"):
        label(footfalls(phases, 0.5), phase_tol=0.3)


def test_non_gaits_are_other():
    walk_phases, _ = PATTERNS["walk"]
    assert label(footfalls(walk_phases, 0.4)) == "other"  # walk sequence without a walk's duty factor
    assert label(footfalls({"FL": 0.0, "FR": 0.3, "HL": 0.6, "HR": 0.8}, 0.5)) == "other"
    rng = np.random.default_rng(0)
    assert label(rng.random((1500, 4)) < 0.5) == "other"
    blocky = np.repeat(rng.random((60, 4)) < 0.5, 25, axis=0)  # random footfalls of stride-like length
    assert label(blocky) == "other"
    trot_phases, _ = PATTERNS["trot"]
    assert label(footfalls(trot_phases, 0.5, n_strides=1)) == "other"  # no complete stride
    # FL-HR in phase and FL-FR half a cycle apart, but HL not with FR: no trot.
    assert label(footfalls({"FL": 0.0, "FR": 0.5, "HL": 0.0, "HR": 0.0}, 0.5)) == "other"
    assert label(footfalls({"FL": 0.0, "FR": 0.5, "HL": 0.25, "HR": 0.0}, 0.5)) == "other"
    # Front pair in phase and FL-HL half a cycle apart, but the hind pair split: no bound.
    assert label(footfalls({"FL": 0.0, "FR": 0.0, "HL": 0.5, "HR": 0.0}, 0.4)) == "other"


def test_irregular_footfalls_are_other():
    """HL alternating between two phases averages to a trot's 0.5 but is not a regular trot."""
    def alternating(hl_a, hl_b, n_strides=6):
        strides = [
            footfalls({"FL": 0.0, "FR": 0.5, "HL": hl_a if k % 2 else hl_b, "HR": 0.0}, 0.25, 1, shift=0.0)
            for k in range(n_strides)
        ]
        return np.concatenate(strides)

    f = G.gait_features(jnp.asarray(alternating(0.3, 0.7)), DT)
    np.testing.assert_allclose(f.phase[LEG_NAMES.index("HL")], 0.5, atol=0.01)
    np.testing.assert_allclose(f.coherence[LEG_NAMES.index("HL")], np.cos(2 * np.pi * 0.2), atol=0.02)
    assert label(alternating(0.3, 0.7)) == "other"
    assert label(alternating(0.45, 0.55)) == "trot"
    assert label(alternating(0.45, 0.55), min_coherence=0.99) == "other"


def test_features_match_generator():
    phases = {"FL": 0.0, "FR": 0.52, "HL": 0.76, "HR": 0.24}
    contacts = footfalls(phases, 0.7)
    f = G.gait_features(jnp.asarray(contacts), DT)
    np.testing.assert_allclose(f.duty_factor, 0.7, atol=1e-6)
    np.testing.assert_allclose(f.stride_period, PERIOD * DT, rtol=1e-6)
    expected = np.array([phases[n] for n in LEG_NAMES])
    np.testing.assert_allclose(f.phase, expected, atol=1.5 / PERIOD)
    np.testing.assert_allclose(f.coherence, 1.0, atol=1e-5)
    assert int(f.n_strides) == 5


def test_phase_follows_changing_stride_frequency():
    """The trot is still found when the stride period changes from 0.5 s to 0.3 s."""
    phases, duty = PATTERNS["trot"]
    contacts = np.concatenate([footfalls(phases, duty, 3, 250, 0.0), footfalls(phases, duty, 5, 150, 0.0)])
    assert label(contacts) == "trot"
    assert 150 * DT < float(G.stride_period(contacts, DT)) < 250 * DT


def test_touchdowns_by_hand():
    contacts = np.zeros((10, 4), bool)
    contacts[2:5, 0] = True
    contacts[7:, 0] = True
    contacts[:3, 1] = True  # stance at the start is no touchdown
    td = np.asarray(G.touchdown_mask(contacts))
    assert td.shape == (10, 4)
    assert np.flatnonzero(td[:, 0]).tolist() == [2, 7] and not td[:, 1:].any()
    times = np.asarray(G.touchdown_times(contacts, 0.01))
    np.testing.assert_allclose(times[[2, 7], 0], [0.02, 0.07], rtol=1e-6)
    assert np.isnan(times[0, 0]) and np.isnan(times[:, 1]).all()
    np.testing.assert_allclose(G.stride_period(contacts, 0.01), 0.05, rtol=1e-6)
    assert np.isnan(G.stride_period(contacts[:6], 0.01))
    np.testing.assert_allclose(G.duty_factor(contacts), [0.6, 0.3, 0.0, 0.0], rtol=1e-6)


def test_debounce_removes_short_runs_and_keeps_long_ones_exactly():
    leg = np.array([1, 1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1], bool)
    #              stance, a 1-sample drop, stance, flight with 1- and 2-sample blips, stance
    want = np.array([1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1], bool)
    contacts = np.stack([leg, want, ~want, np.ones_like(leg)], axis=1)
    out = np.asarray(G.debounce_contacts(contacts, 1))
    np.testing.assert_array_equal(out[:, 0], want)
    np.testing.assert_array_equal(out[:, 1:], contacts[:, 1:])  # clean sequences are unchanged
    np.testing.assert_array_equal(G.debounce_contacts(contacts, 0), contacts)


def test_flicker_no_longer_breaks_the_label():
    # Real MJX contacts: a foot grazes the ground for one sample in swing and drops out for one
    # sample in stance. Without debouncing the extra touchdowns split FL strides (label "other").
    clean = footfalls(*PATTERNS["trot"])
    rng = np.random.default_rng(0)
    noisy = clean.copy()
    for leg in range(4):
        for t in rng.choice(np.arange(5, clean.shape[0] - 5), size=12, replace=False):
            noisy[t, leg] = ~noisy[t, leg]  # single-sample flips
    assert label(noisy, debounce=0) == "other"
    assert label(noisy) == "trot"
    f = G.gait_features(jnp.asarray(noisy), DT)
    np.testing.assert_allclose(f.coherence, 1.0, atol=1e-3)


def test_all_feet_airborne_fraction():
    np.testing.assert_allclose(G.all_feet_airborne_fraction(footfalls(*PATTERNS["pronk"])), 0.6, atol=1e-6)
    np.testing.assert_allclose(G.all_feet_airborne_fraction(footfalls(*PATTERNS["trot"])), 0.0, atol=1e-6)
    bound_phases, _ = PATTERNS["bound"]
    # Front pair in stance for 0.4 cycle, hind pair from 0.5 to 0.9: flight 0.1 + 0.1 of a cycle.
    np.testing.assert_allclose(G.all_feet_airborne_fraction(footfalls(bound_phases, 0.4)), 0.2, atol=1e-6)


def test_jit_and_vmap_over_episodes():
    names = sorted(PATTERNS)
    batch = jnp.asarray(np.stack([footfalls(*PATTERNS[n]) for n in names]))
    classify = jax.jit(jax.vmap(functools.partial(G.classify_gait, dt=DT)))
    assert [G.GAITS[int(c)] for c in classify(batch)] == names
    feats = jax.vmap(G.gait_features, in_axes=(0, None))(batch, DT)
    assert feats.phase.shape == (len(names), 4)


def test_windows_and_transitions_trot_to_pronk():
    trot = footfalls(*PATTERNS["trot"], n_strides=6)  # 3 s
    pronk = footfalls(*PATTERNS["pronk"], n_strides=6)  # 3 s
    contacts = np.concatenate([trot, pronk])
    classes, t_center = G.classify_windows(contacts, DT, window_s=1.5)
    assert [G.GAITS[int(c)] for c in classes] == ["trot", "trot", "pronk", "pronk"]
    np.testing.assert_allclose(t_center, (np.arange(4) * 750 + 374.5) * DT, rtol=1e-6)
    idx = G.transitions(classes)
    assert idx.tolist() == [2]
    assert (G.GAITS[int(classes[idx[0] - 1])], G.GAITS[int(classes[idx[0]])]) == ("trot", "pronk")
    assert np.asarray(G.transition_mask(classes)).tolist() == [False, False, True, False]
    # Overlapping windows: the change is found inside [2.25 s, 3.75 s].
    classes, t_center = G.classify_windows(contacts, DT, window_s=1.5, hop_s=0.25)
    first, last = G.transitions(classes)[[0, -1]]
    assert G.GAITS[int(classes[0])] == "trot" and G.GAITS[int(classes[-1])] == "pronk"
    assert 2.25 <= t_center[first] and t_center[last] <= 3.75
    assert G.transitions(np.array([1, 1, 1])).size == 0


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        G.classify_gait(np.zeros((100, 3), bool), DT)
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        G.duty_factor(np.zeros(100, bool))
    with pytest.raises(ValueError, match="dt"):
        G.stride_period(np.zeros((100, 4), bool), 0.0)
    with pytest.raises(ValueError, match="window_s"):
        G.classify_windows(np.zeros((100, 4), bool), DT, window_s=1.0)
    with pytest.raises(ValueError, match="1-D"):
        G.transitions(np.zeros((3, 2), int))
    with pytest.raises(ValueError, match="debounce"):
        G.classify_gait(np.zeros((100, 4), bool), DT, debounce=-1)


def test_circular_mean_by_hand():
    # 0.9 and 0.1 cycles average to 0 across the wrap, resultant cos(0.1 * 2 pi).
    mean, r = G.circular_mean(jnp.array([0.9, 0.1]))
    assert float(mean) == pytest.approx(0.0, abs=1e-6) or float(mean) == pytest.approx(1.0, abs=1e-6)
    assert float(r) == pytest.approx(np.cos(0.2 * np.pi), abs=1e-6)
    # Opposite phases cancel; weights pick one of them; a zero weight sum gives 0, 0.
    assert float(G.circular_mean(jnp.array([0.25, 0.75]))[1]) == pytest.approx(0.0, abs=1e-6)
    mean, r = G.circular_mean(jnp.array([0.25, 0.75]), jnp.array([False, True]))
    assert (float(mean), float(r)) == pytest.approx((0.75, 1.0), abs=1e-6)
    assert [float(x) for x in G.circular_mean(jnp.array([0.3]), jnp.array([0.0]))] == [0.0, 0.0]
    # Over an axis, with integer phase offsets (whole cycles) making no difference.
    phases = jnp.array([[0.2, 0.5], [1.2, -0.5], [2.2, 0.5]])
    mean, r = G.circular_mean(phases, axis=0)
    np.testing.assert_allclose(np.asarray(mean), [0.2, 0.5], atol=1e-5)
    np.testing.assert_allclose(np.asarray(r), [1.0, 1.0], atol=1e-5)


# ----------------------------------------------------------------------------- gait from CPG phases
PHASE_DT = 0.01  # s, the policy rate


def cpg_phases(lags, n=60, freq=2.0, noise=0.15, seed=0):
    """(n, 4) phases (rad, wrapped): leg i runs lags[i] cycles behind FL at ``freq`` Hz, a random common phase,
    Gaussian phase noise of ``noise`` rad per leg and sample."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] * PHASE_DT
    behind = 2 * np.pi * np.array([lags[name] for name in LEG_NAMES])
    theta = rng.uniform(0, 2 * np.pi) + 2 * np.pi * freq * t - behind + rng.normal(0.0, noise, (n, 4))
    return np.mod(theta, 2 * np.pi)


def phase_label(theta, **kw):
    return G.GAITS[int(G.classify_phases(theta, G.PhaseGaitConfig(**kw)).gait)]


@pytest.mark.parametrize("name", sorted(PATTERNS))
def test_each_gait_of_phases_gets_its_label(name):
    lags, _ = PATTERNS[name]  # a gait's touchdown phases after FL are its oscillators' lags behind FL
    for seed in range(4):
        out = G.classify_phases(cpg_phases(lags, seed=seed))
        assert G.GAITS[int(out.gait)] == name, seed
        d = np.mod(np.asarray(out.lag) - [lags[n] for n in LEG_NAMES] + 0.5, 1.0) - 0.5
        np.testing.assert_allclose(d, 0.0, atol=0.03)
        # Two legs' independent noise of 0.15 rad: locking exp(-2 * 0.15**2 / 2) = 0.978 for the legs after FL.
        np.testing.assert_allclose(np.asarray(out.locking)[1:], np.exp(-0.15**2), atol=0.02)


def test_phase_lags_follow_the_coupling_sign_convention():
    """Coupled oscillators from random phases lock leg i ``lag_i`` BEHIND FL; the classifier names that gait."""
    from cpgrl_jax.cpg import CPGParams, CPGState, integrate

    for name in sorted(PATTERNS):
        theta0 = jax.random.uniform(jax.random.PRNGKey(len(name)), (4,), maxval=2 * np.pi)
        start = CPGState(r=jnp.full(4, 1.5), dr=jnp.zeros(4), theta=theta0, dtheta=jnp.zeros(4))
        params = CPGParams(gait=name, coupling_strength=5.0)
        _, traj = integrate(start, jnp.full(4, 1.5), jnp.full(4, 2 * np.pi * 2.0), params, 3000)
        theta = traj.theta[-500::10]  # the last 0.5 s at 100 Hz
        assert phase_label(theta) == name


def test_drifting_phases_are_other_with_the_dirichlet_locking():
    n, freqs = 80, np.array([2.0, 2.9, 3.7, 1.3])  # Hz: no fixed phase difference
    t = np.arange(n)[:, None] * PHASE_DT
    theta = np.mod(2 * np.pi * freqs * t, 2 * np.pi)
    out = G.classify_phases(theta)
    assert G.GAITS[int(out.gait)] == "other"
    # |mean_t exp(i 2 pi df t)| over n samples: |sin(pi df n dt) / (n sin(pi df dt))|.
    df = freqs - freqs[0]
    expected = np.ones(4)
    expected[1:] = np.abs(np.sin(np.pi * df[1:] * n * PHASE_DT) / (n * np.sin(np.pi * df[1:] * PHASE_DT)))
    np.testing.assert_allclose(np.asarray(out.locking), expected, atol=1e-4)


def test_phase_tolerance_and_locking_thresholds():
    loose = {"FL": 0.0, "FR": 0.5, "HL": 0.39, "HR": 0.0}  # a trot with HL 0.11 cycles off
    assert phase_label(cpg_phases(loose, noise=0.0)) == "other"
    assert phase_label(cpg_phases(loose, noise=0.0), phase_tol=0.125) == "trot"
    noisy = cpg_phases(PATTERNS["trot"][0], noise=0.7)  # locking exp(-0.49) = 0.61 < 0.8
    assert phase_label(noisy) == "other"
    assert phase_label(noisy, min_locking=0.4) == "trot"
    with pytest.raises(ValueError, match="phase_tol"):
        G.PhaseGaitConfig(phase_tol=0.2)  # walk and trot would both be within it
    with pytest.raises(ValueError, match="min_locking"):
        G.PhaseGaitConfig(min_locking=1.5)
    with pytest.raises(ValueError, match=r"\(\.\.\., T, 4\)"):
        G.classify_phases(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="T >= 2"):
        G.classify_phases(np.zeros((1, 4)))


def test_classify_phases_over_windows_and_episodes():
    names = sorted(PATTERNS)
    windows = np.stack([cpg_phases(PATTERNS[n][0], seed=k) for k, n in enumerate(names)])  # (5, T, 4)
    batch = np.stack([windows, windows[::-1]])  # (2, 5, T, 4)
    out = G.classify_phases(batch)
    assert out.lag.shape == (2, 5, 4) and out.locking.shape == (2, 5, 4) and out.gait.shape == (2, 5)
    assert [[G.GAITS[int(c)] for c in row] for row in out.gait] == [names, names[::-1]]


# ----------------------------------------------------------------------------- flight events
def test_flight_events_keep_only_flights_of_at_least_50_ms():
    dt = 0.01  # 100 Hz
    contacts = np.ones((100, 4), bool)
    contacts[10:13] = False  # a 30 ms flight
    contacts[40:48] = False  # an 80 ms flight
    contacts[70:80, :3] = False  # HR stays down: no flight
    np.testing.assert_allclose(G.flight_events(contacts, dt), [[0.40, 0.48]], atol=1e-9)
    mask = np.asarray(G.flight_mask(contacts, dt))
    assert mask.shape == (100,) and np.flatnonzero(mask).tolist() == list(range(40, 48))
    np.testing.assert_allclose(G.flight_events(contacts, dt, min_duration=0.03), [[0.10, 0.13], [0.40, 0.48]],
                               atol=1e-9)
    np.testing.assert_allclose(G.flight_events(contacts, dt, min_duration=0.08), [[0.40, 0.48]], atol=1e-9)
    assert G.flight_events(contacts, dt, min_duration=0.09).shape == (0, 2)
    contacts[95:] = False  # a flight cut by the end counts with its 50 ms inside
    np.testing.assert_allclose(G.flight_events(contacts, dt)[-1], [0.95, 1.0], atol=1e-9)


def test_flight_events_of_gaits():
    """A pronk of duty 0.4 touching down at samples 30 + 250 k flies from 130 + 250 k to 280 + 250 k (0.3 s);
    the flights cut by the sequence's ends count with their parts inside; a trot never has all four feet up."""
    pronk, trot = footfalls(*PATTERNS["pronk"]), footfalls(*PATTERNS["trot"])
    starts = np.r_[0, 130 + 250 * np.arange(6)]
    ends = np.r_[30, 280 + 250 * np.arange(5), 6 * PERIOD]
    np.testing.assert_allclose(G.flight_events(pronk, DT), np.stack([starts, ends], axis=1) * DT, atol=1e-9)
    assert G.flight_events(trot, DT).shape == (0, 2)


def test_flight_bad_arguments_raise():
    with pytest.raises(ValueError, match="min_duration"):
        G.flight_mask(np.ones((10, 4), bool), 0.01, min_duration=-0.05)
    with pytest.raises(ValueError, match="min_duration"):
        G.flight_events(np.ones((10, 4), bool), 0.01, min_duration=0.0)
    with pytest.raises(ValueError, match="dt"):
        G.flight_mask(np.ones((10, 4), bool), -0.01)
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        G.flight_mask(np.ones((10, 2), bool), 0.01)


# ----------------------------------------------------------------------------- footfall windows of gap_gaits
def test_footfall_windows_of_each_gait_at_a_window_length_and_debounce():
    """Windows of 2.4 strides with 3-sample flicker: debounce 2 (runs up to 4 samples removed) recovers each gait,
    the default debounce 1 (up to 2 samples) does not."""
    from cpgrl_jax.analysis import gaps

    names = sorted(PATTERNS)
    contact = np.stack([footfalls(*PATTERNS[n]) for n in names], axis=1)  # (T, 5, 4)
    rng = np.random.default_rng(1)
    for episode in range(len(names)):
        for leg in range(4):
            for t0 in rng.choice(np.arange(10, contact.shape[0] - 10), size=8, replace=False):
                contact[t0:t0 + 3, episode, leg] = ~contact[t0, episode, leg]
    window = int(2.4 * PERIOD)
    starts = np.tile([0, 700], (len(names), 1))  # (N, K) first samples
    for debounce, expected in ((2, [[n, n] for n in names]), (G.DEBOUNCE, [["other", "other"]] * len(names))):
        features = gaps.window_features(jnp.asarray(contact), jnp.asarray(starts), window, DT, debounce)
        assert features.n_strides.shape == (len(names), 2)
        assert [[G.GAITS[int(c)] for c in row] for row in gaps.classes_of(features)] == expected, debounce
    with pytest.raises(ValueError, match="debounce"):
        gaps.GapGaitConfig(debounce=-1)
    with pytest.raises(ValueError, match="min_flight_s"):
        gaps.GapGaitConfig(min_flight_s=0.0)
