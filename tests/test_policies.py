import jax
import jax.numpy as jnp
import pytest

from rcnjax import policies
from rcnjax.policies import ARCH_NAMES, DEFAULT_HIDDEN_SIZE, TCN_WINDOW, init_params, param_count

OBS, ACT = 11, 3  # hopper
# The paper's architectures without biases on hopper (11 observations, 3 actions).
EXPECTED_PARAMS = {"mlp": 4992, "scn": 513, "rnn": 1472, "rcn": 1505, "gru": 4224, "lstm": 5600, "tcn": 1457}
RECURRENT = {"rnn", "rcn", "gru", "lstm"}
MEMORY = RECURRENT | {"tcn"}  # tcn remembers a window of observations


def make_policy(arch, action_size, **kwargs):
    return policies.make_policy(arch, action_size, observation_size=OBS, **kwargs)


def random_params(policy, key, obs_size=OBS, scale=0.5):
    """Parameters with every leaf random (the output maps start at zero, which hides any dependence)."""
    params = init_params(policy, key, obs_size)
    leaves, tree = jax.tree_util.tree_flatten(params)
    keys = jax.random.split(key, len(leaves))
    return jax.tree_util.tree_unflatten(tree, [scale * jax.random.normal(k, x.shape) for k, x in zip(keys, leaves)])


def test_output_maps_start_at_zero(key):
    policy = make_policy("rcn", ACT)
    params = init_params(policy, key, OBS)
    assert not params["linear"]["kernel"].any() and not params["readout"]["kernel"].any()
    assert params["input"]["kernel"].any() and params["recurrent"]["kernel"].any()


def test_registry_matches_expectations():
    assert set(ARCH_NAMES) == set(EXPECTED_PARAMS)


@pytest.mark.parametrize("arch", ARCH_NAMES)
def test_parameter_count_without_bias(arch, key):
    assert param_count(init_params(make_policy(arch, ACT), key, OBS)) == EXPECTED_PARAMS[arch]


@pytest.mark.parametrize("arch", ARCH_NAMES)
def test_bias_toggle_adds_a_bias_to_every_affine_map(arch, key):
    without = init_params(make_policy(arch, ACT), key, OBS)
    with_bias = init_params(make_policy(arch, ACT, use_bias=True), key, OBS)
    dense_layers = jax.tree_util.tree_leaves(jax.tree_util.tree_map(lambda x: 1, without))
    biases = [p for p, _ in jax.tree_util.tree_flatten_with_path(with_bias)[0] if p[-1].key == "bias"]
    assert len(biases) >= 1 and param_count(with_bias) > param_count(without)
    # Every kernel except the bias-free recurrent one gains exactly one bias vector.
    recurrent = 1 if arch in RECURRENT else 0
    assert len(biases) == len(dense_layers) - recurrent
    assert not any(p[-1].key == "bias" for p, _ in jax.tree_util.tree_flatten_with_path(without)[0])


@pytest.mark.parametrize("arch", ARCH_NAMES)
def test_carry_shapes_and_action_shape(arch, key):
    policy = make_policy(arch, ACT)
    params = init_params(policy, key, OBS)
    carry = policy.initial_carry((5,))
    if arch == "lstm":
        assert [c.shape for c in carry] == [(5, 32), (5, 32)]
    elif arch == "tcn":
        assert [c.shape for c in carry] == [(5, TCN_WINDOW, OBS), (5, 16)]
    elif arch in RECURRENT:
        assert carry.shape == (5, DEFAULT_HIDDEN_SIZE[arch])
    else:
        assert carry == ()
    new_carry, action = policy.apply({"params": params}, carry, jnp.ones((5, OBS)))
    assert action.shape == (5, ACT)
    assert jax.tree_util.tree_structure(new_carry) == jax.tree_util.tree_structure(carry)


@pytest.mark.parametrize("arch", ARCH_NAMES)
def test_memory_only_in_recurrent_archs(arch, key):
    """Same final observation after different histories: only a recurrent policy's action differs."""
    policy = make_policy(arch, ACT)
    params = random_params(policy, jax.random.PRNGKey(1))
    histories = jax.random.normal(key, (2, 4, OBS))
    last = jnp.ones((OBS,))
    actions = []
    for history in histories:
        carry = policy.initial_carry(())
        for obs in history:
            carry, _ = policy.apply({"params": params}, carry, obs)
        actions.append(policy.apply({"params": params}, carry, last)[1])
    differs = not jnp.allclose(actions[0], actions[1], atol=1e-6)
    assert differs == (arch in MEMORY)


@pytest.mark.parametrize("bound", ["tanh", "clip"])
def test_actions_stay_in_the_env_range(bound, key):
    low, high = (-0.4, -3.0), (0.4, 3.0)
    policy = make_policy("mlp", 2, action_low=low, action_high=high, action_bound=bound)
    params = random_params(policy, key, scale=20.0)  # drive the outputs far out of range
    _, action = policy.apply({"params": params}, (), 10.0 * jax.random.normal(key, (100, OBS)))
    assert jnp.all(action >= jnp.array(low)) and jnp.all(action <= jnp.array(high))
    assert jnp.max(action[:, 1]) > 2.5  # the range is used, not just respected


def test_unknown_arch_names_the_choices():
    with pytest.raises(ValueError, match="valid choices: mlp, scn, rnn, rcn, gru, lstm, tcn"):
        make_policy("nope", 3)
