"""`python experiments/reproduce/report.py`: figures laid out like the paper's and report.md, from finished cells.

Two quantities per trial, both against timesteps:
- eval: the unperturbed policy's evaluation return (metrics.csv's eval_return);
- train: what the original code plotted, a moving average of training-episode returns over a window of episodes
  (`WINDOWS`). metrics.csv keeps each generation's mean perturbed return (fitness_mean; es=paper has no alive
  shift, so these are raw returns) and its evaluation return, so each generation contributes its population
  episodes at fitness_mean and its evaluation episodes at eval_return; a window boundary inside a generation
  takes that generation's share at its mean (exact when the window is a whole number of generations).
The final reward of a cell is the paper's statistic: the mean of the median trials (5 of 10) of each trial's last
value, with a bootstrap 95% interval over trials. Beside it, `original_final` computes the train quantity as the
original code plotted it: the mean over every trial's episode rows, then a forward-looking moving average.
"""

from __future__ import annotations

import csv
import io
import pathlib
import sys
import tarfile
import zlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from manifest import ABLATION_TASKS, ABLATIONS, CONFIGS, FUTURE_WORK, PROTOCOLS, TASKS  # noqa: E402

from rcnjax.trials import bootstrap_interval, bootstrap_statistics, median_trials_mean  # noqa: E402  (the paper's "average of 5 median trials from 10")
from rcnjax.run_folder import RunFolder  # noqa: E402

WINDOWS = {"HalfCheetah-v4": 200, "Humanoid-v4": 2000, "Swimmer-v4": 100, "Walker2d-v4": 1500, "Hopper-v4": 1500}
"""Moving-average windows in episodes, as the original plots used (Hopper, not plotted there: Walker2d's)."""

PAPER = {  # the original code's plots read at 10M timesteps (../shared/paper/targets.md); None: not plotted
    "HalfCheetah-v4": {"mlp": 1270, "scn": 1050, "rnn": 2110, "rcn": 2230, "gru": 700, "lstm": 290, "rcn-bias": 1590},
    "Humanoid-v4": {"mlp": 450, "scn": 485, "rnn": 475, "rcn": 510, "gru": 230, "lstm": 107, "rcn-bias": 510},
    "Swimmer-v4": {"mlp": 350, "scn": 360, "rnn": 350, "rcn": 355, "gru": 255, "lstm": 200, "rcn-bias": 353},
    "Walker2d-v4": {"mlp": 990, "scn": 930, "rnn": 1100, "rcn": 1095, "gru": 45, "lstm": 160, "rcn-bias": 900},
    "Hopper-v4": {},
}
READING_ERROR = 0.03
"""How far off a reading of the original plots may be (targets.md: about +-3%)."""
C_BOUND = {"HalfCheetah-v4": 56_000, "Swimmer-v4": 56_000, "Walker2d-v4": 22_000, "Hopper-v4": 28_000,
           "Humanoid-v4": 6_900}
"""MuJoCo's C engine on this machine's two cores, env steps/s (mujoco.rollout, random controls; the speed issue's
figures): how a cell's time on a task not yet run is scaled from HalfCheetah-v4's."""
FIGURES = {3: ("mlp", "scn", "rnn", "rcn"), 4: ("rcn", "rcn-bias"), 5: ("rnn", "gru", "lstm")}
CLAIMS = (
    "RNN-32 matches or beats both baselines (MLP-64, SCN-16) on every task",
    "RCN-32 consistently beats RNN-32",
    "SCN-16 improves on MLP-64",
    "Biases lower performance on every task, to below the baselines",
    "GRU-32 and LSTM-32 stay below RNN-32",
)


def moving_average(generations: list[tuple[int, float, int, float]], window: int) -> list[float]:
    """After each generation, the mean return of the last `window` training episodes.

    Args:
      generations: per generation (episodes at its first mean, that mean, episodes at its second mean, that mean):
        its population episodes at fitness_mean and its evaluation episodes at eval_return.
      window: episodes averaged.
    """
    episodes, out = [], []  # (count, mean) blocks, newest last
    for count_a, mean_a, count_b, mean_b in generations:
        episodes.extend(block for block in ((count_a, mean_a), (count_b, mean_b)) if block[0] > 0)
        total, weight = 0.0, 0
        for count, mean in reversed(episodes):
            take = min(count, window - weight)
            if take <= 0:
                break
            total, weight = total + take * mean, weight + take
        out.append(total / weight)
    return out


