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

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from plots import rhythm_overlay, rhythm_plot, robustness_figure, varied_figure  # noqa: E402
from retained import (ARCH_NAMES, ARCHS, FAILS, HOLDS, QUANTITY_WORDS, RHYTHMIC_CYCLES,  # noqa: E402
                      comparisons, draws, load, off_body, period_change, period_rows, retained, returns, verdict)
from study import (CELLS, EPISODES, EVALUATIONS, PUSH_SECONDS, PUSH_STEP, RHYTHM_MASSES, TASKS, VARIED,  # noqa: E402
                   Cell)

HERE = pathlib.Path(__file__).resolve().parent
MATERIAL = 0.05
"""A decided comparison counts towards the answer where the two retained returns differ by at least this much."""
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
                     f"body in {len(count['holds'])} of {len(mine)} task x quantity comparisons (P >= {HOLDS}), "
                     f"less in {len(count['fails'])} (P <= {FAILS}), undecided in {len(count['undecided'])}"
                     + "".join(f"; {word}: " + ", ".join(_short(r) for r in count[verdict_])
                               for word, verdict_ in (("more", "holds"), ("less", "fails")) if count[verdict_])
                     + ".")
    decided = [r for r in rows if r["verdict"] != "undecided"]
    material = [r for r in decided if abs(r["rcn"]["off"] - r["them"]["off"]) >= MATERIAL]
    more = sum(r["verdict"] == "holds" for r in material)
    so = (f"of the decided comparisons, {len(material)} differ by at least {MATERIAL} of the trained-body return "
          f"(the rest are sure but small)")
    if not material:
        lines.append(f"- **So**: {so}: none, so the data give RCN-32 no material advantage or disadvantage.")
    elif more in (0, len(material)):
        word = "more" if more else "less"
        lines.append(f"- **So**: {so}: in all {len(material)} RCN-32 keeps {word}: "
                     + ", ".join(_short(r) for r in material) + ".")
    else:
        lines.append(f"- **So**: {so}: RCN-32 keeps more in {more} ("
                     + ", ".join(_short(r) for r in material if r["verdict"] == "holds") + f") and less in "
                     f"{len(material) - more} ("
                     + ", ".join(_short(r) for r in material if r["verdict"] == "fails")
                     + "): no general advantage either way; which architecture keeps more depends on the quantity "
                     "and the task.")
    return lines


WALKS = 5.0
"""A task's policies walk where some trial of one of its cells went at least this far (m) in training."""


def caveats(found: dict) -> list[str]:
    """Tasks whose compared policies (RCN-32, MLP-64, RNN-32 on the trained body) do not walk: their comparisons
    are about standing (or falling), not a gait."""
    lines = []
    for task in TASKS:
        cells = [e for e in found.values() if e["cell"].task == task and not e["cell"].varied]
        compared = [d for e in cells if e["cell"].arch in ("rcn", "mlp", "rnn") for d in e["distances"]]
        if compared and max(compared) < WALKS:
            walking = [f"{ARCH_NAMES[e['cell'].arch]} {max(e['distances']):.1f} m" for e in cells
                       if max(e["distances"]) >= WALKS]
            lines.append(f"- **{task}: the compared policies do not walk**: RCN-32's, MLP-64's and RNN-32's trials "
                         f"went at most {max(compared):.1f} m in their last training evaluation, so their comparisons "
                         "are about a body that stands or falls, not a gait"
                         + (f" (the best trial elsewhere: {', '.join(walking)})." if walking else "."))
    return lines


def varied_answer(found: dict) -> list[str]:
    """What training on bodies that vary did, per architecture: the trained-body return and the mean return over
    every other body evaluated, plain against varied."""
    parts = []
    for arch in ("rcn", "rnn", "mlp"):
        plain, varied = (found.get(Cell("HalfCheetah-v4", arch, v).name) for v in (False, True))
        if not (plain and varied):
            continue
        (p_off, p_nominal), (v_off, v_nominal) = (off_body(e) for e in (plain, varied))
        parts.append(f"{ARCH_NAMES[arch]} {p_nominal:.0f} -> {v_nominal:.0f} on the nominal body, {p_off:.0f} -> "
                     f"{v_off:.0f} off it")
    if not parts:
        return []
    return ["- **Training on bodies that vary** (HalfCheetah-v4, mean return over trials, plain -> varied): "
            + "; ".join(parts) + "."]


def _short(row: dict) -> str:
    """A decided comparison in a few words: where, both retained returns, P."""
    return (f"{row['task']} {QUANTITY_WORDS[row['quantity']]} ({row['rcn']['off']:.2f} against "
            f"{ARCH_NAMES[row['other']]}'s {row['them']['off']:.2f}, P = {row['probability']:.2f})")


def robustness_table(found: dict) -> list[str]:
    lines = ["| task | architecture | trained-body return (mean of trials) | distance in training (m, trials) | "
             + " | ".join(f"{QUANTITY_WORDS[q]}: retained off-body [95%]" for q in EVALUATIONS) + " |",
             "|---" * (4 + len(EVALUATIONS)) + "|"]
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
            d = entry["distances"]
            lines.append(f"| {task} | {ARCH_NAMES[arch]} | {nominal:.0f} | {min(d):.1f} to {max(d):.1f} | "
                         + " | ".join(cells) + " |")
    return lines


