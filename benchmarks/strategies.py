"""`make bench-strategies`: every evosax strategy beside `es=openai` and `es=paper` on Swimmer-v4 and HalfCheetah-v4
(RCN-32, 5 trials x 2M timesteps, each algorithm at its default hyperparameters, physics=c).

`python benchmarks/strategies.py [cells=TASK/ALGO,...] [jobs=N] [trials=5] [runs=DIR] [out=DIR]`: trains each cell as one run
of `python -m rcnjax.train` (its trials vmapped in one program) into runs/bench-strategies/<task>-<algo>, jobs=N
at a time, one pinned core each; a finished cell is reused and a stopped one resumed, so the benchmark continues
where it was stopped. Then writes OUT/strategies.{json,md,png} from every finished cell (a cell in OUT/strategies.json
whose run folder is not here is kept as it was): the final return (the mean
of the median trials of each trial's last evaluation, with a bootstrap 95% interval over trials) and the wall time
(the loop's, over every launch, plus the newest launch's compile).
"""

from __future__ import annotations

import concurrent.futures
import json
import pathlib
import sys

from rcnjax import campaign
from rcnjax.names import EVOSAX_PREFIX, EVOSAX_STRATEGIES
from rcnjax.procs import cores
from rcnjax.run_folder import RunFolder
from rcnjax.trials import bootstrap_interval, median_trials_mean

TASKS = ("Swimmer-v4", "HalfCheetah-v4")
ALGOS = ("openai", "paper", *EVOSAX_STRATEGIES)
BASE = ["arch=rcn", "physics=c", "timesteps=2000000"]


def words(task: str, algo: str, trials: int = 5) -> list[str]:
    preset = [f"es={algo}"] if algo in ("openai", "paper") else [f"es.name={EVOSAX_PREFIX}{algo}"]
    return [f"env={task}", *preset, *BASE, f"trials={trials}"]


def result(task: str, algo: str, folder: RunFolder, trials: int) -> dict:
    last = {trial: points[-1][1] for trial, points in folder.evaluations().items()}
    finals = [last[t] for t in sorted(last)]
    low, high = bootstrap_interval(finals)
    rows = folder.raw_rows()
    return {"task": task, "algo": algo, "command": "python -m rcnjax.train " + " ".join(words(task, algo, trials)),
            "final_return": median_trials_mean(finals), "interval": [low, high], "trials": finals,
            "wall_seconds": float(rows[-1]["wall_seconds"]) + folder.compile_record()["seconds"],
            "timesteps": max(int(r["timesteps"]) for r in rows)}


def table(results: list[dict]) -> str:
    lines = ["| algorithm | " + " | ".join(f"{t} final return [95% interval] | {t} wall" for t in TASKS) + " |",
             "|---" * (1 + 2 * len(TASKS)) + "|"]
    by = {(r["task"], r["algo"]): r for r in results}
    for algo in ALGOS:
        cells = []
        for task in TASKS:
            r = by.get((task, algo))
            cells += ([f"{r['final_return']:.1f} [{r['interval'][0]:.1f}, {r['interval'][1]:.1f}]",
                       f"{r['wall_seconds'] / 60:.1f} min"] if r else ["not run", ""])
        lines.append(f"| {algo if algo in ('openai', 'paper') else EVOSAX_PREFIX + algo} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(results: list[dict], out: pathlib.Path, trials: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(TASKS), figsize=(7 * len(TASKS), 4.5), squeeze=False)
    for ax, task in zip(axes[0], TASKS):
        rs = [r for algo in ALGOS for r in results if r["task"] == task and r["algo"] == algo]
        x = np.arange(len(rs))
        centre = np.array([r["final_return"] for r in rs])
        error = np.array([[c - r["interval"][0], r["interval"][1] - c] for c, r in zip(centre, rs)]).T
        ax.bar(x, centre, yerr=error if len(rs) else None, color="#8fb3d9", capsize=3)
        for i, r in enumerate(rs):
            ax.scatter([i] * len(r["trials"]), r["trials"], color="k", s=8, alpha=0.6, zorder=3)
        ax.set_xticks(x, [r["algo"] for r in rs], rotation=45, ha="right")
        ax.set_title(f"{task}, RCN-32, {trials} trials x 2M timesteps: final return")
        ax.set_ylabel("last eval return (bars: mean of the median trials, 95% interval)")
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str]) -> None:
    args = dict(a.split("=", 1) for a in argv)
    runs = pathlib.Path(args.get("runs", "runs/bench-strategies"))
    out = pathlib.Path(args.get("out", "experiments/bench"))
    cells = [tuple(c.split("/")) for c in args["cells"].split(",")] if "cells" in args else \
        [(t, a) for t in TASKS for a in ALGOS]
    unknown = [f"{t}/{a}" for t, a in cells if t not in TASKS or a not in ALGOS]
    if unknown:
        sys.exit(f"unknown cells {', '.join(unknown)}; cells are TASK/ALGO with TASK in {', '.join(TASKS)} and ALGO "
                 f"in {', '.join(ALGOS)}")
    jobs, trials = int(args.get("jobs", 1)), int(args.get("trials", 5))
    free = cores()

    def train(index_cell):
        index, (task, algo) = index_cell
        done = campaign.train(words(task, algo, trials), runs / f"{task}-{algo}", core=free[index % jobs] if jobs > 1 else None)
        print(f"{task}/{algo}: {'reused' if done.reused else f'exit {done.status}'}"
              + (f"\n{done.stderr[-1500:]}" if done.status else ""), flush=True)

    with campaign.stopping_runs(), concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        list(pool.map(train, enumerate(cells)))
    found = {(t, a): result(t, a, RunFolder(runs / f"{t}-{a}"), trials) for t in TASKS for a in ALGOS
             if RunFolder(runs / f"{t}-{a}").finished}
    # Cells finished on another machine (whose run folders are gone) stay in the table from its JSON.
    earlier = json.loads((out / "strategies.json").read_text()) if (out / "strategies.json").exists() else []
    kept = {(r["task"], r["algo"]): r for r in earlier}
    results = [r for t in TASKS for a in ALGOS if (r := found.get((t, a), kept.get((t, a))))]
    out.mkdir(parents=True, exist_ok=True)
    text = (f"`make bench-strategies` (`python benchmarks/strategies.py`; the cells ran one or two at a time, "
            f"`cells=TASK/ALGO,...`, each row's command in strategies.json): {len(results)} of "
            f"{len(TASKS) * len(ALGOS)} cells finished; {' '.join(BASE)} trials={trials}; each algorithm at its default "
            "hyperparameters; wall time on this 2-core machine, shared, one cell per core\n\n" + table(results) + "\n")
    (out / "strategies.md").write_text(text)
    (out / "strategies.json").write_text(json.dumps(results, indent=2) + "\n")
    if results:
        plot(results, out / "strategies.png", trials)
    print(text)


if __name__ == "__main__":
    main(sys.argv[1:])
