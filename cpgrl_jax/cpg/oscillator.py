"""Amplitude-phase oscillators of CPG-RL (main text Eq. 1-2).

Per leg i, with state (r_i, dr_i, theta_i):

    ddr_i    = a * (a / 4 * (mu_i - r_i) - dr_i)
    dtheta_i = omega_i + sum_j r_j * w_ij * sin(theta_j - theta_i - phi_ij)

integrated semi-implicitly (velocity first, then position) with step ``dt``.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cpgrl_jax.cpg import coupling

TWO_PI = 2.0 * np.pi

AUTHORS_TROT_PHASES: tuple[float, float, float, float] = (float(np.pi), 0.0, 0.0, float(np.pi))
"""Reset phases of the authors' gap code (FL, FR, HL, HR): its ``CPG_RL`` starts at the trot row of its phase
matrix, 0 for FR and HL and pi for FL and HR (its arrays are in the order FR, FL, RR, RL)."""


@struct.dataclass
class CPGState:
    """Oscillator state, each field (4,) in leg order FL, FR, HL, HR.

    Attributes:
      r: amplitude (dimensionless, mapped to a stride by pattern formation).
      dr: amplitude rate (1/s).
      theta: phase in [0, 2*pi) (rad).
      dtheta: phase rate of the last integration step (rad/s), kept for observations.
    """

    r: jax.Array
    dr: jax.Array
    theta: jax.Array
    dtheta: jax.Array


@dataclasses.dataclass(frozen=True, kw_only=True)
class CPGParams:
    """Oscillator constants.

    Attributes:
      convergence: a, amplitude convergence factor (1/s); critically damped.
      dt: integration step (s); 1 ms inside the physics loop.
      gait: coupling name from ``coupling.COUPLINGS`` ("none" = uncoupled).
      coupling_strength: w_ij for i != j (1/s per unit amplitude).
      initial_phases: (4,) phases theta at reset (rad, leg order FL, FR, HL, HR); None: the gait's
        phase lags, or uniformly random phases if uncoupled. The authors' gap code starts its
        uncoupled oscillators in a trot, FR and HL at 0, FL and HR at pi (``AUTHORS_TROT_PHASES``).
    """

    convergence: float = 150.0
    dt: float = 0.001
    gait: str = "trot"
    coupling_strength: float = 1.0
    initial_phases: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        if not 0.0 < self.convergence < math.inf:
            raise ValueError(f"convergence must be positive, got {self.convergence}")
        if not 0.0 < self.dt <= 0.01:
            raise ValueError(f"dt must be in (0, 0.01] s, got {self.dt}")
        if not 0.0 <= self.coupling_strength < math.inf:
            raise ValueError(f"coupling strength must be a finite number >= 0, got {self.coupling_strength!r}")
        coupling.coupling_weights(self.gait, self.coupling_strength)  # validates both
        if self.initial_phases is not None:
            phases = tuple(float(v) for v in self.initial_phases)
            if len(phases) != 4 or not all(math.isfinite(v) for v in phases):
                raise ValueError(f"initial_phases must be 4 finite phases (rad), got {self.initial_phases!r}")
            object.__setattr__(self, "initial_phases", phases)

    @property
    def weights(self) -> np.ndarray:
        """(4, 4) coupling weights w_ij."""
        return coupling.coupling_weights(self.gait, self.coupling_strength)

    @property
    def phase_bias(self) -> np.ndarray:
        """(4, 4) phase biases phi_ij (rad)."""
        return coupling.phase_bias_matrix(self.gait)


def derivatives(state: CPGState, mu: jax.Array, omega: jax.Array, params: CPGParams):
    """Returns (ddr, dtheta), each (4,): amplitude acceleration and phase rate.

    Args:
      state: current oscillator state.
      mu: (4,) target amplitudes.
      omega: (4,) intrinsic frequencies (rad/s).
      params: oscillator constants.
    """
    a = params.convergence
    ddr = a * (0.25 * a * (mu - state.r) - state.dr)
    phase_diff = state.theta[None, :] - state.theta[:, None] - params.phase_bias  # [i, j]
    coupling_term = jnp.sum(state.r[None, :] * params.weights * jnp.sin(phase_diff), axis=1)
    return ddr, omega + coupling_term


def step(state: CPGState, mu: jax.Array, omega: jax.Array, params: CPGParams) -> CPGState:
    """One semi-implicit Euler step of length ``params.dt``; theta wrapped to [0, 2*pi)."""
    ddr, dtheta = derivatives(state, mu, omega, params)
    dr = state.dr + params.dt * ddr
    r = state.r + params.dt * dr
    theta = jnp.mod(state.theta + params.dt * dtheta, TWO_PI)
    return CPGState(r=r, dr=dr, theta=theta, dtheta=dtheta)


def integrate(state: CPGState, mu: jax.Array, omega: jax.Array, params: CPGParams, num_steps: int):
    """Integrates ``num_steps`` steps with constant inputs; returns (final state, (T,4) trajectories)."""

    def body(s, _):
        s = step(s, mu, omega, params)
        return s, s

    return jax.lax.scan(body, state, None, length=num_steps)


def initial_state(key: jax.Array, params: CPGParams, r_max: float = 0.1) -> CPGState:
    """Reset state: r ~ U(0, r_max), dr = 0, theta at ``params.initial_phases``, else at the gait's
    phase lags (random if uncoupled)."""
    k_r, k_theta = jax.random.split(key)
    r = jax.random.uniform(k_r, (4,), minval=0.0, maxval=r_max)
    if params.initial_phases is not None:
        theta = jnp.mod(jnp.asarray(params.initial_phases, jnp.float32), TWO_PI)
    elif params.gait == "none":
        theta = jax.random.uniform(k_theta, (4,), minval=0.0, maxval=TWO_PI)
    else:
        theta = jnp.mod(-jnp.asarray(coupling.leg_phase_lags(params.gait)), TWO_PI)
    zeros = jnp.zeros(4)
    return CPGState(r=r, dr=zeros, theta=theta, dtheta=zeros)
