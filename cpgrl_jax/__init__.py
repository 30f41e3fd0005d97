"""cpgrl-jax: CPG-RL quadruped locomotion in JAX + MuJoCo MJX, trained with Brax PPO."""

__version__ = "0.1.0"
