"""Every registered env builds, resets and steps on MJX; solver options reach the model."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax.envs import ENV_NAMES, action_bounds, make_env

SIZES = {  # (observations, actions)
    "hopper": (11, 3), "halfcheetah": (17, 6), "walker2d": (17, 6), "ant": (27, 8), "humanoid": (244, 17),
    "swimmer": (8, 2), "inverted_pendulum": (4, 1), "inverted_double_pendulum": (8, 1), "reacher": (11, 2),
}


def test_registry_is_complete():
    assert set(ENV_NAMES) == set(SIZES)


@pytest.mark.parametrize("name", ENV_NAMES)
def test_env_builds_and_steps(name):
    env = make_env(name)
    assert (env.observation_size, env.action_size) == SIZES[name]
    low, high = action_bounds(env)
    assert len(low) == len(high) == env.action_size and all(lo < hi for lo, hi in zip(low, high))

    @jax.jit
    def reset_and_step(key):
        state = env.reset(key)
        return state, env.step(state, jnp.full(env.action_size, 0.5) * jnp.asarray(high))

    first, second = reset_and_step(jax.random.PRNGKey(0))
    assert first.obs.shape == second.obs.shape == (env.observation_size,)
    assert np.isfinite(second.obs).all() and np.isfinite(float(second.reward))
    assert not np.array_equal(first.obs, second.obs)  # the physics moved


def test_solver_options_reach_the_model():
    assert make_env("hopper").sys.opt.iterations == 1  # the registry's fast default
    env = make_env("hopper", iterations=3, ls_iterations=7)
    assert (env.sys.opt.iterations, env.sys.opt.ls_iterations) == (3, 7)


def test_unknown_env_names_the_choices():
    with pytest.raises(ValueError, match="valid choices: hopper, halfcheetah"):
        make_env("nope")
