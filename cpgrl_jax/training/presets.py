"""PPO hyperparameter presets of the study, mapped onto Brax PPO.

Brax PPO (`brax.training.agents.ppo.train.train`) counts data differently from
the PyTorch PPO codes the study used (stable-baselines3-like for PyBullet,
rsl_rl/legged_gym for Isaac Gym):

* one *update* (brax: training step) collects `num_envs` environments x
  `unroll_length` steps, repeated `batch_size * num_minibatches / num_envs`
  times, i.e. `batch_size * num_minibatches * unroll_length` samples;
* that data is cut into `num_minibatches` minibatches of `batch_size`
  *trajectories* of `unroll_length` steps, i.e. `batch_size * unroll_length`
  samples each, and passed over `num_updates_per_batch` times (epochs);
* brax requires `batch_size * num_minibatches % num_envs == 0` and
  `num_envs % device_count == 0`.

Supplementary Table 2 (PyBullet) -> preset `pybullet`:

====================================  =========================================
Table 2 row                           brax argument
====================================  =========================================
Batch size 4096                       num_envs 128 x unroll_length 32 = 4096
                                      (batch_size 4 x num_minibatches 32 x 32)
Mini-batch size 128                   batch_size 4 trajectories x 32 steps
Number of epochs 10                   num_updates_per_batch 10
Learning rate 1e-4                    learning_rate 1e-4, schedule None
Desired KL 0.01                       desired_kl 0.01 (unused, see below)
Clip range 0.2                        clipping_epsilon 0.2
Entropy coefficient 0.01              entropy_cost 0.01
Discount factor 0.99                  discounting 0.99
GAE discount factor 0.95              gae_lambda 0.95
NN hidden layers [256, 256]           policy/value_hidden_layer_sizes (256, 256)
Activation tanh                       activation 'tanh'
3.5e7 samples (Suppl. Method 1)       num_timesteps 35_000_000
====================================  =========================================

Supplementary Table 3 (Isaac Gym) -> preset `isaacgym`:

====================================  =========================================
Table 3 row                           brax argument
====================================  =========================================
Batch size 98304 (4096 x 24)          num_envs 4096 x unroll_length 24
                                      (batch_size 1024 x num_minibatches 4 x 24)
Mini-batch size 24576 (4096 x 6)      batch_size 1024 trajectories x 24 steps
Number of epochs 5                    num_updates_per_batch 5
Learning rate adaptive, KL* 0.01      learning_rate_schedule 'ADAPTIVE_KL',
                                      desired_kl 0.01, learning_rate 1e-3 (start)
Clip range 0.2                        clipping_epsilon 0.2
Entropy coefficient 0.01              entropy_cost 0.01
Discount factor 0.99                  discounting 0.99
GAE discount factor 0.95              gae_lambda 0.95
NN hidden layers [512, 256, 128]      policy/value_hidden_layer_sizes
Activation elu                        activation 'elu'
3.64e8 samples (Suppl. Method 1)      num_timesteps 364_000_000
====================================  =========================================

brax's 'ADAPTIVE_KL' schedule (`ppo/optimizer.py`) is the rsl_rl rule: after
every minibatch, lr /= 1.5 if KL > 2 kl*, lr *= 1.5 if 0 < KL < kl*/2, clipped
to [1e-5, 1e-2]; with it brax updates the observation normaliser after, not
before, the SGD epochs.

What could not be mapped exactly:

* Minibatches: the torch codes shuffle individual samples; brax shuffles whole
  trajectories of `unroll_length` steps (4 x 32 and 1024 x 24 here), so a
  minibatch holds temporally correlated samples.
* GAE: the torch codes compute advantages once per update with the value net of
  the rollout, over the full rollout (24 steps in Isaac Gym; `n_steps` per env in
  PyBullet, not given). brax recomputes them inside every minibatch loss with the
  current value net, over `unroll_length` steps bootstrapped with V. For the
  PyBullet preset the horizon is therefore 32 steps, a choice of ours.
* Desired KL in Table 2 with a fixed learning rate: in stable-baselines3 it
  stops the epochs early when KL > 1.5 kl*. brax has no early stopping, so
  `desired_kl` has no effect without the adaptive schedule.
* Initial learning rate of the adaptive schedule: not in Table 3; 1e-3 is the
  legged_gym/rsl_rl default.
* Not in the tables (our choices, from the codes' defaults where known):
  `max_grad_norm` (0.5 = stable-baselines3 default, 1.0 = rsl_rl default),
  observation normalisation (on), reward scaling (1), value-loss coefficient
  (brax's 0.5; rsl_rl uses 1.0) and no value clipping (rsl_rl clips at 0.2),
  episode length (1000 policy steps = 10 s at 100 Hz), number of evaluations.
* Action distribution: brax's tanh-squashed Gaussian (`tanh_normal`, initial
  std 1); the torch codes use an unsquashed Gaussian.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

from brax.training import networks as brax_networks
from brax.training import types as brax_types
from brax.training.acme import running_statistics
from brax.training.agents.ppo import networks as ppo_networks

from cpgrl_jax import validation
from cpgrl_jax.training import networks

LR_SCHEDULES = (None, "ADAPTIVE_KL")
DISTRIBUTIONS = ("tanh_normal", "normal", "fixed_normal")
"""Policy distributions, see PPOConfig.distribution: brax ``make_ppo_networks``'s ``distribution_type``
("tanh_normal", "normal") or ours with a constant std ("fixed_normal", ``training.networks``)."""
ACTIVATIONS = ("tanh", "elu", "relu", "swish")
KERNEL_INITS = ("lecun_uniform", "torch")
"""Weight initialisations of every Dense layer (PPOConfig.kernel_init): brax's (variance 1 / fan_in) or torch
``nn.Linear``'s default, kaiming-uniform with a = sqrt(5): U(-1/sqrt(fan_in), 1/sqrt(fan_in)), variance 1 / (3 fan_in),
what rsl_rl's actor and critic start from. Biases start at 0 either way (brax's; torch draws them like the weights)."""
MAX_SEED = 2**32 - 1
"""Largest seed: jax.random.PRNGKey keeps the low 32 bits, so 2**32 would be seed 0 again."""

_LOG = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PPOConfig:
    """Brax PPO hyperparameters, validated on construction.

    A "step" or "sample" is one policy step of one environment (10 ms at the
    study's 100 Hz policy rate).

    Attributes:
      num_timesteps: total training samples (environment steps summed over envs).
      num_envs: parallel training environments; multiple of the device count.
      episode_length: policy steps per episode before truncation (1000 = 10 s).
      unroll_length: steps per trajectory segment; also the GAE horizon.
      batch_size: trajectories (of `unroll_length` steps) per minibatch.
      num_minibatches: minibatches per epoch; `batch_size * num_minibatches`
        must be a multiple of `num_envs`.
      num_updates_per_batch: epochs (passes over one update's data).
      learning_rate: Adam step size (initial value if the schedule is adaptive).
      learning_rate_schedule: None (fixed) or 'ADAPTIVE_KL'.
      desired_kl: target KL divergence per minibatch of the adaptive schedule.
      entropy_cost: entropy bonus coefficient. With the "normal" distribution it sets where the std
        drifts: up with Table 3's 0.01, down with 0.001 in CPU gap runs (``benchmarks/NOTES.md`` 13).
      discounting: discount factor gamma per policy step, in (0, 1].
      gae_lambda: GAE lambda, in [0, 1].
      clipping_epsilon: PPO ratio clip range.
      max_grad_norm: global gradient-norm clip, or None for no clipping.
      reward_scaling: factor applied to rewards inside the loss.
      normalize_observations: running mean/std normalisation of observations.
      policy_hidden_layer_sizes: hidden widths of the policy MLP.
      value_hidden_layer_sizes: hidden widths of the value MLP.
      activation: 'tanh', 'elu', 'relu' or 'swish'.
      distribution: policy distribution, one of DISTRIBUTIONS. "tanh_normal" (brax's default):
        tanh-squashed Gaussian whose std the policy MLP outputs per state. "normal": Gaussian with
        one learned std per action (initially 1), actions clipped to [-1, 1] by the env, as
        rsl_rl (the authors' Isaac Gym trainer) does. brax's KL (for the adaptive learning rate)
        is that of the Gaussians before the tanh, so a tanh policy that saturates an action with a
        small std reports a large KL for a loc change that changes no action
        (``benchmarks/NOTES.md`` 9). "fixed_normal": Gaussian with the constant std ``fixed_std``, never
        learned (rsl_rl's actor as the authors ran it, ``training.networks``); entropy_cost then has no
        effect.
      fixed_std: the std of "fixed_normal" (on the raw action, before the env's action_scale).
      vf_loss_coefficient: weight of the value loss (brax's default 0.5; rsl_rl's value_loss_coef 1.0).
      clipping_epsilon_value: clip of the value update around the rollout's values (rsl_rl's
        use_clipped_value_loss with clip_param 0.2), or None for no value clipping (brax's default).
      policy_obs_key: observation entry the policy reads if obs is a dict.
      value_obs_key: observation entry the critic reads if obs is a dict (e.g.
        'privileged_state').
      num_evals: progress reports including the one at step 0 (brax semantics);
        there is a checkpoint and a metrics row after each of the
        `max(num_evals - 1, 1)` equal training intervals.
      num_eval_envs: environments of each evaluation (one episode each).
      deterministic_eval: evaluate the mode of the policy (what `load_policy` and the evaluation
        commands run) rather than samples of it (brax's default). With the "normal" distribution
        the learned std grows past the [-1, 1] action range in gap runs (1.0 -> 1.7 in 1.2e7 CPU
        samples), and sampled evaluations then measure the exploration noise, not the policy.
        Runs and checkpoints from before this field evaluated samples.
      log_training_metrics: also average the training environments' finished episodes (brax's
        ``log_training_metrics``, the last 100 episodes before each report) into every
        ``metrics.csv`` row as ``train/...`` columns: the states the policy trains on, e.g. a
        curriculum's level, which the evaluations (fresh episodes) cannot show. Off by default:
        brax's host callback after every update cost 13-25% of the samples/s of a 64-env gap run
        on a 2-core CPU (``benchmarks/NOTES.md`` 14).
      kernel_init: weight initialisation of the policy and value MLPs, one of KERNEL_INITS.
      seed: PRNG seed of networks, environments and evaluation.
    """

    num_timesteps: int = 35_000_000
    num_envs: int = 128
    episode_length: int = 1000
    unroll_length: int = 32
    batch_size: int = 4
    num_minibatches: int = 32
    num_updates_per_batch: int = 10
    learning_rate: float = 1e-4
    learning_rate_schedule: str | None = None
    desired_kl: float = 0.01
    entropy_cost: float = 0.01
    discounting: float = 0.99
    gae_lambda: float = 0.95
    clipping_epsilon: float = 0.2
    max_grad_norm: float | None = 0.5
    reward_scaling: float = 1.0
    normalize_observations: bool = True
    policy_hidden_layer_sizes: tuple[int, ...] = (256, 256)
    value_hidden_layer_sizes: tuple[int, ...] = (256, 256)
    activation: str = "tanh"
    distribution: str = "tanh_normal"
    fixed_std: float = 1.0
    vf_loss_coefficient: float = 0.5
    clipping_epsilon_value: float | None = None
    policy_obs_key: str = "state"
    value_obs_key: str = "state"
    num_evals: int = 21
    num_eval_envs: int = 128
    deterministic_eval: bool = True
    log_training_metrics: bool = False
    kernel_init: str = "lecun_uniform"
    seed: int = 0

    def __post_init__(self):
        for name in ("policy_hidden_layer_sizes", "value_hidden_layer_sizes"):
            object.__setattr__(self, name, _layer_sizes(name, getattr(self, name)))
        _validate(self)

    @property
    def samples_per_update(self) -> int:
        """Samples collected per brax training step (one PPO update)."""
        return self.batch_size * self.num_minibatches * self.unroll_length

    @property
    def minibatch_samples(self) -> int:
        """Samples per SGD minibatch."""
        return self.batch_size * self.unroll_length

    def network_factory(self) -> functools.partial:
        """Returns brax's `make_ppo_networks` (ours for "fixed_normal") bound to our sizes and activation."""
        init_fn, init_kwargs = networks.kernel_init_fn(self.kernel_init)
        if self.distribution == "fixed_normal":
            return functools.partial(
                networks.make_fixed_std_ppo_networks,
                policy_hidden_layer_sizes=self.policy_hidden_layer_sizes,
                value_hidden_layer_sizes=self.value_hidden_layer_sizes,
                activation=brax_networks.ACTIVATION[self.activation],
                policy_obs_key=self.policy_obs_key, value_obs_key=self.value_obs_key, fixed_std=self.fixed_std,
                kernel_init=init_fn(**init_kwargs))
        return functools.partial(
            ppo_networks.make_ppo_networks,
            policy_hidden_layer_sizes=self.policy_hidden_layer_sizes,
            value_hidden_layer_sizes=self.value_hidden_layer_sizes,
            activation=brax_networks.ACTIVATION[self.activation],
            distribution_type=self.distribution,
            policy_obs_key=self.policy_obs_key,
            value_obs_key=self.value_obs_key,
            policy_network_kernel_init_fn=init_fn, policy_network_kernel_init_kwargs=init_kwargs,
            value_network_kernel_init_fn=init_fn, value_network_kernel_init_kwargs=init_kwargs,
        )

    def make_networks(self, observation_size: Any, action_size: int) -> ppo_networks.PPONetworks:
        """brax's PPO networks for these sizes (`network_factory`), with brax's running observation
        normaliser as preprocessor if `normalize_observations`, as brax's `train` builds them."""
        normalize = (running_statistics.normalize if self.normalize_observations
                     else brax_types.identity_observation_preprocessor)
        return self.network_factory()(observation_size, action_size, preprocess_observations_fn=normalize)

    def to_brax_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of `brax.training.agents.ppo.train.train`.

        Returns:
          Everything but the environment, the callbacks, `wrap_env_fn`,
          `eval_env` and the restore arguments, which `training.train` adds.
        """
        names = ("num_timesteps", "num_envs", "episode_length", "unroll_length",
                 "batch_size", "num_minibatches", "num_updates_per_batch",
                 "learning_rate", "learning_rate_schedule", "desired_kl",
                 "entropy_cost", "discounting", "gae_lambda", "clipping_epsilon",
                 "clipping_epsilon_value", "vf_loss_coefficient",
                 "max_grad_norm", "reward_scaling", "normalize_observations",
                 "num_evals", "num_eval_envs", "deterministic_eval", "log_training_metrics", "seed")
        kwargs = {name: getattr(self, name) for name in names}
        kwargs["network_factory"] = self.network_factory()
        return kwargs

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-ready) of the config."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PPOConfig:
        """Inverse of `to_dict`; ignores (and logs) unknown keys."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            _LOG.warning("PPOConfig.from_dict ignores unknown keys %s", unknown)
        return cls(**{k: v for k, v in data.items() if k in known})


def _layer_sizes(name: str, sizes: Any) -> tuple[int, ...]:
    try:
        sizes = tuple(int(s) for s in sizes)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a sequence of ints, got {sizes!r}") from err
    if not sizes or min(sizes) < 1:
        raise ValueError(f"{name} must be non-empty positive widths, got {sizes}")
    return sizes


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _validate(cfg: PPOConfig) -> None:
    """Raises ValueError naming the first invalid field of `cfg`."""
    validation.require_finite(cfg, "PPOConfig")  # NaN/inf pass the range checks below
    validation.require_count("seed", cfg.seed, least=0, most=MAX_SEED)
    for name in ("num_timesteps", "num_envs", "episode_length", "unroll_length",
                 "batch_size", "num_minibatches", "num_updates_per_batch",
                 "num_evals", "num_eval_envs"):
        value = getattr(cfg, name)
        _check(isinstance(value, numbers.Integral) and not isinstance(value, bool)
               and value > 0,
               f"{name} must be a positive int, got {value!r}")
    _check(0 < cfg.learning_rate <= 1, f"learning_rate must be in (0, 1], got "
           f"{cfg.learning_rate}")
    _check(cfg.learning_rate_schedule in LR_SCHEDULES,
           f"learning_rate_schedule must be one of {LR_SCHEDULES}, got "
           f"{cfg.learning_rate_schedule!r}")
    _check(cfg.desired_kl > 0, f"desired_kl must be > 0, got {cfg.desired_kl}")
    _check(cfg.distribution in DISTRIBUTIONS,
           f"distribution must be one of {DISTRIBUTIONS}, got {cfg.distribution!r}")
    _check(cfg.entropy_cost >= 0, f"entropy_cost must be >= 0, got "
           f"{cfg.entropy_cost}")
    _check(0 < cfg.discounting <= 1, f"discounting must be in (0, 1], got "
           f"{cfg.discounting}")
    _check(0 <= cfg.gae_lambda <= 1, f"gae_lambda must be in [0, 1], got "
           f"{cfg.gae_lambda}")
    _check(cfg.clipping_epsilon > 0, f"clipping_epsilon must be > 0, got "
           f"{cfg.clipping_epsilon}")
    _check(cfg.max_grad_norm is None or cfg.max_grad_norm > 0,
           f"max_grad_norm must be None or > 0, got {cfg.max_grad_norm}")
    _check(cfg.reward_scaling > 0, f"reward_scaling must be > 0, got "
           f"{cfg.reward_scaling}")
    _check(0 < cfg.fixed_std < math.inf, f"fixed_std must be a finite number > 0, got {cfg.fixed_std!r}")
    _check(0 < cfg.vf_loss_coefficient < math.inf,
           f"vf_loss_coefficient must be a finite number > 0, got {cfg.vf_loss_coefficient!r}")
    _check(cfg.clipping_epsilon_value is None or 0 < cfg.clipping_epsilon_value < math.inf,
           f"clipping_epsilon_value must be None or > 0, got {cfg.clipping_epsilon_value!r}")
    for name in ("deterministic_eval", "log_training_metrics"):
        _check(isinstance(getattr(cfg, name), bool), f"{name} must be a bool, got {getattr(cfg, name)!r}")
    _check(cfg.kernel_init in KERNEL_INITS, f"kernel_init must be one of {KERNEL_INITS}, got {cfg.kernel_init!r}")
    _check(cfg.activation in ACTIVATIONS, f"activation must be one of "
           f"{ACTIVATIONS}, got {cfg.activation!r}")
    _check_divisibility(cfg)


def _check_divisibility(cfg: PPOConfig) -> None:
    """brax: data of `num_envs` envs must fill whole minibatch sets."""
    trajectories = cfg.batch_size * cfg.num_minibatches
    if trajectories % cfg.num_envs == 0:
        return
    step = cfg.num_envs // math.gcd(cfg.num_envs, cfg.num_minibatches)
    suggestion = max(step, round(cfg.batch_size / step) * step)
    raise ValueError(
        f"brax PPO needs batch_size * num_minibatches ({cfg.batch_size} * "
        f"{cfg.num_minibatches} = {trajectories}) to be a multiple of num_envs "
        f"({cfg.num_envs}). Change batch_size to a multiple of {step} (e.g. "
        f"batch_size={suggestion}, giving {suggestion * cfg.unroll_length} "
        f"samples per minibatch), or num_minibatches, or pick num_envs dividing "
        f"{trajectories}.")


PRESETS: dict[str, PPOConfig] = {
    "pybullet": PPOConfig(
        num_timesteps=35_000_000, num_envs=128, episode_length=1000,
        unroll_length=32, batch_size=4, num_minibatches=32,
        num_updates_per_batch=10, learning_rate=1e-4,
        learning_rate_schedule=None, desired_kl=0.01, entropy_cost=0.01,
        discounting=0.99, gae_lambda=0.95, clipping_epsilon=0.2,
        max_grad_norm=0.5, reward_scaling=1.0, normalize_observations=True,
        policy_hidden_layer_sizes=(256, 256),
        value_hidden_layer_sizes=(256, 256), activation="tanh", num_evals=21,
        num_eval_envs=128, seed=0),
    "isaacgym": PPOConfig(
        num_timesteps=364_000_000, num_envs=4096, episode_length=1000,
        unroll_length=24, batch_size=1024, num_minibatches=4,
        num_updates_per_batch=5, learning_rate=1e-3,
        learning_rate_schedule="ADAPTIVE_KL", desired_kl=0.01,
        entropy_cost=0.01, discounting=0.99, gae_lambda=0.95,
        clipping_epsilon=0.2, max_grad_norm=1.0, reward_scaling=1.0,
        normalize_observations=True,
        policy_hidden_layer_sizes=(512, 256, 128),
        value_hidden_layer_sizes=(512, 256, 128), activation="elu",
        num_evals=41, num_eval_envs=128, seed=0),
}
AUTHORS_NUM_ENVS = 2048
"""Environments of the authors' run, as their ``quadruped_config.py`` sets them (``env.num_envs``). Their training log
says 2024: its ``Perf/total_fps`` times each iteration's collection and learning time is 48,574-48,576 samples, 24 x
2024 (rsl_rl truncates the fps to an integer); the 1.2% more here keeps the config file's number."""
AUTHORS_ITERATIONS = 3000
"""PPO updates of the authors' published run: their training log (``logs/quadruped/forceLowEnergyLowViabilityHigh``,
iterations 0-2999, ``model_3000.pt``; ``cpgrl_jax/data/deeptransition/training_log.csv``), 1.47e8 samples."""
PRESETS["authors"] = dataclasses.replace(
    PRESETS["isaacgym"], num_envs=AUTHORS_NUM_ENVS, batch_size=AUTHORS_NUM_ENVS // 4,
    num_timesteps=AUTHORS_ITERATIONS * AUTHORS_NUM_ENVS * PRESETS["isaacgym"].unroll_length, episode_length=2000, distribution="fixed_normal",
    fixed_std=1.0, vf_loss_coefficient=2.0, clipping_epsilon_value=0.2, normalize_observations=False,
    log_training_metrics=True, kernel_init="torch")
"""The presets of Supplementary Tables 2 and 3 (see module docstring), and "authors": Table 3 as the authors'
rsl_rl config and training log ran it (DeepTransition ``quadruped_config.py`` ``LeggedRobotCfgPPO``): 2048 envs x
24 steps per update (49,152 samples, 4 minibatches of 12,288) for 3000 updates (1.47e8 samples, not Table 3's
4096 envs and 3.64e8), 20 s episodes, a Gaussian of fixed std 1.0 (``networks``), rsl_rl's value loss coefficient
1.0 (brax's ``vf_loss_coefficient`` 2.0: brax halves the squared error, rsl_rl does not) with value clipping at 0.2,
no observation normaliser, torch's weight initialisation (``KERNEL_INITS``); the training envs' episodes logged
(``train/`` columns), as rsl_rl's ``Train/mean_reward`` logs them, to compare the learning curve with theirs per
update (``experiments.plot_runs --authors_log``). Left as brax does it: advantages normalised per minibatch (rsl_rl:
per update), GAE recomputed per minibatch with the current critic, trajectory-wise minibatches reshuffled every epoch
(rsl_rl: one permutation of samples for all epochs), zero initial biases."""


def make_ppo_config(preset: str, **overrides: Any) -> PPOConfig:
    """Returns a preset with fields replaced by `overrides`.

    Args:
      preset: 'pybullet' (Suppl. Table 2) or 'isaacgym' (Suppl. Table 3).
      **overrides: PPOConfig fields to replace, e.g. `num_envs=8192,
        batch_size=2048` (brax divisibility is re-checked).

    Returns:
      The validated config.

    Raises:
      ValueError: unknown preset or field name, or an invalid combination.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown PPO preset {preset!r}; valid presets: "
                         f"{sorted(PRESETS)}")
    known = {f.name for f in dataclasses.fields(PPOConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"unknown PPOConfig field(s) {unknown}; valid fields: "
                         f"{sorted(known)}")
    return dataclasses.replace(PRESETS[preset], **overrides)


_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """PPOConfig fields from ``FIELD=VALUE`` strings (a command line's ``--ppo``), typed by the field.

    Values: ints, floats, ``true``/``false`` for bools, ``none`` for optional fields, comma-separated
    widths for the hidden layer sizes, e.g. ``["entropy_cost=0.003", "max_grad_norm=none",
    "policy_hidden_layer_sizes=256,128"]``. Range checks are PPOConfig's.

    Raises:
      ValueError: an item without ``=``, an unknown or repeated field, or a value of the wrong type.
    """
    types = {f.name: str(f.type) for f in dataclasses.fields(PPOConfig)}
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name:
            raise ValueError(f"PPO override {item!r} must read FIELD=VALUE")
        if name not in types:
            raise ValueError(f"unknown PPOConfig field {name!r} in {item!r}; valid fields: {sorted(types)}")
        if name in out:
            raise ValueError(f"PPO override {name!r} given twice")
        out[name] = _parse_value(name, types[name], text)
    return out


def _parse_value(name: str, type_name: str, text: str) -> Any:
    optional = type_name.endswith("| None")
    if optional and text.lower() == "none":
        return None
    base = type_name.removesuffix("| None").strip()
    try:
        if base == "bool":
            if text.lower() not in _TRUE + _FALSE:
                raise ValueError(text)
            return text.lower() in _TRUE
        if base == "int":
            return int(text)
        if base == "float":
            return float(text)
        if base.startswith("tuple"):
            return tuple(int(w) for w in text.split(","))
    except ValueError as err:
        raise ValueError(f"PPO override {name}={text!r}: expected {type_name}"
                         + (" (comma-separated ints)" if base.startswith("tuple") else "")) from err
    return text


def scale_to_num_envs(preset: str, num_envs: int, **overrides: Any) -> PPOConfig:
    """A preset run with `num_envs` environments, keeping each env's share of an update.

    Every environment still contributes `unroll_length` steps per update and an
    update is still cut into the preset's `num_minibatches`, so
    `batch_size = num_envs / num_minibatches` (Table 3 at 4096 envs is exactly
    the `isaacgym` preset; the `pybullet` preset's 4096-sample updates grow to
    `num_envs * 32` samples).

    Raises:
      ValueError: `num_envs` is not a positive multiple of the preset's
        `num_minibatches`.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown PPO preset {preset!r}; valid presets: "
                         f"{sorted(PRESETS)}")
    minibatches = overrides.get("num_minibatches",
                                PRESETS[preset].num_minibatches)
    if num_envs < 1 or num_envs % minibatches:
        raise ValueError(f"num_envs ({num_envs}) must be a positive multiple of "
                         f"num_minibatches ({minibatches}) for preset {preset!r}")
    overrides.setdefault("batch_size", num_envs // minibatches)
    overrides.setdefault("num_eval_envs", min(num_envs, PRESETS[preset].num_eval_envs))
    return make_ppo_config(preset, num_envs=num_envs, **overrides)
