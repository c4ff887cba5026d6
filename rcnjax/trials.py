"""Statistics across the trials of a run, as the paper reports them ("average of 5 median trials from 10")."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

SUMMARY_COLUMNS = (
    "generation", "trials", "timesteps", "eval_return_median_trials", "eval_return_mean", "eval_return_median",
    "eval_return_q25", "eval_return_q75",
)
"""Columns of summary.csv."""


def median_trials_mean(values, upper: bool = False) -> float:
    """The mean of the k = ceil(n / 2) middle values. Where n - k is odd the middle has no centre: sorted, the
    lower middle drops floor((n - k) / 2) from the bottom and the rest from the top (for 10 trials: the 3rd to
    the 7th lowest), the upper middle (`upper`) drops one more from the bottom (the 4th to the 8th)."""
    ordered = np.sort(np.asarray(values, dtype=float))
    return float(np.mean(ordered[middle(len(ordered), upper)]))


def middle(n: int, upper: bool = False) -> slice:
    """Which of n sorted values `median_trials_mean` averages (along the last axis of sorted draws too)."""
    keep = math.ceil(n / 2)
    low = (n - keep + upper) // 2
    return slice(low, low + keep)


def bootstrap_statistics(values, samples: int = 2000, seed: int = 0, statistic=median_trials_mean) -> np.ndarray:
    """`statistic` (default `median_trials_mean`) of `samples` resamplings of the trials' `values` (drawn with
    replacement)."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    return np.array([statistic(rng.choice(values, len(values))) for _ in range(samples)])


def bootstrap_interval(values, samples: int = 2000, seed: int = 0, statistic=median_trials_mean) -> tuple[float, float]:
    """95% percentile interval of `statistic` (default `median_trials_mean`) over trials resampled with
    replacement."""
    stats = bootstrap_statistics(values, samples, seed, statistic)
    return float(np.percentile(stats, 2.5)), float(np.percentile(stats, 97.5))


def summarize(rows: list[dict], by: tuple[str, ...] = ()) -> list[dict]:
    """One summary row per evaluated generation of metrics rows (with `trial` and `eval_return` columns), and per
    value of the columns `by` (a sweep's keys, which lead each row): the median-trials mean, mean, median and
    interquartile range of eval_return over the trials evaluated then, and their mean timesteps."""
    groups = defaultdict(list)
    for row in rows:
        if row.get("eval_return") not in (None, ""):
            key = (*(float(row[k]) for k in by), int(row["generation"]))
            groups[key].append((float(row["eval_return"]), int(row["timesteps"])))
    summary = []
    for key in sorted(groups):
        returns = np.array([r for r, _ in groups[key]])
        q25, median, q75 = np.percentile(returns, [25, 50, 75])
        summary.append({
            **dict(zip(by, key)),
            "generation": key[-1],
            "trials": len(returns),
            "timesteps": int(np.mean([t for _, t in groups[key]])),
            "eval_return_median_trials": median_trials_mean(returns),
            "eval_return_mean": float(np.mean(returns)),
            "eval_return_median": float(median),
            "eval_return_q25": float(q25),
            "eval_return_q75": float(q75),
        })
    return summary


def final_returns(rows: list[dict], by: tuple[str, ...] = ()) -> dict[tuple[float, ...], float]:
    """{values of the columns `by` (a sweep point; () without a sweep): the mean of the median trials' last
    evaluations} of metrics rows (one trial: its last evaluation)."""
    last: dict[tuple[float, ...], dict[int, float]] = defaultdict(dict)
    for r in rows:
        if r.get("eval_return") not in ("", None):
            last[tuple(float(r[k]) for k in by)][int(r["trial"])] = float(r["eval_return"])
    return {point: median_trials_mean(list(trials.values())) for point, trials in last.items()}
