"""Inter-limb phase coupling (Supplementary Eq. 19).

Offsets (A, B, C) are the phase lags of FR, HL, HR behind FL (rad). The bias matrix is

    Phi = [[0, -A, -B, -C], [A, 0, A-B, A-C], [B, B-A, 0, B-C], [C, C-A, C-B, 0]],

i.e. ``Phi[i, j] = off_i - off_j``. In the oscillator's coupling term
``sin(theta_j - theta_i - Phi[i, j])`` the phases lock at ``theta_i = theta_FL - off_i``:
leg i lags FL by ``off_i``. The walk offsets then give the lateral sequence FL, HR, FR, HL.
"""

from __future__ import annotations

import numpy as np

GAIT_OFFSETS: dict[str, tuple[float, float, float]] = {
    "trot": (np.pi, np.pi, 0.0),
    "pace": (np.pi, 0.0, np.pi),
    "bound": (0.0, np.pi, np.pi),
    "pronk": (0.0, 0.0, 0.0),
    "walk": (np.pi, 1.5 * np.pi, 0.5 * np.pi),
}
"""Phase lags (A, B, C) of FR, HL, HR behind FL for each coupled gait (rad)."""

COUPLINGS: tuple[str, ...] = (*GAIT_OFFSETS, "none")
"""Valid coupling names: the coupled gaits and "none" (independent oscillators)."""


def _check(gait: str) -> None:
    if gait not in COUPLINGS:
        raise ValueError(f"unknown gait/coupling {gait!r}; choose one of {list(COUPLINGS)}")


def leg_phase_lags(gait: str) -> np.ndarray:
    """(4,) phase lag of each leg behind FL (rad); zeros for "none"."""
    _check(gait)
    return np.array((0.0, *GAIT_OFFSETS.get(gait, (0.0, 0.0, 0.0))), dtype=np.float32)


def phase_bias_matrix(gait: str) -> np.ndarray:
    """(4, 4) phase-bias matrix Phi of Supplementary Eq. 19 (rad); zeros for "none"."""
    off = leg_phase_lags(gait)
    return (off[:, None] - off[None, :]).astype(np.float32)


def coupling_weights(gait: str, strength: float = 1.0) -> np.ndarray:
    """(4, 4) coupling weights w_ij: ``strength`` off the diagonal, all zero for "none"."""
    _check(gait)
    if strength < 0.0:
        raise ValueError(f"coupling strength must be >= 0, got {strength}")
    w = strength * (1.0 - np.eye(4, dtype=np.float32))
    return np.zeros((4, 4), np.float32) if gait == "none" else w
