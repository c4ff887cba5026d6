"""`make ppo-vs-es`: PPO against ES (the paper's question, sections 6 and 7) on HalfCheetah-v4 and Hopper-v4 for
MLP-64, RCN-32 and GRU-32, 3 seeds (trials=3 in one program), at 1M and 3M timesteps, physics=c.

`python experiments/ppo_vs_es.py [cells=TASK/ARCH/STEPS,...] [runs=DIR] [out=DIR] [train=false]` trains each PPO cell
(`python -m rcnjax.train algo=ppo ...` at its defaults) into runs/ppo-vs-es/<task>-<arch>-<steps>, reusing a
finished one and resuming a stopped one, then writes OUT/compare.{json,md,png} from every finished cell beside
ES's: the reproduction's cell (es=paper; experiments/reproduce/cells/: the full cell, 10 trials x 10M, read at 1M
and 3M, where the task has one; else the quick cell, 5 trials x 1M) or, where neither reaches the budget, an
es=paper cell of 3 trials this script trains into runs/ppo-vs-es/es-<task>-<arch>-<steps>: each trial's
evaluation return and forward distance at the evaluation nearest to the budget, as the mean of the median trials
with a bootstrap 95% interval, and the wall seconds per trial (the program's wall time over its trials: trials
share the program's physics calls, so this is a per-seed cost on this machine, shared and noisy); and ES's return
at the wall seconds per trial PPO took to reach the budget (equal wall time).

`train=false` trains nothing: it keeps the cells that have finished and rewrites the table.

A finished cell's evaluated rows (and each trial's last row) and its config are kept in OUT/cells/<cell>/, to be
committed: the table and curves come from there where this machine has no run folder (run folders do not outlast
a machine). A cell with neither keeps its entry of the previous OUT/compare.json, marked "carried".
"""

from __future__ import annotations

import json
import pathlib
import shutil
import sys

from rcnjax import campaign
from rcnjax.run_folder import RunFolder
from rcnjax.trials import bootstrap_interval, median_trials_mean

TASKS = ("HalfCheetah-v4", "Hopper-v4")
ARCHS = ("mlp", "rcn", "gru")
BUDGETS = (1_000_000, 3_000_000)
TRIALS = 3
ES_CELLS = pathlib.Path("experiments/reproduce/cells")
CLEANRL = {"HalfCheetah-v4": "1867 +/- 48 (ppo_fix_continuous_action, seed 2, 1M steps: its model card)",
           "Hopper-v4": "1477 +/- 349, 1608 +/- 419, 2504 +/- 688 (ppo_fix_continuous_action, seeds 1, 4, 5, "
                        "1M steps: their model cards)"}


def cell_name(task: str, arch: str, steps: int) -> str:
    return f"{task}-{arch}-{steps}"


def words(task: str, arch: str, steps: int, algo: str = "ppo") -> list[str]:
    """The cell's `rcnjax.train` settings: PPO at its defaults, or ES as the reproduction runs it (es=paper)."""
    algo = ["algo=ppo"] if algo == "ppo" else ["algo=es", "es=paper"]
    return [*algo, f"env={task}", f"arch={arch}", "physics=c", f"trials={TRIALS}", f"timesteps={steps}"]


