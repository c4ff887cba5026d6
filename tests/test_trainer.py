"""The jitted generation and the outer loop, on inverted_pendulum (cheap to compile and step)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax import Config, from_args, make_setup, train
from rcnjax.trainer import WALL_CLOCK_COLUMNS

SMALL = ["env=inverted_pendulum", "population=8", "eval_episodes=2", "episode_length=100", "chunk_length=20"]


def test_generation_compiles_once_over_generations():
    setup = make_setup(from_args(SMALL))
    traces = []

    def counted(state, key, evaluate):
        traces.append(1)
        return setup.generation(state, key, evaluate)

    step = jax.jit(counted, donate_argnums=0)
    state = setup.init(jax.random.PRNGKey(0))
    for generation in range(4):
        state, metrics = step(state, jax.random.fold_in(state.key, generation), jnp.asarray(generation % 2 == 0))
    assert len(traces) == 1
    assert int(state.generation) == 4 and int(state.timesteps) > 0


def test_timesteps_count_alive_steps_of_every_episode_evaluation_included():
    setup = make_setup(from_args(SMALL))
    state = setup.init(jax.random.PRNGKey(0))
    key = jax.random.PRNGKey(1)
    evaluated, metrics = jax.jit(setup.generation)(state, key, jnp.asarray(True))
    skipped, quiet = jax.jit(setup.generation)(state, key, jnp.asarray(False))
    per_member = metrics["episode_length_mean"] * 8 + metrics["eval_length"] * 2
    assert int(evaluated.timesteps) == int(metrics["generation_timesteps"]) == pytest.approx(float(per_member))
    # Without evaluation only the population's episodes count, and they are the same episodes.
    assert int(skipped.timesteps) == pytest.approx(float(metrics["episode_length_mean"] * 8))
    assert float(quiet["fitness_mean"]) == float(metrics["fitness_mean"])


def test_same_seed_gives_identical_metrics_and_parameters():
    config = from_args([*SMALL, "timesteps=3000", "seed=3"])
    first, second = train(config), train(config)
    assert len(first.metrics) == len(second.metrics) >= 2
    for a, b in zip(first.metrics, second.metrics):
        assert {k: v for k, v in a.items() if k not in WALL_CLOCK_COLUMNS} == {
            k: v for k, v in b.items() if k not in WALL_CLOCK_COLUMNS}
    for x, y in zip(jax.tree_util.tree_leaves(first.params), jax.tree_util.tree_leaves(second.params)):
        np.testing.assert_array_equal(x, y)
    other = train(from_args([*SMALL, "timesteps=3000", "seed=4"]))
    assert other.metrics[0]["fitness_mean"] != first.metrics[0]["fitness_mean"]


def test_paper_preset_runs_with_its_protocol():
    config = from_args(["es=paper", *SMALL[2:], "env=inverted_pendulum", "timesteps=2000"])
    assert config.population == 20 and config.es.optimizer == "sgd" and not config.es.antithetic
    result = train(config)
    assert result.metrics[0]["epsilon"] == 1.0  # exploration starts fully random
    assert result.metrics[-1]["epsilon"] < 1.0
    assert np.isfinite([r["fitness_mean"] for r in result.metrics]).all()


@pytest.mark.parametrize("arch", ["rcn", "mlp"])
def test_inverted_pendulum_learns(arch):
    """End to end: the default ES reaches the 1000-step return of the task well inside 1M timesteps."""
    result = train(Config(env="inverted_pendulum", arch=arch, timesteps=1_000_000))
    best = max(r["eval_return"] for r in result.metrics if r["eval_return"] is not None)
    assert best >= 950, [r["eval_return"] for r in result.metrics]


@pytest.mark.slow
def test_hopper_rcn_learns_to_stay_up():
    """`make test-slow`: 1M timesteps of hopper RCN (about 5 minutes on 2 cores) get well past a falling policy."""
    result = train(Config(env="hopper", arch="rcn", timesteps=1_000_000))
    evals = [r["eval_return"] for r in result.metrics if r["eval_return"] is not None]
    assert evals[0] < 300 and max(evals) >= 800, evals
