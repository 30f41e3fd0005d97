"""Run by .ci/run inside a fresh venv, outside the repository, with the built wheel installed (not editable):
the package, its MJCF and its shipped policies come from site-packages, and an env steps."""

import pathlib
import sys

import jax

import cpgrl_jax
from cpgrl_jax import envs, pretrained, setups
from cpgrl_jax.training import mlp_policy
from cpgrl_jax.robots.spec import MJCF_DIR

package = pathlib.Path(cpgrl_jax.__file__).resolve().parent
repo = pathlib.Path(sys.argv[1]).resolve()
assert repo not in package.parents, f"cpgrl_jax imported from the checkout {package}, not the wheel"
assert MJCF_DIR == package / "mjcf" and (MJCF_DIR / "go1" / "go1.xml").is_file(), MJCF_DIR
policy, env = pretrained.load("go1_trot")
assert pretrained.resolve("go1_trot").is_relative_to(package)
state = jax.jit(env.reset)(jax.random.PRNGKey(0))
step = jax.jit(env.step)
for i in range(3):
    state = step(state, policy(state.obs, jax.random.PRNGKey(i)))
assert bool(jax.numpy.isfinite(state.obs).all()), "non-finite observation"
gap = envs.make("gap", robot="a1", observation="features")
assert mlp_policy.DEEPTRANSITION_POLICY.is_relative_to(package) and mlp_policy.DEEPTRANSITION_POLICY.is_file()
assert len(setups.authors_training_log()["updates"]) == 3000
print(f"wheel OK: {package}, flat env stepped, base height {float(state.pipeline_state.qpos[2]):.3f} m; "
      f"a1 gap env obs {gap.observation_size}")
