"""The training state, the jitted ES generation, and the outer loop's pure parts."""

from __future__ import annotations

import time
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from rcnjax import compile_cache, es, normalize
from rcnjax import mesh as mesh_lib
from rcnjax.config import Config, validate
from rcnjax.envs import action_bounds, make_env
from rcnjax.policies import init_params, make_policy, param_count
from rcnjax.rollout import make_rollout


@struct.dataclass
class TrainState:
    """Everything a run needs to continue: the ES mean, optimiser state, observation statistics, counters.

    Every field is an array (or a tree of arrays), so a leading trial axis can be added with `jax.vmap`.
    """

    params: Any  # the ES mean, a Flax parameter tree
    opt_state: Any
    obs_stats: normalize.RunningStats
    key: jax.Array  # the run's key; generation g draws from fold_in(key, g)
    generation: jax.Array  # () int32, generations completed
    timesteps: jax.Array  # () int32, alive env steps taken so far (evaluation episodes included)


class Setup(NamedTuple):
    """The pieces a run is built from."""

    config: Config
    env: Any
    policy: Any
    optimizer: optax.GradientTransformation
    init: Callable[[jax.Array], TrainState]  # key -> the state of one trial
    generation: Callable  # states (leading trial axis) -> (states, metrics), over `mesh`
    param_count: int
    mesh: jax.sharding.Mesh

    def initial_state(self) -> TrainState:
        """The states of every trial, stacked on a leading axis, replicated over the mesh: trial i starts from
        seed + i, exactly as a single run with that seed does."""
        seeds = jnp.arange(self.config.trials) + self.config.seed
        init = jax.vmap(lambda seed: self.init(jax.random.PRNGKey(seed)))
        return jax.jit(init, out_shardings=mesh_lib.replicated(self.mesh))(seeds)


