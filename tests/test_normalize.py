import jax
import jax.numpy as jnp
import numpy as np

from rcnjax import normalize


def test_running_stats_match_numpy_over_alive_steps(key):
    rng = np.random.default_rng(0)
    stats = normalize.init_stats(3)
    kept = []
    for batch in range(4):
        obs = rng.normal(loc=[10.0, -2.0, 0.0], scale=[3.0, 0.5, 1e-3], size=(50, 3)).astype(np.float32)
        obs[::7] = np.nan  # dead steps may hold anything, NaN included
        mask = rng.random(50) < 0.6
        mask[::7] = False
        shift = stats.mean
        moments = normalize.accumulate(normalize.zero_moments(3), jnp.asarray(obs), jnp.asarray(mask), shift)
        stats = jax.jit(normalize.update)(stats, moments, shift)
        kept.append(obs[mask])
    kept = np.concatenate(kept)
    assert float(stats.count) == len(kept)
    np.testing.assert_allclose(stats.mean, kept.mean(axis=0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(stats.std, np.maximum(kept.std(axis=0), normalize.MIN_STD), rtol=1e-4)


def test_empty_stats_are_identity_and_empty_batches_change_nothing():
    stats = normalize.init_stats(2)
    obs = jnp.array([[0.3, -4.0]])
    np.testing.assert_allclose(normalize.normalize(stats, obs, clip=5.0), obs)
    moments = normalize.accumulate(normalize.zero_moments(2), obs, jnp.array([False]), stats.mean)
    same = normalize.update(stats, moments, stats.mean)
    np.testing.assert_array_equal(same.count, 0.0)
    np.testing.assert_array_equal(same.mean, stats.mean)


def test_normalize_clips():
    stats = normalize.RunningStats(jnp.array(10.0), jnp.zeros(1), jnp.full(1, 10.0))  # std 1
    np.testing.assert_allclose(normalize.normalize(stats, jnp.array([[100.0], [-0.5]]), clip=5.0), [[5.0], [-0.5]])
