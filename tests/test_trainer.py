"""The jitted generation and the outer loop, on inverted_pendulum (cheap to compile and step)."""

import jax
import numpy as np
import pytest

from rcnjax import from_words, make_setup
from rcnjax.config import Launch
from rcnjax.loop import train
from rcnjax.algos.es import WALL_CLOCK_COLUMNS

SMALL = ["env=inverted_pendulum", "physics=c", "population=8", "eval_episodes=2", "episode_length=100", "chunk_length=20"]
MJX = [*SMALL, "physics=mjx"]  # MJX shards the population over the test devices (C runs one device per process)


def test_generation_compiles_once_over_generations():
    setup = make_setup(from_words([*SMALL, "eval_every=2"])[0])
    traces = []

    def counted(states):
        traces.append(1)
        return setup.generation(states)

    step = jax.jit(counted, donate_argnums=0)
    state = setup.initial_state()
    evaluated = []
    for _ in range(4):
        state, metrics = step(state)
        evaluated.append(bool(metrics["evaluated"][0]))
    assert len(traces) == 1
    assert evaluated == [False, True, False, True]
    assert int(state.generation[0]) == 4 and int(state.timesteps[0]) > 0


def test_by_default_mjx_splits_the_population_over_every_device_and_c_takes_one():
    from rcnjax.mesh import population_mesh

    assert population_mesh(8, 2, "mjx").size == len(jax.devices()) == 2
    assert population_mesh(8, 2, "c").size == 1
    assert population_mesh(6, 2, "mjx").size == 1  # three antithetic pairs do not split over two devices


def test_timesteps_count_alive_steps_of_every_episode_evaluation_included():
    states, metrics, quiet = {}, {}, {}
    for every in (1, 2):  # generation 0 is evaluated with eval_every=1, not with eval_every=2
        setup = make_setup(from_words([*SMALL, f"eval_every={every}"])[0])
        states[every], metrics[every] = jax.jit(setup.generation)(setup.initial_state())
    evaluated, skipped, m = states[1], states[2], metrics[1]
    per_member = m["episode_length_mean"][0] * 8 + m["eval_length"][0] * 2
    assert int(evaluated.timesteps[0]) == int(m["generation_timesteps"][0]) == pytest.approx(float(per_member))
    # Without evaluation only the population's episodes count, and they are the same episodes.
    assert int(skipped.timesteps[0]) == pytest.approx(float(m["episode_length_mean"][0] * 8))
    assert float(metrics[2]["fitness_mean"][0]) == float(m["fitness_mean"][0])


def comparable(rows):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in rows]


def assert_rows_close(a, b, rtol):
    assert len(a) == len(b) >= 2
    for x, y in zip(comparable(a), comparable(b)):
        assert x.keys() == y.keys()
        for k in x:
            if isinstance(x[k], float):
                assert x[k] == pytest.approx(y[k], rel=rtol, abs=1e-3), (k, x, y)
            else:
                assert x[k] == y[k], (k, x, y)


def test_a_chunk_longer_than_the_episode_is_the_episode():
    """chunk_length=1e9 (a key nothing bounds but the episode) steps as chunk_length=episode_length does, instead
    of scanning a billion steps."""
    short = [w for w in SMALL if not w.startswith("chunk_length=")] + ["timesteps=1500"]
    whole, huge = (train(from_words([*short, f"chunk_length={c}"])[0]) for c in (100, 1_000_000_000))
    assert comparable(whole.metrics) == comparable(huge.metrics)


def test_sharded_generation_equals_single_device():
    """The same key gives the same run on one device and split over two (the sums cross devices in another
    order, hence a float tolerance)."""
    args = [*MJX, "timesteps=3000", "seed=5"]
    one, two = (train(from_words(args)[0], launch=Launch(devices=n)) for n in (1, 2))
    assert_rows_close(one.metrics, two.metrics, rtol=1e-4)
    for x, y in zip(jax.tree_util.tree_leaves(one.params), jax.tree_util.tree_leaves(two.params)):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-5)


@pytest.mark.slow  # long (the default run's budget); `make test-slow`
def test_vmapped_trials_equal_separate_runs():
    """Trial i of trials=3 is the single run with seed + i, row by row, to the end of its own budget."""
    args = [*SMALL, "timesteps=2500", "seed=7"]
    together = train(from_words([*args, "trials=3"])[0])
    assert together.state.generation.shape == (3,)
    for trial in range(3):
        alone = train(from_words([*SMALL, "timesteps=2500", f"seed={7 + trial}"])[0])
        rows = [{**r, "trial": 0} for r in together.metrics if r["trial"] == trial]
        assert_rows_close(rows, alone.metrics, rtol=1e-4)
        for x, y in zip(jax.tree_util.tree_leaves(together.params), jax.tree_util.tree_leaves(alone.params)):
            np.testing.assert_allclose(x[trial], y[0], rtol=1e-4, atol=1e-5)


