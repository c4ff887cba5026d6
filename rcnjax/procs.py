"""`procs=N`: one run as N processes on this machine, each pinned to its own core, joined over localhost by
jax.distributed (what `dist.*` sets up by hand). On physics=c one process steps MuJoCo's C engine in threads that
take turns at Python's lock with its JAX work; N processes do not share a lock (two on two cores: 1.0-1.4x the
env steps/s of one process on Gymnasium's tasks, experiments/bench/procs.md). The run is the same as one process
with N devices (tests/test_procs.py)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

from rcnjax.signals import two_signal_stop

LAUNCHED = "RCNJAX_PROCS"
"""The environment variable that tells a process `launch` started how many processes it started (for the hints
a process prints, such as the command that resumes the run)."""

_PINNED = ("import ctypes, os, signal, sys\n"
           "if hasattr(os, 'sched_setaffinity'): os.sched_setaffinity(0, {int(sys.argv[1])})\n"
           "if sys.platform == 'linux': ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # die with the launcher\n"
           "os.execv(sys.executable, [sys.executable, *sys.argv[2:]])")


def pinned(command: list[str], core: int) -> list[str]:
    """`command` (a Python command line, `sys.executable` first) run on `core` alone, and killed if the process
    that starts it dies."""
    return [sys.executable, "-c", _PINNED, str(core), *command[1:]]


def cores() -> list[int]:
    """The cores this process may run on."""
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))


def free_port() -> int:
    """A TCP port on localhost that nothing listens on now (for a local coordinator)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(words: list[str], procs: int) -> int:
    """Runs `python -m rcnjax.train *words` as `procs` processes, process i on the i-th core with one XLA device;
    returns the run's exit status. Ctrl-C or SIGTERM stops every process at one generation with a checkpoint
    (JAX's preemption sync point, as a scheduler's SIGTERM does); a second one kills them. A process that fails
    takes the others down with it (they would wait for it forever)."""
    env = {**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=1",
           LAUNCHED: str(procs)}
    coordinator = f"127.0.0.1:{free_port()}"
    children = [subprocess.Popen(pinned([sys.executable, "-m", "rcnjax.train", *words,
                                         f"dist.coordinator={coordinator}", f"dist.num_processes={procs}",
                                         f"dist.process_id={i}"], core), env=env, start_new_session=True)
                for i, core in enumerate(cores()[:procs])]

    def send(signum):
        for child in children:
            if child.poll() is None:
                child.send_signal(signum)

    failure = None
    with two_signal_stop(lambda: send(signal.SIGTERM), lambda: send(signal.SIGKILL), "\ninterrupt: every process "
                         "finishes this generation, then saves a checkpoint (Ctrl-C again to abort)") as received:
        try:
            while any(child.poll() is None for child in children):
                failure = failure or next((_status(c) for c in children if _status(c) not in (None, 0, 130)), None)
                if failure:
                    for child in children:
                        child.kill()
                time.sleep(0.1)
        finally:
            for child in children:
                child.kill()
    codes = [_status(child) for child in children]
    failure = failure or next((c for c in codes if c not in (0, 130)), None)
    if received and failure in (None, 128 + signal.SIGTERM, 128 + signal.SIGKILL):
        return 130  # stopped on request (before JAX's preemption notifier was up, SIGTERM ends a process at once)
    return failure or max(codes)


def _status(child: subprocess.Popen) -> int | None:
    """The exit status as a shell gives it (128 + N when killed by signal N); None while it runs."""
    code = child.poll()
    return code if code is None or code >= 0 else 128 - code
