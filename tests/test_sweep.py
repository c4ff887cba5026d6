"""Hyperparameters as data: a sweep of values times trials is one program (one compile, one run folder) whose every
point equals the single run of that value and seed; its rows are labelled, its summary is per value, it plots and
resumes exactly."""

import json
import logging
import shutil

import jax
import numpy as np
import pytest

import rcnjax
from rcnjax import from_words
from rcnjax.config import ConfigError, Launch
from rcnjax.loop import train
from rcnjax.run_folder import RunFolder

from test_checkpoint import assert_resume_is_exact
from test_trainer import assert_rows_close

SMALL = ["env=Swimmer-v4", "arch=rcn", "physics=c", "population=8", "episode_length=50", "chunk_length=50",
         "eval_every=1", "timesteps=2000"]
SIGMAS = (0.01, 0.05, 0.2)


class GenerationCompiles(logging.Handler):
    """Counts XLA compilations of the loop's generation program (`rcnjax.loop.compile_generation`) while inside."""

    def __enter__(self):
        super().__init__()
        self.count, self.logs = 0, jax.log_compiles(True)
        self.logs.__enter__()
        logging.getLogger("jax._src.dispatch").addHandler(self)
        return self

    def emit(self, record):
        self.count += record.getMessage().startswith("Finished XLA compilation of jit(generation)")

    def __exit__(self, *exc):
        logging.getLogger("jax._src.dispatch").removeHandler(self)
        self.logs.__exit__(*exc)


def test_a_sweep_compiles_once_and_each_point_equals_its_single_run():
    launch = Launch(devices=1, compile_cache="off")
    config = from_words([*SMALL, f"sweep.es.sigma={','.join(map(str, SIGMAS))}", "trials=2"])[0]
    assert config.trial_count == 6
    with GenerationCompiles() as sweep_compiles:
        sweep = train(config, launch=launch)
    with GenerationCompiles() as single_compiles:
        singles = [train(from_words([*SMALL, f"es.sigma={sigma}", "trials=2"])[0], launch=launch) for sigma in SIGMAS]
    assert (sweep_compiles.count, single_compiles.count) == (1, 3)
    drop = ("es.sigma", "steps_per_second", "wall_seconds", "steps_run")
    for p, (sigma, single) in enumerate(zip(SIGMAS, singles)):
        ours = [r for r in sweep.metrics if r["trial"] in (2 * p, 2 * p + 1)]
        assert {r["es.sigma"] for r in ours} == {sigma}  # rows labelled with their value
        ours = [{**{k: v for k, v in r.items() if k not in drop}, "trial": r["trial"] - 2 * p} for r in ours]
        theirs = [{k: v for k, v in r.items() if k not in drop} for r in single.metrics]
        assert_rows_close(ours, theirs, rtol=1e-5)
    last = max(r["generation"] for r in sweep.metrics)
    assert len({round(r["eval_return"], 3) for r in sweep.metrics if r["generation"] == last}) == 6  # six runs


def test_a_sweep_folder_has_a_summary_per_value_and_plots(tmp_path):
    from rcnjax.plot import main as plot

    config = from_words([*SMALL, "sweep.es.sigma=0.01,0.1", "sweep.es.learning_rate=0.01,0.05", "trials=2"])[0]
    result = rcnjax.run(config, tmp_path / "sweep", launch=Launch(devices=1), say=lambda m: None)
    assert result.final_eval_return is None and len(result.finals) == 4
    folder = RunFolder(tmp_path / "sweep")
    assert folder.config().sweep == config.sweep
    summary = folder.summary()
    assert list(summary[0])[:2] == ["es.learning_rate", "es.sigma"]  # the sweep's keys lead each row
    last = {(float(r["es.learning_rate"]), float(r["es.sigma"])): float(r["eval_return_median_trials"])
            for r in summary}
    assert last == pytest.approx(result.finals)
    assert plot(["sweep", f"run={tmp_path / 'sweep'}"]) == 0
    numbers = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert [p["values"] for p in numbers["points"]] == config.points
    assert all(len(p["trials"]) == 2 for p in numbers["points"])
    assert (tmp_path / "sweep" / "sweep.png").stat().st_size > 10_000


def test_a_sweep_resumes_exactly(tmp_path):
    assert_resume_is_exact(from_words([*SMALL, "sweep.es.sigma=0.01,0.1", "timesteps=100000"])[0], tmp_path)


def test_a_resumed_run_takes_the_hyperparameters_of_its_config(tmp_path):
    # hyperparameters are not checkpointed: resuming with es.learning_rate= changes the updates from there on
    run, other = tmp_path / "run", tmp_path / "other"
    rcnjax.run(from_words([*SMALL, "timesteps=800"])[0], run, launch=Launch(devices=1), say=lambda m: None)
    shutil.copytree(run, other)
    same = rcnjax.resume(run, {"timesteps": 1600}, launch=Launch(devices=1), say=lambda m: None)
    changed = rcnjax.resume(other, {"timesteps": 1600, "es.learning_rate": 0.5}, launch=Launch(devices=1),
                            say=lambda m: None)
    assert RunFolder(other).config().es.learning_rate == 0.5
    leaves = lambda r: np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(r.result.params)])
    assert not np.allclose(leaves(same), leaves(changed))


@pytest.mark.parametrize("words, message", [
    (["sweep.es.sigma=0.01,-1"], "sweep point es.sigma=-1: es.sigma=-1.0 is not valid: it must be positive"),
    (["sweep.es.optimizer=1,2"], "sweep.es.optimizer is not valid: es.name=openai sweeps its scalar hyperparameters"),
    (["sweep.es.sigma="], "give one or more comma-separated numbers"),
    (["es.name=evosax:SNES", "sweep.es.sigma=0.1,0.2"], "sweeps its scalar hyperparameters: es.alive_shift, "
                                                        "es.params.std_init, es.params.lr_std_init"),
    (["es.params.std_init=0.1"], "es.params.* sets an evosax strategy's hyperparameters"),
    (["es.name=evosax:PGPE", "es.params.lr=1"], "evosax:PGPE's are: std_init, std_lr, std_max_change"),
])
def test_bad_sweeps_and_strategy_params_are_one_line_errors(words, message):
    with pytest.raises(ConfigError, match=message.replace("*", r"\*").replace("(", r"\(")):
        from_words(words)


def test_a_strategy_param_sweep_is_one_program_whose_points_differ():
    config = from_words([*SMALL, "es.name=evosax:SNES", "sweep.es.params.std_init=0.02,0.5", "timesteps=1200"])[0]
    result = train(config, launch=Launch(devices=1))
    last = {r["trial"]: r["eval_return"] for r in result.metrics}
    assert len(last) == 2 and last[0] != last[1]
    single = train(from_words([*SMALL, "es.name=evosax:SNES", "es.params.std_init=0.5", "timesteps=1200"])[0],
                   launch=Launch(devices=1))
    assert last[1] == pytest.approx(single.metrics[-1]["eval_return"], rel=1e-4)