def at_budget(rows: list[dict], budget: int) -> dict | None:
    """Each trial's evaluated row nearest to `budget` timesteps (ES evaluates every generation, PPO every 20
    iterations: about 21k and 45k steps apart); None where a trial's run did not reach the budget."""
    trials = {int(r["trial"]) for r in rows}
    if any(max(int(r["timesteps"]) for r in rows if int(r["trial"]) == t) < budget for t in trials):
        return None
    firsts = {}
    for row in rows:
        trial, gap = int(row["trial"]), abs(int(row["timesteps"]) - budget)
        if row["eval_return"] not in ("", None) and gap < firsts.get(trial, (None, float("inf")))[1]:
            firsts[trial] = (row, gap)
    firsts = {t: row for t, (row, _) in firsts.items()}
    finals = [float(firsts[t]["eval_return"]) for t in sorted(firsts)]
    distances = [float(firsts[t]["eval_distance"]) for t in sorted(firsts)]
    wall = max(float(r["wall_seconds"]) for r in firsts.values())
    train = [float(firsts[t]["train_return"]) for t in sorted(firsts)] if "train_return" in rows[0] else None
    return {"return": median_trials_mean(finals), "interval": list(bootstrap_interval(finals)), "trials": finals,
            "train_return": None if train is None else median_trials_mean(train),
            "distance": median_trials_mean(distances), "wall_seconds_per_trial": wall / len(trials),
            "trial_count": len(trials)}


def at_wall(rows: list[dict], wall_per_trial: float) -> dict | None:
    """Each trial's evaluated row nearest to `wall_per_trial` (the program's wall seconds over its trials), as
    `at_budget` summarises; None where the run ended before it."""
    count = len({int(r["trial"]) for r in rows})
    walls = [float(r["wall_seconds"]) / count for r in rows]
    if max(walls) < wall_per_trial:
        return None
    nearest = min(range(len(rows)), key=lambda i: abs(walls[i] - wall_per_trial))
    timesteps = int(rows[nearest]["timesteps"])
    return {**at_budget(rows, timesteps), "timesteps": timesteps}


def keep_cell(run: RunFolder, kept: pathlib.Path) -> None:
    """Writes a finished run's evaluated rows, each trial's last row and its config into `kept`."""
    rows = run.raw_rows()
    last = {int(r["trial"]): i for i, r in enumerate(rows)}
    rows = [r for i, r in enumerate(rows) if r["eval_return"] not in ("", None) or i in last.values()]
    kept.mkdir(parents=True, exist_ok=True)
    RunFolder(kept).open_metrics(tuple(rows[0]), rows).close()
    shutil.copy2(run.config_file, RunFolder(kept).config_file)


def cell_rows(runs: pathlib.Path, out: pathlib.Path, name: str) -> list[dict] | None:
    """A finished cell's metric rows: from this machine's run folder, else from the kept copy in OUT/cells."""
    run = RunFolder(runs / name)
    if run.finished:
        return run.raw_rows()
    kept = RunFolder(out / "cells" / name)
    return kept.raw_rows() if kept.has_metrics() else None


def reproduction_source(task: str, arch: str, budget: int) -> tuple[str, list] | None:
    """The reproduction's cell (full, then quick) as (source, rows) where it reaches `budget`."""
    for protocol in ("full", "quick"):
        cell = RunFolder(ES_CELLS / protocol / f"{task}-{arch}")
        if cell.has_metrics():
            rows = cell.raw_rows()
            if at_budget(rows, budget):
                return str(cell.path), rows
    return None


def es_source(task: str, arch: str, budget: int, runs: pathlib.Path, out: pathlib.Path) -> tuple[str, list] | None:
    """ES's (source, rows) for a cell: the reproduction's cell where it reaches `budget`, else this script's own
    es=paper cell of TRIALS trials (trained where the reproduction has none: Hopper-v4 at 3M)."""
    found = reproduction_source(task, arch, budget)
    if found:
        return found
    name = "es-" + cell_name(task, arch, budget)
    rows = cell_rows(runs, out, name)
    return (str(out / "cells" / name), rows) if rows else None


def es_cell(task: str, arch: str, budget: int, runs: pathlib.Path, out: pathlib.Path,
            wall_per_trial: float | None = None) -> dict | None:
    source = es_source(task, arch, budget, runs, out)
    if source is None:
        return None
    path, rows = source
    return {**at_budget(rows, budget), "source": path, "algo": "es=paper",
            "at_ppo_wall": at_wall(rows, wall_per_trial) if wall_per_trial else None}


