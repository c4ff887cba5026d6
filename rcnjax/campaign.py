"""Runs as child processes, for experiment scripts and campaigns: `train` starts a run of `python -m rcnjax.train`
(pinned to one core where asked), resumes it where its folder holds a checkpoint and skips it where it finished;
`stopping_runs` stops every run `train` or `start` began on a signal, the first gently, the second at once
(`rcnjax.signals.two_signal_stop`), and `train` starts no new run after it (a runner's queue ends there)."""

from __future__ import annotations

import contextlib
import dataclasses
import pathlib
import signal
import subprocess
import sys
import threading
import time

from rcnjax import procs
from rcnjax.config import LAUNCH_KEYS
from rcnjax.run_folder import RunFolder
from rcnjax.signals import two_signal_stop

RUNNING: set[subprocess.Popen] = set()
"""The runs `start` began (each in a session of its own, so a signal reaches them only through `stopping_runs`);
`train` drops its run when it ends, and `signal_runs` skips those that have ended."""


STOPPING = threading.Event()
"""Set by the first signal inside `stopping_runs`, until it exits: `train` then starts nothing."""


def signal_runs(signum: int) -> None:
    """Sends `signum` to every run still running."""
    STOPPING.set()
    for process in list(RUNNING):
        if process.poll() is None:
            process.send_signal(signum)


def stopping_runs(message: str = "interrupt: each run finishes its generation and saves a checkpoint (Ctrl-C "
                                 "again to abort)") -> contextlib.AbstractContextManager[list[int]]:
    """`two_signal_stop` for the runs begun here: the first signal asks each to stop (SIGINT: a checkpoint, exit
    130), the second kills them."""
    return _clearing(two_signal_stop(lambda: signal_runs(signal.SIGINT), lambda: signal_runs(signal.SIGKILL),
                                     "\n" + message))


@contextlib.contextmanager
def _clearing(stopping):
    STOPPING.clear()
    try:
        with stopping as received:
            yield received
    finally:
        STOPPING.clear()


def command(words: list[str], run_dir: str | pathlib.Path) -> list[str]:
    """`python -m rcnjax.train` with `words` into `run_dir`, or `resume=run_dir` (launch keys among `words`
    kept) where the folder already holds a checkpoint."""
    checkpoints = pathlib.Path(run_dir) / "checkpoints"
    if checkpoints.is_dir() and any(checkpoints.iterdir()):
        launch = [w for w in words if w.partition("=")[0] in LAUNCH_KEYS and not w.startswith("run_dir=")]
        return [sys.executable, "-m", "rcnjax.train", f"resume={run_dir}", *launch]
    return [sys.executable, "-m", "rcnjax.train", *words, f"run_dir={run_dir}"]


def start(words: list[str], run_dir: str | pathlib.Path, core: int | None = None, env: dict | None = None,
          quiet: bool = True) -> subprocess.Popen:
    """Starts (or resumes) the run of `words` in `run_dir`, on `core` alone where given, with `env` as its
    environment (default: this one's); `quiet` sends its output to a pipe (`Popen.communicate` reads it)."""
    run = command(words, run_dir)
    if core is not None:  # pinned before it starts: its C stepping and XLA see one core
        run = procs.pinned(run, core)
    pipe = subprocess.PIPE if quiet else None
    process = subprocess.Popen(run, env=env, stdout=pipe, stderr=pipe, text=True, start_new_session=True)
    RUNNING.add(process)
    return process


@dataclasses.dataclass(frozen=True)
class Outcome:
    """How a run of `train` ended."""

    status: int  # the train command's exit status (0: finished; 130: stopped by a signal)
    folder: RunFolder
    wall_seconds: float  # of this launch, compile included (0 for a run found finished)
    stdout: str  # what it printed (empty where not quiet, or reused)
    stderr: str
    reused: bool  # the folder held a finished run: nothing was started

    @property
    def compile_seconds(self) -> float | None:
        record = self.folder.compile_record()
        return None if record is None else record["seconds"]


def train(words: list[str], run_dir: str | pathlib.Path, core: int | None = None, env: dict | None = None,
          quiet: bool = True, reuse: bool = True) -> Outcome:
    """Runs `words` into `run_dir` to its end (see `start`); a folder whose run finished is left as it is
    (`reuse`), one holding a checkpoint is resumed."""
    folder = RunFolder(run_dir)
    if reuse and folder.finished:
        return Outcome(0, folder, 0.0, "", "", True)
    if STOPPING.is_set():  # stopped while this run waited its turn
        return Outcome(130, folder, 0.0, "", "not started: the runner was stopped", False)
    tick = time.perf_counter()
    process = start(words, run_dir, core, env, quiet)
    try:
        out, err = process.communicate()
    finally:
        RUNNING.discard(process)
    return Outcome(process.returncode, folder, time.perf_counter() - tick, out or "", err or "", False)


def commit_paths(repo: pathlib.Path, paths: list[str], message: str) -> bool:
    """Commits `paths` of `repo` alone (their additions and deletions; other changes in the work tree stay as they
    are), trying again while another git command holds the index lock. False where nothing was committed (no
    change, or the lock stayed)."""
    for _ in range(10):
        subprocess.call(["git", "-C", str(repo), "add", "-A", *paths])
        if subprocess.call(["git", "-C", str(repo), "diff", "--cached", "--quiet", "--", *paths]) == 0:
            return False  # nothing of these paths changed
        if subprocess.call(["git", "-C", str(repo), "commit", "-q", "-m", message, "--", *paths]) == 0:
            return True
        time.sleep(5)
    return False