def comparison_table(rows: list[dict]) -> list[str]:
    lines = ["| task | quantity | RCN-32 retained | other | other's retained | P(RCN-32 retains more) | verdict |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {QUANTITY_WORDS[r['quantity']]} | "
                     f"{_ci(r['rcn']['off'], r['rcn']['off_interval'])} | {ARCH_NAMES[r['other']]} | "
                     f"{_ci(r['them']['off'], r['them']['off_interval'])} | "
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
            name, cells, base = Cell("HalfCheetah-v4", arch, varied).name, [], None
            for quantity in EVALUATIONS:
                if quantity not in entry:
                    cells.append("-")
                    continue
                at, base = returns(entry[quantity])  # base: the trained body's returns, the same in every JSON
                off = at[draws(len(at), f"{name}-{quantity}")].mean(axis=(1, 2))
                cells.append(f"{at.mean():.0f} [{np.percentile(off, 2.5):.0f}, {np.percentile(off, 97.5):.0f}]")
            low, high = np.percentile(base[draws(len(base), f"{name}-trained body")].mean(axis=1), [2.5, 97.5])
            lines.append(f"| {ARCH_NAMES[arch]} | {'varied' if varied else 'plain'} | {base.mean():.0f} "
                         f"[{low:.0f}, {high:.0f}] | " + " | ".join(cells) + " |")
    return lines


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
    rhythm_png = rhythm_plot(root, figures)
    overlay_png = rhythm_overlay(root, figures)
    periods = period_rows(found)
    missing = [c.name for c in CELLS if c.name not in found]
    text = [
        "# Bodies that vary: is an RCN a sturdier pattern generator?", "",
        "Written by `python experiments/robustness/report.py` from experiments/robustness/cells/ "
        f"({len(found)} of {len(CELLS)} cells evaluated" + (f"; not yet: {', '.join(missing)}" if missing else "")
        + "). Every figure below is computed from the cells' JSONs; nothing is typed in.", "",
        "## The answer", "", *answer(rows), *caveats(found), *varied_answer(found), *_period_answer(periods), "",
        "## How", "",
        "- Training (`make robustness`, `python experiments/robustness/study.py`): per cell one run of "
        f"`python -m rcnjax.train env=TASK arch=ARCH physics=c trials=5 seed=0 timesteps=T` (es=openai at its "
        "defaults and its task defaults: Walker2d-v4 trains with es.alive_shift=1), T = 1M on HalfCheetah-v4 and "
        "Swimmer-v4, 2M on Walker2d-v4; the varied cells add `" + " ".join(VARIED) + "`. Each cell's command is "
        "in its config.json; its policies (best/, checkpoints/) are kept beside it.",
        f"- Evaluation (`rcnjax.robustness`, as `python -m rcnjax.eval run=CELL robustness=QUANTITY:V1,...`): each "
        f"trial's last policy (the ES mean at the end), {EPISODES} deterministic episodes per value, the same resets "
        "at every value; mass (every body's mass and inertia), friction (every geom's sliding friction; not on "
        "Swimmer-v4, which touches nothing), actuator gain, and a push of the torso along x at control step "
        f"{PUSH_STEP} for about {PUSH_SECONDS} s, sized in units of the body's weight (total mass x 9.81 N).",
        "- Statistics: " + __doc__.split("Statistics: ", 1)[1].replace("\n", " "), "",
        "## Return kept off the training body", "",
        "Distance in training: the lowest and highest of the trials' forward distances at their last evaluation "
        "in training (what the policies do on the trained body: Walker2d-v4 pays for standing). "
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
    parts, draws_by = [], {}
    for r in rows:
        moved = _heavy_changes(r)
        kept = int((~np.isnan(moved)).sum())
        if kept:
            draws_by[r["arch"]] = _resampled_medians(moved, r["arch"])
        parts.append(f"{ARCH_NAMES[r['arch']]} {np.nanmedian(moved):.0%} (rhythm kept in {kept} of {moved.size})"
                     if kept else f"{ARCH_NAMES[r['arch']]} keeps no rhythm")
    text = ("- **The rhythm** (HalfCheetah-v4, heavier bodies x1.25 to x2): the median change of a trial's period "
            "from its trained-body period: " + "; ".join(parts))
    if "rcn" in draws_by:
        text += "".join(f"; P(RCN-32's change is smaller than {ARCH_NAMES[a]}'s) = "
                        f"{np.mean(draws_by['rcn'] < d):.2f} ({verdict(float(np.mean(draws_by['rcn'] < d)))})"
                        for a, d in draws_by.items() if a != "rcn")
    return [text + "."]


def _heavy_changes(row: dict) -> np.ndarray:
    """(trials, heavier masses) changes of a trial's period from its own on the trained body."""
    return period_change(row)[:, [k for k, m in enumerate(row["masses"]) if m > 1.0]]


def _resampled_medians(changes: np.ndarray, arch: str) -> np.ndarray:
    """The median change over resampled trials (`draws`, seeded by the architecture's name)."""
    index = draws(len(changes), f"rhythm-{arch}")
    return np.array([np.nanmedian(changes[i]) if not np.all(np.isnan(changes[i])) else np.nan for i in index])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