def folders(task: str, arch: str, steps: int) -> list[tuple[str, str]]:
    """The (algo, run folder) this script trains and keeps for a cell: PPO's, and ES's own where the reproduction
    does not reach the budget."""
    name = cell_name(task, arch, steps)
    return [("ppo", name)] + ([("es", "es-" + name)] if reproduction_source(task, arch, steps) is None else [])


def table(results: list[dict]) -> str:
    lines = ["| task | arch | timesteps | PPO return [95%] | PPO train return | PPO distance | PPO wall/trial | "
             "ES return [95%] | ES distance | ES wall/trial | ES at PPO's wall/trial |", "|---" * 11 + "|"]
    fmt = lambda r: (f"{r['return']:.0f} [{r['interval'][0]:.0f}, {r['interval'][1]:.0f}] ({r['trial_count']} trials)",
                     f"{r['distance']:.1f} m", f"{r['wall_seconds_per_trial'] / 60:.1f} min") if r else \
        ("not run", "", "")
    for r in results:
        ppo = fmt(r["ppo"])
        train = f"{r['ppo']['train_return']:.0f}" if r["ppo"] else ""
        same = r["es"] and r["es"].get("at_ppo_wall")
        same = f"{same['return']:.0f} at {same['timesteps']:,} steps" if same else ""
        lines.append(f"| {r['task']} | {r['arch']} | {r['timesteps']:,} | {ppo[0]} | {train} | {ppo[1]} | {ppo[2]} | "
                     + " | ".join(fmt(r["es"])) + f" | {same} |")
    return "\n".join(lines)


def plot(runs: pathlib.Path, out: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(2, len(TASKS), figsize=(6.5 * len(TASKS), 8), squeeze=False)
    for col, task in enumerate(TASKS):
        for arch, colour in zip(ARCHS, ("#1f77b4", "#d62728", "#2ca02c")):
            curves = []
            for steps in BUDGETS:
                rows = cell_rows(runs, out, cell_name(task, arch, steps))
                if rows:
                    curves.append((f"PPO {arch} {steps // 1_000_000}M", rows, "-"))
            source = es_source(task, arch, BUDGETS[-1], runs, out) or es_source(task, arch, BUDGETS[0], runs, out)
            if source:
                rows = [r for r in source[1] if int(r["timesteps"]) <= BUDGETS[-1] * 1.05]
                protocol = pathlib.Path(source[0]).parent.name  # the reproduction's protocol, or OUT/cells
                curves.append((f"ES {arch} ({protocol if protocol in ('full', 'quick') else f'{TRIALS} trials'})",
                               rows, ":"))
            for label, rows, style in curves:
                rows = [r for r in rows if r["eval_return"] not in ("", None)]
                trials = sorted({int(r["trial"]) for r in rows})
                count = len(trials)
                for row_axis, x_of in ((0, lambda r: int(r["timesteps"])),
                                       (1, lambda r: float(r["wall_seconds"]) / count)):
                    by_trial = [np.array([(x_of(r), float(r["eval_return"])) for r in rows if int(r["trial"]) == t])
                                for t in trials]
                    # Trials evaluate at different x (episodes end early), so each is interpolated on one grid.
                    x = np.linspace(max(c[0, 0] for c in by_trial), min(c[-1, 0] for c in by_trial), 200)
                    y = np.median([np.interp(x, c[:, 0], c[:, 1]) for c in by_trial], axis=0)
                    axes[row_axis][col].plot(x, y, style, color=colour, label=label)
        axes[0][col].set_title(f"{task}: eval return (median over trials)")
        axes[0][col].set_xlabel("timesteps")
        axes[1][col].set_xlabel("wall seconds per trial (program wall / trials)")
        for row_axis in (0, 1):
            axes[row_axis][col].grid(alpha=0.3)
            axes[row_axis][col].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "compare.png", dpi=100)
    plt.close(fig)