def read_cell(folder: pathlib.Path) -> dict:
    """A finished cell: its config and, per trial, (timesteps, eval_return), (timesteps, moving average) and the
    forward distance of its last evaluation (where metrics.csv has eval_distance)."""
    run = RunFolder(folder)
    config, rows = run.config_dict(), run.raw_rows()
    population, evals = int(config["population"]), int(config["eval_episodes"])
    window = WINDOWS[config["env"]]
    per_trial: dict[int, list[dict]] = {}
    for row in rows:
        per_trial.setdefault(int(row["trial"]), []).append(row)
    evals_by_trial, train_by_trial, blocks_by_trial, distance_by_trial = {}, {}, {}, {}
    for trial, trial_rows in sorted(per_trial.items()):
        trial_rows.sort(key=lambda r: int(r["generation"]))
        evaluated = [r for r in trial_rows if r["eval_return"] not in ("", None)]
        evals_by_trial[trial] = [(int(r["timesteps"]), float(r["eval_return"])) for r in evaluated]
        distances = [float(r["eval_distance"]) for r in evaluated if r.get("eval_distance")]
        if distances:
            distance_by_trial[trial] = distances[-1]
        blocks = [(population, float(r["fitness_mean"]), evals if r["eval_return"] not in ("", None) else 0,
                   float(r["eval_return"] or 0.0)) for r in trial_rows]
        averaged = moving_average(blocks, window)
        train_by_trial[trial] = [(int(r["timesteps"]), m) for r, m in zip(trial_rows, averaged)]
        blocks_by_trial[trial] = blocks
    return {"config": config, "eval": evals_by_trial, "train": train_by_trial, "blocks": blocks_by_trial,
            "window": window, "distance": distance_by_trial,
            "protocol": folder.parent.name, "name": folder.name, "rate": median_rate(rows)}


def median_rate(rows: list[dict]) -> float | None:
    """The median generation's env steps/s in metrics.csv rows (None where none was measured)."""
    rates = {int(r["generation"]): float(r["steps_per_second"]) for r in rows if r.get("steps_per_second")}
    return float(np.median(list(rates.values()))) if rates else None


def parked_progress(folder: pathlib.Path) -> dict[str, dict]:
    """Each parked full cell (run.py's `park=true`: folder/CELL.tar.gz) read from its archived metrics.csv: the
    median generation's env steps/s and the env steps its trials have run so far."""
    out = {}
    for archive in sorted(folder.glob("*.tar.gz")):
        with tarfile.open(archive) as tar:
            rows = list(csv.DictReader(io.TextIOWrapper(tar.extractfile("metrics.csv"), encoding="utf-8")))
        done: dict[str, int] = {}
        for row in rows:
            done[row["trial"]] = max(done.get(row["trial"], 0), int(row["timesteps"]))
        out[archive.name.removesuffix(".tar.gz")] = {"rate": median_rate(rows), "done": sum(done.values())}
    return out


