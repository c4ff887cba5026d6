"""rcnjax's own Evolution Strategies (es.name openai, paper, paper-code): its pieces (noise, fitness shaping, the
gradient estimate, the optimiser, `tell`), and `GradientES`, the ask/tell strategy the ES algorithm
(`rcnjax.algos.es.ES`) runs with them.

Sign convention, stated once for the whole package: fitness is episode return and the ES maximises it. The
optimisers below minimise, so the trainer hands them the negated ascent direction.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from rcnjax.mesh import LOCAL, Collectives
from rcnjax.names import FITNESS_SHAPINGS, OPTIMIZERS  # noqa: F401  (the names its functions take)


def sample_noise(key: jax.Array, start: int | jax.Array, count: int, dim: int, antithetic: bool) -> jax.Array:
    """Rows `start` to `start + count - 1` of the population's standard normal perturbations, (count, dim).

    Row i is drawn from its own key, fold_in(key, i) (fold_in(key, i // 2) for antithetic pairs, interleaved so
    that rows 2k and 2k + 1 are eps_k and -eps_k), so a device holding any block of whole pairs generates its own
    rows, and the population's noise does not depend on how it is split over devices.
    """
    rows = start + jnp.arange(count)
    if antithetic:
        draw = lambda row: jax.random.normal(jax.random.fold_in(key, row // 2), (dim,)) * (1 - 2 * (row % 2))
    else:
        draw = lambda row: jax.random.normal(jax.random.fold_in(key, row), (dim,))
    return jax.vmap(draw)(rows)


def centered_ranks(fitness: jax.Array) -> jax.Array:
    """Ranks scaled to [-0.5, 0.5], the lowest fitness getting -0.5 (Salimans et al. 2017, section 2.2)."""
    n = fitness.shape[0]
    ranks = jnp.empty(n).at[jnp.argsort(fitness)].set(jnp.arange(n, dtype=jnp.float32))
    return ranks / max(n - 1, 1) - 0.5


def zscore(fitness: jax.Array) -> jax.Array:
    """(f - mean) / std, the paper's original shaping; zero where every fitness is equal."""
    std = jnp.std(fitness)
    return jnp.where(std > 0, (fitness - jnp.mean(fitness)) / jnp.where(std > 0, std, 1.0), 0.0)


SHAPINGS = {"centered_rank": centered_ranks, "zscore": zscore}
"""Fitness shaping functions by name (the names are `rcnjax.names.FITNESS_SHAPINGS`)."""


def make_shaping(name: str) -> Callable[[jax.Array], jax.Array]:
    """The fitness shaping function `name` (one of FITNESS_SHAPINGS), chosen once when an algorithm is set up."""
    if name not in SHAPINGS:
        raise ValueError(f"unknown fitness shaping {name!r}; valid choices: {', '.join(FITNESS_SHAPINGS)}")
    return SHAPINGS[name]


def estimate_gradient(noise: jax.Array, weights: jax.Array, sigma: float | jax.Array,
                      population: int | None = None) -> jax.Array:
    """Monte-Carlo gradient of E[F(theta + sigma eps)]: sum_i w_i eps_i / (n sigma) (Salimans et al. eq. 1).

    Args:
      noise: (m, dim) perturbations eps_i.
      weights: (m,) shaped fitness w_i of theta + sigma eps_i.
      sigma: perturbation scale.
      population: n, when the m rows are one device's share of the population (the shares' estimates then sum
        to the whole population's); None: n = m.
    """
    return weights @ noise / ((noise.shape[0] if population is None else population) * sigma)


def make_optimizer(name: str) -> optax.GradientTransformation:
    """The update rule as an optax transformation, its learning rate and weight decay held in its state
    (`optax.inject_hyperparams`) so that each trial of a program can have its own (`set_hyperparameters`).

    Args:
      name: "adam" (OpenAI ES) or "sgd" (the paper's code); the L2 term is added to the gradient before the
        update, as in OpenAI's ES code.
    """
    if name not in OPTIMIZERS:
        raise ValueError(f"unknown optimizer {name!r}; valid choices: {', '.join(OPTIMIZERS)}")
    update = {"adam": optax.adam, "sgd": optax.sgd}[name]

    def rule(learning_rate, weight_decay):
        return optax.chain(optax.add_decayed_weights(weight_decay), update(learning_rate))

    return optax.inject_hyperparams(rule, hyperparam_dtype=jnp.float32)(learning_rate=0.0, weight_decay=0.0)


def set_hyperparameters(opt_state, learning_rate, lr_decay, weight_decay):
    """`opt_state` (of `make_optimizer`) set for its next update: the learning rate multiplied by `lr_decay`
    after every update so far (as `optax.exponential_decay(learning_rate, 1, lr_decay)` computes it) and the
    weight decay."""
    count = opt_state.count
    rate = jnp.where(count <= 0, learning_rate, learning_rate * jnp.power(lr_decay, count / 1))
    return opt_state._replace(hyperparams={"learning_rate": jnp.asarray(rate, jnp.float32),
                                           "weight_decay": jnp.asarray(weight_decay, jnp.float32)})


def tell(params, opt_state, noise: jax.Array, fitness: jax.Array, optimizer: optax.GradientTransformation,
         sigma: float | jax.Array, shaping_fn: Callable[[jax.Array], jax.Array], population: int,
         comm: Collectives = LOCAL):
    """The ES update from one share of the population: (new params, new opt_state, every member's fitness).

    Args:
      params: the ES mean (a parameter tree) and `opt_state` its optimiser state.
      noise: (m, dim) this share's perturbations eps_i of the flattened mean.
      fitness: (m,) this share's fitness F(mean + sigma eps_i).
      optimizer, sigma, shaping_fn: the update rule, the perturbation scale and the fitness shaping (`make_shaping`).
      population: n, the members of every share together.
      comm: how shares combine (`rcnjax.mesh.LOCAL` when this share is the whole population).

    Fitness is shaped over the whole population, and the gradient estimate sum_i w_i eps_i / (n sigma) is summed
    over the shares, so the update does not depend on how the population is split.
    """
    everyone = comm.gather(fitness)
    count = noise.shape[0]
    weights = jax.lax.dynamic_slice(shaping_fn(everyone), (comm.index() * count,), (count,))
    gradient = comm.sum(estimate_gradient(noise, weights, sigma, population))
    _, unravel = ravel_pytree(params)
    updates, opt_state = optimizer.update(unravel(-gradient), opt_state, params)
    return optax.apply_updates(params, updates), opt_state, everyone


class GradientES:
    """rcnjax's ES as a strategy of the ES algorithm: members are the mean plus sigma times Gaussian noise
    (`sample_noise`: antithetic pairs or not), and `tell` steps the mean along the shaped-fitness gradient
    estimate with an optax optimiser. Its state is the optimiser's; its hyperparameters (sigma, learning_rate,
    lr_decay, weight_decay) are data in the trial's state, so a sweep over them is one program.

    `settings` are the ES settings (`rcnjax.algos.es_spec.ESConfig`); each device asks for its `local_pop`
    rows of the `population`."""

    def __init__(self, settings, population: int, local_pop: int):
        self.antithetic, self.population, self.local_pop = settings.antithetic, population, local_pop
        self.optimizer = make_optimizer(settings.optimizer)
        self.shaping_fn = make_shaping(settings.fitness_shaping)

    def hyperparameters(self, settings) -> dict[str, np.ndarray]:
        """The scalar hyperparameters of `settings` (one point of a sweep) as a trial's state holds them."""
        return {k: np.float32(v) for k, v in {
            "sigma": settings.sigma, "learning_rate": settings.learning_rate, "lr_decay": settings.lr_decay,
            # OpenAI's ES code adds the L2 term to a gradient estimate without the 1/sigma factor; dividing by
            # sigma here keeps the meaning of its coefficients (0.005 with sigma 0.02) for our scaled estimate.
            "weight_decay": settings.weight_decay / settings.sigma}.items()}

    def init(self, key: jax.Array, params, hyper):
        return self.optimizer.init(params)

    def ask(self, key: jax.Array, state, mean: jax.Array, hyper, shard):
        """(this share's members (local_pop, dim), their noise: what `tell` takes back)."""
        noise = sample_noise(key, shard * self.local_pop, self.local_pop, mean.shape[0], self.antithetic)
        return mean + hyper["sigma"] * noise, noise

    def tell(self, key: jax.Array, params, state, noise: jax.Array, fitness: jax.Array, hyper, comm: Collectives):
        """(new mean, new state, every member's fitness) from this share's members' fitness (`tell`)."""
        opt_state = set_hyperparameters(state, hyper["learning_rate"], hyper["lr_decay"], hyper["weight_decay"])
        return tell(params, opt_state, noise, fitness, self.optimizer, hyper["sigma"], self.shaping_fn,
                    self.population, comm)
