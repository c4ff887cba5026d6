"""Checkpoints: round trip, exact resume, SIGKILL and SIGINT, refusal of incompatible resumes."""

import csv
import json
import shutil
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

from rcnjax import from_words, make_setup
from rcnjax.loop import compile_generation
from rcnjax.checkpoint import FORMAT, Checkpoints
from rcnjax.train import main
from rcnjax.algos.es import WALL_CLOCK_COLUMNS

SMALL = ["env=inverted_pendulum", "population=8", "eval_episodes=2", "episode_length=100", "chunk_length=20"]


def assert_trees_equal(a, b):
    leaves_a, tree_a = jax.tree_util.tree_flatten(a)
    leaves_b, tree_b = jax.tree_util.tree_flatten(b)
    assert tree_a == tree_b
    for x, y in zip(leaves_a, leaves_b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def without_wall_clock(rows):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in rows]


def test_round_trip_of_the_whole_state(tmp_path):
    setup = make_setup(from_words([*SMALL, "trials=2"])[0])
    state, _ = jax.jit(setup.generation)(setup.initial_state())
    checkpoints = Checkpoints(tmp_path, keep=2)
    checkpoints.save(state, {"wall_seconds": 1.5})
    restored, meta = checkpoints.restore(setup.initial_state())
    checkpoints.close()
    assert meta == {"wall_seconds": 1.5, "format": FORMAT}
    assert_trees_equal(restored, state)


def generations(step, state, count):
    """(the state after `count` calls of the compiled `step`, each call's metrics on the host)."""
    metrics = []
    for _ in range(count):
        state, m = step(state)
        metrics.append(jax.tree_util.tree_map(np.asarray, m))
    return state, metrics


def assert_resume_is_exact(config, tmp_path, launch=None):
    """Four generations straight through equal two, a checkpoint, a restore and two more, all with one compiled
    program (the loop's path through a restored state is the run layer's tests'); returns the four's metrics."""
    setup = make_setup(config, launch)
    initial = setup.initial_state()
    fresh = lambda: jax.tree_util.tree_map(lambda x: x.copy(), initial)  # the step donates the state it is given
    step = compile_generation(setup, initial)
    straight, straight_metrics = generations(step, fresh(), 4)
    half, first = generations(step, fresh(), 2)
    checkpoints = Checkpoints(tmp_path)
    checkpoints.save(half, {})
    restored, _ = checkpoints.restore(setup.state_template())
    checkpoints.close()
    resumed, second = generations(step, restored, 2)
    assert_trees_equal(first + second, straight_metrics)
    assert_trees_equal(resumed, straight)
    return straight_metrics


def test_the_best_policies_save_again_when_a_trial_behind_the_others_improves(tmp_path):
    """Trials count their own generations: after a resume with a larger budget, a trial that finished at generation
    100 can improve at 101 while another's best stands at 140 (this raised orbax's StepAlreadyExistsError)."""
    checkpoints = Checkpoints(tmp_path)
    policy = lambda value: {"params": {"w": np.full((2, 3), value, np.float32)}}
    checkpoints.save_best(policy(1.0), {"eval_return": [5.0, 3.0], "generation": [140, 100]})
    checkpoints.save_best(policy(2.0), {"eval_return": [5.0, 4.0], "generation": [140, 101]})
    assert checkpoints.best_meta()["generation"] == [140, 101]
    np.testing.assert_array_equal(checkpoints.restore_best(policy(0.0))["params"]["w"], policy(2.0)["params"]["w"])
    checkpoints.close()


def test_resume_is_exact(tmp_path):
    assert_resume_is_exact(from_words([*SMALL, "timesteps=100000"])[0], tmp_path)


def cli(args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "rcnjax.train", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kwargs)