def remaining(cells: dict, parked: dict[str, dict] | None = None) -> list[dict]:
    """Each (task, config) not yet run at the full protocol, with its estimated hours there: the full
    protocol's timesteps (less what a parked cell has run, `parked_progress`) over a measured rate (the median
    generation's env steps/s, so pauses and a busy machine do not count): a parked cell's own at full, else the
    cell's own (run at protocol=quick), else the mean of its task's cells, else
    HalfCheetah-v4's cell of the same config (or the mean of HalfCheetah-v4's cells) scaled by the C engine's
    speed on the task (`C_BOUND`). None where nothing was measured yet."""
    trials, timesteps = PROTOCOLS["full"]
    measured = {key: cell["rate"] for key, cell in cells.items() if cell.get("rate")}

    by_task = {t: [rate for (task, _), rate in measured.items() if task == t] for t in TASKS}
    task_mean = {t: float(np.mean(rates)) if rates else None for t, rates in by_task.items()}
    out = []
    planned = [(t, a) for t in ABLATION_TASKS for a in ABLATIONS] + [(t, c) for t in TASKS for c in CONFIGS]
    for task, config in planned:
        cell = cells.get((task, config))
        if cell is not None and cell["protocol"] == "full":
            continue
        progress = (parked or {}).get(f"{task}-{config}", {})
        done = progress.get("done", 0)
        if progress.get("rate"):
            rate = progress["rate"]
            source = f"this cell (parked at full, {done / (trials * timesteps):.0%} run)"
        elif (task, config) in measured:
            rate, source = measured[(task, config)], "this cell (quick)"
        elif task_mean[task]:
            rate, source = task_mean[task], f"{task}'s cells"
        elif task_mean["HalfCheetah-v4"]:
            base, what = ((measured[("HalfCheetah-v4", config)], f"HalfCheetah-v4-{config}")
                          if ("HalfCheetah-v4", config) in measured else
                          (task_mean["HalfCheetah-v4"], "HalfCheetah-v4's cells"))
            rate = base * C_BOUND[task] / C_BOUND["HalfCheetah-v4"]
            source = f"{what} x C speed {C_BOUND[task] / C_BOUND['HalfCheetah-v4']:.2f}"
        else:
            rate, source = None, "nothing measured yet"
        out.append({"cell": f"{task}-{config}", "rate": rate, "source": source,
                    "hours": (trials * timesteps - done) / rate / 3600 if rate else None})
    return out


def final(cell: dict, quantity: str) -> dict:
    """The cell's final reward for one quantity: the statistic, its interval and the trials' last values."""
    last = [series[-1][1] for series in cell[quantity].values() if series]
    low, high = bootstrap_interval(last)
    return {"value": median_trials_mean(last), "low": low, "high": high, "trials": len(last), "last": sorted(last),
            "timesteps": int(np.mean([series[-1][0] for series in cell[quantity].values() if series]))}


def original_final(cell: dict) -> float:
    """The train quantity's last value as the original code computed it (vliu15/rcn, `plot.py`: `average` then
    `moving_average`): every trial's episode returns averaged row by row (all trials, not the median ones), then
    a window of the cell's size that looks forward from each row, the last rows repeating the last full window, so
    the curve ends at the mean of the last `window` rows. The original averages rows at equal timesteps; here
    rows are matched by generation, the same thing where every episode runs its full length (HalfCheetah-v4,
    Swimmer-v4)."""
    trials = list(cell["blocks"].values())
    generations = min(len(blocks) for blocks in trials)
    mean = [tuple(float(np.mean([blocks[g][i] for blocks in trials])) for i in range(4)) for g in range(generations)]
    return moving_average([(round(a), b, round(c), d) for a, b, c, d in mean], cell["window"])[-1]


def load_cells(root: pathlib.Path, protocol: str | None = None) -> dict[tuple[str, str], dict]:
    """(task, config) -> cell at `protocol`; without one, at the full protocol where both were run."""
    cells = {}
    for protocol in (protocol,) if protocol else ("quick", "full"):  # full overwrites quick
        for folder in sorted((root / protocol).glob("*")) if (root / protocol).is_dir() else []:
            if (folder / "summary.csv").is_file():
                task, config = next((t, folder.name[len(t) + 1:]) for t in TASKS if folder.name.startswith(t + "-"))
                cells[(task, config)] = read_cell(folder)
    return cells


def _distances(cell: dict) -> str:
    """The lowest and highest forward distance of the trials' last evaluations, or "-" where none was written."""
    distances = cell["distance"].values()
    return f"{round(min(distances), 1) + 0.0:.1f} to {round(max(distances), 1) + 0.0:.1f}" if distances else "-"


def _with_interval(result: dict) -> str:
    return f"{result['value']:.0f} [{result['low']:.0f}, {result['high']:.0f}]"


HOLDS, FAILS = 0.95, 0.05
"""A comparison holds where the bootstrap probability of its order is at least HOLDS, fails at FAILS or below, and
is undecided between."""


