"""procs=N: the command line starts one pinned process per core and joins them; the run equals one process with
N devices, Ctrl-C stops every process at one generation, and what cannot work is one line before anything starts."""

import signal
import subprocess
import sys

import pytest

from rcnjax import procs, train
from test_distributed import LIMIT, RUN, comparable, launch


@pytest.mark.slow  # two pinned processes, a stop and a resume: about 3 minutes
def test_procs_two_stopped_by_ctrl_c_and_resumed_equals_one_process_with_two_devices(tmp_path):
    args = [*RUN, "timesteps=30000", "checkpoint_every=1000"]
    reference = launch([*args, f"run_dir={tmp_path / 'reference'}"], devices=2)
    launcher = subprocess.Popen([sys.executable, "-m", "rcnjax.train", *args, f"run_dir={tmp_path / 'procs'}",
                                 "procs=2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in launcher.stdout:  # process 0's progress, through the launcher's own stdout
            if line.startswith("gen     3 |"):
                break
        launcher.send_signal(signal.SIGINT)
        out, err = launcher.communicate(timeout=LIMIT)
    finally:
        launcher.kill()
    assert launcher.returncode == 130, err[-3000:]
    assert "checkpoint saved" in out and "every process finishes this generation" in err
    assert f"resume={tmp_path / 'procs'} procs=2" in out  # the hint resumes it as it ran
    assert reference.wait(timeout=LIMIT) == 0, reference.stderr.read()[-3000:]
    expected, stopped = comparable(tmp_path / "reference"), comparable(tmp_path / "procs")
    assert 3 <= len(stopped) < len(expected) and stopped == expected[:len(stopped)]

    resumed = subprocess.run([sys.executable, "-m", "rcnjax.train", f"resume={tmp_path / 'procs'}", "procs=2"],
                             capture_output=True, text=True, timeout=LIMIT)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "sharded over 2 cpu device(s) in 2 process(es)" in resumed.stdout
    assert comparable(tmp_path / "procs") == expected


@pytest.mark.parametrize("words, message", [
    (["procs=999"], "procs=999 is not valid: this machine lets the run use"),
    (["procs=2", "population=6"], "population=6 does not split over procs=2 processes in whole antithetic pairs"),
    (["procs=2", "dist.coordinator=127.0.0.1:1234", "dist.num_processes=2", "dist.process_id=0"],
     "procs= starts and joins its processes itself"),
    (["procs=2", "devices=1"], "devices=1 is not valid with procs=2"),
])
def test_what_procs_cannot_do_is_one_line_and_exit_2(words, message, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(procs, "cores", lambda: [0, 1])
    assert train.main(["env=inverted_pendulum", f"run_dir={tmp_path / 'run'}", *words]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "run").exists()


def test_a_process_that_fails_is_the_launchs_exit_status():
    assert procs.launch(["env=no_such_task"], 2) == 2
