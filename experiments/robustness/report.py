"""`make robustness-report` (`python experiments/robustness/report.py [cells=DIR] [out=DIR]`): report.md and its
figures from the study's cells (experiments/robustness/cells/, written by study.py): the return each architecture's
policies keep off their training body, the comparisons that answer whether an RCN keeps more than an MLP or an
RNN, what training on bodies that vary costs and buys, and whether an RCN's period holds as its body gets heavier.

Statistics: a cell's trials are its samples. "Retained" at a value is the trials' mean return there over their
mean return on the trained body (a ratio of means, so one failed trial cannot make it explode); its 95% interval
and every probability come from 2000 resamplings of the cell's trials with replacement (seeded by the CRC-32 of the
cell's name and the quantity, so the report is the same at every run). A comparison holds at P >= 0.95, fails at
P <= 0.05, and is undecided between."""

from __future__ import annotations

import json
import pathlib
import sys
import zlib

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from study import CELLS, EPISODES, EVALUATIONS, PUSH_SECONDS, PUSH_STEP, RHYTHM_MASSES, TASKS, VARIED, Cell  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
ARCH_NAMES = {"mlp": "MLP-64", "scn": "SCN-16", "rnn": "RNN-32", "rcn": "RCN-32", "gru": "GRU-32", "lstm": "LSTM-32"}
ARCHS = tuple(ARCH_NAMES)
SAMPLES, HOLDS, FAILS = 2000, 0.95, 0.05
QUANTITY_WORDS = {"body_mass": "mass", "friction": "friction", "actuator_gain": "actuator gain", "push": "push"}


def load(root: pathlib.Path) -> dict[str, dict]:
    """{cell name: {"cell": Cell, quantity: robustness JSON, ..., "rhythm": rhythm JSON or None}} of the cells
    found with at least one evaluation."""
    found = {}
    for cell in CELLS:
        folder = root / cell.name
        results = {q: json.loads(p.read_text()) for q in EVALUATIONS
                   if (p := folder / f"robustness-{q}-last.json").exists()}
        if results:
            rhythm = folder / "rhythm-body_mass.json"
            found[cell.name] = {"cell": cell, **results,
                                "rhythm": json.loads(rhythm.read_text()) if rhythm.exists() else None}
    return found


def returns(result: dict) -> tuple[np.ndarray, np.ndarray]:
    """(trials x values mean returns, trials' mean returns on the trained body) of one robustness JSON."""
    return (np.array([t["return_mean"] for t in result["trials"]]),
            np.array([t["nominal_return"] for t in result["trials"]]))


def draws(result: dict, name: str) -> np.ndarray:
    """Resampled trials: (SAMPLES, trials) indices, the same for a cell and quantity at every run."""
    rng = np.random.default_rng(zlib.crc32(f"{name}-{result['quantity']}".encode()))
    n = len(result["trials"])
    return rng.integers(0, n, size=(SAMPLES, n))


def retained(result: dict, name: str) -> dict:
    """Retained return at each value and over all of them (their mean: the off-body figure), each with its
    resampled draws and 95% interval."""
    at, nominal = returns(result)
    index = draws(result, name)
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


def _ci(value: float, interval) -> str:
    return f"{value:.2f} [{interval[0]:.2f}, {interval[1]:.2f}]"


def answer(rows: list[dict]) -> list[str]:
    """The report's first paragraph: the question's answer as the comparisons decide it."""
    if not rows:
        return ["No comparison yet: RCN-32 and MLP-64 or RNN-32 of one task have not both been evaluated."]
    lines = []
    for other in ("mlp", "rnn"):
        mine = [r for r in rows if r["other"] == other]
        if not mine:
            continue
        count = {v: [r for r in mine if r["verdict"] == v] for v in ("holds", "fails", "undecided")}
        lines.append(f"- **RCN-32 against {ARCH_NAMES[other]}**: RCN-32 keeps more of its return off its training "
                     f"body in {len(count['holds'])} of {len(mine)} task x quantity comparisons (P >= {HOLDS}), less in "
                     f"{len(count['fails'])} (P <= {FAILS}), undecided in {len(count['undecided'])}"
                     + "".join(f"; {word}: " + ", ".join(_short(r) for r in count[verdict_])
                               for word, verdict_ in (("more", "holds"), ("less", "fails")) if count[verdict_])
                     + ".")
    decided = [r for r in rows if r["verdict"] != "undecided"]
    more = sum(r["verdict"] == "holds" for r in decided)
    if not decided:
        lines.append("- **So**: the data do not decide it; in no comparison is RCN-32's retained return surely above "
                     "or below the other's, and the intervals overlap everywhere.")
    elif more == len(decided):
        lines.append(f"- **So**: where the data decide, RCN-32 keeps more ({more} comparisons); elsewhere undecided.")
    elif more == 0:
        lines.append(f"- **So**: where the data decide ({len(decided)} comparisons), RCN-32 keeps less, not more; "
                     "the data do not support a sturdier pattern generator.")
    else:
        by = [f"{QUANTITY_WORDS[q]} {sum(r['verdict'] == 'holds' for r in decided if r['quantity'] == q)} more / "
              f"{sum(r['verdict'] == 'fails' for r in decided if r['quantity'] == q)} less" for q in EVALUATIONS]
        lines.append(f"- **So**: mixed: RCN-32 keeps more in {more} decided comparisons and less in "
                     f"{len(decided) - more} (by quantity: {'; '.join(by)}); no general advantage either way.")
    return lines


