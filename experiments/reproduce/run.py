"""`python experiments/reproduce/run.py [cells=A,B] [protocol=full|quick] [jobs=N] [runs=DIR] [repo=DIR] [commit=true]`:
runs the reproduction's cells in order, skipping finished ones and resuming an interrupted one from its checkpoint.

`jobs=N` trains N cells at once, each on its own core (its process pinned there): on physics=c one process per
core gets more env steps out of the machine than one process stepping on every core through Python threads
(measured on 2 cores, HalfCheetah-v4: a generation on 1 core takes 1.33x the time it takes on 2, so two at once
give 1.5x the throughput).

Ctrl-C or SIGTERM stops the runner and every cell it is training (each finishes its generation and saves a
checkpoint; a second one kills them); run it again to resume them.

Each finished cell's config.json, summary.csv, metrics.csv (gzip-compressed; at most 2,000 rows a trial, longer
trials' early generations merged in blocks: kept.py) and its trials' policies (best/ and the newest checkpoint:
`RunFolder.export`) are copied to experiments/reproduce/cells/PROTOCOL/CELL/ of `repo` (this checkout unless given; committed there with commit=true, so nothing computed is lost if the machine stops); run folders stay in
runs/reproduce/ (not committed).

A full cell takes hours of a core, longer than a session on a machine that is not kept. `park=true` (after the
runner was stopped) archives each listed cell's unfinished run folder (its newest checkpoint, best policies,
metrics, config; about 0.5 MB; a long trial's early rows merged as kept.py merges a finished cell's) as
experiments/reproduce/parked/PROTOCOL/CELL.tar.gz of `repo` (committed with commit=true); a later run on a fresh
machine unpacks it and resumes the cell exactly where it stopped, and the archive is deleted when the cell finishes.
"""

from __future__ import annotations

import dataclasses
import io
import pathlib
import subprocess
import sys
import tarfile
import threading
from typing import Optional

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import kept  # noqa: E402
from manifest import ABLATION_TASKS, ABLATIONS, CONFIGS, FUTURE_WORK, PROTOCOLS, TASKS, WALK, cells  # noqa: E402

from rcnjax import campaign, options as options_lib, procs  # noqa: E402
from rcnjax.run_folder import RunFolder  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def result_dir(cell, repo: pathlib.Path) -> pathlib.Path:
    return repo / "experiments" / "reproduce" / "cells" / cell.protocol / cell.name


def parked(cell, repo: pathlib.Path) -> pathlib.Path:
    return repo / "experiments" / "reproduce" / "parked" / cell.protocol / f"{cell.name}.tar.gz"


def park(cell, runs: pathlib.Path, repo: pathlib.Path) -> bool:
    """Archives the unfinished run folder of `cell` into `repo` (its newest checkpoint, best policies, metrics and
    config; a trial's rows past `kept.ROWS_PER_TRIAL` merged as a finished cell's are, which a resume keeps as they
    are and the finished cell merges again); False where there is none."""
    run_dir = runs / cell.protocol / cell.name
    newest = RunFolder(run_dir).newest_checkpoint()
    if RunFolder(run_dir).finished or newest is None:
        return False
    target = parked(cell, repo)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".partial")
    coarse = kept.coarse_metrics(RunFolder(run_dir).raw_rows())
    with tarfile.open(partial, "w:gz") as archive:
        for name in ("config.json", "metrics.csv", "compile.json", "best"):
            if name == "metrics.csv" and coarse is not None:
                info = tarfile.TarInfo(name)
                info.size, info.mtime = len(coarse), int((run_dir / name).stat().st_mtime)
                archive.addfile(info, io.BytesIO(coarse))
            elif (run_dir / name).exists():
                archive.add(run_dir / name, arcname=name)
        archive.add(newest, arcname=f"checkpoints/{newest.name}")
    partial.replace(target)  # a kill mid-write leaves the previous archive whole
    return True


def unpark(cell, runs: pathlib.Path, repo: pathlib.Path) -> None:
    """Unpacks a parked run folder of `cell` where this machine has none, so that the cell resumes from it."""
    run_dir, archive = runs / cell.protocol / cell.name, parked(cell, repo)
    if archive.exists() and not (run_dir / "checkpoints").exists():
        print(f"[reproduce] {cell.name} ({cell.protocol}): resuming from {archive}", flush=True)
        with tarfile.open(archive) as tar:
            tar.extractall(run_dir, filter="data")


def run_cell(cell, runs: pathlib.Path, repo: pathlib.Path, extra: list[str] = (), core: int | None = None) -> int:
    """Trains (or resumes, from this machine's run folder or a parked one) one cell, on `core` alone where given;
    copies its kept files when it finishes. Returns the train exit status."""
    run_dir = runs / cell.protocol / cell.name
    unpark(cell, runs, repo)
    words = [*(f"{k}={v}" for k, v in cell.overrides().items()), *extra]
    where = "" if core is None else f" on core {core}"
    print(f"[reproduce] {cell.name} ({cell.protocol}){where}: {' '.join(campaign.command(words, run_dir)[1:])}",
          flush=True)
    status = campaign.train(words, run_dir, core, quiet=False, reuse=False).status
    if status == 0:
        RunFolder(run_dir).export(result_dir(cell, repo))
        kept.coarsen_kept(result_dir(cell, repo))
    return status


COMMIT_LIMIT = 2_000_000
"""The largest file (bytes) `commit` puts in the repository. A finished cell's rows, and a parked one's, are kept
within it (kept.py: Walker2d-v4-rcn-alive-shift's trials learn to fall within 6 steps, 33,000 generations a trial
by half its budget, 11 MB of archive with every row); a file over it
stays in the work tree, uncommitted (the run folder resumes)."""


