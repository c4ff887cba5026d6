"""physics=c steps only the members that are alive: the same returns, lengths and observation statistics as
stepping everyone, for fewer member steps."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax.tasks.physics_c import CEngine
from rcnjax.tasks.registry import c_engine, make_env
from rcnjax.normalize import init_stats
from rcnjax.policies import init_params, make_policy
from rcnjax.rollout import make_rollout


def _rollout(name, members):
    """The rollout's outputs and how many single-member control steps the C engine took for it."""
    env = make_env(name, physics="c")
    engine = c_engine(env)
    policy = make_policy("mlp", env.action_size)
    params = init_params(policy, jax.random.PRNGKey(0), env.observation_size)
    keys = jax.random.split(jax.random.PRNGKey(1), members)
    # Perturbed saturating policies: each falls at its own step, so members die at different times.
    batch = jax.vmap(lambda k: jax.tree_util.tree_map(
        lambda x: 0.5 + 0.3 * jax.random.normal(k, x.shape), params))(keys)
    rollout = jax.jit(make_rollout(env, policy, 200, 20, 5.0))
    alive = jnp.arange(members) < members - 2  # two members start dead, as unused evaluation slots do
    before = engine.member_steps()
    out = jax.device_get(rollout(batch, init_stats(env.observation_size), keys, jnp.zeros(members), alive))
    return out, engine.member_steps() - before


@pytest.mark.parametrize("name", ["hopper", "Hopper-v4"])
def test_alive_only_stepping_matches_stepping_everyone(name, monkeypatch):
    alive_only, alive_steps = _rollout(name, 8)
    step = CEngine.step
    monkeypatch.setattr(CEngine, "step", lambda self, rows, ctrl, skip: step(self, rows, ctrl, jnp.zeros_like(skip)))
    everyone, every_steps = _rollout(name, 8)
    assert np.array_equal(alive_only.returns, everyone.returns)
    assert np.array_equal(alive_only.lengths, everyone.lengths)
    assert np.array_equal(alive_only.moments.sum, everyone.moments.sum)
    assert np.array_equal(alive_only.moments.sumsq, everyone.moments.sumsq)
    # Only alive members were stepped (counted by the C library): their steps, and no more.
    assert alive_steps == int(alive_only.lengths.sum()) < every_steps


def test_a_trial_that_has_used_its_budget_steps_no_member():
    from rcnjax.config import Launch, from_words
    from rcnjax.loop import make_setup

    config = from_words(["env=Hopper-v4", "physics=c", "population=4", "eval_episodes=1", "episode_length=40",
                        "chunk_length=20", "trials=2", "timesteps=1000"])[0]
    setup = make_setup(config, Launch(devices=1))
    start = setup.initial_state()
    generation = jax.jit(setup.generation)
    both, both_metrics = jax.device_get(generation(start))
    finished = start.replace(timesteps=start.timesteps.at[0].set(config.timesteps))
    one, one_metrics = jax.device_get(generation(finished))
    assert not one_metrics["active"][0] and one_metrics["steps_run"][0] == 0  # its batch never stepped
    jax.tree_util.tree_map(lambda a, b: np.testing.assert_array_equal(a[0], b[0]), one, jax.device_get(finished))
    # The other trial's generation is the same as when both train.
    jax.tree_util.tree_map(lambda a, b: np.testing.assert_array_equal(a[1], b[1]), one, both)
    assert one_metrics["eval_return"][1] == both_metrics["eval_return"][1]
