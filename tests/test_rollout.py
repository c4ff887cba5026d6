"""The scanned rollout against a plain Python loop, the alive mask, and early exit (on inverted_pendulum, C physics)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax import normalize
from rcnjax.tasks.registry import action_bounds, make_env
from rcnjax.policies import init_params, make_policy
from rcnjax.rollout import make_rollout

BATCH, T = 6, 60


@pytest.fixture(scope="module")
def setup():
    env = make_env("inverted_pendulum", physics="c")
    low, high = action_bounds(env)
    policy = make_policy("rcn", env.action_size, action_low=low, action_high=high)
    # Varied random policies: some balance for a while, others fall at once.
    template = init_params(policy, jax.random.PRNGKey(4), env.observation_size)
    leaves, tree = jax.tree_util.tree_flatten(template)
    keys = jax.random.split(jax.random.PRNGKey(5), len(leaves))
    scale = jnp.linspace(0.05, 1.0, BATCH)
    params = jax.tree_util.tree_unflatten(tree, [
        scale.reshape((-1,) + (1,) * x.ndim) * jax.random.normal(k, (BATCH, *x.shape)) for k, x in zip(keys, leaves)])
    stats = normalize.RunningStats(jnp.array(100.0), jnp.zeros(4), jnp.full(4, 100 * 0.05**2))
    return env, policy, params, stats


@pytest.fixture(scope="module")
def rollouts(setup):
    """One full-length scan and one chunked early-exit rollout, compiled once for the module."""
    env, policy, _, _ = setup
    return {chunk: jax.jit(make_rollout(env, policy, T, chunk, obs_clip=5.0, explore=True)) for chunk in (T, 7)}


def python_loop(env, policy, params, stats, keys, epsilon, alive):
    """A plain step-by-step reference with the same key schedule and the same alive rule as the rollout."""
    member_keys = [jax.random.split(k) for k in keys]
    state = jax.jit(jax.vmap(env.reset))(jnp.stack([k[0] for k in member_keys]))
    step = jax.jit(jax.vmap(env.step))
    apply = jax.jit(jax.vmap(lambda p, c, o: policy.apply({"params": p}, c, o)))
    carry = policy.initial_carry((BATCH,))
    alive = np.asarray(alive).copy()
    returns, lengths = np.zeros(BATCH), np.zeros(BATCH, int)
    low, high = jnp.asarray(policy.action_low), jnp.asarray(policy.action_high)
    for t in range(T):
        carry, action = apply(params, carry, normalize.normalize(stats, state.obs, 5.0))
        action = np.array(action)
        for i, (_, explore_key) in enumerate(member_keys):
            draw_key, action_key = jax.random.split(jax.random.fold_in(explore_key, t))
            if jax.random.uniform(draw_key) < epsilon[i]:
                action[i] = jax.random.uniform(action_key, action[i].shape, minval=low, maxval=high)
        state = step(state, jnp.asarray(action))
        returns += np.where(alive, np.asarray(state.reward), 0.0)
        lengths += alive
        alive &= ~(np.asarray(state.done) > 0)
    return returns, lengths


@pytest.mark.parametrize("chunk", [T, 7])
def test_rollout_equals_python_loop(setup, rollouts, chunk):
    env, policy, params, stats = setup
    key = jax.random.split(jax.random.PRNGKey(11), BATCH)
    epsilon = jnp.linspace(0.0, 0.5, BATCH)
    alive = jnp.array([True] * (BATCH - 1) + [False])
    result = rollouts[chunk](params, stats, key, epsilon, alive)
    returns, lengths = python_loop(env, policy, params, stats, key, epsilon, alive)
    np.testing.assert_allclose(result.returns, returns, rtol=1e-5, atol=1e-4)
    np.testing.assert_array_equal(result.lengths, lengths)
    assert 0 < lengths.min() or lengths[-1] == 0
    assert lengths[-1] == 0 and float(result.returns[-1]) == 0.0  # started dead: nothing accrues


def test_nothing_accrues_after_an_episode_ends(setup, rollouts):
    env, policy, params, stats = setup
    result = rollouts[T](params, stats, jax.random.split(jax.random.PRNGKey(2), BATCH), jnp.zeros(BATCH), jnp.ones(BATCH, bool))
    lengths = np.asarray(result.lengths)
    assert lengths.min() < T, "some episodes must end early for this test to mean anything"
    # inverted_pendulum pays 1 per alive step, so the return is exactly the episode length.
    np.testing.assert_allclose(result.returns, lengths)
    # The normaliser saw exactly the alive steps.
    assert float(result.moments.count) == lengths.sum()


def test_early_exit_stops_stepping_and_matches_full_length(setup, rollouts):
    env, policy, params, stats = setup
    weak = jax.tree_util.tree_map(jnp.zeros_like, params)  # a still policy: the pole falls within T
    args = (stats, jax.random.split(jax.random.PRNGKey(5), BATCH), jnp.zeros(BATCH), jnp.ones(BATCH, bool))
    full, early = rollouts[T](weak, *args), rollouts[7](weak, *args)
    assert int(full.steps_run) == T
    assert int(early.steps_run) < T and int(early.steps_run) >= int(np.max(early.lengths))
    np.testing.assert_array_equal(early.returns, full.returns)
    np.testing.assert_array_equal(early.lengths, full.lengths)
    np.testing.assert_allclose(early.moments.sum, full.moments.sum, rtol=1e-6)
