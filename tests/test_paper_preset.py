"""es=paper is the original code: one evaluation episode, raw observations unclipped, tanh output layers; and the
training-only alive shift and the forward distance reported beside returns."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax import from_words, make_policy
from rcnjax.loop import train
from rcnjax.tasks.registry import make_env
from rcnjax.normalize import init_stats, normalize
from rcnjax.policies import init_params
from rcnjax.rollout import make_rollout

SMALL = ["env=inverted_pendulum", "physics=c", "population=8", "eval_episodes=2", "episode_length=100",
         "chunk_length=20", "timesteps=800"]


def test_paper_preset_settings():
    paper, openai = from_words(["es=paper"])[0], from_words([])[0]
    assert paper.eval_episodes == 1 and paper.output_tanh and paper.es.input_clip is None
    assert openai.eval_episodes == 4 and not openai.output_tanh and openai.es.input_clip == 5.0


def test_raw_observations_are_not_clipped():
    stats = init_stats(3)
    obs = jnp.array([100.0, -50.0, 0.5])
    assert np.array_equal(normalize(stats, obs, None), obs)
    assert np.array_equal(normalize(stats, obs, 5.0), jnp.array([5.0, -5.0, 0.5]))


@pytest.mark.parametrize("arch", ["mlp", "scn"])
def test_output_tanh_bounds_the_feed_forward_branch(arch):
    # Large weights drive raw outputs far past 1: with output_tanh the nonlinear branch stays within (-1, 1)
    # before the action bound (+-3 here) clips; without it the actions reach the bound.
    obs = jax.random.normal(jax.random.PRNGKey(1), (64, 5))
    actions = {}
    for output_tanh in (False, True):
        policy = make_policy(arch, 2, action_low=(-3.0, -3.0), action_high=(3.0, 3.0), action_bound="clip",
                             output_tanh=output_tanh)
        params = init_params(policy, jax.random.PRNGKey(0), 5)
        params = jax.tree_util.tree_map_with_path(
            lambda path, x: jnp.zeros_like(x) if "linear" in jax.tree_util.keystr(path)
            else 100.0 * jax.random.normal(jax.random.PRNGKey(2), x.shape), params)
        _, actions[output_tanh] = jax.vmap(lambda o: policy.apply({"params": params}, (), o))(obs)
    assert np.max(np.abs(actions[True])) <= 1.0 and np.max(np.abs(actions[False])) == 3.0


def test_alive_shift_lowers_training_fitness_by_the_episode_lengths():
    plain = train(from_words([*SMALL])[0])
    shifted = train(from_words([*SMALL, "es.alive_shift=1.0"])[0])
    first, other = plain.metrics[0], shifted.metrics[0]
    # The first generation rolls out the same members; fitness is each return minus its length.
    assert other["fitness_mean"] == pytest.approx(first["fitness_mean"] - first["episode_length_mean"], abs=1e-4)
    assert other["eval_return"] == first["eval_return"]  # evaluations are unshifted


def test_forward_distance_is_the_root_displacement():
    env = make_env("HalfCheetah-v4", physics="c")
    policy = make_policy("mlp", env.action_size)
    params = init_params(policy, jax.random.PRNGKey(0), env.observation_size)
    params = jax.tree_util.tree_map(lambda x: 0.3 * jnp.ones_like(x), params)  # moves the cheetah
    rollout = jax.jit(make_rollout(env, policy, 20, 10, None))
    batch = jax.tree_util.tree_map(lambda x: x[None], params)
    key = jax.random.PRNGKey(4)
    result = rollout(batch, init_stats(env.observation_size), key[None], jnp.zeros(1), jnp.ones(1, bool))
    reset_key, _ = jax.random.split(key)
    state, carry = env.reset(reset_key), ()
    start = float(state.pipeline_state.q[0])
    for _ in range(20):
        carry, action = policy.apply({"params": params}, carry, state.obs)
        state = env.step(state, action)
    assert abs(float(result.distances[0])) > 0.01
    assert float(result.distances[0]) == pytest.approx(float(state.pipeline_state.q[0]) - start, abs=1e-5)
