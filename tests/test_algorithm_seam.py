"""The loop knows nothing of ES: a toy algorithm (random search, `toy_algorithm.py` beside this file) trains into
a run folder through the unchanged `rcnjax.run`, is stopped, and resumes exactly; registered with one line, it
trains from the command line with its own `toy.*` keys, with no edit to the config, the options, the CLI or the
loop."""

import json
import os
import pathlib
import subprocess
import sys

import jax
import numpy as np

import rcnjax
from rcnjax.config import Launch
from toy_algorithm import RandomSearch

CONFIG = ["env=inverted_pendulum", "physics=c", "population=8", "episode_length=50", "chunk_length=25",
          "eval_every=1", "timesteps=4000"]


def RandomSearchAt(config, model, shares):  # the toy at a step of 0.3, built without registering it
    return RandomSearch(config, model, shares, step=0.3)


def _rows(run_dir):
    import csv

    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("steps_per_second", "wall_seconds")} for r in csv.DictReader(f)]


def test_a_toy_algorithm_trains_stops_and_resumes_exactly_through_the_run_layer(tmp_path):
    config = rcnjax.from_words(CONFIG)[0]
    launch = Launch(devices=1)  # a stop saves its own checkpoint
    straight = rcnjax.run(config, tmp_path / "straight", launch=launch, algorithm=RandomSearchAt, say=lambda m: None)
    assert not straight.stopped
    rows = _rows(tmp_path / "straight")
    assert list(rows[0]) == ["generation", "trial", "timesteps", "eval_return", "sample_max", "generation_timesteps"]
    returns = [float(r["eval_return"]) for r in rows]
    assert len(rows) >= 5 and returns == sorted(returns) and returns[-1] > returns[0]  # it searches

    calls = []
    stopped = rcnjax.run(config, tmp_path / "stopped", launch=launch, algorithm=RandomSearchAt, say=lambda m: None,
                         should_stop=lambda: calls.append(1) or len(calls) >= 3)
    assert stopped.stopped and len(_rows(tmp_path / "stopped")) < len(rows)
    resumed = rcnjax.resume(tmp_path / "stopped", launch=launch, algorithm=RandomSearchAt, say=lambda m: None)
    assert not resumed.stopped
    assert _rows(tmp_path / "stopped") == rows
    jax.tree_util.tree_map(np.testing.assert_array_equal, jax.device_get(resumed.result.state),
                           jax.device_get(straight.result.state))


TESTS = pathlib.Path(__file__).resolve().parent
REGISTER = "from rcnjax.algos import ALGORITHMS; ALGORITHMS['toy'] = 'toy_algorithm:TOY'"
"""Adding the toy: its module (toy_algorithm.py) and this one registry line."""


def _cli(*words):
    code = f"{REGISTER}; import sys; from rcnjax.train import main; sys.exit(main(sys.argv[1:]))"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(TESTS.parent)])}
    return subprocess.run([sys.executable, "-c", code, *words], capture_output=True, text=True, env=env, timeout=300)


def test_a_registered_toy_algorithm_trains_from_its_own_cli_words(tmp_path):
    shown = _cli("--help")
    assert shown.returncode == 0, shown.stderr
    assert "algo=toy" in shown.stdout and "toy: random search around the best policy so far" in shown.stdout
    assert "toy.step=0.3" in shown.stdout and "Standard deviation of the samples" in shown.stdout

    bad = _cli("algo=toy", "toy.step=-1", *CONFIG)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "rcnjax.train: error: toy.step=-1.0 is not valid: it must be positive"], bad.stderr

    run = tmp_path / "toy"
    done = _cli("algo=toy", "toy.step=0.1", *CONFIG, f"run_dir={run}")
    assert done.returncode == 0, done.stderr
    assert "toy random search, 8 samples of step 0.1" in done.stdout
    assert "round     1 | steps" in done.stdout and "sample max" in done.stdout and "done:" in done.stdout
    saved = json.loads((run / "config.json").read_text())
    assert saved["algo"] == "toy" and saved["toy"] == {"step": 0.1}
    rows = _rows(run)
    assert list(rows[0]) == ["generation", "trial", "timesteps", "eval_return", "sample_max", "generation_timesteps"]
    assert float(rows[-1]["eval_return"]) > float(rows[0]["eval_return"])  # it searches
