"""Jitted evaluation rollouts: N environments in parallel, full trajectories for the analysis tools.

``rollout(env, policy, key, num_envs, num_steps)`` returns a ``Trajectory`` whose fields are
time-major ``(T, N, ...)`` arrays sampled at the policy rate (``env.dt`` s per sample).
Episodes do not auto-reset: after a fall, ``alive`` is False for the rest of the rollout
(the physics keeps running but the samples should be masked).

A policy is any ``(obs, key) -> action`` callable. Rollouts are compiled with the policy as an
argument (``compile_rollout``): the parameters of a ``jax.tree_util.Partial`` such as
``load_policy`` returns stay inputs of the program, so evaluating another policy of the same
architecture (another seed, checkpoint or reward setting) reuses the compiled program.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct
from mujoco import mjx

from cpgrl_jax.cpg import pattern
from cpgrl_jax.envs.base import CpgEnv, foot_forces
from cpgrl_jax.training.policy import InferenceFn as Policy  # (obs, key) -> action


@struct.dataclass
class Trajectory:
    """Time-major rollout record; T samples at ``dt`` s, N environments.

    Attributes:
      base_pos: (T, N, 3) base position, world (m).
      base_quat: (T, N, 4) base orientation (w, x, y, z).
      base_lin_vel: (T, N, 3) base linear velocity, world (m/s).
      base_ang_vel: (T, N, 3) base angular velocity, base frame (rad/s).
      rpy: (T, N, 3) roll, pitch, yaw (rad).
      com_pos: (T, N, 3) whole-robot centre of mass, world (m).
      foot_pos: (T, N, 4, 3) foot-sphere centres, world (m).
      foot_force: (T, N, 4) foot normal contact forces (N).
      contact: (T, N, 4) foot contact booleans.
      cpg_r, cpg_dr, cpg_theta, cpg_dtheta: (T, N, 4) CPG state after the step.
      mu, omega, x_off: (T, N, 4) the CPG inputs the policy chose (x_off zero for flat).
      action: (T, N, A) the policy's outputs as the env got them: in [-1, 1] for brax's tanh
        distribution, the Gaussian's mean (or a sample) for "normal", which the env clips to [-1, 1].
      torque: (T, N, 12) joint torques of the last physics substep (N m).
      joint_vel: (T, N, 12) joint velocities (rad/s).
      power: (T, N) substep-mean mechanical power of the motors, sum |tau dq| (W).
      passive_power: (T, N) substep-mean power the joints' passive damping and friction dissipate (W).
      reward: (T, N) reward per step.
      alive: (T, N) False from the step that ended in the first fall on, that step included (gap
        records' ``live`` instead keeps the ending step).
      command: (T, N) commanded forward speed (m/s) or NaN if the task has none.
      qpos: (T, N, nq) full MuJoCo generalized positions (free joint then leg joints), for replay
        and rendering (``cpgrl_jax.viz.video``).
      dt: sample period (s), static.
      mass: robot mass (kg), static.
    """

    base_pos: jax.Array
    base_quat: jax.Array
    base_lin_vel: jax.Array
    base_ang_vel: jax.Array
    rpy: jax.Array
    com_pos: jax.Array
    foot_pos: jax.Array
    foot_force: jax.Array
    contact: jax.Array
    cpg_r: jax.Array
    cpg_dr: jax.Array
    cpg_theta: jax.Array
    cpg_dtheta: jax.Array
    mu: jax.Array
    omega: jax.Array
    x_off: jax.Array
    action: jax.Array
    torque: jax.Array
    joint_vel: jax.Array
    power: jax.Array
    passive_power: jax.Array
    reward: jax.Array
    alive: jax.Array
    command: jax.Array
    qpos: jax.Array
    dt: float = struct.field(pytree_node=False, default=0.01)
    mass: float = struct.field(pytree_node=False, default=0.0)


def _record(env: CpgEnv, state, action: jax.Array, alive: jax.Array) -> dict:
    data: mjx.Data = state.pipeline_state
    pos, quat = env.base_pose(data)
    lin, ang = env.base_velocity(data)
    cpg = state.info["cpg"]
    mu, omega, x_off = pattern.split_action(action, env.config.ranges)
    return dict(
        base_pos=pos, base_quat=quat, base_lin_vel=lin, base_ang_vel=ang, rpy=env.roll_pitch_yaw(data),
        com_pos=data.subtree_com[env.index.trunk_body], foot_pos=env.foot_positions(data),
        foot_force=foot_forces(data, env.index), contact=env.foot_contact(data),
        cpg_r=cpg.r, cpg_dr=cpg.dr, cpg_theta=cpg.theta, cpg_dtheta=cpg.dtheta, mu=mu, omega=omega, x_off=x_off,
        action=action, torque=data.ctrl, joint_vel=data.qvel[env.index.joint_dof], power=state.metrics["power"],
        passive_power=state.metrics["passive_power"],
        reward=state.reward, alive=alive, command=state.info.get("command", jnp.nan * jnp.ones(())),
        qpos=data.qpos,
    )


def make_rollout(env: CpgEnv, policy: Policy, num_steps: int, action_hook: Callable | None = None):
    """Builds a jittable single-env rollout ``(key) -> Trajectory`` fields of shape (T, ...).

    Args:
      env: a CPG env.
      policy: inference function (obs, key) -> action.
      num_steps: policy steps T.
      action_hook: optional ``(t, action, state) -> action`` applied before each step (e.g.
        the fixed-CPG ablation freezes actions; a push test edits the state elsewhere).
    """

    def run(key: jax.Array, overrides: dict | None = None) -> dict:
        k_reset, k_run = jax.random.split(key)
        state = env.reset(k_reset, overrides)

        def body(carry, inp):
            state, alive = carry
            t, k = inp
            action = policy(state.obs, k)
            if action_hook is not None:
                action = action_hook(t, action, state)
            state = env.step(state, action)
            alive = alive & (state.done == 0)
            return (state, alive), _record(env, state, action, alive)

        steps = (jnp.arange(num_steps), jax.random.split(k_run, num_steps))
        _, rec = jax.lax.scan(body, (state, jnp.array(True)), steps)
        return rec

    return run


def as_argument(policy: Policy) -> jax.tree_util.Partial:
    """The policy as a pytree to pass into a compiled function: a `Partial` as it is (its arrays become
    arguments of the program), any other callable wrapped in an argument-less `Partial`."""
    return policy if isinstance(policy, jax.tree_util.Partial) else jax.tree_util.Partial(policy)


def compile_rollout(env: CpgEnv, policy: Policy, num_steps: int, action_hook: Callable | None = None
                    ) -> Callable[[jax.Array, dict | None], dict]:
    """``jit(vmap(make_rollout(...)))`` with the policy's parameters as arguments, not constants.

    Returns:
      ``(keys (N, 2), overrides) -> record`` of (N, T, ...) arrays; a policy of the same architecture
      with other parameters (e.g. another seed's) reuses the compiled program.
    """

    def batched(pol, keys, overrides):
        return jax.vmap(make_rollout(env, pol, num_steps, action_hook))(keys, overrides)

    return jax.tree_util.Partial(jax.jit(batched), as_argument(policy))


def rollout(env: CpgEnv, policy: Policy, key: jax.Array, num_envs: int, num_steps: int,
            action_hook: Callable | None = None, overrides: dict[str, jax.Array] | None = None) -> Trajectory:
    """Runs ``num_envs`` episodes of ``num_steps`` policy steps in parallel under one jit.

    Args:
      env: a CPG env.
      policy: inference function (obs, key) -> action.
      key: PRNG key.
      num_envs: episodes N.
      num_steps: policy steps T per episode.
      action_hook: see ``make_rollout``.
      overrides: per-episode reset overrides, each an (N, ...) array (e.g. ``{"command": speeds}``) or a pytree
        of them (e.g. ``{"layout": layouts}``, a GapLayout batched over N courses); size-1 leading axes broadcast.

    Returns:
      Trajectory with (T, N, ...) arrays.
    """
    if num_envs < 1 or num_steps < 1:
        raise ValueError(f"num_envs and num_steps must be >= 1, got {num_envs}, {num_steps}")

    def batch(x):
        return jnp.broadcast_to(jnp.asarray(x), (num_envs,) + jnp.shape(x)[1:])

    overrides = {k: jax.tree.map(batch, v) for k, v in (overrides or {}).items()}
    rec = compile_rollout(env, policy, num_steps, action_hook)(jax.random.split(key, num_envs), overrides)
    rec = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), rec)
    return Trajectory(**rec, dt=env.dt, mass=env.mass)


def episode_summary(traj: Trajectory, warmup_s: float = 1.0) -> dict[str, jax.Array]:
    """Per-episode numbers: fell (bool), mean forward speed while alive (m/s), distance (m).

    Args:
      traj: rollout record.
      warmup_s: start-up time excluded from the mean speed (s).

    Returns:
      dict of (N,) arrays: ``fell``, ``mean_speed`` (world x velocity averaged over the
      alive samples after the warm-up), ``distance`` (x travelled until the fall or the end).
    """
    t = jnp.arange(traj.alive.shape[0])[:, None] * traj.dt
    alive = (traj.alive & (t >= warmup_s)).astype(jnp.float32)
    n_alive = jnp.maximum(alive.sum(axis=0), 1.0)
    vx = traj.base_lin_vel[..., 0]
    last_alive = jnp.maximum(traj.alive.sum(axis=0).astype(jnp.int32) - 1, 0)
    x = traj.base_pos[..., 0]
    distance = jnp.take_along_axis(x, last_alive[None], axis=0)[0] - x[0]
    return {"fell": ~traj.alive[-1], "mean_speed": (vx * alive).sum(axis=0) / n_alive, "distance": distance}
