"""The benchmarks (benchmarks/bench.py) and the library's timing helper."""

import json
import pathlib
import subprocess
import sys

import pytest

from rcnjax.config import from_words
from rcnjax.timing import time_generation

BENCH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "bench.py"


def test_time_generation_counts_the_steps_of_a_compiled_generation():
    config = from_words(["env=inverted_pendulum", "physics=c", "population=4", "eval_episodes=1", "episode_length=20",
                        "chunk_length=20", "terminate=false", "eval_every=1000"])[0]
    result = time_generation(config, repeats=2)
    assert result["steps_run"] == 20 and len(result["generation_seconds_all"]) == 2
    assert result["steps_per_second"] == pytest.approx(4 * 20 / result["generation_seconds"])
    assert result["generation_seconds"] == min(result["generation_seconds_all"]) > 0


@pytest.mark.slow
def test_bench_smoke(tmp_path):
    out = tmp_path / "bench"
    done = subprocess.run([sys.executable, str(BENCH), "envs=hopper", "archs=rcn", "population=4",
                           "episode_length=20", "brax=false", f"out={out}"], capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())["results"]
    assert not [r for r in results if "error" in r], results
    kinds = {(r["kind"], r.get("physics"), r.get("devices"), r.get("label")) for r in results}
    assert ("c_bound", None, None, None) in kinds and ("rcnjax", "c", 1, None) in kinds
    for r in results:
        assert r["generation_seconds"] > 0 and r["steps_per_second"] > 0 and r["peak_rss_gb"] > 0
    full = [r for r in results if r["kind"] == "rcnjax" and r.get("label") is None]
    assert all(r["steps_run"] == 20 for r in full)  # termination off: every generation does the same work
    table = (out / "results.md").read_text()
    assert "| hopper | rcn |" in table and "MJX all / C bound" in table
    assert table.strip() in done.stdout


def test_bench_rejects_an_unknown_env():
    done = subprocess.run([sys.executable, str(BENCH), "envs=hoper"], capture_output=True, text=True)
    assert done.returncode == 2
    assert "unknown hoper; valid choices: hopper" in done.stderr and "Traceback" not in done.stderr


def test_c_split_times_a_generation_against_the_bound_on_its_own_trajectories(tmp_path):
    out = tmp_path / "split"
    script = BENCH.with_name("c_split.py")
    done = subprocess.run([sys.executable, str(script), "tasks=Swimmer-v4", "population=4", "episode_length=20",
                           "repeats=1", f"out={out}"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    median = json.loads(out.with_suffix(".json").read_text())["results"]["Swimmer-v4"]["median"]
    assert set(median) == {"generation_ms", "rollout_same_actions_ms", "jax_side_ms", "rollout_random_controls_ms"}
    assert all(value > 0 for value in median.values())
    # No order between the times here: at population 4 and 20 steps each is a single timing of well under a
    # millisecond per step, and the machine's noise decides it (a clean clone's CI once read 0.74 ms for the JAX
    # side against 0.15 ms for the whole generation); make bench-c-split measures them at size.
    assert "| Swimmer-v4 |" in out.with_suffix(".md").read_text()


@pytest.mark.slow  # the c_split smoke above runs the same task through the same C engine
def test_gym_bench_smoke_without_mjx(tmp_path):
    out = tmp_path / "gym"
    done = subprocess.run([sys.executable, str(BENCH.with_name("gym_tasks.py")), "tasks=Swimmer-v4", "population=4",
                           "episode_length=20", "mjx=false", "gym_population=2", "gym_steps=5", f"out={out}"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (row,) = json.loads(out.with_suffix(".json").read_text())["results"]
    assert row["c"]["steps_per_second"] > 0 and row["gym_sync"] > 0 and row["brax_c_bound"] > 0
    assert "mjx" not in row and "brax_mjx" not in row
    assert "| Swimmer-v4 |" in out.with_suffix(".md").read_text()


@pytest.mark.slow  # procs=2 launched for every row of the table
def test_procs_bench_smoke(tmp_path):
    out = tmp_path / "procs"
    done = subprocess.run([sys.executable, str(BENCH.with_name("procs.py")), "tasks=Swimmer-v4", "population=4",
                           "episode_length=20", "repeats=1", f"out={out}"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (row,) = json.loads(out.with_suffix(".json").read_text())["results"]
    assert row["one_process"] > 0 and row["per_core"] > 0 and row["c_bound"] > 0 and row["gym_sync"] > 0
    assert "| Swimmer-v4 |" in out.with_suffix(".md").read_text()
