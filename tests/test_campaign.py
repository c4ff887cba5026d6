"""The campaign helper: a run as a child process (finished: reused; checkpointed: resumed) and the two-signal stop."""

import os
import signal

from rcnjax import campaign
from rcnjax.signals import two_signal_stop

TINY = ["env=inverted_pendulum", "population=4", "episode_length=20", "eval_episodes=1", "timesteps=400",
        "checkpoint_every=1"]


def test_two_signal_stop_calls_first_then_second_and_restores_the_handlers():
    calls = []
    before = signal.getsignal(signal.SIGINT)
    with two_signal_stop(lambda: calls.append("first"), lambda: calls.append("second"), "stopping") as received:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
    assert calls == ["first", "second", "second"] and received == [signal.SIGINT, signal.SIGTERM, signal.SIGINT]
    assert signal.getsignal(signal.SIGINT) is before


def test_a_run_trains_then_is_reused_and_a_checkpointed_folder_resumes(tmp_path):
    done = campaign.train(TINY, tmp_path / "run")
    assert done.status == 0 and not done.reused and done.folder.finished, done.stderr[-2000:]
    assert done.compile_seconds > 0 and "done:" in done.stdout
    rows = done.folder.raw_rows()
    assert campaign.train(TINY, tmp_path / "run").reused
    # A folder that holds a checkpoint is resumed from its own config.json (of the words, only launch keys pass).
    assert campaign.command([*TINY, "procs=1"], tmp_path / "run")[3:] == [f"resume={tmp_path / 'run'}",
                                                                            "checkpoint_every=1", "procs=1"]
    assert not campaign.RUNNING
    assert done.folder.raw_rows() == rows


def test_after_a_stop_a_runner_starts_no_new_run(tmp_path):
    """Ctrl-C to a runner working through a queue of cells stops the running ones and starts no others."""
    with campaign.stopping_runs() as received:
        os.kill(os.getpid(), signal.SIGINT)
        done = campaign.train(TINY, tmp_path / "queued")
    assert received == [signal.SIGINT] and done.status == 130 and not (tmp_path / "queued").exists()
    assert not campaign.STOPPING.is_set()  # a later runner starts afresh
