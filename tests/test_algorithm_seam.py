"""The loop knows nothing of ES: a toy algorithm (random search, written here) trains into a run folder through the
unchanged `rcnjax.run`, is stopped, and resumes exactly."""

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.flatten_util import ravel_pytree

import rcnjax
from rcnjax import normalize
from rcnjax.columns import LOOP_COLUMNS, Column
from rcnjax.config import Launch
from rcnjax.policies import init_params
from rcnjax.rollout import make_rollout

CONFIG = ["env=inverted_pendulum", "physics=c", "population=8", "episode_length=50", "chunk_length=25",
          "eval_every=1", "timesteps=4000"]


@struct.dataclass
class SearchState:
    params: Any
    obs_stats: normalize.RunningStats
    key: jax.Array
    generation: jax.Array
    timesteps: jax.Array
    best_return: jax.Array


class RandomSearch:
    """Samples `population` policies around the best so far and keeps the best of them if it beats it."""

    columns = (*LOOP_COLUMNS, Column("sample_max", float, "generation"), Column("generation_timesteps", int,
                                                                                 "generation"))

    def __init__(self, config, model, shares):
        self.config, self.model = config, model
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
        samples = flat + 0.3 * jax.random.normal(key, (n, flat.shape[0]))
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


def _rows(run_dir):
    import csv

    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("steps_per_second", "wall_seconds")} for r in csv.DictReader(f)]


def test_a_toy_algorithm_trains_stops_and_resumes_exactly_through_the_run_layer(tmp_path):
    config = rcnjax.from_words(CONFIG)[0]
    launch = Launch(devices=1)  # a stop saves its own checkpoint
    straight = rcnjax.run(config, tmp_path / "straight", launch=launch, algorithm=RandomSearch, say=lambda m: None)
    assert not straight.stopped
    rows = _rows(tmp_path / "straight")
    assert list(rows[0]) == ["generation", "trial", "timesteps", "eval_return", "sample_max", "generation_timesteps"]
    returns = [float(r["eval_return"]) for r in rows]
    assert len(rows) >= 5 and returns == sorted(returns) and returns[-1] > returns[0]  # it searches

    calls = []
    stopped = rcnjax.run(config, tmp_path / "stopped", launch=launch, algorithm=RandomSearch, say=lambda m: None,
                         should_stop=lambda: calls.append(1) or len(calls) >= 3)
    assert stopped.stopped and len(_rows(tmp_path / "stopped")) < len(rows)
    resumed = rcnjax.resume(tmp_path / "stopped", launch=launch, algorithm=RandomSearch, say=lambda m: None)
    assert not resumed.stopped
    assert _rows(tmp_path / "stopped") == rows
    jax.tree_util.tree_map(np.testing.assert_array_equal, jax.device_get(resumed.result.state),
                           jax.device_get(straight.result.state))