def test_same_seed_gives_identical_metrics_and_parameters():
    config = from_words([*SMALL, "timesteps=3000", "seed=3"])[0]
    first, second = train(config), train(config)
    assert len(first.metrics) == len(second.metrics) >= 2
    for a, b in zip(first.metrics, second.metrics):
        assert {k: v for k, v in a.items() if k not in WALL_CLOCK_COLUMNS} == {
            k: v for k, v in b.items() if k not in WALL_CLOCK_COLUMNS}
    for x, y in zip(jax.tree_util.tree_leaves(first.params), jax.tree_util.tree_leaves(second.params)):
        np.testing.assert_array_equal(x, y)
    other = train(from_words([*SMALL, "timesteps=3000", "seed=4"])[0])
    assert other.metrics[0]["fitness_mean"] != first.metrics[0]["fitness_mean"]


def test_paper_preset_runs_with_its_protocol():
    config = from_words(["es=paper", *SMALL[:2], *SMALL[3:], "timesteps=2000"])[0]  # the preset's population
    assert config.population == 20 and config.es.optimizer == "sgd" and not config.es.antithetic
    result = train(config)
    assert result.metrics[0]["epsilon"] == 1.0  # exploration starts fully random
    assert result.metrics[-1]["epsilon"] < 1.0
    assert np.isfinite([r["fitness_mean"] for r in result.metrics]).all()


@pytest.mark.slow  # learning runs; `make test-slow`
@pytest.mark.parametrize("arch", ["rcn", "mlp"])
def test_inverted_pendulum_learns_on_every_seed(arch):
    """End to end, with every setting at its default but the README's budget (the command a user would type):
    each of 5 seeds, trained as trials=5 in one program, reaches 950 of the task's 1000 within 1M timesteps."""
    result = train(from_words(["env=inverted_pendulum", f"arch={arch}", "timesteps=1000000", "trials=5"])[0])
    best = {t: max(r["eval_return"] for r in result.metrics if r["trial"] == t and r["eval_return"] is not None)
            for t in range(5)}
    assert all(b >= 950 for b in best.values()), best


def test_task_defaults_apply_where_the_command_names_the_task_and_leaves_the_key_out():
    from rcnjax.config import from_dict

    assert from_words(["env=inverted_pendulum"])[0].es.learning_rate == 0.03
    assert from_words(["env=inverted_pendulum"])[0].es.sigma == 0.05
    assert from_words(["env=InvertedPendulum-v4"])[0].es.learning_rate == 0.03
    assert from_words(["env=inverted_pendulum", "es.learning_rate=0.01"])[0].es.learning_rate == 0.01
    assert from_words(["env=hopper"])[0].es.learning_rate == 0.01
    assert from_words(["env=inverted_pendulum", "es=paper"])[0].es.learning_rate == 0.01  # a preset keeps its own
    # A saved run's config keeps its value when it resumes with other keys changed.
    saved = from_words(["env=inverted_pendulum", "es.learning_rate=0.01"])[0]
    assert from_dict({"timesteps": "2000000"}, base=saved).es.learning_rate == 0.01


@pytest.mark.slow
def test_the_headline_command_hops_on_every_seed():
    """`make test-slow`: `python -m rcnjax.train env=hopper arch=rcn` at its defaults (10M timesteps) as trials=3 in
    one program (about 20 minutes on 2 cores): every seed's final evaluation goes at least 5 m forward."""
    result = train(from_words(["env=hopper", "arch=rcn", "trials=3"])[0])
    last = {r["trial"]: r for r in result.metrics if r["eval_return"] is not None}
    assert sorted(last) == [0, 1, 2] and all(r["eval_distance"] >= 5.0 for r in last.values()), last


def test_metrics_csv_writes_a_float32_in_its_shortest_form_and_reads_back_the_same_float32(tmp_path):
    from rcnjax.columns import EVAL_RETURN, GENERATION, STEPS_PER_SECOND, TRIAL, Column, names
    from rcnjax.loop import metrics_rows
    from rcnjax.run_folder import RunFolder

    columns = (GENERATION, TRIAL, Column("fitness_mean", float, "generation"), EVAL_RETURN, STEPS_PER_SECOND)
    fitness = np.array([837.9955444335938, 1 / 3, -1e-7, 3e38, np.nan], np.float32)
    metrics = {"generation": np.full(5, 7, np.int32), "fitness_mean": fitness, "eval_return": fitness[::-1],
               "active": np.ones(5, bool), "evaluated": np.array([1, 1, 1, 1, 0], bool)}
    rate = 5473.720649309535  # measured on the host: written to a thousandth
    folder = RunFolder(tmp_path)
    writer = folder.open_metrics(names(columns), [])
    writer.write(metrics_rows(columns, metrics, rate, 1.0))
    writer.close()
    text = folder.metrics_file.read_text()
    assert "837.99554," in text and "837.9955444" not in text and "0.33333334," in text and ",5473.721" in text
    rows = folder.rows(columns)
    np.testing.assert_array_equal(np.array([r["fitness_mean"] for r in rows], np.float32), fitness)
    np.testing.assert_array_equal(np.array([r["eval_return"] for r in rows[:4]], np.float32), fitness[::-1][:4])
    assert rows[4]["eval_return"] is None and all(r["steps_per_second"] == 5473.721 for r in rows)
    assert [r["generation"] for r in rows] == [7] * 5 and [r["trial"] for r in rows] == list(range(5))
