"""The original code's behaviours as options: gates=original, carry=persist, es.shared_noise, es.explore=per_step
and the es=paper-code preset that gathers them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax import from_words, make_setup
from rcnjax.config import ConfigError, Launch
from rcnjax.mesh import LOCAL
from rcnjax.normalize import init_stats
from rcnjax.policies import init_params, make_policy
from rcnjax.rollout import make_step
from rcnjax.algos.es import ES
from rcnjax.loop import train
from rcnjax.model import make_model

from test_checkpoint import assert_resume_is_exact

SMALL = ["env=inverted_pendulum", "physics=c", "population=8", "eval_episodes=2", "episode_length=100",
         "chunk_length=20"]


def _random_params(policy, key, size=4):
    params = init_params(policy, key, size)
    leaves, tree = jax.tree_util.tree_flatten(params)
    keys = jax.random.split(key, len(leaves))
    return jax.tree_util.tree_unflatten(tree, [0.5 * jax.random.normal(k, x.shape) for k, x in zip(keys, leaves)])


def test_original_gru_gates_are_the_original_code_s(key):
    policy = make_policy("gru", 2, hidden_size=3, gates="original", action_bound="clip")
    params = _random_params(policy, key)
    h, x = jnp.array([0.3, -0.2, 0.5]), jnp.array([0.1, -1.0, 0.4, 2.0])
    w_in = params["input"]["kernel"]  # (4, 9): update, reset, candidate
    u_rec, c_rec = params["recurrent"]["kernel"], params["candidate"]["kernel"]
    u = np.tanh(x @ w_in[:, :3] + h @ u_rec[:, :3])
    r = np.tanh(x @ w_in[:, 3:6] + h @ u_rec[:, 3:])
    expected = u * h + (1 - u) * np.tanh(x @ w_in[:, 6:] + (r * h) @ c_rec)
    new_h, _ = policy.apply({"params": params}, h, x)
    np.testing.assert_allclose(new_h, expected, rtol=1e-5)
    assert new_h.shape == (3,)


def test_original_lstm_gates_are_the_original_code_s(key):
    policy = make_policy("lstm", 2, hidden_size=3, gates="original", action_bound="clip")
    params = _random_params(policy, key)
    c, h, x = jnp.array([0.3, -0.2, 0.5]), jnp.array([-0.1, 0.4, 0.2]), jnp.array([0.1, -1.0, 0.4, 2.0])
    pre = x @ params["input"]["kernel"] + h @ params["recurrent"]["kernel"]
    i, f, g, o = np.split(np.asarray(pre), 4)
    new_c = np.tanh(f) * c + np.tanh(i) / (1 + np.exp(-g))
    (got_c, got_h), _ = policy.apply({"params": params}, (c, h), x)
    np.testing.assert_allclose(got_c, new_c, rtol=1e-5)
    np.testing.assert_allclose(got_h, np.tanh(o) * np.tanh(new_c), rtol=1e-5)


def test_original_lstm_gates_let_a_perturbation_of_zero_weights_reach_the_action_at_third_order(key):
    """From all-zero weights a perturbation sigma * eps moves an original (tanh-gated) LSTM's action by
    O(sigma^3): i ~ sigma, c ~ sigma, o ~ sigma, h = o tanh(c) ~ sigma^2, action ~ sigma^3; with sigmoid gates
    (0.5 at zero) by O(sigma^2)."""
    orders = {}
    for gates in ("standard", "original"):
        policy = make_policy("lstm", 2, hidden_size=3, gates=gates, action_bound="clip")
        eps = _random_params(policy, key)
        act = lambda sigma: policy.apply({"params": jax.tree_util.tree_map(lambda e: sigma * e, eps)},
                                         policy.initial_carry(()), jnp.ones(4))[1]
        orders[gates] = float(np.log2(np.abs(act(2e-2)).sum() / np.abs(act(1e-2)).sum()))
    assert orders["standard"] == pytest.approx(2, abs=0.1)
    assert orders["original"] == pytest.approx(3, abs=0.1)


def test_paper_code_preset_gathers_the_options_and_the_original_biases():
    rnn = from_words(["es=paper-code", "arch=rnn", "env=HalfCheetah-v4"])[0]
    assert (rnn.gates, rnn.carry, rnn.es.explore, rnn.es.shared_noise, rnn.es.name) == (
        "original", "persist", "per_step", True, "paper-code")
    assert rnn.population == 20 and rnn.es.optimizer == "sgd" and rnn.use_bias
    assert from_words(["es=paper-code", "arch=lstm"])[0].use_bias
    assert not from_words(["es=paper-code", "arch=rcn"])[0].use_bias
    assert not from_words(["es=paper-code", "arch=rnn", "use_bias=false"])[0].use_bias
    assert from_words(["es=paper-code", "arch=rcn", "carry=reset"])[0].carry == "reset"  # single options on top
    with pytest.raises(ConfigError, match="es.explore=per_step"):
        from_words(["es.explore=per_step"])[0]
    with pytest.raises(ConfigError, match="valid choices: reset, persist"):
        from_words(["carry=forever"])[0]


def test_per_step_epsilon_falls_within_an_episode():
    env_free_policy = make_policy("mlp", 1, hidden_size=2)

    class Env:  # the smallest env make_step needs: it records nothing, the actions are what we look at
        def step(self, state, action):
            return state

    class State:
        obs = jnp.zeros(3)
        reward = done = jnp.zeros(())
        info = {}

        def replace(self, **kwargs):
            return self

    params = init_params(env_free_policy, jax.random.PRNGKey(0), 3)
    stats = init_stats(3)
    step = make_step(Env(), env_free_policy, None, explore=True, epsilon_decay=0.25)
    actions = [step(params, stats, jax.random.PRNGKey(1), 1.0, State(), (), True, t)[2] for t in range(8)]
    # epsilon 1 - 0.25 t: always random at t = 0, never from t = 4 on (the zero-initialised output gives 0)
    assert float(actions[0][0]) != 0.0
    assert all(float(a[0]) == 0.0 for a in actions[4:])


def test_per_step_epsilons_of_a_generation_follow_the_members_order():
    config = from_words([*SMALL, "es=paper-code", "es.explore_timesteps=100000", "eval_episodes=2"])[0]
    model = make_model(config)
    generation = ES(config, model, shares=1)
    state = generation.init(jax.random.PRNGKey(0), generation.hyperparameters(config)).replace(timesteps=jnp.asarray(4400, jnp.int32),
                                                           generation=jnp.asarray(2, jnp.int32))
    ids = jnp.arange(config.population + config.eval_episodes)
    epsilons = generation.per_step_epsilons(state, ids)
    assert config.population == 8
    mean_length = 4400 / (2 * 8 + 2 * 2)  # two generations of 8 members and 2 evaluations: 220 steps each
    np.testing.assert_allclose(epsilons, 1 - (4400 + ids * mean_length + 1) / 100_000, rtol=1e-6)
    batch = generation.perturb(state, jnp.asarray(True), LOCAL)
    assert float(batch.epsilons[-1]) > 0  # the evaluation episodes are explored too


def test_shared_noise_gives_every_trial_the_same_perturbations():
    noises = {}
    for shared in (False, True):
        config = from_words([*SMALL, f"es.shared_noise={shared}", "trials=2"])[0]
        model = make_model(config)
        generation = ES(config, model, shares=1)
        states = [generation.init(jax.random.PRNGKey(seed), generation.hyperparameters(config)) for seed in (0, 1)]
        noises[shared] = [generation.perturb(s, jnp.asarray(True), LOCAL) for s in states]
    assert not np.allclose(noises[False][0].asked, noises[False][1].asked)
    np.testing.assert_array_equal(noises[True][0].asked, noises[True][1].asked)
    assert not np.array_equal(noises[True][0].keys, noises[True][1].keys)  # resets and exploration still differ


PERSIST = [*SMALL, "arch=rcn", "carry=persist", "timesteps=100000"]


def test_persisted_carry_continues_from_where_each_member_ended():
    config = from_words(PERSIST)[0]
    setup = make_setup(config)
    step = jax.jit(setup.generation)
    state = setup.initial_state()
    members, evals = state.carry
    assert members.shape == (1, 8, 32) and evals.shape == (1, 2, 32) and not np.any(members)
    first, _ = step(state)
    second, _ = step(first)
    assert np.all(np.any(first.carry[0] != 0, axis=-1)) and np.all(np.any(first.carry[1] != 0, axis=-1))
    assert not np.allclose(first.carry[0], second.carry[0])
    # Starting the second generation from reset carries changes its episodes: the carry is used.
    reset = step(first.replace(carry=jax.tree_util.tree_map(jnp.zeros_like, first.carry)))[1]
    assert float(reset["fitness_mean"][0]) != float(step(first)[1]["fitness_mean"][0])


@pytest.mark.slow  # long (the default run's budget); `make test-slow`
def test_persisted_carry_is_the_same_on_one_and_two_devices_and_resumes_exactly(tmp_path):
    # MJX: C runs one device per process. 3 evaluations: the two devices' shares are uneven.
    config = from_words([*PERSIST, "physics=mjx", "eval_episodes=3"])[0]
    states = []
    for devices in (1, 2):  # two generations: the second starts from the carries the shares gathered
        setup = make_setup(config, Launch(devices=devices))
        step = jax.jit(setup.generation)
        states.append(step(step(setup.initial_state())[0])[0])
    # Batched sums round in another order on two devices (as in test_trainer's sharded test): a member given
    # another member's carry would be off by O(1), not by this drift.
    for x, y in zip(jax.tree_util.tree_leaves(states[0]), jax.tree_util.tree_leaves(states[1])):
        np.testing.assert_allclose(x, y, rtol=1e-2, atol=1e-3)
    assert_resume_is_exact(config, tmp_path)