def main(argv: list[str]) -> None:
    args = dict(a.split("=", 1) for a in argv)
    runs = pathlib.Path(args.get("runs", "runs/ppo-vs-es"))
    out = pathlib.Path(args.get("out", "experiments/ppo"))
    cells = [(t, a, int(s)) for t, a, s in (c.split("/") for c in args["cells"].split(","))] if "cells" in args \
        else [(t, a, s) for s in BUDGETS for t in TASKS for a in ARCHS]
    unknown = [f"{t}/{a}/{s}" for t, a, s in cells if t not in TASKS or a not in ARCHS or s not in BUDGETS]
    if unknown:
        sys.exit(f"unknown cells {', '.join(unknown)}; cells are TASK/ARCH/STEPS with TASK in {', '.join(TASKS)}, "
                 f"ARCH in {', '.join(ARCHS)} and STEPS in {', '.join(map(str, BUDGETS))}")
    train = args.get("train", "true") != "false"
    with campaign.stopping_runs():
        for task, arch, steps in cells:
            for algo, folder in folders(task, arch, steps):
                run, kept = RunFolder(runs / folder), out / "cells" / folder
                if train and not (kept.exists() and not run.is_run()):  # not finished on an earlier machine
                    done = campaign.train(words(task, arch, steps, algo), run.path)
                    print(f"{folder}: {'reused' if done.reused else f'exit {done.status}'}", flush=True)
                    if done.status:
                        sys.exit(done.stderr[-2000:])
                if run.finished:
                    keep_cell(run, kept)
    previous = out / "compare.json"
    previous = {(r["task"], r["arch"], r["timesteps"]): r["ppo"] for r in json.loads(previous.read_text())} \
        if previous.exists() else {}
    results = []
    for steps in BUDGETS:
        for task in TASKS:
            for arch in ARCHS:
                rows = cell_rows(runs, out, cell_name(task, arch, steps))
                ppo = at_budget(rows, steps) if rows else None
                if ppo:
                    ppo["command"] = "python -m rcnjax.train " + " ".join(words(task, arch, steps))
                elif previous.get((task, arch, steps)):
                    ppo = {**previous[(task, arch, steps)], "carried": True}
                results.append({"task": task, "arch": arch, "timesteps": steps, "ppo": ppo,
                                "es": es_cell(task, arch, steps, runs, out, ppo and ppo["wall_seconds_per_trial"])})
    out.mkdir(parents=True, exist_ok=True)
    carried = [f"{r['task']}/{r['arch']}/{r['timesteps']}" for r in results if r["ppo"] and r["ppo"].get("carried")]
    text = (f"`make ppo-vs-es` (cells trained apart; this file last written by `python experiments/ppo_vs_es.py "
            f"{' '.join(argv)}`): PPO at its defaults (CleanRL's), {TRIALS} trials "
            "per cell, against es=paper's reproduction cells (its full cell, 10 trials x 10M, read at the budget; "
            f"else its quick cell, 5 trials x 1M; where neither reaches the budget, an es=paper cell of {TRIALS} "
            "trials of its own: the ES column's trial count says which); evaluation return of the deterministic "
            "policy at the evaluation nearest to the budget (mean of the median trials, bootstrap 95% interval), "
            "PPO's train return (its envs' last finished exploring episodes, what CleanRL reports), forward distance "
            "of the evaluation episodes, wall seconds per trial on this 2-core machine, shared. CleanRL's published "
            "PPO: "
            + "; ".join(f"{k} {v}" for k, v in CLEANRL.items()) + "\n\n" + table(results) + "\n"
            + (f"\nCarried from the previous compare.json (their run folders were on an earlier machine and their rows "
               f"were not kept; no curves): {', '.join(carried)}.\n" if carried else ""))
    (out / "compare.md").write_text(text)
    (out / "compare.json").write_text(json.dumps(results, indent=2) + "\n")
    plot(runs, out)
    print(text)


if __name__ == "__main__":
    main(sys.argv[1:])
