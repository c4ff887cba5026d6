"""The training state, the jitted ES generation, and the outer loop's pure parts."""

from __future__ import annotations

import time
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from rcnjax import es, normalize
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
    init: Callable[[jax.Array], TrainState]
    generation: Callable  # (state, key, evaluate) -> (state, metrics)
    param_count: int


def make_setup(config: Config) -> Setup:
    """Builds the env, policy, optimiser, and the pure `init` and `generation` functions of a config."""
    validate(config)
    env = make_env(config.env, iterations=config.solver.iterations, ls_iterations=config.solver.ls_iterations)
    low, high = action_bounds(env)
    policy = make_policy(
        config.arch,
        env.action_size,
        hidden_size=config.hidden_size,
        use_bias=config.use_bias,
        action_low=low,
        action_high=high,
        action_bound=config.action_bound,
    )
    cfg = config.es
    # OpenAI's ES code adds the L2 term to a gradient estimate without the 1/sigma factor; dividing by sigma
    # here keeps the meaning of its coefficients (0.005 with sigma 0.02) for our properly scaled estimate.
    optimizer = es.make_optimizer(cfg.optimizer, cfg.learning_rate, cfg.lr_decay, cfg.weight_decay / cfg.sigma)
    rollout = make_rollout(env, policy, config.episode_length, config.chunk_length, cfg.obs_clip)
    population, evals = config.population, config.eval_episodes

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

    def generation(state: TrainState, key: jax.Array, evaluate: jax.Array):
        """One ES generation: perturb, roll out perturbed and unperturbed policies together, update."""
        noise_key, rollout_key = jax.random.split(key)
        mean, unravel = ravel_pytree(state.params)
        noise = es.sample_noise(noise_key, population, mean.shape[0], cfg.antithetic)  # (population, dim)
        # Evaluation episodes of the unperturbed policy ride in the same batch; when not evaluating they start
        # dead, so they cost their share of the vmapped step but accrue nothing and never extend the loop.
        members = jnp.concatenate([mean + cfg.sigma * noise, jnp.broadcast_to(mean, (evals, mean.shape[0]))])
        if cfg.explore_timesteps:
            epsilon = jnp.clip(1.0 - state.timesteps / cfg.explore_timesteps, 0.0, 1.0)
        else:
            epsilon = jnp.zeros(())
        result = rollout(
            jax.vmap(unravel)(members),
            state.obs_stats,
            rollout_key,
            jnp.concatenate([jnp.full((population,), epsilon), jnp.zeros((evals,))]),
            jnp.concatenate([jnp.ones((population,), bool), jnp.full((evals,), evaluate)]),
        )
        fitness = result.returns[:population]
        gradient = es.estimate_gradient(noise, es.shape_fitness(fitness, cfg.fitness_shaping), cfg.sigma)
        updates, opt_state = optimizer.update(unravel(-gradient), state.opt_state, state.params)
        obs_stats = state.obs_stats
        if cfg.normalize_obs:
            obs_stats = normalize.update(obs_stats, result.moments, state.obs_stats.mean)
        new_steps = jnp.sum(result.lengths)
        new_state = TrainState(
            params=optax.apply_updates(state.params, updates),
            opt_state=opt_state,
            obs_stats=obs_stats,
            key=state.key,
            generation=state.generation + 1,
            timesteps=state.timesteps + new_steps,
        )
        metrics = {
            "fitness_mean": jnp.mean(fitness),
            "fitness_max": jnp.max(fitness),
            "fitness_min": jnp.min(fitness),
            "episode_length_mean": jnp.mean(result.lengths[:population]),
            "eval_return": jnp.mean(result.returns[population:]),
            "eval_length": jnp.mean(result.lengths[population:]),
            "evaluated": evaluate,
            "generation_timesteps": new_steps,
            "steps_run": result.steps_run,
            "epsilon": epsilon,
        }
        return new_state, metrics

    params = jax.eval_shape(lambda: init_params(policy, jax.random.PRNGKey(0), env.observation_size))
    return Setup(config, env, policy, optimizer, init, generation, param_count(params))


