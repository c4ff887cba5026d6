"""Running observation statistics as a pytree (mean and variance over alive steps, as in Salimans et al. 2017)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

MIN_STD = 1e-2
"""Lower bound on the standard deviation used to scale observations (OpenAI ES uses the same floor)."""


@struct.dataclass
class RunningStats:
    """Count, mean and summed squared deviations (M2) of every observation seen so far."""

    count: jax.Array  # ()
    mean: jax.Array  # (obs_size,)
    m2: jax.Array  # (obs_size,)

    @property
    def variance(self) -> jax.Array:
        """Variance of the data seen, 1 before any."""
        return jnp.where(self.count > 0, self.m2 / jnp.maximum(self.count, 1.0), 1.0)

    @property
    def std(self) -> jax.Array:
        """Standard deviation, 1 before any data, floored at MIN_STD."""
        return jnp.sqrt(jnp.maximum(self.variance, MIN_STD**2))


@struct.dataclass
class Moments:
    """Sums over a batch of observations, taken about a fixed shift (the current mean) for accuracy."""

    count: jax.Array  # ()
    sum: jax.Array  # (obs_size,)
    sumsq: jax.Array  # (obs_size,)


def init_stats(obs_size: int) -> RunningStats:
    """Statistics of no data: normalising with them is the identity."""
    return RunningStats(jnp.zeros(()), jnp.zeros((obs_size,)), jnp.zeros((obs_size,)))


def zero_moments(obs_size: int) -> Moments:
    """Empty accumulator."""
    return Moments(jnp.zeros(()), jnp.zeros((obs_size,)), jnp.zeros((obs_size,)))


def accumulate(moments: Moments, obs: jax.Array, mask: jax.Array, shift: jax.Array) -> Moments:
    """Adds the rows of `obs` (batch, obs_size) where `mask` (batch,) is true."""
    centered = jnp.where(mask[:, None], obs - shift, 0.0)  # where, not multiply: dead rows may hold NaN
    return Moments(
        moments.count + jnp.sum(mask),
        moments.sum + jnp.sum(centered, axis=0),
        moments.sumsq + jnp.sum(jnp.square(centered), axis=0),
    )


def update(stats: RunningStats, moments: Moments, shift: jax.Array) -> RunningStats:
    """Merges batch moments into running statistics (Chan et al.'s parallel update)."""
    n = moments.count
    safe_n = jnp.maximum(n, 1.0)
    batch_mean = shift + moments.sum / safe_n
    batch_m2 = jnp.maximum(moments.sumsq - jnp.square(moments.sum) / safe_n, 0.0)
    total = stats.count + n
    safe_total = jnp.maximum(total, 1.0)
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * n / safe_total
    m2 = stats.m2 + batch_m2 + jnp.square(delta) * stats.count * n / safe_total
    merged = RunningStats(total, mean, m2)
    return jax.tree_util.tree_map(lambda new, old: jnp.where(n > 0, new, old), merged, stats)


def normalize(stats: RunningStats, obs: jax.Array, clip: float | None) -> jax.Array:
    """(obs - mean) / std, clipped to [-clip, clip] (not clipped where clip is None)."""
    scaled = (obs - stats.mean) / stats.std
    return scaled if clip is None else jnp.clip(scaled, -clip, clip)
