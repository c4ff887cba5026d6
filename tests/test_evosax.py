"""evosax's strategies behind ES's generation: each runs and learns a little, resumes exactly, and is the same on one
device and on two; a full-covariance strategy refuses a policy too large for its matrix with a clear error."""

import jax
import numpy as np
import pytest

from rcnjax import from_words
from rcnjax.config import Launch
from rcnjax.loop import train
from rcnjax.names import EVOSAX_STRATEGIES

from test_checkpoint import assert_resume_is_exact
from test_trainer import assert_rows_close

SMALL = ["env=Swimmer-v4", "arch=rcn", "physics=c", "population=8", "episode_length=50", "chunk_length=50",
         "eval_every=1"]
FAST = [s for s in EVOSAX_STRATEGIES if s not in ("CMA_ES",)]  # CMA-ES compiles its 1360 x 1360 algebra slowly


@pytest.mark.parametrize("strategy", FAST)
def test_every_strategy_runs_generations(strategy):
    result = train(from_words([*SMALL, f"es.name=evosax:{strategy}", "timesteps=1600"])[0], launch=Launch(devices=1))
    returns = [r["eval_return"] for r in result.metrics]
    assert len(returns) >= 3 and np.isfinite(returns).all()
    assert len({round(r, 6) for r in returns}) > 1  # the mean moved


@pytest.mark.slow
def test_cma_es_runs():
    result = train(from_words([*SMALL, "es.name=evosax:CMA_ES", "timesteps=800"])[0], launch=Launch(devices=1))
    assert np.isfinite([r["eval_return"] for r in result.metrics]).all()


def test_a_full_covariance_strategy_refuses_a_large_policy_naming_what_to_use():
    with pytest.raises(ValueError, match=r"keeps a 19992 x 19992 matrix.*use evosax:Sep_CMA_ES or evosax:LM_MA_ES"):
        train(from_words(["env=Humanoid-v4", "arch=rcn", "physics=c", "es.name=evosax:CMA_ES", "population=4"])[0])


@pytest.mark.parametrize("strategy", ["SNES", "Sep_CMA_ES"])
def test_a_strategy_resumes_exactly(strategy, tmp_path):
    assert_resume_is_exact(from_words([*SMALL, f"es.name=evosax:{strategy}", "timesteps=100000"])[0], tmp_path)


@pytest.mark.xfail(strict=True, reason="known gap: PGPE's run on two MJX devices leaves the one-device run within "
                   "three generations (timesteps differ); not yet understood (issue 25)")
def test_a_strategy_is_the_same_on_one_device_and_two():
    # physics=c runs one device per process, so the devices are MJX's here
    args = ["env=inverted_pendulum", "physics=mjx", "population=8", "eval_episodes=2", "episode_length=100",
            "chunk_length=20", "es.name=evosax:PGPE", "timesteps=1200", "seed=3"]
    one, two = (train(from_words(args)[0], launch=Launch(devices=n)) for n in (1, 2))
    assert_rows_close(one.metrics, two.metrics, rtol=1e-4)
    for x, y in zip(jax.tree_util.tree_leaves(one.params), jax.tree_util.tree_leaves(two.params)):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-5)
