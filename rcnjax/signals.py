"""The one place where "the first signal stops gently, the second aborts" is written: the CLI (`rcnjax.train`),
`procs=N` (`rcnjax.procs`) and the campaigns (`rcnjax.campaign`) use it."""

from __future__ import annotations

import contextlib
import signal
import sys
from typing import Callable, Iterator


@contextlib.contextmanager
def two_signal_stop(first: Callable[[], None], second: Callable[[], None], message: str,
                    signums: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[list[int]]:
    """While open, the first of `signums` to arrive prints `message` and calls `first()` (stop gently: finish the
    generation, save a checkpoint); every later one calls `second()` (abort). Yields the list of the signals
    received; restores the previous handlers on leaving."""
    received: list[int] = []

    def handler(signum, frame):
        received.append(signum)
        if len(received) == 1:
            print(message, file=sys.stderr, flush=True)
            first()
        else:
            second()

    previous = {signum: signal.signal(signum, handler) for signum in signums}
    try:
        yield received
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
