"""Central Pattern Generator: oscillators, coupling, action rescaling, pattern formation."""

from cpgrl_jax.cpg.coupling import COUPLINGS, GAIT_OFFSETS, coupling_weights, leg_phase_lags, phase_bias_matrix
from cpgrl_jax.cpg.oscillator import CPGParams, CPGState, initial_state, integrate, step
from cpgrl_jax.cpg.pattern import ActionRanges, PatternParams, foot_targets, rescale, split_action

__all__ = [
    "COUPLINGS", "GAIT_OFFSETS", "ActionRanges", "CPGParams", "CPGState", "PatternParams", "coupling_weights",
    "foot_targets", "initial_state", "integrate", "leg_phase_lags", "phase_bias_matrix", "rescale",
    "split_action", "step",
]
