"""Run selection: what a cell's trials give under other statistics than the paper's, and how likely a hand-picked
run is to reach the paper's reading.

A reader's next question after a cell falls short of the paper is whether picking runs could explain it. Per cell
the trials' last values give the best trial, the mean of the top three, the paper's statistic (the mean of the
median trials), and the mean over trials; and, resampling the trials with replacement (`DRAWS` sets of as many
trials as the cell ran, the seed the CRC-32 of the cell's name), the probability that the best of them, the mean of
the best half of them, or the paper's statistic of them reaches the reading.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from rcnjax.trials import median_trials_mean, middle

DRAWS = 100_000
STATISTICS = ("best trial", "top 3", "median trials (the paper's)", "mean")


def statistics(last) -> dict[str, float]:
    """Each of `STATISTICS` of the trials' last values."""
    ordered = np.sort(np.asarray(last, dtype=float))
    return dict(zip(STATISTICS, (float(ordered[-1]), float(ordered[-3:].mean()), median_trials_mean(ordered),
                                 float(ordered.mean()))))


def reach_probabilities(last, reading: float, name: str) -> dict[str, float]:
    """The probability that trials drawn like the cell's reach `reading`: {"best": the best of n, "best half":
    the mean of the best ceil(n / 2) of n, "paper": the mean of the median ceil(n / 2) of n}."""
    values = np.asarray(last, dtype=float)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    draws = np.sort(rng.choice(values, (DRAWS, len(values))), axis=1)
    return {"best": float(np.mean(draws[:, -1] >= reading)),
            "best half": float(np.mean(draws[:, -math.ceil(len(values) / 2):].mean(axis=1) >= reading)),
            "paper": float(np.mean(draws[:, middle(len(values))].mean(axis=1) >= reading))}


def probability_text(p: float) -> str:
    """A probability as the report writes it: under 1/DRAWS as "< 1e-05" (no draw reached it)."""
    return f"< {1 / DRAWS:.0e}" if p == 0 else "1" if p == 1 else f"{p:.2g}" if p < 0.01 else f"{p:.2f}"
