"""The training loop, for any algorithm: the state of every trial, one compiled generation program over the
devices, metrics rows, host-side hooks. It knows nothing of ES; an algorithm (`rcnjax.algos`) is what it runs.

An algorithm is built from a config, its `Model` and the number of shares its population is split into, and has:
- `hyperparameters(config) -> hyper`: the scalar hyperparameters of a config (one point of a sweep) as a tree of
  arrays, which the state holds as data, so that trials with different values share one program;
- `init(key, hyper) -> state`: one trial's state, a flax struct with at least `params` and `obs_stats` (the
  policy), `generation` and `timesteps` (alive env steps so far) fields, every field an array; a `hyper` field
  holding `hyper` is not checkpointed, but set from the config when a run is restored (so a resumed run takes
  the config's values);
- `generation(state, comm) -> (state, metrics)`: one generation of one trial on one device's share, whose only
  cross-device operations are those of `comm` (`rcnjax.mesh.Collectives`); `metrics` holds an array for each
  of its "generation" and "evaluation" columns, and `active` (whether the trial was still training) and
  `evaluated` (whether its evaluation columns have values);
- `columns`: the metrics.csv schema in column order, the loop's own `LOOP_COLUMNS` among them.
"""

from __future__ import annotations

import time
from typing import Any, Callable, NamedTuple, Protocol

import jax
import numpy as np

from rcnjax import compile_cache
from rcnjax import mesh as mesh_lib
from rcnjax.algos import make_algorithm
from rcnjax.columns import LOOP_COLUMNS, Column
from rcnjax.config import Config, Launch
from rcnjax.model import Model, make_model


class Algorithm(Protocol):
    columns: tuple[Column, ...]

    def hyperparameters(self, config: Config) -> Any: ...

    def init(self, key: jax.Array, hyper: Any) -> Any: ...

    def generation(self, state: Any, comm: mesh_lib.Collectives) -> tuple[Any, dict[str, jax.Array]]: ...


AlgorithmFactory = Callable[[Config, Model, int], Algorithm]
"""(config, model, shares) -> the algorithm."""


def trial_hyperparameters(algorithm: Algorithm, config: Config):
    """Every trial's hyperparameters, stacked on a leading trial axis (trial t at its sweep point)."""
    points = [algorithm.hyperparameters(config.at(point)) for point in config.points]
    return jax.tree_util.tree_map(lambda *values: np.repeat(np.stack(values), config.trials, axis=0), *points)


def trial_seeds(config: Config) -> np.ndarray:
    """Every trial's seed: trial i of each sweep point has seed + i."""
    return np.array([config.trial_point(t)[1] for t in range(config.trial_count)])


def _init_trials(algorithm: Algorithm):
    return jax.vmap(lambda seed, hyper: algorithm.init(jax.random.PRNGKey(seed), hyper))


def state_template(algorithm: Algorithm, config: Config, sharding: jax.sharding.Sharding | None = None):
    """The shapes and dtypes of every trial's state (leading trial axis), placed by `sharding` (default: this
    process's first device), computed without running anything: what a checkpoint is restored into. A `hyper`
    field holds its values (from the config), which a checkpoint leaves out."""
    hyper = trial_hyperparameters(algorithm, config)
    shapes = jax.eval_shape(_init_trials(algorithm), trial_seeds(config), hyper)
    sharding = sharding or jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    template = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), shapes)
    return template.replace(hyper=jax.device_put(hyper, sharding)) if hasattr(template, "hyper") else template


class Setup(NamedTuple):
    """The pieces a run is built from."""

    config: Config
    model: Model
    algorithm: Algorithm
    generation: Callable  # states (leading trial axis) -> (states, metrics), over `mesh`
    mesh: jax.sharding.Mesh

    @property
    def env(self):
        return self.model.env

    @property
    def policy(self):
        return self.model.policy

    @property
    def param_count(self) -> int:
        return self.model.param_count

    def initial_state(self):
        """The states of every trial, stacked on a leading axis, replicated over the mesh: trial i of a sweep point
        starts from seed + i, exactly as a single run of that point with that seed does."""
        init = jax.jit(_init_trials(self.algorithm), out_shardings=mesh_lib.replicated(self.mesh))
        return init(trial_seeds(self.config), trial_hyperparameters(self.algorithm, self.config))

    def state_template(self):
        """The abstract state of every trial, replicated over the mesh: what a checkpoint is restored into."""
        return state_template(self.algorithm, self.config, mesh_lib.replicated(self.mesh))

    @property
    def columns(self) -> tuple[Column, ...]:
        """metrics.csv's columns: the algorithm's, with the swept keys' values after `trial`."""
        columns = self.algorithm.columns
        at = [c.name for c in columns].index("trial") + 1
        return (*columns[:at], *(Column(key, float, "host") for key, _ in self.config.sweep), *columns[at:])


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


