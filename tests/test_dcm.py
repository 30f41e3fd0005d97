"""DCM, CoP and LIPM viability bound against independent math (Supplementary Method 3)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.analysis import dcm as D

G = 9.81
HEIGHT = 0.28  # m
OMEGA = np.sqrt(G / HEIGHT)


def simulate_lipm(x0, dx0, cop, omega, duration, dt=1e-3):
    """RK4 integration of Supplementary Eq. 1 in float64; returns t (T,), x (T,2), dx (T,2)."""
    def f(s):
        return np.concatenate([s[2:], omega**2 * (s[:2] - cop)])

    n = int(round(duration / dt))
    s = np.concatenate([x0, dx0]).astype(float)
    out = [s]
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * dt * k1)
        k3 = f(s + 0.5 * dt * k2)
        k4 = f(s + dt * k3)
        s = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(s)
    out = np.array(out)
    return np.arange(n + 1) * dt, out[:, :2], out[:, 2:]


def test_omega0():
    np.testing.assert_allclose(D.lipm_omega0(HEIGHT), np.sqrt(G / HEIGHT), rtol=1e-6)
    np.testing.assert_allclose(D.lipm_omega0(jnp.array([1.0, 4.0]), g=4.0), [2.0, 1.0], rtol=1e-6)


def test_dcm_on_simulated_lipm_matches_eq9_and_eq10():
    x0, dx0, cop = np.array([0.02, -0.01]), np.array([0.3, 0.05]), np.array([0.05, 0.0])
    t, x, dx = simulate_lipm(x0, dx0, cop, OMEGA, duration=0.5)
    xi0 = x0 + dx0 / OMEGA
    xi_sim = np.asarray(D.dcm(x, dx, jnp.full(t.shape, OMEGA)))
    xi_eq9 = np.asarray(D.lipm_dcm_trajectory(xi0, cop, OMEGA, t))
    np.testing.assert_allclose(xi_sim, xi_eq9, rtol=1e-4, atol=1e-5)
    # The DCM diverges from the CoP exponentially: |xi - cop| grows by exp(omega t).
    np.testing.assert_allclose(xi_eq9[-1] - cop, (xi0 - cop) * np.exp(OMEGA * t[-1]), rtol=1e-4)
    x_general = np.asarray(D.lipm_com_trajectory(x0, xi0, OMEGA, t, cop0=cop))
    np.testing.assert_allclose(x_general, x, rtol=1e-4, atol=1e-5)
    # Eq. 10 as printed holds the DCM at xi0, which is wrong when xi0 != cop0.
    x_eq10 = np.asarray(D.lipm_com_trajectory(x0, xi0, OMEGA, t))
    assert np.max(np.abs(x_eq10 - x)) > 0.05


def test_eq10_exact_when_dcm_on_cop():
    x0, cop = np.array([-0.03, 0.02]), np.array([0.04, -0.01])
    dx0 = OMEGA * (cop - x0)  # puts xi0 = cop, the stationary DCM
    t, x, _ = simulate_lipm(x0, dx0, cop, OMEGA, duration=0.8)
    xi0 = np.asarray(D.dcm(x0, dx0, OMEGA))
    np.testing.assert_allclose(xi0, cop, atol=1e-6)
    np.testing.assert_allclose(D.lipm_com_trajectory(x0, xi0, OMEGA, t), x, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(x[-1], cop + (x0 - cop) * np.exp(-OMEGA * t[-1]), atol=1e-6)


def test_step_offset_matches_simulated_step():
    """Eq. 14: the DCM offset after a step of duration T and length L is gamma0 sigma - L."""
    x0, dx0, cop0 = np.array([0.0, 0.0]), np.array([0.4, 0.0]), np.array([0.01, 0.0])
    duration, step = 0.2, np.array([0.12, 0.0])
    _, x, dx = simulate_lipm(x0, dx0, cop0, OMEGA, duration)
    gamma0 = np.asarray(D.dcm_offset(D.dcm(x0, dx0, OMEGA), cop0))
    gamma_t_sim = np.asarray(D.dcm_offset(D.dcm(x[-1], dx[-1], OMEGA), cop0 + step))
    sigma = D.lipm_sigma(OMEGA, duration)
    np.testing.assert_allclose(D.lipm_step_offset(gamma0[0], step[0], sigma), gamma_t_sim[0], rtol=1e-4)


def test_gamma_max_formula_and_viability():
    l_max, t_min = 0.15, 0.1
    gmax = float(D.lipm_gamma_max(l_max, t_min, OMEGA))
    np.testing.assert_allclose(gmax, l_max / (np.exp(OMEGA * t_min) - 1.0), rtol=1e-6)
    assert bool(D.is_viable(gmax, gmax))
    assert bool(D.is_viable(-0.5 * gmax, gmax))
    assert not bool(D.is_viable(gmax * 1.01, gmax))
    # gamma_max is the fixed point of the best step (L_max, sigma_min).
    sigma_min = D.lipm_sigma(OMEGA, t_min)
    np.testing.assert_allclose(D.lipm_step_offset(gmax, l_max, sigma_min), gmax, rtol=1e-5)


def test_geometric_divergence_eq16_to_18():
    l_max, t_min, eps = 0.15, 0.1, 1e-3
    sigma_min = float(np.exp(OMEGA * t_min))
    gmax = float(D.lipm_gamma_max(l_max, t_min, OMEGA))
    gamma = gmax + eps
    # Eq. 18: the best step leaves gamma_max + eps sigma_min.
    np.testing.assert_allclose(D.lipm_step_offset(gamma, l_max, sigma_min), gmax + eps * sigma_min, rtol=1e-5)
    # Any feasible step (L <= L_max, sigma >= sigma_min) does no better.
    lengths = np.linspace(0.0, l_max, 7)[:, None]
    sigmas = sigma_min * np.linspace(1.0, 3.0, 9)[None, :]
    assert np.all(np.asarray(D.lipm_step_offset(gamma, lengths, sigmas)) >= gmax + eps * sigma_min - 1e-6)
    # Repeated best steps: excess grows as eps sigma_min**k, out of the bound and diverging.
    excess = []
    for _ in range(5):
        gamma = float(D.lipm_step_offset(gamma, l_max, sigma_min))
        excess.append(gamma - gmax)
    np.testing.assert_allclose(excess, eps * sigma_min ** np.arange(1, 6), rtol=1e-3)
    assert not bool(D.is_viable(gamma, gmax))
    # Just inside the bound the same step pulls the offset back.
    inside = gmax - eps
    for _ in range(5):
        inside = float(D.lipm_step_offset(inside, l_max, sigma_min))
    assert inside < gmax - eps and bool(D.is_viable(inside, gmax))


def test_cop_hand_made():
    feet = jnp.array([[0.2, 0.1, 0.0], [0.2, -0.1, 0.0], [-0.2, 0.1, 0.0], [-0.2, -0.1, 0.0]])
    cop, valid = D.center_of_pressure(feet, jnp.array([50.0, 0.0, 0.0, 50.0]))
    np.testing.assert_allclose(cop, [0.0, 0.0], atol=1e-7)
    assert bool(valid)
    cop, _ = D.center_of_pressure(feet, jnp.array([30.0, 10.0, 0.0, 0.0]))
    np.testing.assert_allclose(cop, [0.2, (0.1 * 30 - 0.1 * 10) / 40], rtol=1e-6)
    cop, valid = D.center_of_pressure(feet, jnp.zeros(4))
    assert not bool(valid) and np.all(np.isfinite(cop)) and np.all(np.asarray(cop) == 0.0)
    # Negative noise is clipped, and below min_total_force counts as flight.
    cop, valid = D.center_of_pressure(feet, jnp.array([0.5, -3.0, 0.0, 0.0]))
    assert not bool(valid)
    cop, valid = D.center_of_pressure(feet, jnp.array([20.0, -3.0, 0.0, 0.0]))
    np.testing.assert_allclose(cop, feet[0, :2], rtol=1e-6)


def test_cop_batched_under_jit_vmap():
    key = jax.random.PRNGKey(0)
    feet = jax.random.normal(key, (5, 3, 4, 3))
    fz = jnp.abs(jax.random.normal(jax.random.PRNGKey(1), (5, 3, 4))) * 40.0
    fz = fz.at[0, 0].set(0.0)
    cop, valid = jax.jit(jax.vmap(D.center_of_pressure))(feet, fz)
    assert cop.shape == (5, 3, 2) and valid.shape == (5, 3)
    f, p = np.asarray(fz)[1:], np.asarray(feet)[1:, ..., :2]
    expected = np.einsum("abi,abij->abj", f, p) / f.sum(-1)[..., None]
    np.testing.assert_allclose(np.asarray(cop)[1:], expected, rtol=1e-5, atol=1e-6)
    assert not bool(valid[0, 0]) and bool(valid[1:].all())


def test_summarize_dcm_offset():
    offset = np.zeros((4, 3, 2))
    offset[..., 0] = [[0.1, 0.2, 9.0], [0.3, 0.2, 9.0], [5.0, 0.2, 9.0], [0.2, 0.2, 9.0]]
    offset[..., 1] = [[-0.02, 0.01, 1.0], [0.04, -0.01, 1.0], [7.0, 0.01, 1.0], [0.0, -0.01, 1.0]]
    valid = np.ones((4, 3), bool)
    valid[2, 0] = False
    valid[:, 2] = False
    s = D.summarize_dcm_offset(offset, valid)
    np.testing.assert_allclose(s.lateral[:2], [0.02, 0.01], rtol=1e-6)
    np.testing.assert_allclose(s.longitudinal[:2], [0.2, 0.2], rtol=1e-6)
    np.testing.assert_allclose(s.masked_fraction, [0.25, 0.0, 1.0])
    assert np.isnan(s.lateral[2]) and np.isnan(s.longitudinal[2])


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="foot_pos"):
        D.center_of_pressure(jnp.zeros((4, 2)), jnp.zeros(4))
    with pytest.raises(ValueError, match="foot_fz"):
        D.center_of_pressure(jnp.zeros((4, 3)), jnp.zeros(3))
    with pytest.raises(ValueError, match="com_vel_xy"):
        D.dcm(jnp.zeros((5, 2)), jnp.zeros((4, 2)), 1.0)
    with pytest.raises(ValueError, match="com_xy"):
        D.dcm(jnp.zeros((5, 3)), jnp.zeros((5, 3)), 1.0)
    with pytest.raises(ValueError, match=r"\(T, N, 2\)"):
        D.summarize_dcm_offset(jnp.zeros((5, 2)), jnp.ones(5, bool))
    with pytest.raises(ValueError, match="valid"):
        D.summarize_dcm_offset(jnp.zeros((5, 3, 2)), jnp.ones((5, 2), bool))
