"""The paper's readings and claims, and how the report decides them: each order a claim asserts with the bootstrap
probability that it holds, and each cell against the paper's reading as the ratio ours / paper with its interval."""

from __future__ import annotations

import functools
import zlib

import numpy as np

from manifest import PROTOCOLS, TASKS
from rcnjax.trials import bootstrap_statistics, median_trials_mean

PAPER = {  # the original code's plots read at 10M timesteps (../shared/paper/targets.md); None: not plotted
    "HalfCheetah-v4": {"mlp": 1270, "scn": 1050, "rnn": 2110, "rcn": 2230, "gru": 700, "lstm": 290, "rcn-bias": 1590},
    "Humanoid-v4": {"mlp": 450, "scn": 485, "rnn": 475, "rcn": 510, "gru": 230, "lstm": 107, "rcn-bias": 510},
    "Swimmer-v4": {"mlp": 350, "scn": 360, "rnn": 350, "rcn": 355, "gru": 255, "lstm": 200, "rcn-bias": 353},
    "Walker2d-v4": {"mlp": 990, "scn": 930, "rnn": 1100, "rcn": 1095, "gru": 45, "lstm": 160, "rcn-bias": 900},
    "Hopper-v4": {},
}
READING_ERROR = 0.03
"""How far off a reading of the original plots may be (targets.md: about +-3%)."""
TOLERANCE = 1.25
"""A cell agrees with the paper where the 95% interval of ours / paper lies inside [1 / TOLERANCE, TOLERANCE]
(within 20% below or 25% above), and differs where it lies wholly outside; in between it is undecided (the
interval is too wide to say). The paper's own figures differ by about 8% between repetitions of a cell (Humanoid's
RCN-32 reads 510 in Figure 3 and 550 in Figure 4) and a reading by about 3%: twice that, rounded up, is 25%."""

CLAIMS = (
    "RNN-32 matches or beats both baselines (MLP-64, SCN-16) on every task",
    "RCN-32 consistently beats RNN-32",
    "SCN-16 improves on MLP-64",
    "Biases lower performance on every task, to below the baselines",
    "GRU-32 and LSTM-32 stay below RNN-32",
)
CHECKS = (
    (("rnn", "mlp", "scn"), lambda r: r["rnn"] >= np.maximum(r["mlp"], r["scn"])),
    (("rcn", "rnn"), lambda r: r["rcn"] > r["rnn"]),
    (("scn", "mlp"), lambda r: r["scn"] > r["mlp"]),
    (("rcn-bias", "rcn", "mlp", "scn"),
     lambda r: (r["rcn-bias"] < r["rcn"]) & (r["rcn-bias"] < np.minimum(r["mlp"], r["scn"]))),
    (("gru", "lstm", "rnn"), lambda r: np.maximum(r["gru"], r["lstm"]) < r["rnn"]),
)
"""The cells each claim of CLAIMS compares, and the order it asserts (of numbers or of arrays of draws)."""
HOLDS, FAILS = 0.95, 0.05
"""A comparison holds where the bootstrap probability of its order is at least HOLDS, fails at FAILS or below, and
is undecided between."""


def order_probability(results: dict[str, dict], test, task: str, upper: bool = False) -> float:
    """The probability that `test` holds of the cells' final rewards: each cell's trials resampled on their own
    (`bootstrap_statistics`, 2000 draws, its seed the CRC-32 of the cell's name, so the report is the same at every
    run), the statistic (the median trials' mean, its upper middle where `upper`) recomputed per draw, `test`
    applied draw by draw."""
    statistic = functools.partial(median_trials_mean, upper=upper)
    draws = {c: bootstrap_statistics(r["last"], seed=zlib.crc32(f"{task}-{c}".encode()), statistic=statistic)
             for c, r in results.items()}
    return float(np.mean(test(draws)))


def verdict(probability: float) -> str:
    return "holds" if probability >= HOLDS else "fails" if probability <= FAILS else "undecided"


def with_interval(result: dict) -> str:
    return f"{result['value']:.0f} [{result['low']:.0f}, {result['high']:.0f}]"


def judge(finals: dict[str, dict[tuple[str, str], dict]], upper: bool = False) -> list[dict]:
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
                probability = order_probability(results, test, task, upper)
                numbers = ", ".join(f"{c} {with_interval(r)}" for c, r in results.items())
                per_task.append((task, verdict(probability), probability, numbers))
            if per_task:
                found = {v for _, v, _, _ in per_task}
                status = "fails" if "fails" in found else "holds" if found == {"holds"} else "undecided"
                status += f" where run (not yet run: {', '.join(missing)})" if missing else ""
                judged.append({"claim": claim, "protocol": protocol, "status": status, "tasks": per_task,
                               "missing": missing})
        verdicts += judged or [{"claim": claim, "protocol": None, "status": "not yet run", "tasks": [],
                                "missing": list(TASKS)}]
    return verdicts


def agreement(result: dict, paper: float) -> dict:
    """Ours against the paper's reading: the ratio ours / paper, its 95% interval (ours' interval over the
    reading give or take READING_ERROR) and the verdict: agrees, ours lower, ours higher or undecided
    (`TOLERANCE`)."""
    low, high = result["low"] / (paper * (1 + READING_ERROR)), result["high"] / (paper * (1 - READING_ERROR))
    outcome = ("agrees" if 1 / TOLERANCE <= low and high <= TOLERANCE else "ours lower" if high < 1 / TOLERANCE
               else "ours higher" if low > TOLERANCE else "undecided")
    return {"ratio": result["value"] / paper, "low": low, "high": high, "verdict": outcome}


def agreements(finals: dict) -> list[dict]:
    """Each cell with a paper reading, from the final rewards {(task, config): `final`}: `agreement` with its
    cell, ours and the paper's reading."""
    rows = []
    for (task, config), result in finals.items():
        paper = PAPER[task].get(config)
        if paper is not None:
            rows.append({"cell": f"{task}-{config}", "task": task, "config": config, "ours": result, "paper": paper,
                         **agreement(result, paper)})
    return rows


def ratio_text(row: dict) -> str:
    return f"{row['ratio']:.2f} [{row['low']:.2f}, {row['high']:.2f}]"