def varied_answer(found: dict) -> list[str]:
    """What training on bodies that vary did, per architecture: the trained-body return and the mean return over
    every other body evaluated, plain against varied."""
    parts = []
    for arch in ("rcn", "rnn", "mlp"):
        plain, varied = (found.get(Cell("HalfCheetah-v4", arch, v).name) for v in (False, True))
        if not (plain and varied):
            continue
        (p_off, p_nominal), (v_off, v_nominal) = (_off_body(e) for e in (plain, varied))
        parts.append(f"{ARCH_NAMES[arch]} {p_nominal:.0f} -> {v_nominal:.0f} on the nominal body, {p_off:.0f} -> "
                     f"{v_off:.0f} off it")
    if not parts:
        return []
    return ["- **Training on bodies that vary** (HalfCheetah-v4, mean return over trials, plain -> varied): "
            + "; ".join(parts) + "."]


def _off_body(entry: dict) -> tuple[float, float]:
    """(mean return over every evaluated value of every quantity, trained-body mean return) of a cell."""
    values, nominal = [], None
    for quantity in EVALUATIONS:
        if quantity in entry:
            at, base = returns(entry[quantity])
            values.append(at.mean(axis=0))
            nominal = float(base.mean())
    return float(np.mean(np.concatenate(values))), nominal


def _short(row: dict) -> str:
    """A decided comparison in a few words: where, both retained returns, P."""
    return (f"{row['task']} {QUANTITY_WORDS[row['quantity']]} ({row['rcn']['off']:.2f} against "
            f"{row['them']['off']:.2f}, P = {row['probability']:.2f})")


def robustness_table(found: dict) -> list[str]:
    lines = ["| task | architecture | trained-body return (mean of trials) | "
             + " | ".join(f"{QUANTITY_WORDS[q]}: retained off-body [95%]" for q in EVALUATIONS) + " |",
             "|---" * (3 + len(EVALUATIONS)) + "|"]
    for task in TASKS:
        for arch in ARCHS:
            entry = found.get(f"{task}-{arch}")
            if not entry:
                continue
            cells, nominal = [], None
            for quantity in EVALUATIONS:
                if quantity in entry:
                    r = retained(entry[quantity], f"{task}-{arch}")
                    nominal = r["nominal"]
                    cells.append(_ci(r["off"], r["off_interval"]))
                else:
                    cells.append("-")
            lines.append(f"| {task} | {ARCH_NAMES[arch]} | {nominal:.0f} | " + " | ".join(cells) + " |")
    return lines


def comparison_table(rows: list[dict]) -> list[str]:
    lines = ["| task | quantity | RCN-32 retained | other | other's retained | P(RCN-32 retains more) | verdict |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {QUANTITY_WORDS[r['quantity']]} | {_ci(r['rcn']['off'], r['rcn']['off_interval'])}"
                     f" | {ARCH_NAMES[r['other']]} | {_ci(r['them']['off'], r['them']['off_interval'])} | "
                     f"{r['probability']:.3f} | {r['verdict']} |")
    return lines