class TrainResult(NamedTuple):
    """What `train` returns."""

    config: Config
    state: TrainState
    params: Any  # final ES mean
    obs_stats: normalize.RunningStats
    metrics: list[dict[str, Any]]  # one row per generation, as written to metrics.csv
    param_count: int
    compile_seconds: float
    wall_seconds: float


def metrics_row(metrics: dict[str, Any], generation: int, timesteps: int, seconds: float, wall: float) -> dict:
    """The host-side row of one generation: the columns of metrics.csv, in order."""
    return {
        "generation": generation,
        "timesteps": timesteps,
        "fitness_mean": float(metrics["fitness_mean"]),
        "fitness_max": float(metrics["fitness_max"]),
        "eval_return": float(metrics["eval_return"]) if bool(metrics["evaluated"]) else None,
        "steps_per_second": float(metrics["generation_timesteps"]) / max(seconds, 1e-9),
        "wall_seconds": wall,
        "fitness_min": float(metrics["fitness_min"]),
        "episode_length_mean": float(metrics["episode_length_mean"]),
        "eval_length": float(metrics["eval_length"]) if bool(metrics["evaluated"]) else None,
        "generation_timesteps": int(metrics["generation_timesteps"]),
        "steps_run": int(metrics["steps_run"]),
        "epsilon": float(metrics["epsilon"]),
    }


METRIC_COLUMNS = (
    "generation", "timesteps", "fitness_mean", "fitness_max", "eval_return", "steps_per_second", "wall_seconds",
    "fitness_min", "episode_length_mean", "eval_length", "generation_timesteps", "steps_run", "epsilon",
)
"""Columns of metrics.csv."""
WALL_CLOCK_COLUMNS = ("steps_per_second", "wall_seconds")
"""Columns that depend on the machine's speed rather than on the seed."""


def train(
    config: Config,
    *,
    state: TrainState | None = None,
    on_start: Callable[[Setup, float], None] | None = None,
    on_generation: Callable[[dict[str, Any], TrainState], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    wall_offset: float = 0.0,
) -> TrainResult:
    """Trains a policy with ES until `config.timesteps` alive steps have been taken.

    Args:
      config: the run's config.
      state: a state to continue from (a restored checkpoint); None starts from `config.seed`.
      on_start: called once with the setup and the compile time in seconds, before the first generation.
      on_generation: called with each generation's metrics row (see `metrics_row`) and the new state.
      should_stop: polled after every generation; True ends the loop early (the CLI's Ctrl-C).
      wall_offset: seconds already spent by the run before `state` (continues the wall_seconds column).

    Returns:
      The final state, parameters, observation statistics and the metrics of the generations run here.

    This loop is not pure: it times generations and calls the callbacks; each generation itself is one jitted
    program, compiled once, ahead of the loop. Generation g draws its randomness from fold_in(state.key, g), so
    a run continued from a checkpoint takes exactly the steps it would have taken uninterrupted.
    """
    setup = make_setup(config)
    start = time.perf_counter()
    if state is None:
        state = setup.init(jax.random.PRNGKey(config.seed))
    step = jax.jit(setup.generation, donate_argnums=0)
    step = step.lower(state, state.key, jnp.asarray(True)).compile()
    compile_seconds = time.perf_counter() - start
    if on_start:
        on_start(setup, compile_seconds)
    rows = []
    loop_start = time.perf_counter() - wall_offset
    while int(state.timesteps) < config.timesteps and not (should_stop and should_stop()):
        generation = int(state.generation)
        key = jax.random.fold_in(state.key, generation)
        evaluate = jnp.asarray((generation + 1) % config.eval_every == 0)
        tick = time.perf_counter()
        state, metrics = step(state, key, evaluate)
        metrics = jax.device_get(metrics)
        now = time.perf_counter()
        row = metrics_row(metrics, generation + 1, int(state.timesteps), now - tick, now - loop_start)
        rows.append(row)
        if on_generation:
            on_generation(row, state)
    return TrainResult(
        config=config,
        state=state,
        params=state.params,
        obs_stats=state.obs_stats,
        metrics=rows,
        param_count=setup.param_count,
        compile_seconds=compile_seconds,
        wall_seconds=time.perf_counter() - loop_start,
    )
