"""The robustness study's statistics, from its cells' JSONs (experiments/robustness/cells/): the return each cell's
trials retain off their training body, with intervals and probabilities from resampled trials (see report.py's
"Statistics"), the comparisons of RCN-32 with MLP-64 and RNN-32, and the periods of the recorded rhythms."""

from __future__ import annotations

import json
import pathlib
import sys
import zlib

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from study import CELLS, EVALUATIONS, TASKS  # noqa: E402

from rcnjax.run_folder import RunFolder  # noqa: E402

ARCH_NAMES = {"mlp": "MLP-64", "scn": "SCN-16", "rnn": "RNN-32", "rcn": "RCN-32", "gru": "GRU-32", "lstm": "LSTM-32"}
ARCHS = tuple(ARCH_NAMES)
SAMPLES, HOLDS, FAILS = 2000, 0.95, 0.05
QUANTITY_WORDS = {"body_mass": "mass", "friction": "friction", "actuator_gain": "actuator gain", "push": "push"}


def load(root: pathlib.Path) -> dict[str, dict]:
    """{cell name: {"cell": Cell, quantity: robustness JSON, ..., "rhythm": rhythm JSON or None, "distances": each
    trial's forward distance at its last training evaluation}} of the cells found with at least one evaluation."""
    found = {}
    for cell in CELLS:
        folder = root / cell.name
        results = {q: json.loads(p.read_text()) for q in EVALUATIONS
                   if (p := folder / f"robustness-{q}-last.json").exists()}
        if results:
            rhythm = folder / "rhythm-body_mass.json"
            found[cell.name] = {"cell": cell, **results, "distances": last_distances(folder),
                                "rhythm": json.loads(rhythm.read_text()) if rhythm.exists() else None}
    return found


def last_distances(folder: pathlib.Path) -> list[float]:
    """Each trial's eval_distance at its last evaluation in training (the cell's metrics)."""
    last = {}
    for row in RunFolder(folder).raw_rows():
        if row.get("eval_distance") not in (None, ""):
            last[int(row["trial"])] = float(row["eval_distance"])
    return [last[t] for t in sorted(last)]


def returns(result: dict) -> tuple[np.ndarray, np.ndarray]:
    """(trials x values mean returns, trials' mean returns on the trained body) of one robustness JSON."""
    return (np.array([t["return_mean"] for t in result["trials"]]),
            np.array([t["nominal_return"] for t in result["trials"]]))


def draws(n: int, label: str) -> np.ndarray:
    """Resampled trials: (SAMPLES, n) indices, the same for a label (a cell and what is resampled) at every run."""
    rng = np.random.default_rng(zlib.crc32(label.encode()))
    return rng.integers(0, n, size=(SAMPLES, n))


def retained(result: dict, name: str) -> dict:
    """Retained return at each value and over all of them (their mean: the off-body figure), each with its
    resampled draws and 95% interval."""
    at, nominal = returns(result)
    index = draws(len(result["trials"]), f"{name}-{result['quantity']}")
    point = at.mean(axis=0) / nominal.mean()
    sampled = at[index].mean(axis=1) / nominal[index].mean(axis=1)[:, None]  # (SAMPLES, values)
    off = sampled.mean(axis=1)
    return {"values": point, "low": np.percentile(sampled, 2.5, axis=0), "high": np.percentile(sampled, 97.5, axis=0),
            "off": float(point.mean()), "off_draws": off,
            "off_interval": (float(np.percentile(off, 2.5)), float(np.percentile(off, 97.5))),
            "nominal": float(nominal.mean())}


def verdict(probability: float) -> str:
    return "holds" if probability >= HOLDS else "fails" if probability <= FAILS else "undecided"


def comparisons(found: dict) -> list[dict]:
    """RCN-32 against MLP-64 and RNN-32 on each task and quantity (plain bodies): P(RCN retains more off-body)."""
    rows = []
    for task in TASKS:
        for other in ("mlp", "rnn"):
            a, b = found.get(f"{task}-rcn"), found.get(f"{task}-{other}")
            for quantity in EVALUATIONS:
                if not (a and b and quantity in a and quantity in b):
                    continue
                ra, rb = retained(a[quantity], f"{task}-rcn"), retained(b[quantity], f"{task}-{other}")
                p = float(np.mean(ra["off_draws"] > rb["off_draws"]))
                rows.append({"task": task, "other": other, "quantity": quantity, "rcn": ra, "them": rb,
                             "probability": p, "verdict": verdict(p)})
    return rows


def off_body(entry: dict) -> tuple[float, float]:
    """(mean return over every evaluated value of every quantity, trained-body mean return) of a cell."""
    values, nominal = [], None
    for quantity in EVALUATIONS:
        if quantity in entry:
            at, base = returns(entry[quantity])
            values.append(at.mean(axis=0))
            nominal = float(base.mean())
    return float(np.mean(np.concatenate(values))), nominal


RHYTHMIC_CYCLES = 10
"""A trial keeps a rhythm at a mass where its period (the median of its actions' dominant periods) fits at least
this many times into its episode (a longer "period" is the spectrum's lowest bins: the body stalled or flipped)."""


def _median_period(trials: list, unit: str) -> np.ndarray:
    """Trials x masses: the median over a recorded episode's actions of their dominant periods (in `unit`: seconds
    or steps; inf where an action has none)."""
    return np.array([[np.median([a[f"period_{unit}"] or np.inf for a in e["actions"]]) for e in t] for t in trials])


def period_rows(found: dict) -> list[dict]:
    """Per architecture (HalfCheetah-v4, plain): each trial's period at each mass (the median of its actions'
    dominant periods; NaN where it keeps no rhythm: see RHYTHMIC_CYCLES) and its return."""
    rows = []
    for arch in ("rcn", "rnn", "mlp"):
        entry = found.get(f"HalfCheetah-v4-{arch}")
        if not entry or not entry["rhythm"]:
            continue
        trials = entry["rhythm"]["trials"]
        periods, steps = _median_period(trials, "seconds"), np.array([[e["steps"] for e in t] for t in trials])
        periods[_median_period(trials, "steps") * RHYTHMIC_CYCLES > steps] = np.nan
        rows.append({"arch": arch, "masses": entry["rhythm"]["masses"], "periods": periods,
                     "returns": np.array([[e["return"] for e in t] for t in trials])})
    return rows


def period_change(row: dict) -> np.ndarray:
    """Each trial's |period / its trained-body period - 1| at each mass (NaN where either keeps no rhythm)."""
    one = row["periods"][:, list(row["masses"]).index(1.0)]
    return np.abs(row["periods"] / one[:, None] - 1)
