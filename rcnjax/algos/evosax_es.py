"""evosax's distribution-based strategies as strategies of the ES algorithm (`es.name=evosax:<Strategy>`).

The generation is ES's (`rcnjax.algos.es.ES`: the same members, rollout, evaluation of the mean, observation
statistics and metrics), with the members and the update the strategy's (`ask`, `tell`): every device asks the
strategy for the whole population with the same key (so `ask` is replicated and only fitness crosses devices),
rolls out its share, gathers everyone's fitness and tells the strategy, replicated. The strategy's state is the
ES state's `strategy`, checkpointed and resumed as rcnjax's strategy's is. evosax minimises: it is told the
negated returns.

The strategies run at evosax's default hyperparameters, each settable as `es.params.NAME=`, with two changes
sized for a policy's weights: the members' starting std is `es.sigma` (SimpleES's 2.5 times it, `START_STD`), not
evosax's 1.0 (a perturbation of std 1 saturates every action of a small policy, and nothing is learnt; xNES's
std_init is its square root, see `hyperparameters`), and the gradient strategies (ARS, Open_ES, PGPE) step with
`es.optimizer` at `es.learning_rate`, as rcnjax's ES does; ARS and Open_ES keep their std in the constructor, so
`es.sigma` is their constant std. The strategy's `Params` are data in the trial's state (`hyper`), so a sweep
over them is one program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from rcnjax.config import ConfigError
from rcnjax.names import CONSTRUCTOR_STD, EVOSAX_PARAMS, EVOSAX_STRATEGIES, GRADIENT_STRATEGIES
from rcnjax.policies import init_params, param_count

FULL_COVARIANCE = {"CMA_ES": "evosax:Sep_CMA_ES or evosax:LM_MA_ES", "xNES": "evosax:SNES"}
"""Strategies that keep a parameters x parameters matrix, and what to use instead on a large policy."""
MATRIX_LIMIT = 4096
"""The most parameters a full-covariance strategy is given (a 4096 x 4096 float32 matrix is 64 MiB)."""


START_STD = {"SimpleES": 2.5}
"""Strategies whose members start at a multiple of es.sigma. SimpleES's std follows its elites' spread, so it stays
near where it starts: from es.sigma (0.02) 5 trials on Swimmer-v4 (RCN-32, 2M) ended at 32, 198, 205, 234, 255
(the median trials' mean 212) and from 0.05 at 312 (HalfCheetah-v4, 2 trials: 1646, 2840; from 0.1: 341 and 1340;
experiments/bench/strategies-defaults)."""


class EvosaxStrategy:
    """An evosax strategy's `ask` and `tell`, for the members of one device's share (`local_pop` rows of
    `population`) of a policy shaped like `solution` (a tree of `jax.ShapeDtypeStruct`)."""

    def __init__(self, settings, population: int, local_pop: int, solution):
        name = settings.strategy
        assert name in EVOSAX_STRATEGIES, name
        dim = param_count(solution)
        if name in FULL_COVARIANCE and dim > MATRIX_LIMIT:
            raise ConfigError(f"es.name=evosax:{name} keeps a {dim} x {dim} matrix for this policy's {dim} "
                              f"parameters ({4 * dim * dim / 2**30:.1f} GiB), more than it is given here "
                              f"({MATRIX_LIMIT} parameters); use {FULL_COVARIANCE[name]}")
        # evosax computes arrays when imported, which starts JAX's backend: imported only when a strategy is
        # wanted, so that a multi-process run can still initialise jax.distributed first.
        from evosax import algorithms as evosax_algorithms

        solution = jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), solution)
        kwargs = {}
        if name in GRADIENT_STRATEGIES:
            kwargs["optimizer"] = {"adam": optax.adam, "sgd": optax.sgd}[settings.optimizer](settings.learning_rate)
        if name in CONSTRUCTOR_STD:
            kwargs["std_schedule"] = optax.constant_schedule(settings.sigma)
        self.local_pop = local_pop
        self.strategy = getattr(evosax_algorithms, name)(population_size=population, solution=solution, **kwargs)

    def hyperparameters(self, settings):
        """The strategy's `Params`: evosax's defaults, std_init at es.sigma (`START_STD`), with es.params."""
        name = settings.strategy
        start = {}
        if "std_init" in EVOSAX_PARAMS[name]:
            # evosax's xNES starts its matrix B at std_init * I and samples mean + std * z @ B, so its members'
            # std is std_init squared (std_init=0.02 perturbs by 0.0004, and nothing is learnt).
            std = settings.sigma * START_STD.get(name, 1.0)
            start["std_init"] = np.sqrt(std) if name == "xNES" else std
        params = self.strategy.default_params.replace(**{**start, **dict(settings.params)})
        return jax.tree_util.tree_map(lambda x: np.asarray(x, np.result_type(np.asarray(x).dtype, np.float32)),
                                      params)

    def init(self, key: jax.Array, params, hyper):
        return self.strategy.init(key, params, hyper)

    def ask(self, key: jax.Array, state, mean: jax.Array, hyper, shard):
        """(this share's rows of the population the strategy asks for (the same on every device), (the whole
        population, the strategy's state after asking): what `tell` takes back)."""
        population, asked = self.strategy.ask(key, state, hyper)
        flat = jax.vmap(lambda tree: ravel_pytree(tree)[0])(population)
        return jax.lax.dynamic_slice_in_dim(flat, shard * self.local_pop, self.local_pop), (flat, asked)

    def tell(self, key: jax.Array, params, state, asked, fitness: jax.Array, hyper, comm):
        """(the strategy's new mean, its new state, every member's fitness)."""
        flat, asked_state = asked
        everyone = comm.gather(fitness)
        _, unravel = ravel_pytree(params)
        new_state, _ = self.strategy.tell(key, jax.vmap(unravel)(flat), -everyone, asked_state, hyper)
        return self.strategy.get_mean(new_state), new_state, everyone