def make_setup(config: Config) -> Setup:
    """Builds the env, policy, optimiser, and the pure `init` and `generation` functions of a config."""
    validate(config)
    compile_cache.enable(config.compile_cache)  # before the first compilation of this process
    env = make_env(config.env, iterations=config.solver.iterations, ls_iterations=config.solver.ls_iterations,
                   physics=config.physics, terminate=config.terminate)
    low, high = action_bounds(env)
    policy = make_policy(
        config.arch,
        env.action_size,
        hidden_size=config.hidden_size,
        use_bias=config.use_bias,
        action_low=low,
        action_high=high,
        action_bound=config.action_bound,
        output_tanh=config.output_tanh,
    )
    cfg = config.es
    # OpenAI's ES code adds the L2 term to a gradient estimate without the 1/sigma factor; dividing by sigma
    # here keeps the meaning of its coefficients (0.005 with sigma 0.02) for our properly scaled estimate.
    optimizer = es.make_optimizer(cfg.optimizer, cfg.learning_rate, cfg.lr_decay, cfg.weight_decay / cfg.sigma)
    explore = cfg.explore_timesteps > 0
    rollout = make_rollout(env, policy, config.episode_length, config.chunk_length, cfg.input_clip, explore=explore)
    population, evals = config.population, config.eval_episodes
    mesh = mesh_lib.population_mesh(population, cfg.antithetic, config.resolved_physics, config.devices)
    shards = mesh.size
    # Each device rolls out its share of the perturbed members and of the evaluation episodes.
    local_pop, local_evals = population // shards, -(-evals // shards)

    def init(key: jax.Array) -> TrainState:
        params_key, run_key = jax.random.split(key)
        params = init_params(policy, params_key, env.observation_size)
        if cfg.zero_init:
            params = jax.tree_util.tree_map(jnp.zeros_like, params)
        return TrainState(
            params=params,
            opt_state=optimizer.init(params),
            obs_stats=normalize.init_stats(env.observation_size),
            key=run_key,
            generation=jnp.zeros((), jnp.int32),
            timesteps=jnp.zeros((), jnp.int32),
        )

    def trial_generation(state: TrainState):
        """One ES generation of one trial, run on every device of the mesh for its share of the population:
        perturb, roll out perturbed and unperturbed policies together, gather fitness, reduce the gradient."""
        key = jax.random.fold_in(state.key, state.generation)
        evaluate = (state.generation + 1) % config.eval_every == 0
        noise_key, rollout_key = jax.random.split(key)
        shard = jax.lax.axis_index(mesh_lib.AXIS)
        mean, unravel = ravel_pytree(state.params)
        noise = es.sample_noise(noise_key, shard * local_pop, local_pop, mean.shape[0], cfg.antithetic)
        # Evaluation episodes of the unperturbed policy ride in the same batch; when not evaluating (and the
        # padding when evals do not split evenly) they start dead: they cost their share of the vmapped step but
        # accrue nothing and never extend the loop.
        members = jnp.concatenate([mean + cfg.sigma * noise, jnp.broadcast_to(mean, (local_evals, mean.shape[0]))])
        eval_ids = shard * local_evals + jnp.arange(local_evals)
        member_ids = jnp.concatenate([shard * local_pop + jnp.arange(local_pop), population + eval_ids])
        eval_alive = evaluate & (eval_ids < evals)
        if explore:
            epsilon = jnp.clip(1.0 - state.timesteps / cfg.explore_timesteps, 0.0, 1.0)
        else:
            epsilon = jnp.zeros(())
        result = rollout(
            jax.vmap(unravel)(members),
            state.obs_stats,
            jax.vmap(jax.random.fold_in, (None, 0))(rollout_key, member_ids),
            jnp.concatenate([jnp.full((local_pop,), epsilon), jnp.zeros((local_evals,))]),
            jnp.concatenate([jnp.ones((local_pop,), bool), eval_alive]),
        )
        # Only fitness values and the sums below cross devices.
        total = lambda x: jax.lax.psum(x, mesh_lib.AXIS)
        # ARS's alive shift: the survival bonus lowered in training only, so standing still stops paying.
        shifted = result.returns[:local_pop] - cfg.alive_shift * result.lengths[:local_pop]
        fitness = jax.lax.all_gather(shifted, mesh_lib.AXIS, tiled=True)
        weights = jax.lax.dynamic_slice(es.shape_fitness(fitness, cfg.fitness_shaping), (shard * local_pop,),
                                        (local_pop,))
        gradient = total(es.estimate_gradient(noise, weights, cfg.sigma, population))
        updates, opt_state = optimizer.update(unravel(-gradient), state.opt_state, state.params)
        obs_stats = state.obs_stats
        if cfg.normalize_obs:
            obs_stats = normalize.update(obs_stats, total(result.moments), state.obs_stats.mean)
        new_steps = total(jnp.sum(result.lengths))
        new_state = TrainState(
            params=optax.apply_updates(state.params, updates),
            opt_state=opt_state,
            obs_stats=obs_stats,
            key=state.key,
            generation=state.generation + 1,
            timesteps=state.timesteps + new_steps,
        )
        # A trial that has used its budget stands still while the others finish (its metrics are not reported).
        active = state.timesteps < config.timesteps
        new_state = jax.tree_util.tree_map(lambda new, old: jnp.where(active, new, old), new_state, state)
        metrics = {
            "generation": new_state.generation,
            "timesteps": new_state.timesteps,
            "active": active,
            "fitness_mean": jnp.mean(fitness),
            "fitness_max": jnp.max(fitness),
            "fitness_min": jnp.min(fitness),
            "episode_length_mean": total(jnp.sum(result.lengths[:local_pop])) / population,
            "eval_return": total(jnp.sum(jnp.where(eval_alive, result.returns[local_pop:], 0.0))) / evals,
            "eval_length": total(jnp.sum(jnp.where(eval_alive, result.lengths[local_pop:], 0))) / evals,
            "eval_distance": total(jnp.sum(jnp.where(eval_alive, result.distances[local_pop:], 0.0))) / evals,
            "evaluated": evaluate,
            "generation_timesteps": new_steps,
            "steps_run": jax.lax.pmax(result.steps_run, mesh_lib.AXIS),
            "epsilon": epsilon,
        }
        return new_state, metrics

    spec = jax.sharding.PartitionSpec()
    # The state and metrics are replicated: every device holds them whole and computes the same update.
    if config.trials == 1:  # a vmap over one trial would only add a unit axis to every array of the rollout
        squeeze = lambda tree: jax.tree_util.tree_map(lambda x: x[0], tree)
        expand = lambda tree: jax.tree_util.tree_map(lambda x: x[None], tree)
        per_device = lambda states: expand(trial_generation(squeeze(states)))
    else:
        per_device = jax.vmap(trial_generation)
    generation = jax.shard_map(per_device, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)
    params = jax.eval_shape(lambda: init_params(policy, jax.random.PRNGKey(0), env.observation_size))
    return Setup(config, env, policy, optimizer, init, generation, param_count(params), mesh)


class TrainResult(NamedTuple):
    """What `train` returns."""

    config: Config
    state: TrainState  # every trial's state, on a leading axis
    metrics: list[dict[str, Any]]  # one row per trial and generation, as written to metrics.csv
    param_count: int
    compile_seconds: float
    wall_seconds: float

    @property
    def params(self):
        """The final ES mean of every trial (leading trial axis)."""
        return self.state.params

    @property
    def obs_stats(self) -> normalize.RunningStats:
        """The final observation statistics of every trial (leading trial axis)."""
        return self.state.obs_stats


