"""Shared test setup: JAX persistent compilation cache and one compiled flat and gap env per session."""

import os
import pathlib

# Tests run tiny batches, so XLA's compile time is most of their time: compile with the CPU backend's
# optimisation level 0 (on a 2-core CPU the flat env's vmapped step compiled in 11.0 s instead of 19.6 s and
# ran 3x slower). Set before jax creates its backend; subprocesses started by tests inherit it.
# A user's own --xla_backend_optimization_level in XLA_FLAGS wins.
_FAST_COMPILE = "--xla_backend_optimization_level=0"
if "--xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {_FAST_COMPILE}".strip()

import ctypes  # noqa: E402
import gc  # noqa: E402
import logging  # noqa: E402

import jax  # noqa: E402  (after XLA_FLAGS)
import pytest  # noqa: E402

_CACHE = pathlib.Path(os.environ.get("CPGRL_JAX_CACHE", pathlib.Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


@pytest.fixture(autouse=True)
def _scripts_keep_the_tests_jax_cache(monkeypatch):
    """Scripts' main() calls experiments.common.setup(), which points JAX at $CPGRL_JAX_CACHE: keep the tests' cache."""
    monkeypatch.setenv("CPGRL_JAX_CACHE", jax.config.jax_compilation_cache_dir)


def _glibc():
    """glibc (for ``malloc_trim``), None elsewhere (macOS, musl)."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        return libc if hasattr(libc, "malloc_trim") else None
    except OSError:
        return None


_LIBC = _glibc()


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_programs():
    """Drops every compiled program after each test module (they load back from the persistent cache) and hands
    the freed heap back to the system.

    A worker of CI's ``-n 2`` runs about 250 tests; the XLA executables of all of them stayed in its jit
    caches, each worker grew past 3.5 GB by 15% of the suite and two workers were killed near the end of it
    on the 24 GB machine ("node down: Not properly terminated"). Clearing the caches alone frees little
    resident memory: glibc keeps the freed heap (compiling and dropping a flat env's reset and step left a
    process at 1032 MB; ``malloc_trim`` took it to 427 MB).
    """
    yield
    from cpgrl_jax.analysis import push  # pylint: disable=import-outside-toplevel

    push.clear_compiled()
    jax.clear_caches()
    gc.collect()
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


@pytest.fixture(autouse=True)
def _trim_heap():
    """Hands the heap a test freed (e.g. compilation's temporaries) back to the system."""
    yield
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


@pytest.fixture(autouse=True)
def _restore_root_logging():
    """The scripts' ``common.setup`` points the root logger at the stderr of the test that ran them (pytest's
    capture, closed after it); later tests would print "Logging error" tracebacks. Restore the handlers after each."""
    handlers, level = logging.root.handlers[:], logging.root.level
    yield
    logging.root.handlers[:] = handlers
    logging.root.setLevel(level)


@pytest.fixture(scope="session")
def flat_env():
    """A Go1 trot flat env and its jitted, vmapped reset/step (compiled once per session)."""
    from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig

    env = FlatEnv(FlatEnvConfig())
    return env, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))


@pytest.fixture(scope="session")
def tiny_policy_path(tmp_path_factory):
    """An untrained flat-env PPO policy (32x32 MLPs) saved as a checkpoint that ``load_policy`` reads.

    Made by initialising brax's PPO networks and saving them (no training, no env compile), so
    study scripts can be smoke-tested with ``--walk_policy/--trot_policy`` in seconds.
    """
    import jax.numpy as jnp
    from brax.training.acme import running_statistics, specs

    from cpgrl_jax.observations import PROPRIO_SIZE
    from cpgrl_jax.training import checkpoint as ckpt
    from cpgrl_jax.training import policy as policy_lib
    from cpgrl_jax.training import presets

    obs_size, action_size = PROPRIO_SIZE + 8 + 1, 8  # flat env: proprioception, last action, command
    cfg = presets.scale_to_num_envs("isaacgym", 8, num_timesteps=192, num_evals=2, num_eval_envs=8,
                                    episode_length=100, policy_hidden_layer_sizes=(32, 32),
                                    value_hidden_layer_sizes=(32, 32))
    meta = ckpt.CheckpointMetadata(step=0, wall_time_s=0.0, observation_size=(obs_size,), action_size=action_size,
                                   ppo_config=cfg.to_dict(), env_name="flat",
                                   env_config={"robot": "go1", "cpg": {"gait": "trot"}})
    network = policy_lib.make_ppo_network(meta)
    k_policy, k_value = jax.random.split(jax.random.PRNGKey(0))
    params = (running_statistics.init_state(specs.Array((obs_size,), jnp.float32)),
              network.policy_network.init(k_policy), network.value_network.init(k_value))
    return ckpt.save_checkpoint(tmp_path_factory.mktemp("tiny_policy") / "policy", params, meta)


@pytest.fixture(scope="session")
def gap_env():
    """A Go1 gap env (features observation, curriculum from scale 0.5) and its jitted, vmapped reset/step."""
    from cpgrl_jax.envs.gap import GapCurriculumConfig, GapEnv, GapEnvConfig

    env = GapEnv(GapEnvConfig(observation="features", curriculum=GapCurriculumConfig(initial_scale=0.5)))
    return env, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))