def order_probability(results: dict[str, dict], test, task: str) -> float:
    """The probability that `test` holds of the cells' final rewards: each cell's trials resampled on their own
    (`bootstrap_statistics`, 2000 draws, its seed the CRC-32 of the cell's name, so the report is the same at every
    run), `test` applied draw by draw."""
    draws = {c: bootstrap_statistics(r["last"], seed=zlib.crc32(f"{task}-{c}".encode())) for c, r in results.items()}
    return float(np.mean(test(draws)))


def _verdict(probability: float) -> str:
    return "holds" if probability >= HOLDS else "fails" if probability <= FAILS else "undecided"


CHECKS = (
    (("rnn", "mlp", "scn"), lambda r: r["rnn"] >= np.maximum(r["mlp"], r["scn"])),
    (("rcn", "rnn"), lambda r: r["rcn"] > r["rnn"]),
    (("scn", "mlp"), lambda r: r["scn"] > r["mlp"]),
    (("rcn-bias", "rcn", "mlp", "scn"),
     lambda r: (r["rcn-bias"] < r["rcn"]) & (r["rcn-bias"] < np.minimum(r["mlp"], r["scn"]))),
    (("gru", "lstm", "rnn"), lambda r: np.maximum(r["gru"], r["lstm"]) < r["rnn"]),
)
"""The cells each claim of CLAIMS compares, and the order it asserts (of numbers or of arrays of draws)."""


def judge(finals: dict[str, dict[tuple[str, str], dict]]) -> list[dict]:
    """Each claim at each protocol that has cells for it: per task the probability that the claim's order holds
    (`order_probability`) and its verdict (holds, fails, undecided: HOLDS, FAILS), and the claim's status at the
    protocol: holds where every task run holds, fails where one fails, else undecided (not yet run where no task
    has every cell). From the train quantity's final rewards {protocol: {(task, config): `final`}}; cells are
    compared within a task and one protocol only (never 10M timesteps against 1M)."""
    verdicts = []
    for claim, (needed, test) in zip(CLAIMS, CHECKS):
        judged = []
        for protocol in PROTOCOLS:
            cells = finals.get(protocol, {})
            per_task, missing = [], []
            for task in TASKS:
                if not all((task, c) in cells for c in needed):
                    missing.append(task)
                    continue
                results = {c: cells[(task, c)] for c in needed}
                probability = order_probability(results, test, task)
                numbers = ", ".join(f"{c} {_with_interval(r)}" for c, r in results.items())
                per_task.append((task, _verdict(probability), probability, numbers))
            if per_task:
                found = {v for _, v, _, _ in per_task}
                status = "fails" if "fails" in found else "holds" if found == {"holds"} else "undecided"
                status += f" where run (not yet run: {', '.join(missing)})" if missing else ""
                judged.append({"claim": claim, "protocol": protocol, "status": status, "tasks": per_task,
                               "missing": missing})
        verdicts += judged or [{"claim": claim, "protocol": None, "status": "not yet run", "tasks": [],
                                "missing": list(TASKS)}]
    return verdicts


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def curve(cell: dict, quantity: str, points: int = 200) -> tuple[np.ndarray, ...]:
    """(timesteps, mean of the median trials, 25th and 75th percentiles) on a grid up to the timestep every trial
    reached. Trials pass the same timestep at different generations (episodes end early at different times), so
    each trial is interpolated onto the grid rather than compared generation by generation."""
    series = [s for s in cell[quantity].values() if s]
    steps = np.linspace(0, min(s[-1][0] for s in series), points)
    values = np.array([np.interp(steps, [t for t, _ in s], [x for _, x in s]) for s in series])
    q25, q75 = np.percentile(values, [25, 75], axis=0)
    return steps, np.array([median_trials_mean(col) for col in values.T]), q25, q75