def metrics_rows(metrics: dict[str, Any], seconds: float, wall: float) -> list[dict]:
    """The host-side rows of one generation, one per trial still training: the columns of metrics.csv, in order.

    `steps_per_second` is the whole program's rate: every trial's alive env steps over the generation's time.
    """
    rate = float(np.sum(metrics["generation_timesteps"][metrics["active"]])) / max(seconds, 1e-9)
    rows = []
    for trial in np.flatnonzero(metrics["active"]):
        value = lambda name: metrics[name][trial]
        evaluated = bool(value("evaluated"))
        rows.append({
            "generation": int(value("generation")),
            "trial": int(trial),
            "timesteps": int(value("timesteps")),
            "fitness_mean": float(value("fitness_mean")),
            "fitness_max": float(value("fitness_max")),
            "eval_return": float(value("eval_return")) if evaluated else None,
            "steps_per_second": rate,
            "wall_seconds": wall,
            "fitness_min": float(value("fitness_min")),
            "episode_length_mean": float(value("episode_length_mean")),
            "eval_length": float(value("eval_length")) if evaluated else None,
            "generation_timesteps": int(value("generation_timesteps")),
            "steps_run": int(value("steps_run")),
            "epsilon": float(value("epsilon")),
            "eval_distance": float(value("eval_distance")) if evaluated else None,
        })
    return rows


METRIC_COLUMNS = (
    "generation", "trial", "timesteps", "fitness_mean", "fitness_max", "eval_return", "steps_per_second",
    "wall_seconds", "fitness_min", "episode_length_mean", "eval_length", "generation_timesteps", "steps_run",
    "epsilon", "eval_distance",
)
"""Columns of metrics.csv."""
WALL_CLOCK_COLUMNS = ("steps_per_second", "wall_seconds", "steps_run")
"""Columns that depend on the machine's speed, or on the other trials of the program, rather than on the seed
(`steps_run` counts the steps the whole program stepped, the longest episode of any trial)."""


def compile_generation(setup: Setup, state: TrainState):
    """The generation program, compiled ahead of time for `state`'s shapes; it takes and returns the state
    replicated over the mesh and donates the old state's buffers."""
    replicated = mesh_lib.replicated(setup.mesh)
    step = jax.jit(setup.generation, donate_argnums=0, in_shardings=replicated, out_shardings=replicated)
    return step.lower(state).compile()


def train(
    config: Config,
    *,
    state: TrainState | None = None,
    on_start: Callable[[Setup, float, bool], None] | None = None,
    on_generation: Callable[[list[dict[str, Any]], TrainState], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    wall_offset: float = 0.0,
    setup: Setup | None = None,
) -> TrainResult:
    """Trains `config.trials` policies with ES until each has taken `config.timesteps` alive steps.

    Args:
      config: the run's config.
      state: the stacked trial states to continue from (a restored checkpoint); None starts from the seeds.
      on_start: called once with the setup, the compile time in seconds and whether the generation program
        came from the persistent compilation cache, before the first generation.
      on_generation: called after each generation with its metrics rows (see `metrics_rows`; one per trial
        still training) and the new state.
      should_stop: polled after every generation; True ends the loop early (the CLI's Ctrl-C).
      wall_offset: seconds already spent by the run before `state` (continues the wall_seconds column).
      setup: `make_setup(config)`, when the caller has built it already.

    Returns:
      The final states and the metrics of the generations run here.

    This loop is not pure: it times generations and calls the callbacks; each generation itself is one jitted
    program over the mesh, compiled once, ahead of the loop. Generation g of a trial draws its randomness from
    fold_in(key, g), so a run continued from a checkpoint takes exactly the steps it would have taken
    uninterrupted, and trial i takes the steps of a single run with seed + i.
    """
    setup = setup or make_setup(config)
    start = time.perf_counter()
    if state is None:
        state = setup.initial_state()
    with compile_cache.count_hits() as hits:
        step = compile_generation(setup, state)
    compile_seconds = time.perf_counter() - start
    if on_start:
        on_start(setup, compile_seconds, hits[0] > 0)
    rows = []
    loop_start = time.perf_counter() - wall_offset
    timesteps = mesh_lib.to_host(state.timesteps)
    while np.any(timesteps < config.timesteps) and not (should_stop and should_stop()):
        tick = time.perf_counter()
        state, metrics = step(state)
        metrics = mesh_lib.to_host(metrics)
        now = time.perf_counter()
        timesteps = metrics["timesteps"]
        new_rows = metrics_rows(metrics, now - tick, now - loop_start)
        rows.extend(new_rows)
        if on_generation:
            on_generation(new_rows, state)
    return TrainResult(
        config=config,
        state=state,
        metrics=rows,
        param_count=setup.param_count,
        compile_seconds=compile_seconds,
        wall_seconds=time.perf_counter() - loop_start,
    )
