"""evosax's distribution-based strategies as algorithms of the loop (`es.name=evosax:<Strategy>`).

The generation is ES's (`rcnjax.algos.es.ES`: the same members, rollout, evaluation of the mean, observation
statistics and metrics), with the candidates and the update the strategy's: every device asks the strategy
for the whole population with the same key (so `ask` is replicated and only fitness crosses devices), rolls out
its share, gathers everyone's fitness and tells the strategy, replicated. The strategy's state is ES's
`opt_state` field, so it is checkpointed and resumed as ES's optimiser state is. evosax minimises: it is told
the negated returns.

The strategies run at evosax's default hyperparameters, each settable as `es.params.NAME=`, with two changes
sized for a policy's weights: the members' starting std is `es.sigma` (SimpleES's 2.5 times it, `START_STD`), not
evosax's 1.0 (a perturbation of std 1 saturates every action of a small policy, and nothing is learnt; xNES's
std_init is its square root, see `hyperparameters`), and the gradient strategies (ARS, Open_ES, PGPE) step with
`es.optimizer` at `es.learning_rate`, as rcnjax's ES does; ARS and Open_ES keep their std in the constructor, so
`es.sigma` is their constant std. The
strategy's `Params` are data in the trial's state (`hyper`), so a sweep over them is one program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from rcnjax.algos.es import ES, Members, ESState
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


class EvosaxES(ES):
    """ES with an evosax strategy's candidates and update."""

    def __init__(self, config, model, shares: int):
        super().__init__(config, model, shares)
        name = config.es.strategy
        assert name in EVOSAX_STRATEGIES, name
        solution = jax.eval_shape(lambda: init_params(model.policy, jax.random.PRNGKey(0),
                                                      model.env.observation_size))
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
            kwargs["optimizer"] = {"adam": optax.adam, "sgd": optax.sgd}[config.es.optimizer](config.es.learning_rate)
        if name in CONSTRUCTOR_STD:
            kwargs["std_schedule"] = optax.constant_schedule(config.es.sigma)
        self.strategy = getattr(evosax_algorithms, name)(population_size=config.population, solution=solution,
                                                         **kwargs)

    def hyperparameters(self, config) -> dict:
        """{"alive_shift", "strategy": the strategy's `Params`: evosax's defaults, std_init at es.sigma, with
        config's es.params}."""
        name = config.es.strategy
        start = {}
        if "std_init" in EVOSAX_PARAMS[name]:
            # evosax's xNES starts its matrix B at std_init * I and samples mean + std * z @ B, so its members'
            # std is std_init squared (std_init=0.02 perturbs by 0.0004, and nothing is learnt).
            std = config.es.sigma * START_STD.get(name, 1.0)
            start["std_init"] = np.sqrt(std) if name == "xNES" else std
        params = self.strategy.default_params.replace(**{**start, **dict(config.es.params)})
        params = jax.tree_util.tree_map(lambda x: np.asarray(x, np.result_type(np.asarray(x).dtype, np.float32)), params)
        return {"alive_shift": np.float32(config.es.alive_shift), "strategy": params}

    def init(self, key: jax.Array, hyper) -> ESState:
        state = super().init(key, hyper)
        strategy_state = self.strategy.init(jax.random.fold_in(key, 1), state.params, hyper["strategy"])
        return state.replace(opt_state=strategy_state)

    def candidates(self, state: ESState, key: jax.Array, shard, mean: jax.Array):
        """This share's rows of the population the strategy asks for (the same on every device)."""
        population, asked = self.strategy.ask(key, state.opt_state, state.hyper["strategy"])
        flat = jax.vmap(lambda tree: ravel_pytree(tree)[0])(population)
        ours = jax.lax.dynamic_slice_in_dim(flat, shard * self.local_pop, self.local_pop)
        return ours, flat, asked

    def update(self, state: ESState, batch: Members, fitness: jax.Array, comm):
        everyone = comm.gather(fitness)
        _, unravel = ravel_pytree(state.params)
        population = jax.vmap(unravel)(batch.noise)
        key = jax.random.fold_in(jax.random.fold_in(state.key, state.generation), 2)
        strategy_state, _ = self.strategy.tell(key, population, -everyone, batch.asked, state.hyper["strategy"])
        return self.strategy.get_mean(strategy_state), strategy_state, everyone