def draw(cells: dict, figure: int, quantity: str, out: pathlib.Path) -> None:
    """One figure like the paper's: a panel per task, a curve per configuration (mean of the median trials,
    interquartile band)."""
    plt = _pyplot()
    configs = FIGURES[figure]
    fig, axes = plt.subplots(1, len(TASKS), figsize=(4 * len(TASKS), 3.2))
    for ax, task in zip(axes, TASKS):
        for config in configs:
            cell = cells.get((task, config))
            if cell is None:
                continue
            steps, centre, q25, q75 = curve(cell, quantity)
            (line,) = ax.plot(steps, centre, label=f"{config} ({cell['protocol']})")
            ax.fill_between(steps, q25, q75, color=line.get_color(), alpha=0.2)
        ax.set_title(task)
        ax.set_xlabel("timesteps")
        if cells and any((task, c) in cells for c in configs):
            ax.legend(fontsize=7)
    axes[0].set_ylabel("evaluation return" if quantity == "eval" else "moving average of training returns")
    fig.suptitle(f"Figure {figure}: " + ", ".join(configs) + f" ({quantity})")
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)


def report(by_protocol: dict[str, dict], parked: dict[str, dict] | None = None) -> str:
    """report.md's text, from the finished cells at each protocol ({protocol: `load_cells(root, protocol)`}) and
    the parked full cells' progress (`parked_progress`)."""
    lines = ["# The paper reproduced: Figures 3 to 5 on Gymnasium's v4 tasks", "",
             "Made by `make reproduce-report` from the cells in `cells/` (each with its config.json, metrics.csv "
             "and summary.csv; `make reproduce` runs them). ES: `es=paper`; physics: as each cell's config.json "
             "says. Final reward: the mean of the median trials (5 of 10; 3 of 5 at protocol=quick, 2 of 3 for "
             "Humanoid-v4 there) of each trial's last value, with a bootstrap 95% interval over trials. **train** "
             "is the quantity the original code plotted (moving average of training-episode returns); **eval** is "
             "the unperturbed policy's return; **eval distance** is how far forward (m) each trial's last "
             "evaluation episode went, the lowest and highest of the trials: it tells a gait from a stand, since "
             "Walker2d-v4, Hopper-v4 and Humanoid-v4 pay a bonus for every step the body stays up (a 1000-step "
             "Walker2d-v4 or Hopper-v4 episode that goes nowhere earns about 1000). A quick cell (1M timesteps) is "
             "not comparable with the paper's 10M readings.", "",
             "| task | config | protocol | physics | timesteps | train [95%] | eval [95%] | eval distance (m) | "
             "train (original) | paper (10M) |", "|---|---|---|---|---|---|---|---|---|---|"]
    finals = {p: {} for p in PROTOCOLS}  # protocol -> (task, config) -> the train quantity's final reward
    for task in TASKS:
        for config in CONFIGS:
            paper = PAPER[task].get(config)
            paper_text = "-" if paper is None else f"{paper}"
            ran = [(p, by_protocol[p][(task, config)]) for p in PROTOCOLS if (task, config) in by_protocol.get(p, {})]
            if not ran:
                lines.append(f"| {task} | {config} | not yet run | | | | | | | {paper_text} |")
            for protocol, cell in ran:
                train, evaluation = final(cell, "train"), final(cell, "eval")
                finals[protocol][(task, config)] = train
                lines.append(f"| {task} | {config} | {protocol} ({train['trials']} trials) | "
                             f"{cell['config']['physics']} | {train['timesteps']:,} | {_with_interval(train)} | "
                             f"{_with_interval(evaluation)} | {_distances(cell)} | {original_final(cell):.0f} | "
                             f"{paper_text} |")
    lines += ["", "## The paper's claims (on the train quantity, within each task, at one protocol)", "",
              "Each comparison carries the probability that its order holds: each cell's trials resampled with "
              "replacement (2000 draws; the seed of a cell's draws is the CRC-32 of its name, so the report is the "
              "same at every run), the final reward recomputed per draw and the claim's order tested draw by draw. "
              f"A comparison **holds** at a probability of {HOLDS} or more, **fails** at {FAILS} or less and is "
              "**undecided** between; a claim holds at a protocol where every task run holds, fails where one "
              "fails. The protocols are judged apart: a quick cell (1M timesteps) says how the configurations "
              "stand early in training, not at the paper's 10M.", ""]
    for verdict in judge(finals):
        where = f" (protocol={verdict['protocol']})" if verdict["protocol"] else ""
        lines.append(f"- **{verdict['claim']}**{where}: {verdict['status']}.")
        for task, outcome, probability, numbers in verdict["tasks"]:
            lines.append(f"  - {task}: {outcome}, P = {probability:.2f} ({numbers})")
    lines += ["", "## Where our results and the paper's differ", "",
              "Each cell run at the full protocol against the original code's reading at 10M (train quantity): the "
              f"reading, give or take its reading error ({READING_ERROR:.0%}), meeting our 95% interval counts as "
              "agreeing.", ""]
    lines += [f"- {row['cell']}: {row['verdict']} (ours {row['ours']:.0f} [{row['low']:.0f}, {row['high']:.0f}], "
              f"paper {row['paper']}; our trials' last values: {', '.join(f'{x:.0f}' for x in row['last'])})"
              for row in differences(finals["full"])] or ["- no cell has run at the full protocol yet"]
    lines += ["", "Figures: " + ", ".join(f"`figure{n}_{q}.png`" for n in FIGURES for q in ("train", "eval")), ""]
    lines += ablation_lines(by_protocol.get("full", {}))
    lines += future_work_lines(by_protocol)
    preferred = {**by_protocol.get("quick", {}), **by_protocol.get("full", {})}
    return "\n".join(lines + _remaining_lines(preferred, parked))