def rows_of(run_dir):
    with open(run_dir / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def wait_for_rows(run_dir, count, process, limit=300):
    deadline = time.time() + limit
    while time.time() < deadline:
        if (run_dir / "metrics.csv").exists() and len(rows_of(run_dir)) >= count:
            return
        if process.poll() is not None:
            pytest.fail(f"training ended before {count} rows: {process.stdout.read()}")
        time.sleep(0.05)
    process.kill()
    pytest.fail("timed out waiting for metrics rows")


RUN = [*SMALL, "timesteps=6000", "checkpoint_every=3", "keep_checkpoints=2"]


def test_sigkill_then_resume_matches_an_uninterrupted_run(tmp_path):
    straight_dir, killed_dir = tmp_path / "straight", tmp_path / "killed"
    straight = cli([*RUN, f"run_dir={straight_dir}"])
    killed = cli([*RUN, f"run_dir={killed_dir}"])
    wait_for_rows(killed_dir, 5, killed)
    killed.send_signal(signal.SIGKILL)
    killed.wait(timeout=60)
    assert straight.wait(timeout=600) == 0, straight.stdout.read()
    resumed = cli([f"resume={killed_dir}"])
    output = resumed.communicate(timeout=600)[0]
    assert resumed.returncode == 0, output
    assert "resuming" in output
    expected, got = rows_of(straight_dir), rows_of(killed_dir)
    assert len(got) == len(expected) > 5
    assert without_wall_clock(got) == without_wall_clock(expected)


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_save_a_checkpoint_and_exit_130(tmp_path, stop):
    run_dir = tmp_path / "run"
    process = cli([*SMALL, "timesteps=1000000", f"run_dir={run_dir}"])
    wait_for_rows(run_dir, 2, process)
    process.send_signal(stop)
    output = process.communicate(timeout=120)[0]
    assert process.returncode == 130, output
    assert f"resume={run_dir}" in output
    checkpoints = Checkpoints(run_dir)
    assert checkpoints.latest_step() == len(rows_of(run_dir))
    checkpoints.close()


def test_an_extension_stopped_before_its_budget_resumes_instead_of_reading_finished(tmp_path, capsys):
    """A finished run resumed with a larger budget and stopped before reaching it is not finished: its old
    summary.csv goes, so the next resume=DIR trains on (it used to answer "finished at its budget")."""
    run_dir = tmp_path / "run"
    assert main([*SMALL, "timesteps=500", f"run_dir={run_dir}"]) == 0
    finished_rows = len(rows_of(run_dir))
    assert (run_dir / "summary.csv").exists()
    process = cli([f"resume={run_dir}", "timesteps=1000000"])
    wait_for_rows(run_dir, finished_rows + 2, process)
    process.send_signal(signal.SIGINT)
    assert process.communicate(timeout=120)[0] and process.returncode == 130
    assert not (run_dir / "summary.csv").exists()
    capsys.readouterr()
    assert main([f"resume={run_dir}", "timesteps=2000"]) == 0  # already past 2000: ends at once, finished
    assert "finished at its budget" not in capsys.readouterr().out and (run_dir / "summary.csv").exists()


def test_incompatible_or_missing_resume_is_refused(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main([*SMALL, "timesteps=500", f"run_dir={run_dir}"]) == 0
    capsys.readouterr()
    for word, message in [("arch=mlp", "resume cannot change arch ('rcn' -> 'mlp')"),
                          ("population=16", "resume cannot change population (8 -> 16)")]:
        assert main([f"resume={run_dir}", word]) == 2
        assert message in capsys.readouterr().err
    assert main([f"resume={tmp_path / 'nothing'}"]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main([f"resume={tmp_path / 'empty'}"]) == 2
    assert "is not a run folder" in capsys.readouterr().err
    # A compatible resume with a larger budget continues from the end.
    assert main([f"resume={run_dir}", "timesteps=900"]) == 0
    rows = rows_of(run_dir)
    assert int(rows[-1]["timesteps"]) >= 900
    assert [int(r["generation"]) for r in rows] == list(range(1, len(rows) + 1))


def test_resume_before_the_first_checkpoint_starts_over(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main([*SMALL, "timesteps=500", f"run_dir={run_dir}"]) == 0
    expected = without_wall_clock(rows_of(run_dir))
    fresh = tmp_path / "killed-early"
    fresh.mkdir()
    (fresh / "config.json").write_text((run_dir / "config.json").read_text().replace(str(run_dir), str(fresh)))
    (fresh / "metrics.csv").write_text((run_dir / "metrics.csv").read_text()[:120])  # a row cut short
    assert main([f"resume={fresh}"]) == 0
    assert "no complete checkpoint yet" in capsys.readouterr().out
    assert without_wall_clock(rows_of(fresh)) == expected


def _corrupt(checkpoint_dir):
    for path in checkpoint_dir.rglob("*"):
        if path.is_file():
            path.write_bytes(b"not a checkpoint")


def test_a_corrupted_newest_checkpoint_falls_back_to_the_one_before(tmp_path):
    run_dir = tmp_path / "run"
    assert main([*RUN, f"run_dir={run_dir}"]) == 0
    steps = sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    assert len(steps) == 2
    _corrupt(run_dir / "checkpoints" / str(steps[-1]))
    resumed = cli([f"resume={run_dir}", "timesteps=9000"])
    output = resumed.communicate(timeout=600)[0]
    assert resumed.returncode == 0, output
    assert f"checkpoint of generation {steps[-1]} is unreadable" in output
    assert f"resuming {run_dir} at generation {steps[0]}" in output
    generations = [int(r["generation"]) for r in rows_of(run_dir)]
    assert generations == list(range(1, len(generations) + 1))  # no row lost or repeated


def test_no_readable_checkpoint_exits_2_naming_the_folder(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main([*RUN, f"run_dir={run_dir}"]) == 0
    # a folder whose checkpoints are of the format before hyperparameters were data: said so, in one line
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    for meta in old.glob("checkpoints/*/meta/metadata"):
        meta.write_text(json.dumps({k: v for k, v in json.loads(meta.read_text()).items() if k != "format"}))
    capsys.readouterr()
    assert main([f"resume={old}", "timesteps=9000"]) == 2
    err = capsys.readouterr().err
    assert "holds checkpoints of format 1, written by an older rcnjax" in err and err.count("\n") == 1
    for folder in (run_dir / "checkpoints").iterdir():
        _corrupt(folder)
    capsys.readouterr()
    assert main([f"resume={run_dir}", "timesteps=9000"]) == 2
    err = capsys.readouterr().err
    assert "no readable checkpoint in" in err and str(run_dir / "checkpoints") in err and err.count("\n") == 1
    assert (run_dir / "metrics.csv").is_file()  # nothing deleted
