"""physics=c: MuJoCo's C engine behind the same env definitions gives MJX's returns, and trains."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax import from_words
from rcnjax.loop import train
from rcnjax.tasks.registry import make_env

BATCH, STEPS = 4, 30


def rollout(env, key):
    """STEPS control steps of a fixed smooth open-loop action pattern, from the env's own resets."""
    state = jax.vmap(env.reset)(jax.random.split(key, BATCH))
    phases = jnp.arange(env.action_size)[None, None, :] + jnp.arange(BATCH)[None, :, None]
    actions = 0.5 * jnp.sin(0.3 * jnp.arange(STEPS)[:, None, None] + phases)

    def body(state, action):
        state = jax.vmap(env.step)(state, action)
        return state, (state.reward, state.done, state.obs)

    return jax.lax.scan(body, state, actions)[1]


@pytest.mark.parametrize("name", ["hopper", *(pytest.param(n, marks=pytest.mark.slow)
                                             for n in ("walker2d", "halfcheetah", "swimmer"))])
def test_c_physics_gives_mjx_returns(name):
    """Same model, same state, same actions: the first steps agree to float32 tolerance, and so do the returns
    up to the slow growth of float32-versus-float64 differences through contacts (halfcheetah's, from about
    step 4). The solver is run to convergence (100 iterations) so that both engines solve the same problem; at
    (1, 4) iterations the two solvers stop at different points (MJX also carries its warm start between
    control steps)."""
    key = jax.random.PRNGKey(3)
    results = {}
    for physics in ("mjx", "c"):
        env = make_env(name, physics=physics, iterations=100, ls_iterations=50)
        results[physics] = jax.device_get(jax.jit(rollout, static_argnums=0)(env, key))
    (mjx_reward, mjx_done, mjx_obs), (c_reward, c_done, c_obs) = results["mjx"], results["c"]
    np.testing.assert_array_equal(mjx_done, c_done)
    np.testing.assert_allclose(c_obs[:3], mjx_obs[:3], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(c_reward[:10], mjx_reward[:10], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(c_reward.sum(axis=0), mjx_reward.sum(axis=0), rtol=2e-3, atol=2e-3)
    assert np.abs(mjx_reward.sum(axis=0)).max() > 0.1  # the bodies did move


def test_c_physics_trains_with_the_same_loop():
    result = train(from_words(["env=hopper", "physics=c", "population=8", "eval_episodes=2", "episode_length=100",
                              "chunk_length=20", "timesteps=2000"])[0])
    assert len(result.metrics) >= 2
    assert np.isfinite([r["fitness_mean"] for r in result.metrics]).all()
    assert result.metrics[0]["generation_timesteps"] > 0


@pytest.mark.slow  # the default suite's longest test (8 min of 84 on one shared core): a build, like the other brax ones
def test_brax_humanoid_runs_on_c_from_the_model_brax_loads():
    """brax fuses humanoid's jointless bodies (14 in the file, 12 in brax's model); the C physics loads the same
    fused model, so brax's observation (body inertias and velocities from x and xd) is computed from C's frames.
    At the reset they agree with MJX's outside the free joint's quaternion (C normalises brax's noisy one); the
    first steps' rewards agree closely (the contact solvers then part: MJX's float32, C's float64)."""
    key = jax.random.PRNGKey(3)
    results, models = {}, {}
    for physics in ("mjx", "c"):
        env = make_env("humanoid", physics=physics, iterations=100, ls_iterations=50)
        models[physics] = env.unwrapped.physics.model if physics == "c" else env.unwrapped.sys.mj_model
        first = jax.vmap(env.reset)(jax.random.split(key, BATCH)).obs
        results[physics] = (jax.device_get(first), *jax.device_get(jax.jit(rollout, static_argnums=0)(env, key)))
    assert models["c"].nbody == models["mjx"].nbody == 12
    (mjx_first, mjx_reward, mjx_done, _), (c_first, c_reward, c_done, _) = results["mjx"], results["c"]
    outside_quaternion = np.r_[0:1, 5:c_first.shape[-1]]  # obs starts at q[2:]: z, then the quaternion q[3:7]
    np.testing.assert_allclose(c_first[:, outside_quaternion], mjx_first[:, outside_quaternion], atol=1e-5)
    np.testing.assert_array_equal(mjx_done[:5], c_done[:5])
    np.testing.assert_allclose(c_reward[:5], mjx_reward[:5], rtol=1e-3)
