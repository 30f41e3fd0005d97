"""PPO networks with a Gaussian of fixed, never learned std (rsl_rl's actor as the study's authors ran it).

brax's ``make_ppo_networks`` offers a tanh-squashed Gaussian or a Gaussian whose std is a learned parameter
(``PolicyModuleWithStd``). The authors' rsl_rl ``ActorCritic`` keeps ``self.std`` at ``init_noise_std`` = 1.0 with
``requires_grad=False``: exploration noise of std 1 on the raw action for the whole run, which their env scales by
0.25 before clipping (0.25 of the action range, ``pattern.ActionRanges.action_scale``). Here the policy MLP outputs
the mean only and the std is a constant outside the parameters, so no loss term can move it:

* brax's entropy bonus is then a constant (sum_i log(std sqrt(2 pi e))) with zero gradient: ``entropy_cost`` has
  no effect on the update, as in rsl_rl (whose entropy loss has no gradient either);
* brax's KL of two such Gaussians is sum_i (mu_i - mu'_i)^2 / (2 std^2), rsl_rl's formula at equal stds, so the
  adaptive learning rate sees the same KL as rsl_rl's;
* evaluations and ``load_policy`` act with the mean (``deterministic=True``), as rsl_rl's ``act_inference``.

The policy parameters are brax's ``MLP`` tree (``hidden_0`` ... ``hidden_<n>``, the last of width action_size),
the same tree as brax's tanh-Gaussian policy MLP.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
from brax.training import distribution
from brax.training import networks as brax_networks
from brax.training import types
from brax.training.agents.ppo import networks as ppo_networks


def kernel_init_fn(name: str) -> tuple[Callable[..., Callable[..., Any]], dict[str, Any]]:
    """(initialiser factory, its kwargs) of a ``presets.KERNEL_INITS`` name, as brax's ``make_ppo_networks`` takes
    them: "lecun_uniform" (brax's), or "torch", torch ``nn.Linear``'s U(-1/sqrt(fan_in), 1/sqrt(fan_in)).

    Raises:
      ValueError: an unknown name.
    """
    if name == "lecun_uniform":
        return jax.nn.initializers.lecun_uniform, {}
    if name == "torch":
        return jax.nn.initializers.variance_scaling, {"scale": 1.0 / 3.0, "mode": "fan_in",
                                                      "distribution": "uniform"}
    raise ValueError(f"unknown kernel_init {name!r}; choose lecun_uniform or torch")


def make_fixed_std_ppo_networks(
    observation_size: types.ObservationSize,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    policy_hidden_layer_sizes: Sequence[int] = (512, 256, 128),
    value_hidden_layer_sizes: Sequence[int] = (512, 256, 128),
    activation: brax_networks.ActivationFn = brax_networks.ACTIVATION["elu"],
    policy_obs_key: str = "state",
    value_obs_key: str = "state",
    fixed_std: float = 1.0,
    kernel_init: Callable[..., Any] = jax.nn.initializers.lecun_uniform(),
) -> ppo_networks.PPONetworks:
    """brax ``PPONetworks`` whose policy is N(MLP(obs), fixed_std^2 I), unsquashed (the env clips actions).

    Args mirror brax's ``make_ppo_networks``; ``fixed_std`` is the Gaussian's std on every action, ``kernel_init``
    the weight initialiser of both MLPs (brax's default: lecun-uniform).

    Raises:
      ValueError: ``fixed_std`` is not a finite number > 0.
    """
    if not 0.0 < fixed_std < float("inf"):
        raise ValueError(f"fixed_std must be a finite number > 0, got {fixed_std!r}")
    mean_network = brax_networks.make_policy_network(
        action_size, observation_size, preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=policy_hidden_layer_sizes, activation=activation, obs_key=policy_obs_key,
        distribution_type="tanh_normal", kernel_init=kernel_init)  # brax's plain MLP head of width param_size = action_size

    def apply(processor_params, policy_params, obs):
        mean = mean_network.apply(processor_params, policy_params, obs)
        return mean, jnp.full_like(mean, fixed_std)

    value_network = brax_networks.make_value_network(
        observation_size, preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=value_hidden_layer_sizes, activation=activation, obs_key=value_obs_key,
        kernel_init=kernel_init)
    return ppo_networks.PPONetworks(
        policy_network=brax_networks.FeedForwardNetwork(init=mean_network.init, apply=apply),
        value_network=value_network,
        parametric_action_distribution=distribution.NormalDistribution(event_size=action_size))
