"""Divergent Component of Motion (DCM), centre of pressure and the LIPM viability bound.

Supplementary Method 3 of the study. Every function is a pure ``jax.numpy`` array function that
works under ``jax.jit`` and ``jax.vmap``; leading ``...`` axes (time, episodes) broadcast.

Conventions: horizontal vectors are ``(..., 2)`` arrays ``(x, y)`` in metres with ``x`` the
locomotion (longitudinal) direction and ``y`` lateral, so rollouts should be expressed in a
heading-aligned frame before calling :func:`summarize_dcm_offset`.

LIPM (Supplementary Eq. 1): ``ddx = omega0**2 * (x - cop)``. With a fixed CoP its exact solution
is given by :func:`lipm_dcm_trajectory` (Eq. 9) and :func:`lipm_com_trajectory` (Eq. 10, which
the paper writes for a DCM held at ``xi0``; see that function for the general case).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

GRAVITY = 9.81
"""Standard gravity (m/s^2)."""


def _check_last_dim(name: str, x: jnp.ndarray, size: int) -> None:
    if x.ndim < 1 or x.shape[-1] != size:
        raise ValueError(f"{name} must have a last axis of size {size}, got shape {x.shape}")


def lipm_omega0(com_height, g: float = GRAVITY) -> jnp.ndarray:
    """LIPM natural frequency ``omega0 = sqrt(g / dz)``.

    Args:
      com_height: (...) CoM height above the ground under it, dz (m); must be positive.
      g: gravitational acceleration (m/s^2).

    Returns:
      (...) natural frequency (1/s).
    """
    if g <= 0.0:
        raise ValueError(f"g must be positive, got {g}")
    return jnp.sqrt(g / jnp.asarray(com_height))


def dcm(com_xy, com_vel_xy, omega0) -> jnp.ndarray:
    """DCM ``xi = x + dx / omega0`` (Supplementary Eq. 2).

    Args:
      com_xy: (..., 2) horizontal CoM position (m).
      com_vel_xy: (..., 2) horizontal CoM velocity (m/s).
      omega0: (...) or scalar LIPM natural frequency (1/s).

    Returns:
      (..., 2) DCM position (m).
    """
    com_xy, com_vel_xy = jnp.asarray(com_xy), jnp.asarray(com_vel_xy)
    _check_last_dim("com_xy", com_xy, 2)
    if com_vel_xy.shape != com_xy.shape:
        raise ValueError(f"com_vel_xy shape {com_vel_xy.shape} must equal com_xy shape {com_xy.shape}")
    return com_xy + com_vel_xy / jnp.asarray(omega0)[..., None]


def center_of_pressure(foot_pos, foot_fz, min_total_force: float = 1.0):
    """CoP on flat ground: contact-force-weighted mean of the foot contact points.

    ``cop = sum_i Fz_i p_i / sum_i Fz_i`` over the four feet. Negative normal forces (numerical
    noise) are clipped to zero. Samples whose total normal force is below ``min_total_force``
    (flight phases) have no CoP: they are flagged invalid and their CoP is set to zeros (never NaN),
    so mask them with ``valid`` downstream.

    Args:
      foot_pos: (..., 4, 3) foot contact points in the world frame (m); only x, y are used.
      foot_fz: (..., 4) normal contact force of each foot (N).
      min_total_force: total normal force below which a sample counts as flight (N).

    Returns:
      cop: (..., 2) horizontal CoP (m), zeros where invalid.
      valid: (...) bool, True where at least ``min_total_force`` of contact force acts.
    """
    foot_pos, foot_fz = jnp.asarray(foot_pos), jnp.asarray(foot_fz)
    if foot_pos.ndim < 2 or foot_pos.shape[-2:] != (4, 3):
        raise ValueError(f"foot_pos must have shape (..., 4, 3), got {foot_pos.shape}")
    if foot_fz.shape != foot_pos.shape[:-1]:
        raise ValueError(f"foot_fz must have shape {foot_pos.shape[:-1]} (..., 4), got {foot_fz.shape}")
    if min_total_force <= 0.0:
        raise ValueError(f"min_total_force must be positive, got {min_total_force}")
    fz = jnp.maximum(foot_fz, 0.0)
    total = jnp.sum(fz, axis=-1)
    valid = total >= min_total_force
    safe_total = jnp.where(valid, total, 1.0)
    cop = jnp.sum(fz[..., None] * foot_pos[..., :2], axis=-2) / safe_total[..., None]
    return jnp.where(valid[..., None], cop, 0.0), valid


def dcm_offset(dcm_xy, cop_xy) -> jnp.ndarray:
    """DCM offset ``gamma = xi - cop``.

    Args:
      dcm_xy: (..., 2) DCM position (m).
      cop_xy: (..., 2) CoP position (m).

    Returns:
      (..., 2) DCM offset (m): component 0 longitudinal, 1 lateral.
    """
    dcm_xy, cop_xy = jnp.asarray(dcm_xy), jnp.asarray(cop_xy)
    _check_last_dim("dcm_xy", dcm_xy, 2)
    _check_last_dim("cop_xy", cop_xy, 2)
    return dcm_xy - cop_xy


class DcmOffsetSummary(NamedTuple):
    """Per-episode DCM offset statistics over the valid (non-flight) samples.

    Attributes:
      lateral: (N,) mean |gamma_y| (m).
      longitudinal: (N,) mean gamma_x, signed (m).
      masked_fraction: (N,) fraction of samples masked out as flight (0..1).
    """

    lateral: jnp.ndarray
    longitudinal: jnp.ndarray
    masked_fraction: jnp.ndarray


def summarize_dcm_offset(offset, valid) -> DcmOffsetSummary:
    """Mean lateral and longitudinal DCM offset per episode, ignoring flight samples.

    Args:
      offset: (T, N, 2) DCM offset over T time steps of N episodes (m).
      valid: (T, N) bool, False where the CoP is undefined (flight) or the sample is to be ignored.

    Returns:
      DcmOffsetSummary with (N,) fields; an episode without any valid sample gets NaN means.
    """
    offset, valid = jnp.asarray(offset), jnp.asarray(valid, dtype=bool)
    if offset.ndim != 3 or offset.shape[-1] != 2:
        raise ValueError(f"offset must have shape (T, N, 2), got {offset.shape}")
    if valid.shape != offset.shape[:2]:
        raise ValueError(f"valid must have shape {offset.shape[:2]} (T, N), got {valid.shape}")
    w = valid.astype(offset.dtype)
    count = jnp.sum(w, axis=0)
    safe = jnp.where(count > 0, count, 1.0)
    lateral = jnp.sum(w * jnp.abs(offset[..., 1]), axis=0) / safe
    longitudinal = jnp.sum(w * offset[..., 0], axis=0) / safe
    nan = jnp.asarray(jnp.nan, offset.dtype)
    return DcmOffsetSummary(
        lateral=jnp.where(count > 0, lateral, nan),
        longitudinal=jnp.where(count > 0, longitudinal, nan),
        masked_fraction=1.0 - count / offset.shape[0],
    )


def lipm_sigma(omega0, step_duration) -> jnp.ndarray:
    """Step-duration factor ``sigma = exp(omega0 * T)``.

    Args:
      omega0: (...) LIPM natural frequency (1/s).
      step_duration: (...) step duration T (s).

    Returns:
      (...) sigma (dimensionless, >= 1 for T >= 0).
    """
    return jnp.exp(jnp.asarray(omega0) * jnp.asarray(step_duration))


def lipm_gamma_max(l_max, t_min, omega0) -> jnp.ndarray:
    """Largest viable DCM offset ``gamma_max = L_max / (sigma_min - 1)`` (Supplementary Eq. 15).

    Args:
      l_max: (...) maximum step length L_max (m).
      t_min: (...) fastest step duration T_min (s), positive.
      omega0: (...) LIPM natural frequency (1/s), positive.

    Returns:
      (...) gamma_max (m), with ``sigma_min = exp(omega0 * T_min)``.
    """
    return jnp.asarray(l_max) / (lipm_sigma(omega0, t_min) - 1.0)


def is_viable(gamma, gamma_max) -> jnp.ndarray:
    """Whether a DCM offset lies inside the LIPM viability bound, ``|gamma| <= gamma_max``.

    The bound is derived for forward steps; backward steps are symmetric, hence the absolute value.

    Args:
      gamma: (...) DCM offset along the stepping direction (m).
      gamma_max: (...) bound from :func:`lipm_gamma_max` (m).

    Returns:
      (...) bool.
    """
    return jnp.abs(jnp.asarray(gamma)) <= jnp.asarray(gamma_max)


def lipm_step_offset(gamma0, l_step, sigma) -> jnp.ndarray:
    """DCM offset at the end of a step, ``gamma_T = gamma0 * sigma - L_step`` (Supplementary Eq. 14).

    Args:
      gamma0: (...) DCM offset at the start of the step (m).
      l_step: (...) step length L_step = cop_T - cop_0 (m).
      sigma: (...) step-duration factor exp(omega0 * T), see :func:`lipm_sigma`.

    Returns:
      (...) DCM offset relative to the new CoP (m).
    """
    return jnp.asarray(gamma0) * jnp.asarray(sigma) - jnp.asarray(l_step)


def lipm_dcm_trajectory(xi0, cop0, omega0, t) -> jnp.ndarray:
    """DCM under a fixed CoP, ``xi(t) = (xi0 - cop0) exp(omega0 t) + cop0`` (Supplementary Eq. 9).

    Args:
      xi0: (..., 2) initial DCM (m).
      cop0: (..., 2) fixed CoP (m).
      omega0: scalar or (...) natural frequency broadcastable with ``t`` (1/s).
      t: (...) times since the start (s); the output is ``t.shape + (2,)`` broadcast with xi0,
        e.g. t (T,) and xi0 (2,) give (T, 2).

    Returns:
      DCM positions (..., 2) (m).
    """
    xi0, cop0 = jnp.asarray(xi0), jnp.asarray(cop0)
    _check_last_dim("xi0", xi0, 2)
    _check_last_dim("cop0", cop0, 2)
    growth = jnp.exp(jnp.asarray(omega0) * jnp.asarray(t))[..., None]
    return (xi0 - cop0) * growth + cop0


def lipm_com_trajectory(x0, xi0, omega0, t, cop0=None) -> jnp.ndarray:
    """CoM of the LIPM under a fixed CoP (Supplementary Eq. 10 and its general form).

    Supplementary Eq. 10, ``x(t) = (x0 - xi0) exp(-omega0 t) + xi0``, integrates
    ``dx = omega0 (xi - x)`` with the DCM held at ``xi0``; that is exact only when the DCM stays
    put, i.e. when ``xi0 == cop0``. With ``cop0`` given, the exact solution of Supplementary Eq. 1 is
    returned instead::

        x(t) = cop0 + (xi0 - cop0)/2 * exp(omega0 t) + (x0 - (xi0 + cop0)/2) * exp(-omega0 t),

    which reduces to Eq. 10 for ``cop0 = xi0`` (the default).

    Args:
      x0: (..., 2) initial CoM (m).
      xi0: (..., 2) initial DCM (m).
      omega0: scalar or (...) natural frequency broadcastable with ``t`` (1/s).
      t: (...) times since the start (s); broadcast as in :func:`lipm_dcm_trajectory`.
      cop0: optional (..., 2) fixed CoP (m); None means ``cop0 = xi0`` (Eq. 10 as printed).

    Returns:
      CoM positions (..., 2) (m).
    """
    x0, xi0 = jnp.asarray(x0), jnp.asarray(xi0)
    _check_last_dim("x0", x0, 2)
    _check_last_dim("xi0", xi0, 2)
    cop0 = xi0 if cop0 is None else jnp.asarray(cop0)
    _check_last_dim("cop0", cop0, 2)
    wt = (jnp.asarray(omega0) * jnp.asarray(t))[..., None]
    return cop0 + 0.5 * (xi0 - cop0) * jnp.exp(wt) + (x0 - 0.5 * (xi0 + cop0)) * jnp.exp(-wt)
