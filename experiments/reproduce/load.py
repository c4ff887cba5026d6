"""The reproduction's cells as the report reads them (through `RunFolder`): per trial the eval and train
quantities against timesteps, and a cell's final reward.

Two quantities per trial, both against timesteps:
- eval: the unperturbed policy's evaluation return (metrics.csv's eval_return);
- train: what the original code plotted, a moving average of training-episode returns over a window of episodes
  (`WINDOWS`). metrics.csv keeps each generation's mean perturbed fitness (fitness_mean: the raw return under
  es=paper; where a cell subtracts its alive bonus, `es.alive_shift` per step, the shift is added back,
  fitness_mean + alive_shift x episode_length_mean, the members' mean raw return) and its evaluation return, so
  each generation contributes its population episodes at that mean and its evaluation episodes at eval_return; a window boundary inside a generation
  takes that generation's share at its mean (exact when the window is a whole number of generations).
"""

from __future__ import annotations

import functools
import pathlib
import tarfile

import numpy as np

from manifest import TASKS
from rcnjax.run_folder import MERGED, RunFolder, raw_metrics
from rcnjax.trials import bootstrap_interval, median_trials_mean

ORIGINAL_ROWS = pathlib.Path(__file__).resolve().parent / "original" / "trials.csv.gz"
"""The authors' code's trials (`original/run.py`): every episode it logged, per noise stream and trial."""
SELECTION_EPISODES = 200
"""The window of the run-selection marks: the last 200 training episodes before a mark (HalfCheetah-v4's
moving-average window in the original's plots; a cell's last 200 / population generations' members)."""

