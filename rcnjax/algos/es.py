"""Evolution Strategies as an algorithm of the training loop (`rcnjax.loop`): the ES state and one generation
(the strategy's `ask`, the members' rollouts and evaluation episodes, the strategy's `tell`, observation
statistics). The strategy is rcnjax's own (`rcnjax.algos.gradient_es.GradientES`) or evosax's
(`rcnjax.algos.evosax_es.EvosaxStrategy`); the settings, columns and progress words are `rcnjax.algos.es_spec`'s."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.flatten_util import ravel_pytree

from rcnjax import normalize
from rcnjax.algos.gradient_es import GradientES
from rcnjax import mesh as mesh_lib
from rcnjax.algos.es_spec import METRIC_COLUMNS, METRICS, WALL_CLOCK_COLUMNS  # noqa: F401 (their old home)
from rcnjax.config import Config, ConfigError
from rcnjax.model import Model
from rcnjax.policies import init_params
from rcnjax.rollout import evaluation_mean, evaluation_share, make_rollout


@struct.dataclass
class ESState:
    """Everything a run needs to continue: the ES mean, optimiser state, observation statistics, counters, and the
    trial's hyperparameters.

    Every field is an array (or a tree of arrays), so a leading trial axis can be added with `jax.vmap`. `hyper`
    comes from the config (`ES.hyperparameters`): it is not checkpointed but set again when a run is restored.
    """

    params: Any  # the ES mean, a Flax parameter tree
    strategy: Any  # the strategy's state: rcnjax's ES, its optimiser's; evosax's, the strategy's
    obs_stats: normalize.RunningStats
    key: jax.Array  # the run's key; generation g draws from fold_in(key, g)
    generation: jax.Array  # () int32, generations completed
    timesteps: jax.Array  # () int32, alive env steps taken so far (evaluation episodes included)
    carry: Any = ()  # carry=persist: (the perturbed members' policy carries, the evaluation episodes'); else ()
    hyper: Any = None  # the trial's scalar hyperparameters ({name: () float32}), data rather than constants


ESState.checkpoint_names = {"strategy": "opt_state"}
"""The strategy's state is saved under its name from before strategies were ask/tell (checkpoint format 2)."""


class Members(NamedTuple):
    """One device's share of a generation's batch: perturbed members first, then evaluation episodes."""

    asked: Any  # what the strategy's `ask` gave for its `tell` (rcnjax's ES: the members' noise)
    params: Any  # every member's parameters (leading batch axis)
    keys: jax.Array  # every member's rollout key
    epsilons: jax.Array  # every member's exploration probability
    alive: jax.Array  # whether each member starts alive (evaluations only when evaluating; none once finished)
    evaluate: jax.Array  # () bool, whether this generation evaluates the mean
    eval_alive: jax.Array  # (local evals,) which evaluation episodes run
    epsilon: jax.Array  # () the exploration probability of the perturbed members


def make_strategy(config: Config, model: Model, local_pop: int):
    """The strategy `config.es` names, for one device's `local_pop` members: an evosax strategy
    (es.name=evosax:<Strategy>) or rcnjax's own (`rcnjax.algos.gradient_es.GradientES`)."""
    if not config.es.strategy:
        return GradientES(config.es, config.population, local_pop)
    from rcnjax.algos.evosax_es import EvosaxStrategy

    solution = jax.eval_shape(lambda: init_params(model.policy, jax.random.PRNGKey(0), model.env.observation_size))
    return EvosaxStrategy(config.es, config.population, local_pop, solution)


MAX_ELEMENTS = 2**31 - 1  # XLA's arrays index with 32-bit integers on CPU