def commit(cell, repo: pathlib.Path, message: str | None = None) -> bool:
    """Commits one cell's results, or its parked run folder, alone (other changes in the work tree stay as they
    are), with the deletion of a finished cell's parked folder; nothing, with a line saying why, where a file is
    larger than `COMMIT_LIMIT`. Whether it committed."""
    archive = str(parked(cell, repo).relative_to(repo))
    tracked = subprocess.run(["git", "-C", str(repo), "ls-files", archive], capture_output=True, text=True).stdout
    paths = [str(result_dir(cell, repo).relative_to(repo))] if result_dir(cell, repo).exists() else []
    paths += [archive] if (repo / archive).exists() or tracked.strip() else []
    files = [f for p in paths for f in ([repo / p] if (repo / p).is_file() else (repo / p).rglob("*"))]
    large = [f for f in files if f.is_file() and f.stat().st_size > COMMIT_LIMIT]
    if large:
        print(f"[reproduce] {cell.name} ({cell.protocol}): not committed: {large[0].relative_to(repo)} is "
              f"{large[0].stat().st_size / 1e6:.1f} MB, more than the {COMMIT_LIMIT / 1e6:.0f} MB a committed file "
              f"may be; left in {repo} uncommitted", flush=True)
        return False
    return campaign.commit_paths(repo, paths, message or f"reproduce: {cell.name} at protocol={cell.protocol}")


@dataclasses.dataclass(frozen=True)
class ReproduceOptions:
    cells: str = ""
    """Comma-separated cell names; empty: all of the protocol's."""
    protocol: Optional[str] = options_lib.choice(None, PROTOCOLS)
    """full or quick; none: full."""
    runs: str = "runs/reproduce"
    """Where the run folders go."""
    commit: bool = False
    """Commit each finished cell's kept files in `repo`."""
    park: bool = False
    """Archive the listed cells' unfinished run folders into `repo` instead of training (see above)."""
    repo: str = str(HERE.parents[1])
    """The checkout the kept files are copied to."""
    jobs: int = options_lib.checked(1, "at_least_1")
    """Cells trained at once, each pinned to its own core (at most one per core this process may use)."""


def main(argv: list[str]) -> int:
    fields = {f.name for f in dataclasses.fields(ReproduceOptions)}
    # Other words go to rcnjax.train (for example population=4 episode_length=20 in tests).
    extra = [w for w in argv if w.partition("=")[0] not in fields]
    try:
        parsed = options_lib.parse(ReproduceOptions, [w for w in argv if w.partition("=")[0] in fields])
        options_lib.split_words(extra)
    except options_lib.OptionError as error:
        print(f"run.py: error: {error}", file=sys.stderr)
        return 2
    options = dataclasses.asdict(parsed)
    chosen = cells(options["protocol"])
    if options["cells"]:
        wanted = options["cells"].split(",")
        names = {c.name for c in chosen}
        unknown = [w for w in wanted if w not in names]
        if unknown:
            print(f"run.py: error: unknown cell(s) {', '.join(unknown)}; cells are TASK-CONFIG with TASK one of "
                  f"{', '.join(TASKS)} and CONFIG one of {', '.join(CONFIGS)}, or {'/'.join(ABLATION_TASKS)}-"
                  f"ABLATION with ABLATION one of {', '.join(ABLATIONS)}, or "
                  f"{', '.join(f'{t}-{n}' for n, (_, ts) in {**WALK, **FUTURE_WORK}.items() for t in ts)}",
                  file=sys.stderr)
            return 2
        chosen = [c for c in chosen if c.name in wanted]
    cores = procs.cores()
    if options["jobs"] > len(cores):
        print(f"run.py: error: jobs={options['jobs']} but this process may use {len(cores)} core(s); give jobs=1 to "
              f"{len(cores)}", file=sys.stderr)
        return 2
    repo = pathlib.Path(options["repo"]).resolve()
    if options["park"]:
        for cell in chosen:
            if park(cell, pathlib.Path(options["runs"]), repo):
                print(f"[reproduce] {cell.name} ({cell.protocol}): parked in {parked(cell, repo)}", flush=True)
                if options["commit"]:
                    commit(cell, repo, f"reproduce: {cell.name} at protocol={cell.protocol}, parked unfinished")
        return 0
    queue, failures, committing = iter(chosen), [], threading.Lock()

    def work(core):  # one job: the next cell not yet taken, until none is left, one fails or a stop comes
        for cell in queue:  # a list iterator's next() is atomic under the GIL: each cell goes to one job
            if failures or stops:
                return
            if RunFolder(result_dir(cell, repo)).finished:
                print(f"[reproduce] {cell.name} ({cell.protocol}): done, skipped", flush=True)
                continue
            status = run_cell(cell, pathlib.Path(options["runs"]), repo, extra, core)
            if stops:
                return
            if status != 0:
                failures.append(status)
                return
            parked(cell, repo).unlink(missing_ok=True)
            if options["commit"]:
                with committing:
                    commit(cell, repo)

    pinned_to = cores[:options["jobs"]] if options["jobs"] > 1 else [None]  # one job: on every core
    jobs = [threading.Thread(target=work, args=(core,)) for core in pinned_to]
    # Ctrl-C or SIGTERM: each running cell saves a checkpoint and stops; twice: killed.
    with campaign.stopping_runs("[reproduce] interrupt: each running cell finishes its generation and saves a "
                                "checkpoint (Ctrl-C again to abort)") as stops:
        for job in jobs:
            job.start()
        for job in jobs:
            job.join()
    if stops:
        print("run.py: interrupted; run it again to resume the interrupted cells from their checkpoints",
              file=sys.stderr)
        return 130
    return failures[0] if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