def varied_table(found: dict) -> list[str]:
    """Plain against varied training (HalfCheetah-v4): the trained-body return, and the mean return over each
    quantity's other values (absolute: the varied policy's own trained-body return is not the reference)."""
    lines = ["| architecture | training | trained-body return [95%] | "
             + " | ".join(f"{QUANTITY_WORDS[q]}: mean return off-body [95%]" for q in EVALUATIONS) + " |",
             "|---" * (3 + len(EVALUATIONS)) + "|"]
    for arch in ("rcn", "rnn", "mlp"):
        for varied in (False, True):
            entry = found.get(Cell("HalfCheetah-v4", arch, varied).name)
            if not entry:
                continue
            cells, nominal = [], None
            for quantity in EVALUATIONS:
                if quantity not in entry:
                    cells.append("-")
                    continue
                at, base = returns(entry[quantity])
                index = draws(entry[quantity], Cell("HalfCheetah-v4", arch, varied).name)
                off = at[index].mean(axis=(1, 2))
                nominal = (base.mean(), np.percentile(base[index].mean(axis=1), [2.5, 97.5]))
                cells.append(f"{at.mean():.0f} [{np.percentile(off, 2.5):.0f}, {np.percentile(off, 97.5):.0f}]")
            lines.append(f"| {ARCH_NAMES[arch]} | {'varied' if varied else 'plain'} | {nominal[0]:.0f} "
                         f"[{nominal[1][0]:.0f}, {nominal[1][1]:.0f}] | " + " | ".join(cells) + " |")
    return lines


RHYTHMIC_CYCLES = 10
"""A trial keeps a rhythm at a mass where its period (the median of its actions' dominant periods) fits at least
this many times into its episode (a longer "period" is the spectrum's lowest bins: the body stalled or flipped)."""


def period_rows(found: dict) -> list[dict]:
    """Per architecture (HalfCheetah-v4, plain): each trial's period at each mass (the median of its actions'
    dominant periods; NaN where it keeps no rhythm: see RHYTHMIC_CYCLES) and its return."""
    rows = []
    for arch in ("rcn", "rnn", "mlp"):
        entry = found.get(f"HalfCheetah-v4-{arch}")
        if not entry or not entry["rhythm"]:
            continue
        trials = entry["rhythm"]["trials"]
        dt = 0.05  # HalfCheetah-v4's control step
        periods = np.array([[np.median([a["period_seconds"] or np.inf for a in e["actions"]]) for e in t]
                            for t in trials])
        steps = np.array([[e["steps"] for e in t] for t in trials])
        periods[periods * RHYTHMIC_CYCLES > steps * dt] = np.nan
        rows.append({"arch": arch, "masses": entry["rhythm"]["masses"], "periods": periods,
                     "returns": np.array([[e["return"] for e in t] for t in trials])})
    return rows


def period_change(row: dict) -> np.ndarray:
    """Each trial's |period / its trained-body period - 1| at each mass (NaN where either keeps no rhythm)."""
    one = row["periods"][:, list(row["masses"]).index(1.0)]
    return np.abs(row["periods"] / one[:, None] - 1)


def period_table(rows: list[dict]) -> list[str]:
    masses = RHYTHM_MASSES
    lines = ["| architecture | " + " | ".join(f"mass x{m:g}" for m in masses) + " |", "|---" * (1 + len(masses)) + "|"]
    for r in rows:
        change = period_change(r)
        cells = []
        for k in range(len(masses)):
            kept = ~np.isnan(r["periods"][:, k])
            if not kept.any():
                cells.append(f"no rhythm (0/{len(kept)})")
                continue
            text = f"{np.median(r['periods'][kept, k]):.3f} s ({kept.sum()}/{len(kept)})"
            moved = change[:, k][~np.isnan(change[:, k])]
            if masses[k] != 1.0 and len(moved):
                text += f", change {np.median(moved):.0%}"
            cells.append(text)
        lines.append(f"| {ARCH_NAMES[r['arch']]} | " + " | ".join(cells) + " |")
    return lines


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


COLORS = {"mlp": "#1f77b4", "scn": "#17becf", "rnn": "#2ca02c", "rcn": "#d62728", "gru": "#9467bd", "lstm": "#8c564b"}


def _factor_axis(ax, quantity: str) -> None:
    """Pushes on a linear axis in body weights; factors on a log2 axis, ticked at the values evaluated."""
    if quantity == "push":
        ax.set_xlabel("push (body weights, +: forwards)")
        return
    ticks = sorted({*EVALUATIONS[quantity], 1.0})
    ax.set_xscale("log", base=2)
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.set_xlabel("factor (1: trained body)")