def make_setup(config: Config, launch: Launch | None = None, algorithm: AlgorithmFactory | None = None) -> Setup:
    """Builds the model, the algorithm (default: the one `config` names) and the generation program of a config,
    over the devices `launch` asks for (default: all of them)."""
    launch = launch or Launch()
    compile_cache.enable(launch.compile_cache)  # before the first compilation of this process
    model = make_model(config)
    size, unit, key = config.parallel
    mesh = mesh_lib.population_mesh(size, unit, config.resolved_physics, launch.devices, name=key)
    algo = (algorithm or make_algorithm)(config, model, mesh.size)
    names = {c.name for c in algo.columns}
    missing = [c.name for c in LOOP_COLUMNS if c.name not in names]
    if missing:
        raise ValueError(f"the algorithm's columns lack the loop's {', '.join(missing)}")
    return Setup(config, model, algo, over_mesh(algo.generation, mesh, config.trial_count), mesh)


class TrainResult(NamedTuple):
    """What `train` returns."""

    config: Config
    state: Any  # every trial's state, on a leading axis
    metrics: list[dict[str, Any]]  # one row per trial and generation, as written to metrics.csv
    param_count: int
    compile_seconds: float
    wall_seconds: float

    @property
    def params(self):
        """The final policy parameters of every trial (leading trial axis)."""
        return self.state.params

    @property
    def obs_stats(self):
        """The final observation statistics of every trial (leading trial axis)."""
        return self.state.obs_stats


def metrics_rows(columns: tuple[Column, ...], metrics: dict[str, Any], rate: float, wall: float,
                 config: Config | None = None) -> list[dict]:
    """The host-side rows of one generation, one per trial still training: the `columns`, in order, with the
    loop's `steps_per_second` (`rate`) and `wall_seconds` (`wall`) to a thousandth, and each trial's sweep values
    (`config`'s); each value at the precision it holds (`Column.value`), so metrics.csv writes no noise digits."""
    rows = []
    for trial in np.flatnonzero(np.asarray(metrics["active"], bool)):
        point = config.trial_point(int(trial))[0] if config is not None else {}
        host = {"trial": int(trial), "steps_per_second": round(rate, 3), "wall_seconds": round(wall, 3), **point}
        evaluated = bool(metrics["evaluated"][trial])
        rows.append({c.name: host[c.name] if c.source == "host" else
                     None if c.source == "evaluation" and not evaluated else c.value(metrics[c.name][trial])
                     for c in columns})
    return rows


def compile_generation(setup: Setup, state):
    """The generation program, compiled ahead of time for `state`'s shapes; it takes and returns the state
    replicated over the mesh and donates the old state's buffers."""
    def generation(state):  # named, so that JAX's compile log says jit(generation)
        return setup.generation(state)

    replicated = mesh_lib.replicated(setup.mesh)
    step = jax.jit(generation, donate_argnums=0, in_shardings=replicated, out_shardings=replicated)
    return step.lower(state).compile()


def _policy(state) -> dict:
    return {"params": state.params, "obs_stats": state.obs_stats}


def _timed_generation(step, state, setup: Setup, loop_start: float):
    """(state, every trial's timesteps, metrics rows) after one generation, its rate all trials' alive env steps
    over its time."""
    tick = time.perf_counter()
    state, metrics = step(state)
    metrics = mesh_lib.to_host(metrics)
    now = time.perf_counter()
    active = np.asarray(metrics["active"], bool)
    rate = float(np.sum(metrics["generation_timesteps"][active])) / max(now - tick, 1e-9)
    return state, metrics["timesteps"], metrics_rows(setup.columns, metrics, rate, now - loop_start, setup.config)


def train(
    config: Config,
    *,
    state: Any = None,
    on_start: Callable[[Setup, float, bool], None] | None = None,
    on_generation: Callable[[list[dict[str, Any]], Any], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    wall_offset: float = 0.0,
    setup: Setup | None = None,
    launch: Launch | None = None,
) -> TrainResult:
    """Trains `config.trial_count` policies (`trials` at each sweep point) until each has taken `config.timesteps`
    alive steps.

    Args:
      config: the run's config.
      state: the stacked trial states to continue from (a restored checkpoint); None starts from the seeds.
      on_start: called once with the setup, the compile time in seconds and whether the generation program
        came from the persistent compilation cache, before the first generation.
      on_generation: called after each generation with its metrics rows (see `metrics_rows`; one per trial
        still training), a function giving that generation's policies ({"params", "obs_stats"}, leading trial
        axis) and the state after it.
      should_stop: polled after every generation; True ends the loop early (the CLI's Ctrl-C).
      wall_offset: seconds already spent by the run before `state` (continues the wall_seconds column).
      setup: `make_setup(config, launch)`, when the caller has built it already (or with another algorithm).
      launch: the devices and compilation cache to run with; None: the defaults.

    Returns:
      The final states and the metrics of the generations run here.

    This loop is not pure: it times generations and calls the callbacks; each call is one jitted program over the
    mesh (one generation), compiled once, ahead of the loop. An algorithm that draws generation g's randomness
    from fold_in(key, g) (ES does) makes a run continued from a checkpoint take exactly the steps it would have
    taken uninterrupted.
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
        state, timesteps, new_rows = _timed_generation(step, state, setup, loop_start)
        rows.extend(new_rows)
        if on_generation:
            on_generation(new_rows, lambda state=state: _policy(state), state)
    return TrainResult(
        config=config,
        state=state,
        metrics=rows,
        param_count=setup.param_count,
        compile_seconds=compile_seconds,
        wall_seconds=time.perf_counter() - loop_start,
    )
