"""arch=tcn, the temporal-convolution control net: its carry is the window of recent observations, and a step is
the causal dilated convolution over that window, summed with the linear module."""

import jax
import jax.numpy as jnp
import numpy as np

from rcnjax.policies import TCN_DILATIONS, TCN_WINDOW, init_params, make_policy, param_count

from test_policies import random_params

OBS, ACT = 5, 2


def _convolved(params, window):
    """The convolutions by hand: y[t] = tanh(x[t] K_0 + x[t + d] K_1), no padding, layer after layer."""
    x = np.asarray(window, np.float64)
    for layer, d in enumerate(TCN_DILATIONS):
        kernel = np.asarray(params[f"conv{layer}"]["kernel"], np.float64)
        x = np.tanh(np.stack([x[t] @ kernel[0] + x[t + d] @ kernel[1] for t in range(len(x) - d)]))
    assert len(x) == 1  # the receptive field is the window: one output step
    return x[0]


def test_tcn_carry_holds_the_last_window_and_a_step_is_the_convolution_over_it(key):
    policy = make_policy("tcn", ACT, observation_size=OBS, action_bound="clip", action_low=(-9.0,) * ACT,
                         action_high=(9.0,) * ACT)
    params = random_params(policy, key, OBS)
    observations = np.asarray(jax.random.normal(jax.random.PRNGKey(1), (12, OBS)))
    step = jax.jit(lambda carry, obs: policy.apply({"params": params}, carry, obs))
    carry = policy.initial_carry(())
    for t, obs in enumerate(observations):
        carry, action = step(carry, jnp.asarray(obs))
        seen = observations[max(0, t + 1 - TCN_WINDOW):t + 1]
        expected_window = np.concatenate([np.zeros((TCN_WINDOW - len(seen), OBS)), seen])
        np.testing.assert_allclose(carry[0], expected_window, rtol=1e-6)
        features = _convolved(params, expected_window)
        np.testing.assert_allclose(carry[1], features, rtol=1e-4, atol=1e-6)
        expected = obs @ np.asarray(params["linear"]["kernel"]) + features @ np.asarray(params["readout"]["kernel"])
        np.testing.assert_allclose(action, expected, rtol=1e-4, atol=1e-5)


def test_tcn_has_about_rcn_s_parameter_count(key):
    for obs, act in ((8, 2), (11, 3), (17, 6)):  # Swimmer, Hopper, HalfCheetah
        policies = {arch: make_policy(arch, act, observation_size=obs) for arch in ("rcn", "tcn")}
        counts = {arch: param_count(jax.eval_shape(lambda k: init_params(policy, k, obs), key))  # shapes only
                  for arch, policy in policies.items()}
        assert abs(counts["tcn"] - counts["rcn"]) <= 0.1 * counts["rcn"], counts
