"""A toy algorithm written outside rcnjax, as a user would add one: random search around the best policy so far,
with its own settings (`toy.step`). `TOY` is its declaration; registering it is one line,
`rcnjax.algos.ALGORITHMS["toy"] = "toy_algorithm:TOY"`, before `rcnjax.config` is first imported."""

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from jax.flatten_util import ravel_pytree

from rcnjax import normalize
from rcnjax.algos.spec import AlgorithmSpec, median
from rcnjax.columns import LOOP_COLUMNS, Column
from rcnjax.options import checked
from rcnjax.policies import init_params
from rcnjax.rollout import make_rollout


@dataclass(frozen=True)
class ToyConfig:
    """Random search's settings."""

    step: float = checked(0.3, "positive")
    """Standard deviation of the samples drawn around the best policy so far."""


@struct.dataclass
class SearchState:
    params: Any
    obs_stats: normalize.RunningStats
    key: jax.Array
    generation: jax.Array
    timesteps: jax.Array
    best_return: jax.Array


COLUMNS = (*LOOP_COLUMNS, Column("sample_max", float, "generation"), Column("generation_timesteps", int,
                                                                             "generation"))


class RandomSearch:
    """Samples `population` policies around the best so far and keeps the best of them if it beats it."""

    columns = COLUMNS

    def __init__(self, config, model, shares, step: float):
        self.config, self.model, self.step = config, model, step
        self.rollout = make_rollout(model.env, model.policy, config.episode_length, config.chunk_length, None)

    def hyperparameters(self, config):
        return {}  # none: the step size is a constant of the program

    def init(self, key, hyper):
        params = init_params(self.model.policy, key, self.model.env.observation_size)
        zero = jnp.zeros((), jnp.int32)
        return SearchState(params, normalize.init_stats(self.model.env.observation_size), key, zero, zero,
                           jnp.full((), -jnp.inf))

    def generation(self, state, comm):
        n = self.config.population
        key = jax.random.fold_in(state.key, state.generation)
        flat, unravel = ravel_pytree(state.params)
        samples = flat + self.step * jax.random.normal(key, (n, flat.shape[0]))
        result = self.rollout(jax.vmap(unravel)(samples), state.obs_stats, jax.random.split(key, n), jnp.zeros(n),
                              jnp.ones(n, bool))
        best = jnp.argmax(result.returns)
        better = result.returns[best] > state.best_return
        steps = jnp.sum(result.lengths)
        new = state.replace(params=jax.tree_util.tree_map(lambda new, old: jnp.where(better, new, old),
                                                          unravel(samples[best]), state.params),
                            best_return=jnp.maximum(state.best_return, result.returns[best]),
                            generation=state.generation + 1, timesteps=state.timesteps + steps)
        return new, {"generation": new.generation, "timesteps": new.timesteps, "eval_return": new.best_return,
                     "sample_max": result.returns[best], "generation_timesteps": steps,
                     "active": jnp.ones((), bool), "evaluated": jnp.ones((), bool)}


class ToySpec(AlgorithmSpec):
    name = "toy"
    settings = ToyConfig
    doc = "random search around the best policy so far (toy.step sets its step)"
    columns = COLUMNS
    unit = "round"
    units = "rounds"
    usage = (("algo=toy", "train by random search (its settings: toy.KEY=VALUE)"),)

    @staticmethod
    def implementation(config, model, shares):
        return RandomSearch(config, model, shares, config.toy.step)

    def describe(self, config):
        return f"toy random search, {config.population} samples of step {config.toy.step:g}"

    def progress(self, row):
        return f"sample max {row['sample_max']:9.1f}"

    def overview(self, rows):
        return {"sample_max": median(rows, "sample_max")}


TOY = ToySpec()
