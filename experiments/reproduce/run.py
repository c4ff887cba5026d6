"""`python experiments/reproduce/run.py [cells=A,B] [protocol=full|quick] [runs=DIR] [repo=DIR] [commit=true]`: runs the
reproduction's cells in order, skipping finished ones and resuming an interrupted one from its checkpoint.

Each finished cell's config.json, metrics.csv and summary.csv are copied to experiments/reproduce/cells/PROTOCOL/
CELL/ of `repo` (this checkout unless given; committed there with commit=true, so nothing computed is lost if the machine stops); run folders stay in
runs/reproduce/ (not committed).
"""

from __future__ import annotations

import pathlib
import shutil
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from manifest import CONFIGS, PROTOCOLS, TASKS, cells  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
KEPT = ("config.json", "metrics.csv", "summary.csv")


def result_dir(cell, repo: pathlib.Path) -> pathlib.Path:
    return repo / "experiments" / "reproduce" / "cells" / cell.protocol / cell.name


def run_cell(cell, runs: pathlib.Path, repo: pathlib.Path, extra: list[str] = ()) -> int:
    """Trains (or resumes) one cell; copies its kept files when it finishes. Returns the train exit status."""
    run_dir = runs / cell.protocol / cell.name
    if (run_dir / "checkpoints").is_dir() and any((run_dir / "checkpoints").iterdir()):
        command = [sys.executable, "-m", "rcnjax.train", f"resume={run_dir}"]
    else:
        command = [sys.executable, "-m", "rcnjax.train", *(f"{k}={v}" for k, v in cell.overrides().items()),
                   f"run_dir={run_dir}", *extra]
    print(f"[reproduce] {cell.name} ({cell.protocol}): {' '.join(command[1:])}", flush=True)
    status = subprocess.call(command)
    if status == 0:
        out = result_dir(cell, repo)
        out.mkdir(parents=True, exist_ok=True)
        for name in KEPT:
            shutil.copy2(run_dir / name, out / name)
    return status


def commit(cell, repo: pathlib.Path) -> None:
    """Commits one cell's results alone (other changes in the work tree stay as they are)."""
    path = result_dir(cell, repo).relative_to(repo)
    for _ in range(10):  # another git command may hold the index lock for a moment
        subprocess.call(["git", "-C", str(repo), "add", str(path)])
        if subprocess.call(["git", "-C", str(repo), "commit", "-q", "-m",
                            f"reproduce: {cell.name} at protocol={cell.protocol}", "--", str(path)]) == 0:
            return
        time.sleep(5)


def main(argv: list[str]) -> int:
    options = {"cells": "", "protocol": "", "runs": "runs/reproduce", "commit": "false", "repo": str(HERE.parents[1])}
    extra = []
    for word in argv:
        key, sep, value = word.partition("=")
        if not sep:
            print(f"run.py: error: expected key=value, got {word!r}", file=sys.stderr)
            return 2
        if key in options:
            options[key] = value
        else:
            extra.append(word)  # passed to train.py (for example population=4 episode_length=20 in tests)
    if options["protocol"] and options["protocol"] not in PROTOCOLS:
        print(f"run.py: error: protocol={options['protocol']!r} is not valid; valid choices: "
              f"{', '.join(PROTOCOLS)}", file=sys.stderr)
        return 2
    chosen = cells(options["protocol"] or None)
    if options["cells"]:
        wanted = options["cells"].split(",")
        names = {c.name for c in chosen}
        unknown = [w for w in wanted if w not in names]
        if unknown:
            print(f"run.py: error: unknown cell(s) {', '.join(unknown)}; cells are TASK-CONFIG with TASK one of "
                  f"{', '.join(TASKS)} and CONFIG one of {', '.join(CONFIGS)}", file=sys.stderr)
            return 2
        chosen = [c for c in chosen if c.name in wanted]
    for cell in chosen:
        repo = pathlib.Path(options["repo"]).resolve()
        if (result_dir(cell, repo) / "summary.csv").is_file():
            print(f"[reproduce] {cell.name} ({cell.protocol}): done, skipped", flush=True)
            continue
        status = run_cell(cell, pathlib.Path(options["runs"]), repo, extra)
        if status != 0:
            return status
        if options["commit"] == "true":
            commit(cell, repo)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