def robustness_figure(found: dict, out: pathlib.Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(len(TASKS), len(EVALUATIONS), figsize=(4.2 * len(EVALUATIONS), 3.3 * len(TASKS)),
                             squeeze=False)
    for row, task in enumerate(TASKS):
        for col, quantity in enumerate(EVALUATIONS):
            ax = axes[row, col]
            for arch in ARCHS:
                entry = found.get(f"{task}-{arch}")
                if not entry or quantity not in entry:
                    continue
                result = entry[quantity]
                r = retained(result, f"{task}-{arch}")
                x = result.get("weights", result["values"])
                base = 0.0 if quantity == "push" else 1.0
                order = np.argsort([*x, base])
                xs = np.array([*x, base])[order]
                ax.plot(xs, np.array([*r["values"], 1.0])[order], "o-", ms=3, color=COLORS[arch],
                        label=ARCH_NAMES[arch])
                ax.fill_between(xs, np.array([*r["low"], 1.0])[order], np.array([*r["high"], 1.0])[order],
                                color=COLORS[arch], alpha=0.12)
            ax.axhline(1.0, color="k", lw=0.6, alpha=0.4)
            ax.set_title(f"{task}: {QUANTITY_WORDS[quantity]}", fontsize=10)
            _factor_axis(ax, quantity)
            if col == 0:
                ax.set_ylabel("return retained")
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Return retained (trials' mean return over their trained-body mean; band: 95% bootstrap interval "
                 "over trials)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def varied_figure(found: dict, out: pathlib.Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(EVALUATIONS), figsize=(4.2 * len(EVALUATIONS), 3.6), squeeze=False)
    for col, quantity in enumerate(EVALUATIONS):
        ax = axes[0, col]
        for arch in ("rcn", "rnn", "mlp"):
            for varied in (False, True):
                entry = found.get(Cell("HalfCheetah-v4", arch, varied).name)
                if not entry or quantity not in entry:
                    continue
                result = entry[quantity]
                at, nominal = returns(result)
                x = [*result.get("weights", result["values"]), 0.0 if quantity == "push" else 1.0]
                order = np.argsort(x)
                ax.plot(np.array(x)[order], np.array([*at.mean(axis=0), nominal.mean()])[order],
                        "o-" if varied else "o--", ms=3, color=COLORS[arch],
                        label=f"{ARCH_NAMES[arch]} {'varied' if varied else 'plain'}")
        ax.set_title(f"HalfCheetah-v4: {QUANTITY_WORDS[quantity]}", fontsize=10)
        _factor_axis(ax, quantity)
        ax.set_ylabel("mean return over trials")
        ax.grid(alpha=0.3)
        if col == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv: list[str]) -> int:
    args = dict(a.split("=", 1) for a in argv)
    root = pathlib.Path(args.get("cells", HERE / "cells"))
    out = pathlib.Path(args.get("out", HERE))
    found = load(root)
    rows = comparisons(found)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    robustness_figure(found, figures / "robustness.png")
    varied_figure(found, figures / "varied.png")
    rhythm_png = _rhythm_plot(root, figures)
    overlay_png = _rhythm_overlay(root, figures)
    periods = period_rows(found)
    missing = [c.name for c in CELLS if c.name not in found]
    text = [
        "# Bodies that vary: is an RCN a sturdier pattern generator?", "",
        "Written by `python experiments/robustness/report.py` from experiments/robustness/cells/ "
        f"({len(found)} of {len(CELLS)} cells evaluated" + (f"; not yet: {', '.join(missing)}" if missing else "")
        + "). Every figure below is computed from the cells' JSONs; nothing is typed in.", "",
        "## The answer", "", *answer(rows), *varied_answer(found), *_period_answer(periods), "",
        "## How", "",
        "- Training (`make robustness`, `python experiments/robustness/study.py`): per cell one run of "
        f"`python -m rcnjax.train env=TASK arch=ARCH physics=c trials=5 seed=0 timesteps=T` (es=openai at its "
        "defaults and its task defaults: Walker2d-v4 trains with es.alive_shift=1), T = 1M on HalfCheetah-v4 and "
        "Swimmer-v4, 2M on Walker2d-v4; the varied cells add `" + " ".join(VARIED) + "`. Each cell's command is "
        "in its config.json; its policies (best/, checkpoints/) are kept beside it.",
        f"- Evaluation (`rcnjax.robustness`, as `python -m rcnjax.eval run=CELL robustness=QUANTITY:V1,...`): each "
        f"trial's last policy (the ES mean at the end), {EPISODES} deterministic episodes per value, the same resets at "
        "every value; mass (every body's mass and inertia), friction (every geom's sliding friction; not on "
        "Swimmer-v4, which touches nothing), actuator gain, and a push of the torso along x at control step "
        f"{PUSH_STEP} for about {PUSH_SECONDS} s, sized in units of the body's weight (total mass x 9.81 N).",
        "- Statistics: " + __doc__.split("Statistics: ", 1)[1].replace("\n", " "), "",
        "## Return kept off the training body", "",
        "Off-body retained: the mean over a quantity's values (mass x0.5, 0.75, 1.25, 1.5, 2; friction x0.25, 0.5, "
        "2, 4; gain x0.5, 0.75, 1.25, 1.5; push -1, -0.5, 0.5, 1 body weights) of the return retained at each.", "",
        *robustness_table(found), "", "![return retained](figures/robustness.png)", "",
        "## RCN-32 against MLP-64 and RNN-32", "", *comparison_table(rows), "",
        "## Training on bodies that vary (HalfCheetah-v4)", "",
        "What randomisation costs on the nominal body and buys off it, in absolute returns (each cell's own "
        "trained-body return is not the reference here).", "", *varied_table(found), "",
        "![plain and varied training](figures/varied.png)", "",
        "## Does the rhythm hold? (HalfCheetah-v4, plain training)", "",
        "One deterministic episode (seed 0) of each trial's last policy at each mass; a trial's period is the "
        "median over its six actions of each one's dominant period (`rcnjax.rhythm.dominant_period`), counted "
        f"where it fits at least {RHYTHMIC_CYCLES} times into the episode. Each cell: the trials' median period, how "
        "many trials keep a rhythm, and the median change of a trial's period from its own on the trained body.",
        "", *period_table(periods), "",
        *([f"![the first action of trial 0 at each mass]({overlay_png.relative_to(out)})", ""] if overlay_png else []),
        *([f"`python -m rcnjax.plot rhythm run=experiments/robustness/cells/HalfCheetah-v4-rcn checkpoint=last "
           f"body=body_mass:1.5`:", "", f"![RCN-32 on a body 1.5 times heavier]({rhythm_png.relative_to(out)})", ""]
          if rhythm_png else []),
    ]
    (out / "report.md").write_text("\n".join(text) + "\n")
    print(f"wrote {out / 'report.md'} ({len(found)} cells)")
    return 0


def _period_answer(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    parts = []
    for r in rows:
        change = period_change(r)
        heavy = [k for k, m in enumerate(r["masses"]) if m > 1.0]
        moved = change[:, heavy]
        kept = int((~np.isnan(r["periods"][:, heavy])).sum())
        parts.append(f"{ARCH_NAMES[r['arch']]} {np.nanmedian(moved):.0%} (rhythm kept in {kept} of {moved.size})"
                     if kept else f"{ARCH_NAMES[r['arch']]} keeps no rhythm")
    return ["- **The rhythm** (HalfCheetah-v4, heavier bodies x1.25 to x2): the median change of a trial's period "
            "from its trained-body period: " + "; ".join(parts) + "."]


def _rhythm_plot(root: pathlib.Path, figures: pathlib.Path) -> pathlib.Path | None:
    """`rcnjax.plot rhythm` of RCN-32 (HalfCheetah-v4, trial 0's last policy) on a body 1.5 times heavier."""
    folder = root / "HalfCheetah-v4-rcn"
    if not (folder / "checkpoints").is_dir():
        return None
    from rcnjax.plot import rhythm

    out = figures / "rhythm-rcn-mass1.5.png"
    rhythm(folder, "last", 0, out, 0, "body_mass:1.5")
    return out


OVERLAY_MASSES, OVERLAY_SECONDS = (1.0, 1.5, 2.0), 3.0


def _rhythm_overlay(root: pathlib.Path, figures: pathlib.Path) -> pathlib.Path | None:
    """Trial 0's first action over the first OVERLAY_SECONDS at each of OVERLAY_MASSES, a panel per architecture
    (RCN-32, RNN-32, MLP-64 on HalfCheetah-v4, last policies): does the waveform keep its period?"""
    from rcnjax.rhythm import record_all

    archs = [a for a in ("rcn", "rnn", "mlp") if (root / f"HalfCheetah-v4-{a}" / "checkpoints").is_dir()]
    if not archs:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(archs), figsize=(5.2 * len(archs), 3.4), squeeze=False, sharey=True)
    for ax, arch in zip(axes[0], archs):
        episodes = record_all(root / f"HalfCheetah-v4-{arch}", "last", 0, (0,), "body_mass", OVERLAY_MASSES)[0]
        for episode, mass, shade in zip(episodes, OVERLAY_MASSES, ("#000000", "#d62728", "#1f77b4")):
            steps = min(int(OVERLAY_SECONDS / episode.dt), len(episode.actions))
            period = episode.periods[0]["period_seconds"]
            ax.plot(np.arange(steps) * episode.dt, episode.actions[:steps, 0], color=shade, lw=1.1,
                    label=f"mass x{mass:g}" + (f": period {period:.3f} s" if period else ""))
        ax.set_title(f"HalfCheetah-v4 {ARCH_NAMES[arch]}, trial 0: action 0", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0, 0].set_ylabel("action")
    fig.tight_layout()
    out = figures / "rhythm-by-mass.png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
