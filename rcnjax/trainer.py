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
from rcnjax.config import Config, Launch, validate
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
    carry: Any = ()  # carry=persist: (the perturbed members' policy carries, the evaluation episodes'); else ()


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

    def state_template(self) -> TrainState:
        """The abstract state of every trial, replicated over the mesh: what a checkpoint is restored into."""
        model = Model(self.config, self.env, self.policy, self.optimizer)
        return model.state_template(mesh_lib.replicated(self.mesh))


class Members(NamedTuple):
    """One device's share of a generation's batch: perturbed members first, then evaluation episodes."""

    noise: jax.Array  # (local population, dim) perturbations of the flattened mean
    params: Any  # every member's parameters (leading batch axis)
    keys: jax.Array  # every member's rollout key
    epsilons: jax.Array  # every member's exploration probability
    alive: jax.Array  # whether each member starts alive (evaluations only when evaluating; none once finished)
    evaluate: jax.Array  # () bool, whether this generation evaluates the mean
    eval_alive: jax.Array  # (local evals,) which evaluation episodes run
    epsilon: jax.Array  # () the exploration probability of the perturbed members


class Model(NamedTuple):
    """A config's env, policy and optimiser: what training, loading and evaluating a policy share (no devices)."""

    config: Config
    env: Any
    policy: Any
    optimizer: optax.GradientTransformation

    def init(self, key: jax.Array) -> TrainState:
        """The state of one trial before its first generation."""
        params_key, run_key = jax.random.split(key)
        params = init_params(self.policy, params_key, self.env.observation_size)
        if self.config.es.zero_init:
            params = jax.tree_util.tree_map(jnp.zeros_like, params)
        config, policy = self.config, self.policy
        carry = ((policy.initial_carry((config.population,)), policy.initial_carry((config.eval_episodes,)))
                 if config.carry == "persist" else ())
        return TrainState(
            carry=carry,
            params=params,
            opt_state=self.optimizer.init(params),
            obs_stats=normalize.init_stats(self.env.observation_size),
            key=run_key,
            generation=jnp.zeros((), jnp.int32),
            timesteps=jnp.zeros((), jnp.int32),
        )

    def state_template(self, sharding: jax.sharding.Sharding | None = None) -> TrainState:
        """The shapes and dtypes of every trial's state (leading trial axis), placed by `sharding` (default:
        this process's first device), computed without running anything: what a checkpoint is restored into."""
        seeds = jnp.arange(self.config.trials)
        shapes = jax.eval_shape(jax.vmap(lambda seed: self.init(jax.random.PRNGKey(seed))), seeds)
        sharding = sharding or jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
        return jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), shapes)


def make_model(config: Config) -> Model:
    """The env, policy and optimiser of a config."""
    validate(config)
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
        gates=config.gates,
        observation_size=env.observation_size,
    )
    cfg = config.es
    # OpenAI's ES code adds the L2 term to a gradient estimate without the 1/sigma factor; dividing by sigma
    # here keeps the meaning of its coefficients (0.005 with sigma 0.02) for our properly scaled estimate.
    optimizer = es.make_optimizer(cfg.optimizer, cfg.learning_rate, cfg.lr_decay, cfg.weight_decay / cfg.sigma)
    return Model(config, env, policy, optimizer)


