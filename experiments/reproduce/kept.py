"""A finished cell's rows as the repository keeps them: at most `ROWS_PER_TRIAL` rows a trial.

A cell of short episodes runs many generations: Walker2d-v4-rcn-alive-shift's trials fall within 6 steps, 126 env
steps a generation, some 80,000 generations a trial in 10M timesteps (6.6 MB of metrics.csv.gz at 28% of its
budget); Humanoid-v4's quick trials ran 1,400 to 1,500 generations in 1M timesteps. Such a trial's rows, but for its last `RAW_TAIL` generations
(which hold every final value the report reads: the last evaluation and distance, and the train quantity's last
window of episodes), are merged into blocks of consecutive generations, each row saying how many it holds
(`generations`): the block's last generation, timesteps, wall time and epsilon; its summed env steps; the mean of
its generations' fitness, episode lengths and rates and of its evaluations; the highest and lowest fitness.
`load.read_cell` weighs a block's episodes by its generations, so the train quantity's moving average is exact
where its window spans whole blocks and takes a block's mean where the window cuts it. Rows merged before (a parked
run's, see `coarse_metrics`) merge again by their counts. summary.csv (a row per generation, statistics across
trials) keeps `ROWS_PER_TRIAL` of its rows, evenly spaced, its last included: a subset, each row as it was.
"""

from __future__ import annotations

import csv
import io
import math
import pathlib

import numpy as np

from rcnjax.run_folder import MERGED, RunFolder

ROWS_PER_TRIAL = 2000
"""The rows a trial keeps (a cell of 10 trials: about 1.3 MB of metrics.csv.gz)."""
RAW_TAIL = 200
"""A trial's last generations kept as they are (the train window is at most 2000 / 20 = 100 generations)."""

SUMMED = ("generation_timesteps", "steps_run")
MEANS = ("fitness_mean", "episode_length_mean", "steps_per_second")
EVALUATION = ("eval_return", "eval_length", "eval_distance")


def merge(rows: list[dict[str, str]]) -> dict[str, str]:
    """One row for consecutive generations `rows` of one trial (see the module's docstring)."""
    out = dict(rows[-1])  # the last generation's values, for every column not merged otherwise
    evaluated = [r for r in rows if r.get("eval_return") not in ("", None)]
    for name in out:
        if name in SUMMED:
            out[name] = str(sum(int(r[name]) for r in rows))
        elif name in MEANS:
            out[name] = _mean(rows, name)
        elif name in EVALUATION:
            out[name] = _mean([r for r in evaluated if r.get(name) not in ("", None)], name)
        elif name in ("fitness_max", "fitness_min"):
            out[name] = _float((max if name == "fitness_max" else min)(float(r[name]) for r in rows))
    out[MERGED] = str(sum(_generations(r) for r in rows))
    return out


def coarsen(rows: list[dict[str, str]], limit: int = ROWS_PER_TRIAL, tail: int = RAW_TAIL) -> list[dict[str, str]]:
    """`rows` (one generation's row per trial, as metrics.csv has them) with each trial at most `limit` rows:
    a longer trial's rows but its last `tail` merged into blocks of equal length (the first block the shortest).
    Rows that need no merging come back as they are."""
    trials: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        trials.setdefault(row["trial"], []).append(row)
    if all(len(t) <= limit for t in trials.values()):
        return rows
    out = []
    for trial_rows in trials.values():
        trial_rows.sort(key=lambda r: int(r["generation"]))
        if len(trial_rows) <= limit:
            out += [{**r, MERGED: str(_generations(r))} for r in trial_rows]
            continue
        head, raw = trial_rows[:-tail], trial_rows[-tail:]
        size = math.ceil(len(head) / (limit - tail))
        first = len(head) - size * (math.ceil(len(head) / size) - 1)  # blocks end at the raw tail
        blocks = [head[:first]] + [head[i:i + size] for i in range(first, len(head), size)]
        out += [merge(b) for b in blocks] + [{**r, MERGED: str(_generations(r))} for r in raw]
    out.sort(key=lambda r: (int(r["generation"]), int(r["trial"])))
    return out


def coarse_metrics(rows: list[dict[str, str]]) -> bytes | None:
    """metrics.csv's bytes of `rows` coarsened, or None where they need no merging."""
    coarse = coarsen(rows)
    if coarse is rows:
        return None
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]) if MERGED in rows[0] else [*rows[0], MERGED])
    writer.writeheader()
    writer.writerows(coarse)
    return text.getvalue().encode()


def coarsen_kept(folder: pathlib.Path) -> bool:
    """Rewrites the kept cell `folder`'s metrics.csv.gz coarsened and its summary.csv thinned (see the module's
    docstring); False where neither needed it."""
    run = RunFolder(folder)
    metrics, summary = coarse_metrics(run.raw_rows()), run.summary() or []
    thin = len(summary) > ROWS_PER_TRIAL
    if metrics is not None:
        run.write_compressed_metrics(io.BytesIO(metrics))
    if thin:
        keep = np.unique(np.linspace(0, len(summary) - 1, ROWS_PER_TRIAL).round().astype(int))
        run.write_summary([summary[i] for i in keep], tuple(summary[0]))
    return metrics is not None or thin


def _generations(row: dict[str, str]) -> int:
    """How many generations a row holds (a row as training wrote it: one)."""
    return int(row.get(MERGED) or 1)


def _mean(rows: list[dict[str, str]], name: str) -> str:
    """The mean of column `name` over `rows`, each weighed by its generations (empty where there are none)."""
    total = sum(_generations(r) for r in rows)
    return _float(sum(float(r[name]) * _generations(r) for r in rows) / total) if total else ""


def _float(value: float) -> str:
    """A float as metrics.csv writes one: 7 significant digits, with a point (so a reader types it a float)."""
    text = format(value, ".7g")
    return text if any(c in text for c in ".enai") else text + ".0"
