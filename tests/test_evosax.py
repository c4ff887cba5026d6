"""evosax's strategies behind ES's generation: every strategy of the registry runs, learns a little and resumes exactly
(one compile each), and is the same on one device and on two; a full-covariance strategy refuses a policy too large
for its matrix with a clear error."""

import jax
from jax.flatten_util import ravel_pytree
import numpy as np
import pytest

from rcnjax import from_words
from rcnjax.config import Launch
from rcnjax.loop import train
from rcnjax.names import EVOSAX_PARAMS, EVOSAX_STRATEGIES

from test_checkpoint import assert_resume_is_exact
from test_trainer import assert_rows_close

# a small RCN (160 parameters), so that the full-covariance strategies' algebra compiles quickly
SMALL = ["env=Swimmer-v4", "arch=rcn", "hidden_size=8", "physics=c", "population=8", "episode_length=50",
         "chunk_length=50", "eval_every=1", "timesteps=100000"]


@pytest.mark.parametrize("strategy", EVOSAX_STRATEGIES)
def test_every_strategy_runs_moves_its_mean_and_resumes_exactly(strategy, tmp_path):
    """The strategy's state is the ES state's checkpointed strategy: four generations straight through equal two, a
    checkpoint, a restore and two more."""
    metrics = assert_resume_is_exact(from_words([*SMALL, f"es.name=evosax:{strategy}"])[0], tmp_path,
                                     Launch(devices=1))
    returns = [float(m["eval_return"][0]) for m in metrics]
    assert np.isfinite(returns).all() and len({round(r, 6) for r in returns}) > 1  # the mean moved


def test_the_settable_params_are_each_strategys_scalar_params():
    from evosax import algorithms

    for name in EVOSAX_STRATEGIES:
        params = getattr(algorithms, name)(population_size=8, solution=np.zeros(4, np.float32)).default_params
        scalar = {k for k in params.__dataclass_fields__ if np.ndim(getattr(params, k)) == 0}
        assert set(EVOSAX_PARAMS[name]) == scalar - ({"std_init"} if name == "ARS" else set()), name


def test_a_full_covariance_strategy_refuses_a_large_policy_naming_what_to_use():
    with pytest.raises(ValueError, match=r"keeps a 19992 x 19992 matrix.*use evosax:Sep_CMA_ES or evosax:LM_MA_ES"):
        train(from_words(["env=Humanoid-v4", "arch=rcn", "physics=c", "es.name=evosax:CMA_ES", "population=4"])[0])


def one_and_two_devices(strategy):
    # physics=c runs one device per process, so the devices are MJX's here. A small starting std: at evosax's
    # default of 1.0 the policies' large actions make MJX's float rounding, which differs with the batch each
    # device steps, flip episode ends within a few generations (rcnjax's own ES does the same at es.sigma=1).
    std = ["es.params.std_init=0.05"] if "std_init" in EVOSAX_PARAMS[strategy] else []
    args = ["env=inverted_pendulum", "physics=mjx", "population=8", "eval_episodes=2", "episode_length=100",
            "chunk_length=20", f"es.name=evosax:{strategy}", *std, "timesteps=1200", "seed=3"]
    one, two = (train(from_words(args)[0], launch=Launch(devices=n)) for n in (1, 2))
    assert_rows_close(one.metrics, two.metrics, rtol=1e-4)
    for x, y in zip(jax.tree_util.tree_leaves(one.params), jax.tree_util.tree_leaves(two.params)):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-5)


@pytest.mark.slow  # two MJX compiles per strategy (the default run's budget); `make test-slow`
@pytest.mark.parametrize("strategy", ["PGPE", "Sep_CMA_ES"])
def test_a_strategy_is_the_same_on_one_device_and_two(strategy):
    one_and_two_devices(strategy)


KNOWN_GAPS = {
    "Open_ES": "its std is fixed at 1.0 (a constructor argument, not a param): large actions, and MJX's rounding "
               "flips episode ends",
    "ARS": "the same: its std is fixed at 1.0 (evosax 0.3's ARS never reads its Params.std_init)",
}


@pytest.mark.slow
@pytest.mark.parametrize("strategy", [
    pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=KNOWN_GAPS[s])) if s in KNOWN_GAPS else s
    for s in EVOSAX_STRATEGIES if s not in ("PGPE", "Sep_CMA_ES")])
def test_every_other_strategy_is_the_same_on_one_device_and_two(strategy):
    one_and_two_devices(strategy)


@pytest.mark.slow  # learning runs, about 3 minutes each on 2 cores; `make test-slow`
@pytest.mark.parametrize("strategy", ["SNES", "PGPE", "ARS", "Open_ES", "SimpleES"])
def test_a_strategy_learns_at_its_defaults(strategy):
    """HalfCheetah-v4, RCN-32, 2 trials x 1M timesteps at the strategy's defaults: each trial's last evaluation
    passes 500. Measured (experiments/bench/strategies-defaults/, at 1M): 994 to 2730; at evosax's own starting
    std (1.0) and optimisers these five stayed at -90 to 481 even at 2M (experiments/bench/strategies.md)."""
    result = train(from_words(["env=HalfCheetah-v4", "arch=rcn", "physics=c", f"es.name=evosax:{strategy}",
                               "trials=2", "timesteps=1000000"])[0])
    last = {r["trial"]: r["eval_return"] for r in result.metrics if r["eval_return"] is not None}
    assert sorted(last) == [0, 1] and min(last.values()) >= 500, last


@pytest.mark.parametrize("strategy", sorted(set(EVOSAX_STRATEGIES) - {"ARS"}))  # ARS: fixed at 1.0, above
def test_every_strategy_starts_its_members_at_es_sigma(strategy):
    """The members' starting perturbation has std es.sigma, SimpleES's 2.5 times it (xNES's is std_init squared:
    evosax starts its B at std_init * I and samples mean + std * z @ B, so rcnjax gives it the square root)."""
    from rcnjax.algos import make_algorithm
    from rcnjax.model import make_model

    config = from_words([*SMALL, f"es.name=evosax:{strategy}", "es.sigma=0.05", "population=256"])[0]
    algorithm = make_algorithm(config, make_model(config), shares=1)
    hyper = algorithm.hyperparameters(config)
    state = algorithm.init(jax.random.PRNGKey(0), hyper)
    mean = ravel_pytree(state.params)[0]
    population, _ = algorithm.strategy.ask(jax.random.PRNGKey(1), state.strategy, mean, hyper["strategy"], 0)
    expected = 0.05 * (2.5 if strategy == "SimpleES" else 1.0)
    assert float(np.std(np.asarray(population) - np.asarray(mean))) == pytest.approx(expected, rel=0.05)