RESTORES = {
    "rcn-paper-code": "es=paper-code: all of the below, biases as the original's RCN (none)",
    "lstm-original": "gates=original (tanh gates, sigmoid candidate)",
    "gru-original": "gates=original (tanh gates)",
    "rnn-paper-code": "es=paper-code, with the original's RNN biases (input and readout)",
    "rcn-persist": "carry=persist (the hidden state is never reset)",
    "rcn-shared-noise": "es.shared_noise=true (every trial draws the same perturbations)",
    "gru-paper-code": "es=paper-code (no biases, as the original's GRU)",
    "lstm-paper-code": "es=paper-code, with the original's LSTM biases",
}
"""What each ablation restores of the original code (the options are documented where they are defined)."""


def _spread(result: dict) -> str:
    q25, q75 = np.percentile(result["last"], [25, 75])
    return f"interquartile range of the trials' last values {q75 - q25:.0f} ({q25:.0f} to {q75:.0f})"


def ablation_lines(cells: dict) -> list[str]:
    """report.md's section on the ablations: each beside its standard cell and the paper's reading, then what
    they show, from the cells at the full protocol {(task, config): cell}."""
    lines = ["## What explains the differences: the original code's behaviours as options", "",
             "Each ablation restores behaviours of the original code (vliu15/rcn at 933a7db, the code behind the "
             "plots) that `es=paper` leaves out, on the task whose headline we do not reproduce; it is compared "
             "with its standard cell (`es=paper`) and the paper's reading. **train (original)** is the train "
             "quantity as the original computed it: the mean over all trials' episode rows, then a forward-looking "
             "window (`original_final`); the paper's readings are of that curve.", "",
             "| cell | restores | train [95%] | eval [95%] | train (original) | standard cell: train [95%] | "
             "its eval [95%] | its train (original) | paper (10M) |", "|---|---|---|---|---|---|---|---|---|"]
    finals = {}
    for task in ABLATION_TASKS:
        for ablation, (_, standard) in ABLATIONS.items():
            paper = PAPER[task].get(standard, "-")
            base = cells.get((task, standard))
            base_text = ("not yet run | | " if base is None else
                         f"{_with_interval(final(base, 'train'))} | {_with_interval(final(base, 'eval'))} | "
                         f"{original_final(base):.0f}")
            cell = cells.get((task, ablation))
            if cell is None:
                lines.append(f"| {task}-{ablation} | {RESTORES[ablation]} | not yet run | | | {base_text} | {paper} |")
                continue
            finals[ablation] = final(cell, "train")
            lines.append(f"| {task}-{ablation} | {RESTORES[ablation]} | {_with_interval(finals[ablation])} | "
                         f"{_with_interval(final(cell, 'eval'))} | {original_final(cell):.0f} | {base_text} | "
                         f"{paper} |")
        standard = {c: final(cells[(task, c)], "train") for c in CONFIGS if (task, c) in cells}
        lines += ["", f"What they show on {task} (train quantity, at the full protocol):", ""]
        lines += _findings(task, finals, standard)
    return lines + [""]


