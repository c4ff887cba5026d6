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


def median_trials_mean(values) -> float:
    """The mean of the ceil(n / 2) middle values: sorted, with floor((n - k) / 2) dropped from the bottom and the
    rest of the n - k from the top (for 10 trials: the 3rd to the 7th lowest)."""
    ordered = np.sort(np.asarray(values, dtype=float))
    keep = math.ceil(len(ordered) / 2)
    low = (len(ordered) - keep) // 2
    return float(np.mean(ordered[low:low + keep]))


def summarize(rows: list[dict]) -> list[dict]:
    """One summary row per evaluated generation of metrics rows (with `trial` and `eval_return` columns): the
    median-trials mean, mean, median and interquartile range of eval_return over the trials evaluated then,
    and their mean timesteps."""
    by_generation = defaultdict(list)
    for row in rows:
        if row.get("eval_return") not in (None, ""):
            by_generation[int(row["generation"])].append((float(row["eval_return"]), int(row["timesteps"])))
    summary = []
    for generation in sorted(by_generation):
        returns = np.array([r for r, _ in by_generation[generation]])
        q25, median, q75 = np.percentile(returns, [25, 50, 75])
        summary.append({
            "generation": generation,
            "trials": len(returns),
            "timesteps": int(np.mean([t for _, t in by_generation[generation]])),
            "eval_return_median_trials": median_trials_mean(returns),
            "eval_return_mean": float(np.mean(returns)),
            "eval_return_median": float(median),
            "eval_return_q25": float(q25),
            "eval_return_q75": float(q75),
        })
    return summary
