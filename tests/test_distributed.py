"""Two processes on localhost (jax.distributed, gloo collectives, one CPU device each) train exactly as one
process with two devices, and only process 0 writes the run's files."""

import csv
import os
import signal
import subprocess
import sys

import pytest

from rcnjax.algos.es import WALL_CLOCK_COLUMNS
from rcnjax.procs import free_port

RUN = ["env=inverted_pendulum", "physics=mjx", "population=8", "eval_episodes=2", "episode_length=100", "chunk_length=20",
       "timesteps=3000", "checkpoint_every=2"]
LIMIT = 600  # seconds


def with_devices(devices: int) -> dict:
    """This environment with `devices` CPU devices, appended as procs=N does, so a child keeps the suite's other XLA
    flags (the reference runs of test_procs are compared with procs=N runs, which inherit them)."""
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}"
    return {**os.environ, "XLA_FLAGS": flags}


def launch(args, devices):
    return subprocess.Popen([sys.executable, "-m", "rcnjax.train", *args], env=with_devices(devices), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def comparable(run_dir):
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in csv.DictReader(f)]


@pytest.mark.slow  # long (the default run's budget); `make test-slow`
def test_two_processes_equal_one_process_with_two_devices(tmp_path):
    single_dir, dist_dir = tmp_path / "single", tmp_path / "dist"
    single = launch([*RUN, f"run_dir={single_dir}"], devices=2)
    assert single.wait(timeout=LIMIT) == 0, single.stderr.read()[-3000:]

    coordinator = f"127.0.0.1:{free_port()}"
    processes = [launch([*RUN, f"run_dir={dist_dir}", f"dist.coordinator={coordinator}", "dist.num_processes=2",
                         f"dist.process_id={i}"], devices=1) for i in range(2)]
    try:
        outputs = [p.communicate(timeout=LIMIT) for p in processes]
    finally:
        for p in processes:
            p.kill()
    for p, (out, err) in zip(processes, outputs):
        assert p.returncode == 0, err[-3000:]
    assert "sharded over 2 cpu device(s) in 2 process(es)" in outputs[0][0]
    # Process 1 prints nothing (gloo's own connection line aside).
    assert [line for line in outputs[1][0].splitlines() if not line.startswith("[Gloo]")] == []

    expected = comparable(single_dir)
    assert len(expected) >= 3
    assert comparable(dist_dir) == expected
    # The same files as the single-process run, written by process 0; only orbax's checkpoint folders hold
    # per-process parts (checkpoints are written collectively).
    names = lambda d: sorted(p.name for p in d.iterdir())
    assert names(dist_dir) == names(single_dir)
    assert names(dist_dir / "checkpoints") == names(single_dir / "checkpoints")
    assert all(p.relative_to(dist_dir).parts[0] in ("checkpoints", "best")
               for p in dist_dir.rglob("*") if "process_1" in p.name)

    # The two-process run resumes in one process (two devices) and continues.
    resumed = launch([f"resume={dist_dir}", "timesteps=4000"], devices=2)
    assert resumed.wait(timeout=LIMIT) == 0, resumed.stderr.read()[-3000:]
    rows = comparable(dist_dir)
    assert rows[:len(expected)] == expected and int(rows[-1]["timesteps"]) >= 4000


def launch_pair(args, run_dirs):
    coordinator = f"127.0.0.1:{free_port()}"
    return [launch([*args, f"run_dir={run_dir}", f"dist.coordinator={coordinator}", "dist.num_processes=2",
                    f"dist.process_id={i}"], devices=1) for i, run_dir in enumerate(run_dirs)]


@pytest.mark.slow  # two processes run, stop and resume: about 3 minutes (test_two_processes_... stays by default)
def test_sigterm_stops_both_processes_at_one_generation_and_the_run_resumes_exactly(tmp_path):
    args = [*RUN, "timesteps=60000", "checkpoint_every=1000"]
    reference = launch([*args, f"run_dir={tmp_path / 'reference'}"], devices=2)
    processes = launch_pair(args, [tmp_path / "stopped"] * 2)
    try:
        for line in processes[0].stdout:  # wait for the run to be under way
            if line.startswith("gen     3 |"):
                break
        processes[1].send_signal(signal.SIGTERM)  # what a scheduler sends one host before preemption
        outputs = [p.communicate(timeout=LIMIT) for p in processes]
    finally:
        for p in processes:
            p.kill()
    assert [p.returncode for p in processes] == [130, 130], [err[-2000:] for _, err in outputs]
    assert "checkpoint saved" in outputs[0][0]
    assert reference.wait(timeout=LIMIT) == 0, reference.stderr.read()[-3000:]
    expected = comparable(tmp_path / "reference")
    stopped = comparable(tmp_path / "stopped")
    assert 3 <= len(stopped) < len(expected) and stopped == expected[:len(stopped)]

    resumed = launch([f"resume={tmp_path / 'stopped'}"], devices=2)
    assert resumed.wait(timeout=LIMIT) == 0, resumed.stderr.read()[-3000:]
    assert comparable(tmp_path / "stopped") == expected


def test_processes_given_different_run_folders_exit_with_one_line(tmp_path):
    processes = launch_pair(RUN, [tmp_path / "a", tmp_path / "b"])
    try:
        outputs = [p.communicate(timeout=LIMIT) for p in processes]
    finally:
        for p in processes:
            p.kill()
    assert [p.returncode for p in processes] == [2, 2]
    for _, err in outputs:
        assert "the processes of this run were given different settings" in err and "Traceback" not in err