WINDOWS = {"HalfCheetah-v4": 200, "Humanoid-v4": 2000, "Swimmer-v4": 100, "Walker2d-v4": 1500, "Hopper-v4": 1500}
"""Moving-average windows in episodes, as the original plots used (Hopper, not plotted there: Walker2d's)."""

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
    forward distance and length (env steps) of its last evaluation (where metrics.csv has eval_distance and
    eval_length)."""
    run = RunFolder(folder)
    config, rows = run.config_dict(), run.raw_rows()
    population, evals = int(config["population"]), int(config["eval_episodes"])
    window = WINDOWS[config["env"]]
    shift = float(config["es"].get("alive_shift", 0.0)) if isinstance(config.get("es"), dict) else 0.0
    raw_return = lambda r: float(r["fitness_mean"]) + (shift * float(r["episode_length_mean"]) if shift else 0.0)
    per_trial: dict[int, list[dict]] = {}
    for row in rows:
        per_trial.setdefault(int(row["trial"]), []).append(row)
    evals_by_trial, train_by_trial, distance_by_trial, fitness_by_trial, length_by_trial = {}, {}, {}, {}, {}
    for trial, trial_rows in sorted(per_trial.items()):
        trial_rows.sort(key=lambda r: int(r["generation"]))
        evaluated = [r for r in trial_rows if r["eval_return"] not in ("", None)]
        evals_by_trial[trial] = [(int(r["timesteps"]), float(r["eval_return"])) for r in evaluated]
        distances = [float(r["eval_distance"]) for r in evaluated if r.get("eval_distance")]
        if distances:
            distance_by_trial[trial] = distances[-1]
        lengths = [float(r["eval_length"]) for r in evaluated if r.get("eval_length")]
        if lengths:
            length_by_trial[trial] = lengths[-1]
        # A row holds `generations` generations where kept.py merged them (each evaluated: eval_every=1).
        weight = lambda r: int(r.get(MERGED) or 1)
        blocks = [(population * weight(r), raw_return(r),
                   evals * weight(r) if r["eval_return"] not in ("", None) else 0, float(r["eval_return"] or 0.0))
                  for r in trial_rows]
        fitness_by_trial[trial] = [(int(r["timesteps"]), raw_return(r), weight(r)) for r in trial_rows]
        averaged = moving_average(blocks, window)
        train_by_trial[trial] = [(int(r["timesteps"]), m) for r, m in zip(trial_rows, averaged)]
    return {"config": config, "eval": evals_by_trial, "train": train_by_trial, "fitness": fitness_by_trial,
            "window": window, "distance": distance_by_trial, "length": length_by_trial,
            "protocol": folder.parent.name, "name": folder.name, "rate": median_rate(rows),
            "policies": run.has_policies(), "merged": any(r.get(MERGED) not in (None, "", "1") for r in rows)}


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
            rows = raw_metrics(tar.extractfile("metrics.csv"))
        done: dict[str, int] = {}
        for row in rows:
            done[row["trial"]] = max(done.get(row["trial"], 0), int(row["timesteps"]))
        out[archive.name.removesuffix(".tar.gz")] = {"rate": median_rate(rows), "done": sum(done.values())}
    return out


def final(cell: dict, quantity: str, upper: bool = False) -> dict:
    """The cell's final reward for one quantity: the paper's statistic ("average of 5 median trials from 10":
    `median_trials_mean`, its lower middle unless `upper`), its bootstrap 95% interval over trials and the trials'
    last values."""
    series = [s for s in cell[quantity].values() if s]
    out = dict(_final(tuple(s[-1][1] for s in series), upper))
    return {**out, "last": list(out["last"]), "timesteps": int(np.mean([s[-1][0] for s in series]))}


@functools.cache
def _final(last: tuple[float, ...], upper: bool) -> dict:
    """`final` of the trials' last values, computed once per set of values (the report asks for each cell's
    several times, and each costs a 2000-draw bootstrap)."""
    statistic = functools.partial(median_trials_mean, upper=upper)
    low, high = bootstrap_interval(last, statistic=statistic)
    return {"value": statistic(last), "low": low, "high": high, "trials": len(last), "last": tuple(sorted(last))}


def original_final(cell: dict) -> tuple[float, int]:
    """The train quantity's last value as the original code computed it (vliu15/rcn, `plot.py`: `average` then
    `moving_average`): every trial's episode returns averaged (all trials, not the median ones) at equal
    timesteps, the curve ending at the mean of the last window. The window's average is linear in the episodes,
    so that is the mean over trials of each trial's train quantity, each read at the same timesteps: the last
    generation at or before the timesteps every trial reached (within a generation of them). Returns (value,
    those timesteps)."""
    series = [s for s in cell["train"].values() if s]
    common = min(s[-1][0] for s in series)
    return float(np.mean([[x for t, x in s if t <= common][-1] for s in series])), common


def load_cells(root: pathlib.Path, protocol: str | None = None) -> dict[tuple[str, str], dict]:
    """(task, config) -> cell at `protocol`; without one, at the full protocol where both were run."""
    cells = {}
    for protocol in (protocol,) if protocol else ("quick", "full"):  # full overwrites quick
        for folder in sorted((root / protocol).glob("*")) if (root / protocol).is_dir() else []:
            if (folder / "summary.csv").is_file():
                task, config = next((t, folder.name[len(t) + 1:]) for t in TASKS if folder.name.startswith(t + "-"))
                cells[(task, config)] = read_cell(folder)
    return cells


def truncated(cell: dict, timesteps: int) -> dict:
    """The cell as it stood when each trial had taken `timesteps` (its generations up to there): a long cell
    compared with a shorter one at equal timesteps (the train quantity's window looks back, so it is unchanged)."""
    cut = lambda series: {trial: [p for p in points if p[0] <= timesteps] for trial, points in series.items()}
    return {**cell, "train": cut(cell["train"]), "eval": cut(cell["eval"])}


def members_at(cell: dict, mark: int, episodes: int = SELECTION_EPISODES) -> list[float]:
    """Per trial that reached `mark` timesteps, the mean return of its members over its last `episodes`
    population episodes at or before it (the mean of its last episodes / population generations' fitness_mean; a
    merged row counts as its generations, the window's oldest at its share)."""
    wanted = max(1, episodes // int(cell["config"]["population"]))
    out = []
    for series in cell["fitness"].values():
        if not series or series[-1][0] < mark:
            continue
        total = taken = 0
        for _, value, generations in reversed([p for p in series if p[0] <= mark]):
            share = min(generations, wanted - taken)
            total, taken = total + share * value, taken + share
            if taken == wanted:
                break
        out.append(total / taken)
    return out


def original_trials(path: pathlib.Path = ORIGINAL_ROWS) -> dict[str, dict[int, list[tuple[int, float]]]]:
    """{stream: {trial: [(timesteps, episode return), ...] in the order logged}} of the authors' code, or {}."""
    if not path.is_file():
        return {}
    trials: dict[str, dict[int, list[tuple[int, float]]]] = {}
    for r in raw_metrics(path):
        trials.setdefault(r["stream"], {}).setdefault(int(r["trial"]), []).append(
            (int(r["timesteps"]), float(r["episode_return"])))
    return trials


def episodes_at(trials: dict[int, list[tuple[int, float]]], mark: int,
                episodes: int = SELECTION_EPISODES) -> list[float]:
    """Per trial that reached `mark` timesteps, the mean return of its last `episodes` logged episodes at or before
    it."""
    return [float(np.mean([x for t, x in logged if t <= mark][-episodes:]))
            for logged in trials.values() if logged and logged[-1][0] >= mark]
