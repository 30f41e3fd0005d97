"""Viability, energy and gait analysis of rollouts: DCM offset, cost of transport, footfall gaits."""
