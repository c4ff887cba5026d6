"""`python experiments/reproduce/original/run.py checkout=PATH [trials=10] [timesteps=2000000] [jobs=1] [work=DIR]`:
the authors' own program, unchanged, on Gymnasium's HalfCheetah-v4, beside the reproduction's cells.

`checkout` is a clone of https://github.com/vliu15/rcn at commit 933a7db, which the user makes (`git clone
https://github.com/vliu15/rcn && git -C rcn checkout 933a7db`); nothing of it is copied into this project and it is
left as it is. Without `checkout=` the runner says so in one line and does nothing.

It runs RCN-32 in its Figure 3 configuration (no biases) to `timesteps` as their README's command does (`run.py
--model rcn --env HalfCheetah-v2 --num_timesteps 2000000 --collect_data`, their defaults otherwise: population 20,
sigma 0.1, learning rate 0.01, exploration from 1 to 0 over 1M steps), `trials` times in each of two ways: `shared`,
as the code runs them (its `np.random.seed(0)` at import: every trial has the same noise stream), and `own`, a
stream per trial (numpy reseeded with the trial number + 1, so that none is the shared stream). Each trial is its own process (`trial.py`, with the
`gym` adapter `gym_shim.py`), `jobs` at once; a finished trial is kept in `work` and skipped when the runner runs
again, an interrupted one starts over.

Every episode the code logs (its 20 members' and, after each iteration, the one of its printed mean policy; their
`--collect_data` rows: timesteps, return) goes into experiments/reproduce/original/trials.csv.gz (stream, trial,
timesteps, episode_return), rewritten as each trial finishes; the report reads it (`load.original_trials`).
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import io
import pathlib
import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))
from rcnjax import options as options_lib  # noqa: E402

COMMIT = "933a7db"
STREAMS = ("shared", "own")
ROWS = HERE / "trials.csv.gz"
COLUMNS = ("stream", "trial", "timesteps", "episode_return")
ENV, MODEL = "HalfCheetah-v2", "rcn"
"""What their command names (the adapter maps the env onto Gymnasium's v4)."""
LOG = f"data/env_{ENV}_model_{MODEL}.csv"
"""Their --collect_data log in a trial's working directory."""


@dataclasses.dataclass(frozen=True)
class OriginalOptions:
    checkout: str = ""
    """A clone of github.com/vliu15/rcn at 933a7db; empty: nothing is run."""
    trials: int = options_lib.checked(10, "at_least_1")
    """Trials per stream (shared and own)."""
    timesteps: int = options_lib.checked(2_000_000, "at_least_1")
    """Their --num_timesteps (they stop at 1.05 times it)."""
    jobs: int = options_lib.checked(1, "at_least_1")
    """Trials run at once (one process each)."""
    work: str = "runs/original"
    """Where each trial's working directory (their data/ and weights/) goes."""
    out: str = str(ROWS)
    """The rows file (default: experiments/reproduce/original/trials.csv.gz of this checkout)."""


def check_checkout(path: pathlib.Path) -> str | None:
    """None where `path` is a checkout of the authors' code at COMMIT, else what is wrong."""
    if not (path / "es" / "wrapper.py").is_file() or not (path / "config.py").is_file():
        return f"checkout={str(path)!r} is not a clone of github.com/vliu15/rcn (it has no es/wrapper.py, config.py)"
    head = subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    if not head.startswith(COMMIT):
        return (f"checkout={str(path)!r} is at {head.strip()[:7] or 'no commit'}, not {COMMIT}; run git -C "
                f"{path} checkout {COMMIT}")
    return None


def run_trial(checkout: pathlib.Path, work: pathlib.Path, stream: str, trial: int, timesteps: int) -> int:
    """One trial in its own process; returns its exit status. A finished one (its `done` marker) is skipped."""
    folder = work / f"{stream}-{trial}"
    if (folder / "done").exists():
        return 0
    log = folder / LOG
    log.unlink(missing_ok=True)  # their code refuses to append to an earlier log
    (folder / "weights").mkdir(parents=True, exist_ok=True)
    with open(work / f"{stream}-{trial}.log", "w") as out:
        status = subprocess.call([sys.executable, str(HERE / "trial.py"), str(checkout), str(folder),
                                  ENV, MODEL, str(timesteps), str(trial), stream],
                                 stdout=out, stderr=subprocess.STDOUT, cwd=HERE)
    if status == 0:
        (folder / "done").write_text("")
    print(f"[original] {stream} trial {trial}: {'done' if status == 0 else f'failed ({status})'}", flush=True)
    return status


def write_rows(work: pathlib.Path, out: pathlib.Path) -> int:
    """`out` (trials.csv.gz) from every finished trial in `work` (the same rows give the same bytes); returns their
    count."""
    text, count = io.StringIO(), 0
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(COLUMNS)
    for stream in STREAMS:
        done = sorted((int(p.parent.name.split("-")[1]), p.parent) for p in work.glob(f"{stream}-*/done"))
        for trial, folder in done:
            with open(folder / LOG, newline="") as f:
                for timesteps, value in csv.reader(f):
                    writer.writerow((stream, trial, int(timesteps), value))
            count += 1
    raw = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=9, mtime=0) as f:
        f.write(text.getvalue().encode())
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_bytes(raw.getvalue())
    os.replace(tmp, out)  # a kill mid-write leaves the previous file
    return count


def main(argv: list[str]) -> int:
    try:
        options = options_lib.parse(OriginalOptions, argv)
    except options_lib.OptionError as error:
        print(f"original/run.py: error: {error}", file=sys.stderr)
        return 2
    if not options.checkout:
        print(f"original/run.py: no checkout given (checkout=PATH, a clone of github.com/vliu15/rcn at {COMMIT}); "
              "nothing run", file=sys.stderr)
        return 0
    checkout, work = pathlib.Path(options.checkout).resolve(), pathlib.Path(options.work).resolve()
    out = pathlib.Path(options.out).resolve()
    problem = check_checkout(checkout)
    if problem:
        print(f"original/run.py: error: {problem}", file=sys.stderr)
        return 2
    work.mkdir(parents=True, exist_ok=True)
    order = [(stream, trial) for trial in range(options.trials) for stream in STREAMS]

    writing = threading.Lock()

    def one(job):
        status = run_trial(checkout, work, *job, options.timesteps)
        with writing:
            print(f"[original] {write_rows(work, out)} trials in {out}", flush=True)
        return status

    with ThreadPoolExecutor(options.jobs) as pool:
        statuses = list(pool.map(one, order))
    return max(statuses, default=0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
