"""Figures of rollouts and analysis results (matplotlib, written to PNG files)."""