def _findings(task: str, ablations: dict, standard: dict) -> list[str]:
    def compare(a_name, a, b_name, b, relation=">"):
        if a is None or b is None:
            return f"{a_name} against {b_name}: not yet run"
        held = a["value"] > b["value"] if relation == ">" else a["value"] < b["value"]
        return (f"{a_name} {_with_interval(a)} against {b_name} {_with_interval(b)}: "
                f"{'holds' if held else 'does not hold'}")

    out = ["- Does RCN-32 beat RNN-32 under any option?"]
    for name, rnn_name in (("rcn-paper-code", "rnn-paper-code"), ("rcn-persist", "rnn"), ("rcn-shared-noise", "rnn")):
        rnn = ablations.get(rnn_name) if rnn_name in ABLATIONS else standard.get(rnn_name)
        out.append(f"  - {compare(name, ablations.get(name), rnn_name, rnn)}")
    out.append("- Do GRU-32 and LSTM-32 fall to the paper's level under gates=original?")
    for name in ("gru-original", "lstm-original", "gru-paper-code", "lstm-paper-code"):
        result, standard_config = ablations.get(name), ABLATIONS[name][1]
        paper = PAPER[task][standard_config]
        if result is None:
            out.append(f"  - {name}: not yet run (paper {paper})")
        else:
            (row,) = differences({(task, standard_config): result})
            out.append(f"  - {name} {_with_interval(result)} against the paper's {paper}: {row['verdict']}")
    shared, independent = ablations.get("rcn-shared-noise"), standard.get("rcn")
    out.append("- Spread between trials: " + (
        f"independent noise (rcn): {_spread(independent)}; shared noise (rcn-shared-noise): {_spread(shared)}"
        if shared and independent else "not yet run"))
    out.append("- The paper's claims judged again on the `es=paper-code` cells (at ec1b2e7 the paper's RNN-32 and "
               "LSTM-32 trained biases, Figure 3's RCN-32 and the GRU-32 had none; es=paper-code sets use_bias so):")
    rnn = ablations.get("rnn-paper-code")
    out.append(f"  - {CLAIMS[1]}: {compare('rcn-paper-code', ablations.get('rcn-paper-code'), 'rnn-paper-code', rnn)}")
    for name in ("gru-paper-code", "lstm-paper-code"):
        out.append(f"  - {CLAIMS[4]}: {compare(name, ablations.get(name), 'rnn-paper-code', rnn, '<')}")
    return out


def truncated(cell: dict, timesteps: int) -> dict:
    """The cell as it stood when each trial had taken `timesteps` (its generations up to there): a long cell
    compared with a shorter one at equal timesteps (the train quantity's window looks back, so it is unchanged)."""
    cut = lambda series: {trial: [p for p in points if p[0] <= timesteps] for trial, points in series.items()}
    return {**cell, "train": cut(cell["train"]), "eval": cut(cell["eval"])}