class Generation:
    """One ES generation of one trial on one device's share of the population, as small named steps: `perturb`,
    roll out, `es.tell` (fitness shaping, gradient, optimiser), observation statistics, holding a trial that has
    used its budget, `metrics`. Its only cross-device operations are the `comm` it is called with
    (`rcnjax.mesh.OVER_MESH` inside `over_mesh`, `rcnjax.mesh.LOCAL` for one undivided share)."""

    def __init__(self, config: Config, model: Model, shares: int):
        self.config, self.model = config, model
        cfg = config.es
        self.explore = cfg.explore_timesteps > 0
        self.per_step = cfg.explore == "per_step"
        self.rollout = make_rollout(model.env, model.policy, config.episode_length, config.chunk_length,
                                    cfg.input_clip, explore=self.explore,
                                    epsilon_decay=1.0 / cfg.explore_timesteps if self.per_step else 0.0)
        # Each device rolls out its share of the perturbed members and of the evaluation episodes.
        self.shares = shares
        self.local_pop, self.local_evals = config.population // shares, -(-config.eval_episodes // shares)

    def perturb(self, state: TrainState, active: jax.Array, comm: mesh_lib.Collectives) -> Members:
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
        noise = es.sample_noise(noise_key, shard * local_pop, local_pop, mean.shape[0], cfg.antithetic)
        # Evaluation episodes of the unperturbed policy ride in the same batch; when not evaluating (and the
        # padding when evals do not split evenly) they start dead: they cost their share of the vmapped step but
        # accrue nothing and never extend the loop.
        members = jnp.concatenate([mean + cfg.sigma * noise, jnp.broadcast_to(mean, (local_evals, mean.shape[0]))])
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
            noise=noise, params=jax.vmap(unravel)(members),
            keys=jax.vmap(jax.random.fold_in, (None, 0))(rollout_key, member_ids),
            epsilons=epsilons,
            alive=jnp.concatenate([jnp.full((local_pop,), active), eval_alive]), evaluate=evaluate,
            eval_alive=eval_alive, epsilon=epsilon)

    def per_step_epsilons(self, state: TrainState, member_ids: jax.Array) -> jax.Array:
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
        evaluated_mean = (lambda x: comm.sum(jnp.sum(jnp.where(batch.eval_alive, x[local_pop:], 0)))
                          / self.config.eval_episodes)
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

    def __call__(self, state: TrainState, comm: mesh_lib.Collectives = mesh_lib.OVER_MESH):
        """(the trial's new state, its metrics)."""
        cfg, local_pop = self.config.es, self.local_pop
        # A trial that has used its budget stands still while the others finish: its members start dead, and its
        # state is kept (its metrics are not reported).
        active = state.timesteps < self.config.timesteps
        batch = self.perturb(state, active, comm)
        result = self.rollout(batch.params, state.obs_stats, batch.keys, batch.epsilons, batch.alive,
                              self.local_carry(state.carry, comm))
        # ARS's alive shift: the survival bonus lowered in training only, so standing still stops paying.
        shifted = result.returns[:local_pop] - cfg.alive_shift * result.lengths[:local_pop]
        params, opt_state, fitness = es.tell(state.params, state.opt_state, batch.noise, shifted,
                                             self.model.optimizer, cfg.sigma, cfg.fitness_shaping,
                                             self.config.population, comm)
        obs_stats = state.obs_stats
        if cfg.normalize_obs:
            obs_stats = normalize.update(obs_stats, comm.sum(result.moments), state.obs_stats.mean)
        new_state = state.replace(params=params, opt_state=opt_state, obs_stats=obs_stats,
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


def over_mesh(trial_generation: Callable, mesh: jax.sharding.Mesh, trials: int) -> Callable:
    """The generation of every trial (leading trial axis) as one program over `mesh`: each device runs its share
    of every trial with the mesh's collectives. The state and metrics are replicated: every device holds them
    whole and computes the same update."""
    spec = jax.sharding.PartitionSpec()
    if trials == 1:  # a vmap over one trial would only add a unit axis to every array of the rollout
        squeeze = lambda tree: jax.tree_util.tree_map(lambda x: x[0], tree)
        expand = lambda tree: jax.tree_util.tree_map(lambda x: x[None], tree)
        per_device = lambda states: expand(trial_generation(squeeze(states), mesh_lib.OVER_MESH))
    else:
        per_device = jax.vmap(lambda state: trial_generation(state, mesh_lib.OVER_MESH))
    return jax.shard_map(per_device, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)


def make_setup(config: Config, launch: Launch | None = None) -> Setup:
    """Builds the env, policy, optimiser, and the pure `init` and `generation` functions of a config, over the
    devices `launch` asks for (default: all of them)."""
    launch = launch or Launch()
    compile_cache.enable(launch.compile_cache)  # before the first compilation of this process
    model = make_model(config)
    mesh = mesh_lib.population_mesh(config.population, config.es.antithetic, config.resolved_physics,
                                    launch.devices)
    generation = over_mesh(Generation(config, model, mesh.size), mesh, config.trials)
    params = jax.eval_shape(lambda: init_params(model.policy, jax.random.PRNGKey(0), model.env.observation_size))
    return Setup(config, model.env, model.policy, model.optimizer, model.init, generation, param_count(params), mesh)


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


class Column(NamedTuple):
    """One column of metrics.csv."""

    name: str
    kind: type  # int or float
    source: str  # "generation": from the generation's metrics; "evaluation": the same, empty when not evaluated;
    # "host": measured around the program ("trial", and the wall-clock columns)
    wall_clock: bool = False  # depends on the machine's speed or on the other trials, not on the seed


METRICS = (
    Column("generation", int, "generation"),
    Column("trial", int, "host"),
    Column("timesteps", int, "generation"),
    Column("fitness_mean", float, "generation"),
    Column("fitness_max", float, "generation"),
    Column("eval_return", float, "evaluation"),
    Column("steps_per_second", float, "host", wall_clock=True),
    Column("wall_seconds", float, "host", wall_clock=True),
    Column("fitness_min", float, "generation"),
    Column("episode_length_mean", float, "generation"),
    Column("eval_length", float, "evaluation"),
    Column("generation_timesteps", int, "generation"),
    # the steps the whole program stepped: the longest episode of any trial
    Column("steps_run", int, "generation", wall_clock=True),
    Column("epsilon", float, "generation"),
    Column("eval_distance", float, "evaluation"),
)
"""The schema of metrics.csv, in column order; `metrics_rows` builds its rows and experiment scripts import it."""
METRIC_COLUMNS = tuple(c.name for c in METRICS)
"""Columns of metrics.csv."""
WALL_CLOCK_COLUMNS = tuple(c.name for c in METRICS if c.wall_clock)
"""Columns that depend on the machine's speed, or on the other trials of the program, rather than on the seed."""


def metrics_rows(metrics: dict[str, Any], seconds: float, wall: float) -> list[dict]:
    """The host-side rows of one generation, one per trial still training: the columns of metrics.csv, in order.

    `steps_per_second` is the whole program's rate: every trial's alive env steps over the generation's time.
    """
    rate = float(np.sum(metrics["generation_timesteps"][metrics["active"]])) / max(seconds, 1e-9)
    rows = []
    for trial in np.flatnonzero(metrics["active"]):
        host = {"trial": int(trial), "steps_per_second": rate, "wall_seconds": wall}
        evaluated = bool(metrics["evaluated"][trial])
        rows.append({c.name: host[c.name] if c.source == "host" else
                     None if c.source == "evaluation" and not evaluated else c.kind(metrics[c.name][trial])
                     for c in METRICS})
    return rows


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
    launch: Launch | None = None,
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
      setup: `make_setup(config, launch)`, when the caller has built it already.
      launch: the devices (and compilation cache) to run on; None: all devices.

    Returns:
      The final states and the metrics of the generations run here.

    This loop is not pure: it times generations and calls the callbacks; each generation itself is one jitted
    program over the mesh, compiled once, ahead of the loop. Generation g of a trial draws its randomness from
    fold_in(key, g), so a run continued from a checkpoint takes exactly the steps it would have taken
    uninterrupted, and trial i takes the steps of a single run with seed + i.
    """
    setup = setup or make_setup(config, launch)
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
