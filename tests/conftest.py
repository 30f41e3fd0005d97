"""Shared test setup: JAX persistent compilation cache and one compiled flat env per session."""

import os
import pathlib

import jax
import pytest

_CACHE = pathlib.Path(os.environ.get("CPGRL_JAX_CACHE", pathlib.Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


@pytest.fixture(scope="session")
def flat_env():
    """A Go1 trot flat env and its jitted, vmapped reset/step (compiled once per session)."""
    from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig

    env = FlatEnv(FlatEnvConfig())
    return env, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))