def future_work_lines(by_protocol: dict[str, dict]) -> list[str]:
    """report.md's section on the paper's future work (section 7): each such cell beside RCN-32 and RNN-32 of its
    task at the same protocol."""
    lines = ["## The paper's future work: convolution in the place of the RNN module", "",
             "\"It would be interesting to see if convolution could replace the RNN module\" (section 7): `arch=tcn` "
             "sums the linear module with causal dilated convolutions over the last 8 observations (16 channels, "
             "about RCN-32's parameter count), with the paper's ES (`es=paper`), beside RCN-32 and RNN-32 at the "
             "same protocol, or, where those ran only at the full protocol, beside their full cells cut at the "
             "same timesteps (10 trials there, 5 here).", "",
             "| task | protocol | config | train [95%] | eval [95%] |", "|---|---|---|---|---|"]
    for name, (_, tasks) in FUTURE_WORK.items():
        for task in tasks:
            ran = [p for p in PROTOCOLS if (task, name) in by_protocol.get(p, {})]
            if not ran:
                lines.append(f"| {task} | not yet run | {name} | | |")
            for protocol in ran:
                timesteps = by_protocol[protocol][(task, name)]["config"]["timesteps"]
                for config in (name, "rcn", "rnn"):
                    cell, where = by_protocol[protocol].get((task, config)), protocol
                    if cell is None and (task, config) in by_protocol.get("full", {}):  # the full cell, cut
                        cell = truncated(by_protocol["full"][(task, config)], int(timesteps))
                        where = f"full, its first {int(timesteps):,} timesteps"
                    if cell is None:
                        lines.append(f"| {task} | {protocol} | {config} | not yet run | |")
                        continue
                    lines.append(f"| {task} | {where} | {config} | {_with_interval(final(cell, 'train'))} | "
                                 f"{_with_interval(final(cell, 'eval'))} |")
    return lines + [""]


def differences(finals: dict) -> list[dict]:
    """Cells with a paper reading, from their final rewards at the full protocol {(task, config): {"value": ...,
    "low": ..., "high": ...}}, each marked agrees (the reading, give or take its reading error, meets our
    interval), ours higher or ours lower."""
    rows = []
    for (task, config), result in finals.items():
        paper = PAPER[task].get(config)
        if paper is None:
            continue
        below, above = paper * (1 - READING_ERROR), paper * (1 + READING_ERROR)
        verdict = ("agrees" if result["low"] <= above and below <= result["high"] else
                   "ours higher" if result["low"] > above else "ours lower")
        rows.append({"cell": f"{task}-{config}", "verdict": verdict, "ours": result["value"], "low": result["low"],
                     "high": result["high"], "paper": paper, "last": result.get("last", [])})
    return rows


def _remaining_lines(cells: dict, parked: dict[str, dict] | None) -> list[str]:
    todo = remaining(cells, parked)
    if not todo:
        return []
    hours = sum(row["hours"] or 0.0 for row in todo)
    lines = ["## What remains", "",
             "`make reproduce PROTOCOL=full JOBS=2` runs every cell at the full protocol (finished cells are skipped, "
             f"an interrupted one resumes from its checkpoint). {len(todo)} cell(s) are not yet run at it: about "
             f"{hours:.0f} cell-hours, {hours / 2:.0f} hours on this machine with two cells at once (JOBS=2), "
             "from each cell's measured median generation rate and, for a cell parked part-way at full, the "
             "timesteps it has left at its own rate there (see `remaining` in report.py; a rate is as "
             "measured, on the cores its cell had: both under JOBS=1, one under JOBS=2, so estimates from a "
             "cell that ran under JOBS=1 are low; and the machines of the campaign's sessions differed, one "
             "stepping MuJoCo about 3.5x slower than another, so an estimate holds for a machine like the one "
             "its rate came from):", "",
             "| cell | env steps/s | measured from | hours left at full |", "|---|---|---|---|"]
    for row in todo:
        rate = f"{row['rate']:,.0f}" if row["rate"] else "-"
        time_text = f"{row['hours']:.1f}" if row["hours"] else "-"
        lines.append(f"| {row['cell']} | {rate} | {row['source']} | {time_text} |")
    lines += ["", "On one GPU: not measured (no GPU was lent to the sessions that ran this). There the cells would "
              "run on MJX (`python experiments/reproduce/run.py protocol=full physics=mjx`), which has no PGS "
              "solver: Humanoid-v4 would step with Newton instead, not Gymnasium's model.", ""]
    return lines


def main() -> int:
    cells = load_cells(HERE / "cells")
    for figure in FIGURES:
        for quantity in ("train", "eval"):
            draw(cells, figure, quantity, HERE / f"figure{figure}_{quantity}.png")
    (HERE / "report.md").write_text(report({p: load_cells(HERE / "cells", p) for p in PROTOCOLS},
                                          parked_progress(HERE / "parked" / "full")))
    print(f"report: {len(cells)} finished cell(s); wrote {HERE / 'report.md'} and figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