class ES:
    """ES as an algorithm of `rcnjax.loop`. Its generation, of one trial on one device's share of the population,
    runs as small named steps: `perturb` (the strategy's `ask`), roll out, the strategy's `tell`, observation
    statistics, holding a trial that has used its budget, `metrics`. Its only cross-device operations are the `comm` it is called with
    (`rcnjax.mesh.OVER_MESH` inside `over_mesh`, `rcnjax.mesh.LOCAL` for one undivided share)."""

    columns = METRICS

    def __init__(self, config: Config, model: Model, shares: int):
        members = config.trial_count * config.population
        if model.param_count * members > MAX_ELEMENTS:  # the perturbed copies of a generation in one XLA array
            raise ConfigError(f"{config.arch}-{config.resolved_hidden_size} has {model.param_count:,} parameters, too "
                              f"many for {members:,} members per generation in one array (at most {MAX_ELEMENTS:,} "
                              f"numbers): choose a smaller hidden_size= or population=")
        self.config, self.model = config, model
        cfg = config.es
        self.explore = cfg.explore_timesteps > 0
        self.per_step = cfg.explore == "per_step"
        self.rollout = make_rollout(model.env, model.policy, config.episode_length, config.chunk_length,
                                    cfg.input_clip, explore=self.explore,
                                    epsilon_decay=1.0 / cfg.explore_timesteps if self.per_step else 0.0)
        # Each device rolls out its share of the perturbed members and of the evaluation episodes.
        self.shares = shares
        self.local_pop, self.local_evals = config.population // shares, evaluation_share(config.eval_episodes, shares)
        self.strategy = make_strategy(config, model, self.local_pop)
        self.bodies = tuple(config.randomize.varied(config.sweep))

    def hyperparameters(self, config: Config) -> dict[str, Any]:
        """The scalar hyperparameters of `config` (one point of a sweep) as a trial's state holds them: the alive
        shift, and the strategy's."""
        hyper = {"alive_shift": np.float32(config.es.alive_shift), "strategy": self.strategy.hyperparameters(config.es)}
        if self.bodies:  # the scales of the bodies that vary, as data: a sweep over them is one program
            hyper["bodies"] = {k: np.float32(getattr(config.randomize, k)) for k in self.bodies}
        return hyper

    def init(self, key: jax.Array, hyper: dict[str, jax.Array]) -> ESState:
        """The state of one trial before its first generation, with its hyperparameters (`hyperparameters`)."""
        params_key, run_key = jax.random.split(key)
        config, policy, env = self.config, self.model.policy, self.model.env
        params = init_params(policy, params_key, env.observation_size)
        if config.es.zero_init:
            params = jax.tree_util.tree_map(jnp.zeros_like, params)
        carry = ((policy.initial_carry((config.population,)), policy.initial_carry((config.eval_episodes,)))
                 if config.carry == "persist" else ())
        return ESState(
            carry=carry,
            params=params,
            strategy=self.strategy.init(jax.random.fold_in(key, 1), params, hyper["strategy"]),
            hyper=hyper,
            obs_stats=normalize.init_stats(env.observation_size),
            key=run_key,
            generation=jnp.zeros((), jnp.int32),
            timesteps=jnp.zeros((), jnp.int32),
        )

    def perturb(self, state: ESState, active: jax.Array, comm: mesh_lib.Collectives) -> Members:
        """This share's members: its perturbations of the mean, then its evaluation episodes of the mean itself,
        with their rollout keys, exploration epsilons and whether each starts alive (none of a trial that has
        used its budget: `active` false; on C physics they then cost nothing)."""
        config, cfg, local_pop, local_evals = self.config, self.config.es, self.local_pop, self.local_evals
        key = jax.random.fold_in(state.key, state.generation)
        evaluate = (state.generation + 1) % config.eval_every == 0
        noise_key, rollout_key = jax.random.split(key)
        if cfg.shared_noise:  # from the run's seed, not the trial's key: every trial draws the same noise
            noise_key = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(config.seed), state.generation))[0]
        shard = comm.index()
        mean, unravel = ravel_pytree(state.params)
        candidates, asked = self.strategy.ask(noise_key, state.strategy, mean, state.hyper["strategy"], shard)
        # Evaluation episodes of the unperturbed policy ride in the same batch; when not evaluating (and the
        # padding when evals do not split evenly) they start dead: they cost their share of the vmapped step but
        # accrue nothing and never extend the loop.
        members = jnp.concatenate([candidates, jnp.broadcast_to(mean, (local_evals, mean.shape[0]))])
        eval_ids = shard * local_evals + jnp.arange(local_evals)
        member_ids = jnp.concatenate([shard * local_pop + jnp.arange(local_pop), config.population + eval_ids])
        eval_alive = active & evaluate & (eval_ids < config.eval_episodes)
        epsilon = (jnp.clip(1.0 - state.timesteps / cfg.explore_timesteps, 0.0, 1.0) if self.explore
                   else jnp.zeros(()))
        if self.per_step:
            epsilons = self.per_step_epsilons(state, member_ids)
        else:
            epsilons = jnp.concatenate([jnp.full((local_pop,), epsilon), jnp.zeros((local_evals,))])
        return Members(
            asked=asked, params=jax.vmap(unravel)(members),
            keys=jax.vmap(jax.random.fold_in, (None, 0))(rollout_key, member_ids),
            epsilons=epsilons,
            alive=jnp.concatenate([jnp.full((local_pop,), active), eval_alive]), evaluate=evaluate,
            eval_alive=eval_alive, epsilon=epsilon)

    def per_step_epsilons(self, state: ESState, member_ids: jax.Array) -> jax.Array:
        """Each member's epsilon at its first step under `es.explore=per_step` (the rollout lowers it by
        1 / explore_timesteps per step after that).

        The paper's code (vliu15/rcn at 933a7db, `es/wrapper.py`, `get_reward`) runs the generation's episodes
        one after another, the evaluation episode last, and lowers epsilon before every env step, so an episode's
        epsilon depends on the lengths of the episodes before it. The batch runs them at once, so member j
        starts as if j episodes of the run's mean length so far (episode_length before the first generation) had
        run before it in this generation: exact where every episode runs episode_length steps (HalfCheetah-v4,
        Swimmer-v4), an estimate where episodes end early.
        """
        config = self.config
        evaluations = (state.generation // config.eval_every) * config.eval_episodes
        episodes = state.generation * config.population + evaluations
        mean_length = jnp.where(episodes > 0, state.timesteps / jnp.maximum(episodes, 1), config.episode_length)
        steps_before = state.timesteps + member_ids * mean_length + 1  # the original lowers it before a step
        return jnp.clip(1.0 - steps_before / config.es.explore_timesteps, 0.0, 1.0)

    def metrics(self, state, new_state, batch: Members, result, fitness, active, comm) -> dict[str, jax.Array]:
        """The generation's metrics for one trial: the columns of METRICS that come from the program."""
        local_pop = self.local_pop
        evaluated_mean = lambda x: evaluation_mean(x[local_pop:], batch.eval_alive, self.config.eval_episodes, comm)
        return {
            "generation": new_state.generation,
            "timesteps": new_state.timesteps,
            "active": active,
            "fitness_mean": jnp.mean(fitness),
            "fitness_max": jnp.max(fitness),
            "fitness_min": jnp.min(fitness),
            "episode_length_mean": comm.sum(jnp.sum(result.lengths[:local_pop])) / self.config.population,
            "eval_return": evaluated_mean(result.returns),
            "eval_length": evaluated_mean(result.lengths),
            "eval_distance": evaluated_mean(result.distances),
            "evaluated": batch.evaluate,
            "generation_timesteps": new_state.timesteps - state.timesteps,
            "steps_run": comm.max(result.steps_run),
            "epsilon": batch.epsilon,
        }

    def generation(self, state: ESState, comm: mesh_lib.Collectives = mesh_lib.OVER_MESH):
        """(the trial's new state, its metrics)."""
        local_pop = self.local_pop
        # A trial that has used its budget stands still while the others finish: its members start dead, and its
        # state is kept (its metrics are not reported).
        active = state.timesteps < self.config.timesteps
        batch = self.perturb(state, active, comm)
        result = self.rollout(batch.params, state.obs_stats, batch.keys, batch.epsilons, batch.alive,
                              self.local_carry(state.carry, comm), state.hyper.get("bodies"))
        # ARS's alive shift: the survival bonus lowered in training only, so standing still stops paying.
        shifted = result.returns[:local_pop] - state.hyper["alive_shift"] * result.lengths[:local_pop]
        tell_key = jax.random.fold_in(jax.random.fold_in(state.key, state.generation), 2)
        params, strategy, fitness = self.strategy.tell(tell_key, state.params, state.strategy, batch.asked, shifted,
                                                       state.hyper["strategy"], comm)
        obs_stats = state.obs_stats
        if self.config.es.normalize_obs:
            obs_stats = normalize.update(obs_stats, comm.sum(result.moments), state.obs_stats.mean)
        new_state = state.replace(params=params, strategy=strategy, obs_stats=obs_stats,
                                  carry=self.gathered_carry(result.carry, comm) if state.carry else (),
                                  generation=state.generation + 1,
                                  timesteps=state.timesteps + comm.sum(jnp.sum(result.lengths)))
        new_state = jax.tree_util.tree_map(lambda new, old: jnp.where(active, new, old), new_state, state)
        return new_state, self.metrics(state, new_state, batch, result, fitness, active, comm)

    def local_carry(self, carry, comm):
        """This share's members' starting carries under carry=persist (its rows of the state's carries; zeros for
        the padding of uneven evaluation shares); None (the policy's initial carry) otherwise."""
        if not carry:
            return None
        members, evals = carry
        shard, local_pop, local_evals = comm.index(), self.local_pop, self.local_evals
        padded = jax.tree_util.tree_map(
            lambda x: jnp.concatenate([x, jnp.zeros((self.shares * local_evals - x.shape[0], *x.shape[1:]), x.dtype)]),
            evals)
        take = lambda tree, start, count: jax.tree_util.tree_map(
            lambda x: jax.lax.dynamic_slice_in_dim(x, start, count), tree)
        ours = (take(members, shard * local_pop, local_pop), take(padded, shard * local_evals, local_evals))
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), *ours)

    def gathered_carry(self, local, comm):
        """The state's carries (members', evaluations') from every share's end-of-episode carries."""
        local_pop, evals = self.local_pop, self.config.eval_episodes
        members = jax.tree_util.tree_map(lambda x: comm.gather(x[:local_pop]), local)
        evaluations = jax.tree_util.tree_map(lambda x: comm.gather(x[local_pop:])[:evals], local)
        return members, evaluations
