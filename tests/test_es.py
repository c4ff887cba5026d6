import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from rcnjax.algos import gradient_es as es


def test_centered_ranks_exact_values():
    ranks = es.centered_ranks(jnp.array([3.0, -1.0, 10.0, 0.5, 2.0]))
    np.testing.assert_allclose(ranks, [0.25, -0.5, 0.5, -0.25, 0.0])


def test_centered_ranks_under_jit():
    fitness = jax.random.normal(jax.random.PRNGKey(3), (64,))
    ranks = jax.jit(es.centered_ranks)(fitness)
    assert float(jnp.min(ranks)) == pytest.approx(-0.5) and float(jnp.max(ranks)) == pytest.approx(0.5)
    assert float(jnp.sum(ranks)) == pytest.approx(0.0, abs=1e-5)
    np.testing.assert_array_equal(np.argsort(ranks), np.argsort(fitness))


def test_zscore_exact_and_constant():
    np.testing.assert_allclose(es.zscore(jnp.array([1.0, 2.0, 3.0])), [-1.2247449, 0.0, 1.2247449], rtol=1e-6)
    np.testing.assert_array_equal(es.zscore(jnp.full(4, 7.0)), np.zeros(4))


def test_antithetic_noise_is_interleaved_pairs(key):
    noise = es.sample_noise(key, 0, 8, 5, antithetic=True)
    assert noise.shape == (8, 5)
    np.testing.assert_array_equal(noise[0::2], -noise[1::2])
    assert len(np.unique(np.asarray(noise[0::2, 0]))) == 4


@pytest.mark.parametrize("antithetic", [True, False])
def test_noise_rows_do_not_depend_on_the_split(key, antithetic):
    """A device generating rows 4..7 gets exactly rows 4..7 of the whole population's noise."""
    whole = es.sample_noise(key, 0, 8, 5, antithetic)
    np.testing.assert_array_equal(es.sample_noise(key, 4, 4, 5, antithetic), whole[4:])
    shares = [es.sample_noise(key, 2 * i, 2, 5, antithetic) for i in range(4)]
    np.testing.assert_allclose(sum(es.estimate_gradient(n, jnp.arange(2.0) + 2 * i, 0.1, population=8)
                                   for i, n in enumerate(shares)),
                               es.estimate_gradient(whole, jnp.arange(8.0), 0.1), rtol=1e-5, atol=1e-6)


def test_antithetic_gradient_points_along_true_gradient(key):
    """On f(x) = -|x - c|^2 the ES estimate from raw fitness aligns with -2 (x - c)."""
    dim, sigma = 20, 0.05
    c = jax.random.normal(jax.random.PRNGKey(7), (dim,))
    x = jnp.zeros(dim)
    noise = es.sample_noise(key, 0, 2000, dim, antithetic=True)
    fitness = -jnp.sum(jnp.square(x + sigma * noise - c), axis=1)
    estimate = es.estimate_gradient(noise, fitness - jnp.mean(fitness), sigma)
    true = -2.0 * (x - c)
    cosine = estimate @ true / (jnp.linalg.norm(estimate) * jnp.linalg.norm(true))
    assert float(cosine) > 0.95
    np.testing.assert_allclose(jnp.linalg.norm(estimate), jnp.linalg.norm(true), rtol=0.15)
    # With centered ranks the direction still holds.
    shaped = es.estimate_gradient(noise, es.centered_ranks(fitness), sigma)
    assert float(shaped @ true / (jnp.linalg.norm(shaped) * jnp.linalg.norm(true))) > 0.9


def _optimizer(name, learning_rate, lr_decay=1.0, weight_decay=0.0):
    """make_optimizer's rule and a function setting its hyperparameters before an update."""
    return es.make_optimizer(name), lambda state: es.set_hyperparameters(state, learning_rate, lr_decay, weight_decay)


@pytest.mark.parametrize("name", es.OPTIMIZERS)
def test_optimizer_ascends_with_negated_gradient(name):
    optimizer, setting = _optimizer(name, 0.1, lr_decay=0.999, weight_decay=0.01)
    params = jnp.array([1.0, -1.0])
    state = setting(jax.jit(optimizer.init)(params))
    ascent = jnp.array([1.0, 1.0])
    updates, state = jax.jit(optimizer.update)(-ascent, state, params)
    moved = optax.apply_updates(params, updates) - params
    assert jnp.all(moved > 0)


