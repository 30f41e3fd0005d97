"""Fixed-CPG ablation: the freeze hook, freeze moments, and a batched run that really freezes."""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.analysis import ablation

FREEZES = (30, 60, 90)  # inside QUICK's [0.3, 1.0] s


def test_hook_repeats_the_last_action_only_after_the_freeze_step():
    state = types.SimpleNamespace(info={ablation.FREEZE_STEP: jnp.int32(5), "last_action": jnp.full(8, 0.3)})
    fresh = jnp.full(8, -0.7)
    np.testing.assert_array_equal(ablation.freeze_actions(jnp.int32(5), fresh, state), fresh)
    np.testing.assert_array_equal(ablation.freeze_actions(jnp.int32(6), fresh, state), jnp.full(8, 0.3))


def test_freeze_steps_are_distinct_increasing_and_in_range():
    cfg = ablation.AblationConfig(earliest_s=1.0, latest_s=1.05, num_freezes=3)
    steps = ablation.sample_freeze_steps(jax.random.PRNGKey(0), cfg, 0.01)
    assert len(set(steps.tolist())) == 3 and (np.diff(steps) > 0).all()
    assert steps.min() >= 100 and steps.max() <= 105
    with pytest.raises(ValueError, match="fewer than"):
        ablation.sample_freeze_steps(jax.random.PRNGKey(0), ablation.AblationConfig(earliest_s=1.0, latest_s=1.01,
                                                                                    num_freezes=3), 0.01)


@pytest.mark.parametrize("kwargs", [{"num_freezes": 0}, {"episodes": 0}, {"latest_s": 20.0},
                                    {"earliest_s": 3.0, "latest_s": 2.0}, {"speed": -1.0}])
def test_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        ablation.AblationConfig(**kwargs)


@pytest.fixture(scope="module")
def result(flat_env, tiny_policy_path):
    """The experiment's --quick run (2 episodes per case) with fixed freeze moments."""
    from cpgrl_jax.training import load_policy
    from experiments.fixed_cpg import QUICK

    policy, _ = load_policy(tiny_policy_path)
    return ablation.fixed_cpg_ablation(flat_env[0], policy, QUICK, jax.random.PRNGKey(0), freeze_steps=FREEZES)


@pytest.mark.slow
def test_actions_are_frozen_after_the_chosen_moment(result):
    closed = np.asarray(result.case(0).action)
    assert np.abs(np.diff(closed[FREEZES[0]:], axis=0)).max() > 1e-3, "the closed loop keeps changing its action"
    for c, k in enumerate(FREEZES, start=1):
        for e in range(2):
            actions = np.asarray(result.case(c, e).action)
            np.testing.assert_array_equal(actions[:k + 1], np.asarray(result.case(0, e).action)[:k + 1])
            np.testing.assert_array_equal(actions[k + 1:], np.broadcast_to(actions[k], actions[k + 1:].shape))
            np.testing.assert_array_equal(result.frozen_action[c, e], actions[k])
            mu = np.asarray(result.case(c, e).mu)
            np.testing.assert_array_equal(mu[k + 1:], np.broadcast_to(mu[k], mu[k + 1:].shape))


@pytest.mark.slow
def test_cases_share_the_closed_loop_run_until_the_freeze(result):
    for c, k in enumerate(FREEZES, start=1):
        np.testing.assert_array_equal(np.asarray(result.case(c).base_pos)[:k + 1],
                                      np.asarray(result.case(0).base_pos)[:k + 1])
    assert not np.array_equal(np.asarray(result.case(0, 0).action), np.asarray(result.case(0, 1).action))


@pytest.mark.slow
def test_outcomes_and_rows(result):
    assert result.labels[0] == "closed loop" and result.labels[1] == "frozen at 0.30 s"
    assert result.distance.shape == result.fell.shape == (4, 2)
    assert np.isnan(result.distance_after_freeze[0]).all() and np.isfinite(result.distance_after_freeze[1:]).all()
    assert np.isnan(result.frozen_action[0]).all()
    x = np.asarray(result.case(1).base_pos[:, 0])
    if not result.fell[1, 0]:
        np.testing.assert_allclose(result.distance_after_freeze[1, 0], x[-1] - x[FREEZES[0]], rtol=1e-5)
    rows = ablation.ablation_rows(result)
    assert [r["case"] for r in rows] == list(result.labels) and rows[2]["freeze_time_s"] == pytest.approx(0.6)


@pytest.mark.slow
def test_trajectory_records_qpos(result):
    traj = result.trajectory
    assert traj.qpos.shape == (150, 8, 19)
    np.testing.assert_allclose(traj.qpos[..., :3], traj.base_pos)