def test_sgd_learning_rate_decays_per_update():
    optimizer, setting = _optimizer("sgd", 1.0, lr_decay=0.5)
    params = jnp.zeros(1)
    state = optimizer.init(params)
    steps = []
    for _ in range(3):
        updates, state = optimizer.update(-jnp.ones(1), setting(state), params)
        steps.append(float(updates[0]))
    np.testing.assert_allclose(steps, [1.0, 0.5, 0.25])


@pytest.mark.parametrize("name, lr_decay, weight_decay", [("adam", 1.0, 0.25), ("sgd", 0.999, 0.0)])
def test_hyperparameters_as_state_give_the_updates_of_the_constant_rule_bit_for_bit(name, lr_decay, weight_decay):
    # the rule rcnjax built before its hyperparameters were data: constants closed over, a decay schedule
    schedule = optax.exponential_decay(0.01, 1, lr_decay) if lr_decay != 1.0 else 0.01
    constant = optax.chain(optax.add_decayed_weights(weight_decay), {"adam": optax.adam, "sgd": optax.sgd}[name](schedule))
    optimizer, setting = _optimizer(name, np.float32(0.01), np.float32(lr_decay), np.float32(weight_decay))
    params = jax.random.normal(jax.random.PRNGKey(0), (5,))
    old, new = constant.init(params), optimizer.init(params)
    for step in range(5):
        gradient = jax.random.normal(jax.random.PRNGKey(step + 1), (5,))
        old_updates, old = jax.jit(constant.update)(gradient, old, params)
        new_updates, new = jax.jit(optimizer.update)(gradient, setting(new), params)
        np.testing.assert_array_equal(old_updates, new_updates)


NOISE = jnp.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
FITNESS = jnp.array([1.0, 2.0, 3.0, 4.0])


def test_tell_against_hand_computed_values():
    # z-scores of 1..4: (f - 2.5) / sqrt(1.25); the estimate is (w0 - w2, w1 - w3) / (4 sigma) = -2/sqrt(5) each
    # with sigma 0.5, and SGD at lr 0.1 ascends it: 0.1 * -2/sqrt(5) = -0.0894427.
    optimizer, setting = _optimizer("sgd", 0.1)
    params = {"w": jnp.zeros(2)}
    new, _, fitness = es.tell(params, setting(optimizer.init(params)), NOISE, FITNESS, optimizer, 0.5, es.zscore, 4)
    np.testing.assert_allclose(new["w"], [-0.2 / np.sqrt(5)] * 2, rtol=1e-6)
    np.testing.assert_array_equal(fitness, FITNESS)


def test_tell_split_over_two_devices_equals_the_whole():
    from jax.sharding import Mesh, PartitionSpec

    from rcnjax.mesh import AXIS, OVER_MESH

    optimizer, setting = _optimizer("adam", 0.01)
    params = {"w": jnp.array([0.3, -0.2])}
    whole = es.tell(params, setting(optimizer.init(params)), NOISE, FITNESS, optimizer, 0.02, es.centered_ranks, 4)
    mesh = Mesh(np.asarray(jax.devices()[:2]), (AXIS,))
    share = lambda noise, fitness: es.tell(params, setting(optimizer.init(params)), noise, fitness, optimizer, 0.02,
                                           es.centered_ranks, 4, OVER_MESH)
    split = jax.shard_map(share, mesh=mesh, in_specs=(PartitionSpec(AXIS), PartitionSpec(AXIS)),
                          out_specs=PartitionSpec(), check_vma=False)(NOISE, FITNESS)
    for a, b in zip(jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(split)):
        np.testing.assert_allclose(a, b, rtol=1e-6)


def test_shaping_is_a_function_chosen_by_name_once():
    from rcnjax.names import FITNESS_SHAPINGS

    assert tuple(es.SHAPINGS) == FITNESS_SHAPINGS
    assert es.make_shaping("zscore") is es.zscore and es.make_shaping("centered_rank") is es.centered_ranks
    with pytest.raises(ValueError, match="unknown fitness shaping 'rank'; valid choices: centered_rank, zscore"):
        es.make_shaping("rank")
