"""`python experiments/reproduce/report.py`: report.md and the figures, from the finished cells.

report.md leads with its conclusions (`conclusions`), written from the data so they cannot go stale; then the
method and every cell's final reward (`load`), the paper's claims decided with their bootstrap probabilities and
each cell against the paper's reading as a ratio (`claims`), which five of ten trials the statistic averages,
run selection (`selection`) with the authors' own code beside the cells, the ablations, the alive-shift pair, the future work and what remains.
"""

from __future__ import annotations

import math
import pathlib
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from claims import (CLAIMS, CHECKS, FAILS, HOLDS, PAPER, READING_ERROR, TOLERANCE, agreement, agreements,  # noqa: E402
                    judge, order_probability, ratio_text, verdict, with_interval)
from figures import FIGURES, draw_all  # noqa: E402
from load import (SELECTION_EPISODES, episodes_at, final, load_cells, members_at, original_final,  # noqa: E402
                  original_trials, parked_progress, truncated)
import kept  # noqa: E402
from manifest import ABLATION_TASKS, ABLATIONS, CONFIGS, FUTURE_WORK, PROTOCOLS, TASKS, WALK  # noqa: E402
from selection import STATISTICS, probability_text, reach_probabilities, statistics  # noqa: E402

C_BOUND = {"HalfCheetah-v4": 56_000, "Swimmer-v4": 56_000, "Walker2d-v4": 22_000, "Hopper-v4": 28_000,
           "Humanoid-v4": 6_900}
"""MuJoCo's C engine on this machine's two cores, env steps/s (mujoco.rollout, random controls; the speed issue's
figures): how a cell's time on a task with no full cell yet is scaled from HalfCheetah-v4's."""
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
GAIT_METRES = 1.0
"""The forward distance of an evaluation episode (at most 1000 steps, 8 s of Walker2d-v4) past which the alive-shift
section counts a trial as going somewhere: 0.125 m/s over a whole episode, a slow shuffle, not yet a walk."""


def _lengths(cell: dict) -> str:
    """The fewest and most env steps of the trials' last evaluations, or "-" where none was written."""
    lengths = cell["length"].values()
    return f"{min(lengths):.0f} to {max(lengths):.0f}" if lengths else "-"


def _going(cell: dict) -> str:
    """How many of the trials' last evaluations went past `GAIT_METRES` forward."""
    return f"{sum(d > GAIT_METRES for d in cell['distance'].values())} of {len(cell['distance'])}"


def _distances(cell: dict, digits: int = 1) -> str:
    """The lowest and highest forward distance of the trials' last evaluations, or "-" where none was written."""
    distances = cell["distance"].values()
    text = lambda d: f"{round(d, digits) + 0.0:.{digits}f}"
    return f"{text(min(distances))} to {text(max(distances))}" if distances else "-"


def _listing(rows: list[dict]) -> str:
    return "; ".join(f"{r['cell']} {ratio_text(r)}" for r in rows) or "none"


def conclusions(by_protocol: dict[str, dict], finals: dict[str, dict], original: dict | None = None) -> list[str]:
    """report.md's opening section: what reproduced, what did not, what explains it, what run selection can and
    cannot explain, and what is open; every figure in it computed from the cells."""
    full, full_finals = by_protocol.get("full", {}), finals.get("full", {})
    rows = agreements({k: v for k, v in full_finals.items() if k[1] in CONFIGS})
    by_verdict = {v: [r for r in rows if r["verdict"] == v] for v in ("agrees", "ours lower", "ours higher",
                                                                       "undecided")}
    lines = ["## Conclusions", "",
             f"At the paper's budget (protocol=full: 10 trials x 10M timesteps), {len(rows)} cells have a reading "
             "of the paper's plots to compare with. Each is given as ours / paper with its 95% interval; it agrees "
             f"where that interval lies inside [{1 / TOLERANCE:.2f}, {TOLERANCE:.2f}] (section \"Ours against the "
             "paper\" says why), and differs where it lies wholly outside.", "",
             f"- **Reproduced** ({len(by_verdict['agrees'])}): {_listing(by_verdict['agrees'])}.",
             f"- **Not reproduced, ours lower** ({len(by_verdict['ours lower'])}): "
             f"{_listing(by_verdict['ours lower'])}.",
             f"- **Not reproduced, ours higher** ({len(by_verdict['ours higher'])}): "
             f"{_listing(by_verdict['ours higher'])}.",
             f"- **Too uncertain to say** ({len(by_verdict['undecided'])}; the trials spread too widely): "
             f"{_listing(by_verdict['undecided'])}."]
    verdicts = [v for v in judge(finals) if v["protocol"] == "full"]
    lines.append("- **The paper's claims at full**, each order's bootstrap probability per task (holds at P >= "
                 f"{HOLDS}, fails at P <= {FAILS}):")
    for v in verdicts:
        per_task = ", ".join(f"{task} {outcome} (P = {p:.2f})" for task, outcome, p, _ in v["tasks"])
        lines.append(f"  - {v['claim']}: {v['status']}; {per_task}.")
    lines += _ablation_conclusions(full)
    lines += _selection_conclusions(full) + _original_conclusion(full, original or {}) + _walk_conclusion(full)
    lines += [f"- **Open**: {_open_text(by_protocol, verdicts)}", ""]
    return lines


def _ablation_conclusions(full: dict) -> list[str]:
    task = ABLATION_TASKS[0]
    out = []
    gates = [(name, ABLATIONS[name][1]) for name in ("gru-original", "lstm-original")
             if (task, name) in full and (task, ABLATIONS[name][1]) in full]
    if gates:
        parts = []
        for name, standard in gates:
            paper = PAPER[task][standard]
            before = agreement(final(full[(task, standard)], "train"), paper)
            after = agreement(final(full[(task, name)], "train"), paper)
            closed = 1 - abs(np.log(after["ratio"])) / abs(np.log(before["ratio"]))
            parts.append(f"{standard.upper()}-32 from {before['ratio']:.2f}x the paper's {paper} with sigmoid gates "
                         f"to {ratio_text(after)} with the original's tanh gates ({after['verdict']}; "
                         f"{closed:.0%} of the gap closed, in log ratio)")
        out.append(f"- **What explains GRU-32 and LSTM-32** ({task}, train quantity): " + "; ".join(parts) + ".")
    rcn = {name: final(full[(task, name)], "train") for name in ABLATIONS
           if name.startswith("rcn") and (task, name) in full}
    if rcn and (task, "rcn") in full:
        paper = PAPER[task]["rcn"]
        best = max(rcn, key=lambda n: rcn[n]["value"])
        row = agreement(rcn[best], paper)
        out.append(f"- **RCN-32's headline** ({task}, paper {paper}): ours "
                   f"{with_interval(final(full[(task, 'rcn')], 'train'))}; no ablation of the original code's "
                   f"behaviours, alone or together ({', '.join(rcn)}), brings it near: the highest, {best}, "
                   f"reaches {with_interval(rcn[best])}, {ratio_text(row)} of the paper ({row['verdict']}).")
    return out


def _walk_conclusion(full: dict) -> list[str]:
    """Item 7's answer: each finished alive-shift cell beside the es=paper cell of its architecture."""
    parts = []
    for name, (overrides, tasks) in WALK.items():
        for task in tasks:
            cell, base = full.get((task, name)), full.get((task, overrides["arch"]))
            if cell is None:
                continue
            steps = f" in {_lengths(cell)} steps" if cell["length"] else ""
            text = (f"{task}-{name} eval {with_interval(final(cell, 'eval'))}, its trials' last evaluations "
                    f"{_distances(cell, 2)} m forward{steps}, {_going(cell)} past {GAIT_METRES:.0f} m")
            if base is not None:
                text += (f" (es=paper's {task}-{overrides['arch']}: {_distances(base, 2)} m, {_going(base)} past "
                         f"{GAIT_METRES:.0f} m)")
            parts.append(text)
    if not parts:
        return []
    return ["- **Can the paper's ES walk once standing no longer pays?** (`es.alive_shift=1`, beside the protocol, "
            "section \"Can the paper's ES walk?\"): " + "; ".join(parts) + "."]


def _selection_conclusions(full: dict) -> list[str]:
    task = ABLATION_TASKS[0]
    paper = PAPER[task].get("rcn")
    rcn_cells = sorted(name for t, name in full if t == task and name.startswith("rcn") and name != "rcn-bias")
    if not rcn_cells or paper is None:
        return []
    last = {name: final(full[(task, name)], "train")["last"] for name in rcn_cells}
    text = (f"- **Run selection** ({task}): trials reaching RCN-32's reading ({paper}) per RCN cell: "
            + ", ".join(f"{n} {sum(x >= paper for x in v)} of {len(v)}" for n, v in last.items()) + ".")
    if "rcn" in last:
        n = len(last["rcn"])
        p = reach_probabilities(last["rcn"], paper, f"{task}-rcn")
        text += (f" For the rcn cell, the best of {n} runs reaches it with {_p(p['best'])}, the mean of the best "
                 f"{math.ceil(n / 2)} of {n} with {_p(p['best half'])}, the paper's statistic with "
                 f"{_p(p['paper'])}.")
    fits = _statistic_fits(full, task)
    if fits:
        text += (f" Under each statistic applied to every configuration ({', '.join(_readings(full, task))}), "
                 "those within the tolerance of their reading: ")
        text += "; ".join(f"{s}: {', '.join(c) or 'none'}" for s, c in fits.items()) + ". "
        if all(len(c) < len(_readings(full, task)) for c in fits.values()):
            text += "No single statistic reproduces every reading together."
    return [text]


def _p(probability: float) -> str:
    text = probability_text(probability)
    return f"P {text}" if text.startswith("<") else f"P = {text}"


def _readings(full: dict, task: str) -> list[str]:
    return [c for c in ("rnn", "rcn", "gru", "lstm", "mlp", "scn") if (task, c) in full and c in PAPER[task]]


def _statistic_fits(full: dict, task: str) -> dict[str, list[str]]:
    """{statistic: the configurations of `task` whose value under it is within TOLERANCE of the paper's reading}."""
    configs = _readings(full, task)
    values = {c: statistics(final(full[(task, c)], "train")["last"]) for c in configs}
    return {s: [c for c in configs if 1 / TOLERANCE <= values[c][s] / PAPER[task][c] <= TOLERANCE]
            for s in STATISTICS}


def _open_text(by_protocol: dict, verdicts: list[dict]) -> str:
    planned = [(t, c) for t in TASKS for c in CONFIGS] + [(t, n) for n, (_, ts) in WALK.items() for t in ts]
    missing = [f"{t}-{c}" for t, c in planned if (t, c) not in by_protocol.get("full", {})]
    undecided = [f"{v['claim']} ({', '.join(t for t, o, _, _ in v['tasks'] if o == 'undecided')})"
                 for v in verdicts if any(o == "undecided" for _, o, _, _ in v["tasks"])]
    return (f"{len(missing)} cells are not yet run at full ({', '.join(missing) or 'none'}; see \"What remains\"); "
            f"undecided at full: {'; '.join(undecided) or 'nothing'}.")


def method_lines(by_protocol: dict[str, dict]) -> list[str]:
    presets = sorted({c["config"]["es"]["name"] for cells in by_protocol.values() for c in cells.values()
                      if isinstance(c["config"].get("es"), dict)})
    return ["## Method", "",
            "Made by `make reproduce-report` from the cells in `cells/` (each with its config.json, metrics.csv.gz "
            "and summary.csv; `make reproduce` runs them). ES: `es=paper` for the paper's cells; an ablation names "
            f"its own where it differs (presets run: {', '.join(presets) or 'none yet'}); physics: as each cell's "
            "config.json says. **Final reward**: the paper's \"average of 5 median trials from 10\", the mean of "
            "the middle ceil(n/2) of each trial's last value (the 3rd to 7th of 10: section \"Which five of ten\"; "
            "3 of 5 at protocol=quick, 2 of 3 for Humanoid-v4 there), with a bootstrap 95% interval over trials. "
            "**train** is the quantity the original code plotted (moving average of training-episode returns); "
            "**eval** is the unperturbed policy's return; **train (original)** is the train quantity as the "
            "original computed it, over every trial (not the median ones), each trial read at the same timesteps "
            "(the last generation at or before the timesteps every trial reached, within a generation of them); "
            "**eval distance** is how far forward (m) each trial's last evaluation episode went, the lowest and "
            "highest of the trials: it tells a gait from a stand, since Walker2d-v4, Hopper-v4 and Humanoid-v4 pay "
            "a bonus for every step the body stays up (a 1000-step Walker2d-v4 or Hopper-v4 episode that goes "
            "nowhere earns about 1000). A quick cell (1M timesteps) is not comparable with the paper's 10M "
            "readings: it has no ratio.", "", policies_text(by_protocol), "", *merged_text(by_protocol)]


def merged_text(by_protocol: dict[str, dict]) -> list[str]:
    """Which cells keep their early generations merged in blocks (kept.py), if any."""
    merged = [f"{c['name']} ({p})" for p, cells in by_protocol.items() for c in cells.values() if c.get("merged")]
    return [f"**Rows merged**: {', '.join(merged)} ran more than {kept.ROWS_PER_TRIAL:,} generations a trial; "
            f"each trial's rows but its last {kept.RAW_TAIL} are kept merged in blocks of consecutive generations "
            "(kept.py), so every final value is exact and a curve's earlier points are block means.", ""] \
        if merged else []


def policies_text(by_protocol: dict[str, dict]) -> str:
    """Which cells keep their trials' policies (best/ and the last checkpoint, copied when a cell finishes)."""
    keeping = [f"{c['name']} ({p})" for p, cells in by_protocol.items() for c in cells.values() if c["policies"]]
    return ("**Policies**: the cells that keep each trial's best and last policy, to evaluate, plot or perturb "
            "(`python -m rcnjax.eval run=experiments/reproduce/cells/PROTOCOL/CELL trial=N`, `python -m rcnjax.plot "
            f"rhythm run=...`): {', '.join(keeping) or 'none yet'}. The cells finished before policies were kept "
            "(2026-12-23) have none: their run folders were on machines that are gone.")


def table_lines(by_protocol: dict[str, dict], finals: dict[str, dict]) -> list[str]:
    lines = ["| task | config | protocol | physics | timesteps | train [95%] | eval [95%] | eval distance (m) | "
             "train (original) | paper (10M) | ours / paper [95%] |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for task in TASKS:
        for config in CONFIGS:
            paper = PAPER[task].get(config)
            paper_text = "-" if paper is None else f"{paper}"
            ran = [p for p in PROTOCOLS if (task, config) in by_protocol.get(p, {})]
            if not ran:
                lines.append(f"| {task} | {config} | not yet run | | | | | | | {paper_text} | |")
            for protocol in ran:
                cell, train = by_protocol[protocol][(task, config)], finals[protocol][(task, config)]
                ratio = ratio_text(agreement(train, paper)) if paper is not None and protocol == "full" else "-"
                lines.append(f"| {task} | {config} | {protocol} ({train['trials']} trials) | "
                             f"{cell['config']['physics']} | {train['timesteps']:,} | {with_interval(train)} | "
                             f"{with_interval(final(cell, 'eval'))} | {_distances(cell)} | "
                             f"{original_final(cell)[0]:.0f} | {paper_text} | {ratio} |")
    return lines + [""]


def claims_lines(finals: dict[str, dict]) -> list[str]:
    lines = ["## The paper's claims (on the train quantity, within each task, at one protocol)", "",
             "Each comparison carries the probability that its order holds: each cell's trials resampled with "
             "replacement (2000 draws; the seed of a cell's draws is the CRC-32 of its name, so the report is the "
             "same at every run), the final reward recomputed per draw and the claim's order tested draw by draw. "
             f"A comparison **holds** at a probability of {HOLDS} or more, **fails** at {FAILS} or less and is "
             "**undecided** between; a claim holds at a protocol where every task run holds, fails where one "
             "fails. The protocols are judged apart: a quick cell (1M timesteps) says how the configurations "
             "stand early in training, not at the paper's 10M.", ""]
    for v in judge(finals):
        where = f" (protocol={v['protocol']})" if v["protocol"] else ""
        lines.append(f"- **{v['claim']}**{where}: {v['status']}.")
        for task, outcome, probability, numbers in v["tasks"]:
            lines.append(f"  - {task}: {outcome}, P = {probability:.2f} ({numbers})")
    return lines + [""]


def agreement_lines(full_finals: dict) -> list[str]:
    lines = ["## Ours against the paper", "",
             "Each cell at the full protocol against the original code's reading at 10M (train quantity), as the "
             "ratio ours / paper: its interval is our bootstrap 95% interval over the reading give or take its "
             f"reading error ({READING_ERROR:.0%}). **Agrees**: the interval lies inside [{1 / TOLERANCE:.2f}, "
             f"{TOLERANCE:.2f}]. The paper's own figures differ by about 8% between repetitions of a cell "
             "(Humanoid's RCN-32 reads 510 in Figure 3 and 550 in Figure 4) and a reading by about 3%: twice "
             f"that, rounded up, is {TOLERANCE - 1:.0%}. **Ours lower** / **ours higher**: the interval lies "
             "wholly below / above that band. **Undecided**: it crosses the band's edge, so the trials do not say "
             "(a reading inside a wide interval is not agreement).", ""]
    rows = agreements(full_finals)
    lines += [f"- {r['cell']}: {r['verdict']}, {ratio_text(r)} (ours {with_interval(r['ours'])}, paper "
              f"{r['paper']}; our trials' last values: {', '.join(f'{x:.0f}' for x in r['ours']['last'])})"
              for r in rows] or ["- no cell has run at the full protocol yet"]
    return lines + [""]


def statistic_lines(by_protocol: dict[str, dict], finals: dict[str, dict]) -> list[str]:
    """Which five of ten: the lower middle beside the upper, and every verdict that the choice changes."""
    upper = {p: {k: final(c, "train", upper=True) for k, c in cells.items()} for p, cells in by_protocol.items()}
    lines = ["## Which five of ten", "",
             "\"Average of 5 median trials from 10\" has no centre: of 10 sorted trials, the 3rd to 7th and the "
             "4th to 8th are equally central. This report averages the lower middle (the 3rd to 7th; for 3 "
             "trials the lower 2), the one rcnjax's `median_trials_mean` has used since 3539237, a day before the "
             "first full cell ran, so the choice was not made after seeing the results. The upper middle is "
             "computed beside it; the verdicts it changes:", ""]
    changed = []
    for lower_v, upper_v in zip(judge(finals), judge(upper, upper=True)):
        for (task, a, pa, _), (_, b, pb, _) in zip(lower_v["tasks"], upper_v["tasks"]):
            if a != b:
                changed.append(f"- {lower_v['claim']} (protocol={lower_v['protocol']}), {task}: {a} (P = {pa:.2f}) "
                               f"with the lower middle, {b} (P = {pb:.2f}) with the upper")
    low_rows, up_rows = agreements(finals.get("full", {})), {r["cell"]: r for r in agreements(upper.get("full", {}))}
    for row in low_rows:
        other = up_rows[row["cell"]]
        if other["verdict"] != row["verdict"]:
            changed.append(f"- {row['cell']} against the paper: {row['verdict']} {ratio_text(row)} with the lower "
                           f"middle ({row['ours']['value']:.0f}), {other['verdict']} {ratio_text(other)} with the "
                           f"upper ({other['ours']['value']:.0f})")
    lines += changed or ["- none"]
    lines += ["", "Both, per cell at the full protocol (train quantity):", "",
              "| cell | 3rd to 7th (this report) | 4th to 8th |", "|---|---|---|"]
    for key, result in sorted(finals.get("full", {}).items(), key=lambda kv: (TASKS.index(kv[0][0]), kv[0][1])):
        lines.append(f"| {key[0]}-{key[1]} | {with_interval(result)} | {with_interval(upper['full'][key])} |")
    return lines + [""]


def selection_lines(full: dict) -> list[str]:
    """Run selection: per full cell with a reading, other statistics of its trials and the probability that a
    hand-picked run reaches the reading."""
    lines = ["## Run selection", "",
             "Could picking runs explain a difference? Per cell at the full protocol (train quantity, each trial's "
             "last value): the best trial, the mean of the top three, the paper's statistic, the mean over "
             "trials, how many trials reach the paper's reading, and the probability that runs drawn like ours "
             "reach it (the trials resampled with replacement, 100,000 draws of n, the cell's trials, seeded by the "
             "cell's name): the best of n, the mean of the best half of n (5 of 10), and the paper's statistic of "
             "n.", "",
             "| cell | paper | " + " | ".join(STATISTICS) + " | trials reaching it | P(best of n) | "
             "P(best half) | P(paper's statistic) |", "|---" * (len(STATISTICS) + 6) + "|"]
    for (task, config), cell in sorted(full.items(), key=lambda kv: (TASKS.index(kv[0][0]), kv[0][1])):
        standard = ABLATIONS[config][1] if config in ABLATIONS else config
        paper = PAPER[task].get(standard)
        if paper is None:
            continue
        last = final(cell, "train")["last"]
        values, p = statistics(last), reach_probabilities(last, paper, f"{task}-{config}")
        lines.append(f"| {task}-{config} | {paper} | " + " | ".join(f"{values[s]:.0f}" for s in STATISTICS)
                     + f" | {sum(x >= paper for x in last)} of {len(last)} | {probability_text(p['best'])} | "
                     f"{probability_text(p['best half'])} | {probability_text(p['paper'])} |")
    for task in TASKS:
        fits = _statistic_fits(full, task) if _readings(full, task) else {}
        if fits:
            lines += ["", f"On {task}, the configurations whose value is within the tolerance of their reading, "
                          "under each statistic applied to every configuration: "
                      + "; ".join(f"{s}: {', '.join(c) or 'none'}" for s, c in fits.items()) + "."]
    return lines + [""]


MARKS = (1_000_000, 1_500_000, 2_000_000)
"""Where the authors' code (2M timesteps, as their README runs it) and the cells are compared."""
ORIGINAL_COMMAND = ("python experiments/reproduce/original/run.py checkout=PATH trials=10 timesteps=2000000 jobs=2 "
                    "(PATH: git clone https://github.com/vliu15/rcn && git -C rcn checkout 933a7db)")


def original_sources(full: dict, original: dict) -> list[tuple[str, object]]:
    """(label, mark -> per-trial values) of the authors' code's streams and the HalfCheetah-v4 RCN-32 cells."""
    task = ABLATION_TASKS[0]
    sources = [(f"authors' code, {stream} noise", lambda mark, t=original[stream]: episodes_at(t, mark))
               for stream in ("shared", "own") if stream in original]
    return sources + [(f"rcnjax {task}-{name}", lambda mark, c=full[(task, name)]: members_at(c, mark))
                      for t, name in sorted(full) if t == task and name.startswith("rcn") and name != "rcn-bias"]


def original_lines(full: dict, original: dict) -> list[str]:
    """The authors' own program beside the cells: the same statistics and probabilities at MARKS."""
    task, paper = ABLATION_TASKS[0], PAPER[ABLATION_TASKS[0]]["rcn"]
    lines = ["### The authors' code beside the cells", "",
             f"The authors' program (github.com/vliu15/rcn at 933a7db, unchanged; `original/run.py` maps its old "
             f"`gym` calls onto Gymnasium's {task}) trains RCN-32 without biases (their Figure 3 configuration) "
             "to 2M timesteps, as their README runs it: each trial as the code runs them (`shared`: its "
             "`np.random.seed(0)` at import gives every trial one noise stream) and with a stream per trial "
             "(`own`); the env's first reset and their exploration are seeded by the trial. Per trial, the mean "
             f"return of the last {SELECTION_EPISODES} training episodes before each mark (theirs: every episode "
             "their `--collect_data` logs, the printed mean policy's included; the cells': their members' over "
             f"the last {SELECTION_EPISODES} / population generations), the same statistics as above and the "
             f"probability of reaching the paper's reading for RCN-32 ({paper}, read at 10M: at these marks it "
             f"asks whether a run is already there). Command: `{ORIGINAL_COMMAND}`.", ""]
    if not original:
        return lines + ["Not run yet (no `original/trials.csv.gz`).", ""]
    lines += ["| source | timesteps | trials | " + " | ".join(STATISTICS) + " | P(best of n) | P(best half) | "
              "P(paper's statistic) |", "|---" * (len(STATISTICS) + 6) + "|"]
    for mark in MARKS:
        for label, values_at in original_sources(full, original):
            values = values_at(mark)
            if not values:
                continue
            stats, p = statistics(values), reach_probabilities(values, paper, f"{label}-{mark}")
            lines.append(f"| {label} | {mark / 1e6:g}M | {len(values)} | "
                         + " | ".join(f"{stats[s]:.0f}" for s in STATISTICS)
                         + f" | {probability_text(p['best'])} | {probability_text(p['best half'])} | "
                         f"{probability_text(p['paper'])} |")
    return lines + [""]


def _original_conclusion(full: dict, original: dict) -> list[str]:
    if not original:
        return []
    mark, statistic = MARKS[-1], STATISTICS[2]
    values = {label: v for label, values_at in original_sources(full, original) if (v := values_at(mark))}
    parts = [f"{label} {statistics(v)[statistic]:.0f} (best trial {max(v):.0f}, {len(v)} trials)"
             for label, v in values.items()]
    text = (f"- **The authors' own code** on {ABLATION_TASKS[0]} (RCN-32 without biases, unchanged, through a gym "
            f"adapter), at {mark / 1e6:g}M timesteps, the paper's statistic of the trials' last "
            f"{SELECTION_EPISODES} training episodes: " + "; ".join(parts) + ".")
    ours = values.get(f"rcnjax {ABLATION_TASKS[0]}-rcn")
    for stream in ("shared", "own"):
        theirs = values.get(f"authors' code, {stream} noise")
        if ours and theirs:
            p = order_probability({"rcnjax": {"last": ours}, "authors": {"last": theirs}},
                                  lambda d: d["rcnjax"] > d["authors"], f"{mark}-{stream}")
            ratio = statistics(ours)[statistic] / statistics(theirs)[statistic]
            text += (f" The rcn cell against the authors' code with {stream} noise: ratio {ratio:.2f}, "
                     f"P(the cell higher) = {p:.2f} ({verdict(p)}).")
    return [text + " Section \"The authors' code beside the cells\"."]


def ablation_lines(cells: dict) -> list[str]:
    """report.md's section on the ablations: each beside its standard cell and the paper's reading, then what
    they show, from the cells at the full protocol {(task, config): cell}."""
    lines = ["## What explains the differences: the original code's behaviours as options", "",
             "Each ablation restores behaviours of the original code (vliu15/rcn at 933a7db, the code behind the "
             "plots) that `es=paper` leaves out, on the task whose headline we do not reproduce; it is compared "
             "with its standard cell (`es=paper`) and the paper's reading.", "",
             "| cell | restores | train [95%] | eval [95%] | train (original) | standard cell: train [95%] | "
             "its eval [95%] | its train (original) | paper (10M) |", "|---|---|---|---|---|---|---|---|---|"]
    finals = {}
    for task in ABLATION_TASKS:
        for ablation, (_, standard) in ABLATIONS.items():
            paper = PAPER[task].get(standard, "-")
            base = cells.get((task, standard))
            base_text = ("not yet run | | " if base is None else
                         f"{with_interval(final(base, 'train'))} | {with_interval(final(base, 'eval'))} | "
                         f"{original_final(base)[0]:.0f}")
            cell = cells.get((task, ablation))
            if cell is None:
                lines.append(f"| {task}-{ablation} | {RESTORES[ablation]} | not yet run | | | {base_text} | {paper} |")
                continue
            finals[ablation] = final(cell, "train")
            lines.append(f"| {task}-{ablation} | {RESTORES[ablation]} | {with_interval(finals[ablation])} | "
                         f"{with_interval(final(cell, 'eval'))} | {original_final(cell)[0]:.0f} | {base_text} | "
                         f"{paper} |")
        standard = {c: final(cells[(task, c)], "train") for c in CONFIGS if (task, c) in cells}
        lines += ["", f"What they show on {task} (train quantity, at the full protocol; P: the bootstrap "
                      "probability of the order, as for the claims):", ""]
        lines += _findings(task, finals, standard)
    return lines + [""]


def _findings(task: str, ablations: dict, standard: dict) -> list[str]:
    def compare(a_name, a, b_name, b, relation=">"):
        if a is None or b is None:
            return f"{a_name} against {b_name}: not yet run"
        test = CHECKS[1][1] if relation == ">" else (lambda r: r["rcn"] < r["rnn"])
        p = order_probability({"rcn": a, "rnn": b}, test, f"{task}-{a_name}-{b_name}")
        return f"{a_name} {with_interval(a)} {relation} {b_name} {with_interval(b)}: {verdict(p)}, P = {p:.2f}"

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
            row = agreement(result, paper)
            out.append(f"  - {name} {with_interval(result)} against the paper's {paper}: {row['verdict']}, "
                       f"{ratio_text(row)}")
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


def _spread(result: dict) -> str:
    q25, q75 = np.percentile(result["last"], [25, 75])
    return f"interquartile range of the trials' last values {q75 - q25:.0f} ({q25:.0f} to {q75:.0f})"


def walk_lines(by_protocol: dict[str, dict]) -> list[str]:
    """report.md's section on the alive-shift pair: each beside the es=paper cell of its architecture."""
    lines = ["## Can the paper's ES walk? (es=paper with es.alive_shift=1, beside the protocol)", "",
             "Under es=paper the alive-bonus tasks mostly stand (Walker2d-v4 and Hopper-v4 pay 1 per step the body "
             "stays up). These cells subtract that bonus from the fitness (`es.alive_shift=1`, as ARS does), "
             "leaving es=paper otherwise as it is; they are not the paper's and are not judged against it. Eval "
             "distance and steps: the lowest and highest forward distance and length of the trials' last evaluation "
             f"episodes (1000 steps: the body stayed up to the end); past {GAIT_METRES:.0f} m: the trials whose last "
             f"evaluation went further forward ({GAIT_METRES:.0f} m in Walker2d-v4's 8 s episode is a slow shuffle, "
             "not yet a walk).", "",
             "| cell | protocol | train [95%] | eval [95%] | eval distance (m) | eval steps | "
             f"past {GAIT_METRES:.0f} m | es=paper cell: eval [95%] | its eval distance (m) | its eval steps |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, (overrides, tasks) in WALK.items():
        base_config = overrides["arch"]
        for task in tasks:
            ran = [p for p in PROTOCOLS if (task, name) in by_protocol.get(p, {})]
            if not ran:
                lines.append(f"| {task}-{name} | not yet run | | | | | | | | |")
            for protocol in ran:
                cell, base = by_protocol[protocol][(task, name)], by_protocol[protocol].get((task, base_config))
                base_text = (f"{with_interval(final(base, 'eval'))} | {_distances(base, 2)} | {_lengths(base)}" if base
                             else "not yet run | | ")
                lines.append(f"| {task}-{name} | {protocol} | {with_interval(final(cell, 'train'))} | "
                             f"{with_interval(final(cell, 'eval'))} | {_distances(cell, 2)} | {_lengths(cell)} | "
                             f"{_going(cell)} | {base_text} |")
    return lines + [""]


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
                    lines.append(f"| {task} | {where} | {config} | {with_interval(final(cell, 'train'))} | "
                                 f"{with_interval(final(cell, 'eval'))} |")
    return lines + [""]


def remaining(by_protocol: dict[str, dict], parked: dict[str, dict] | None = None) -> list[dict]:
    """Each planned cell (the ablations, the standard cells, the alive-shift pair) not yet run at the full
    protocol, with its estimated hours there: the full protocol's timesteps (less what a parked cell has run,
    `parked_progress`) over a measured rate (the median generation's env steps/s, so pauses do not count). The
    rate is a full cell's: the parked cell's own, else the mean of its task's full cells; where its task has none,
    a quick cell's (its own, else its task's mean) times how much slower the full cells ran than their quick
    cells (the median ratio over the cells run at both; quick cells ran alone more often), else HalfCheetah-v4's
    full cells scaled by the C engine's speed on the task (`C_BOUND`). None where nothing was measured yet."""
    trials, timesteps = PROTOCOLS["full"]
    full, quick = by_protocol.get("full", {}), by_protocol.get("quick", {})
    rate = lambda cells, task: [c["rate"] for (t, _), c in cells.items() if t == task and c.get("rate")]
    both = [full[k]["rate"] / quick[k]["rate"] for k in full if k in quick and full[k].get("rate")
            and quick[k].get("rate")]
    slowdown = float(np.median(both)) if both else 1.0
    planned = ([(t, a) for t in ABLATION_TASKS for a in ABLATIONS] + [(t, c) for t in TASKS for c in CONFIGS]
               + [(t, n) for n, (_, ts) in WALK.items() for t in ts])
    out = []
    for task, config in planned:
        if (task, config) in full:
            continue
        progress = (parked or {}).get(f"{task}-{config}", {})
        done = progress.get("done", 0)
        if progress.get("rate"):
            speed, source = progress["rate"], f"this cell (parked at full, {done / (trials * timesteps):.0%} run)"
        elif rate(full, task):
            speed, source = float(np.mean(rate(full, task))), f"{task}'s full cells"
        elif quick.get((task, config), {}).get("rate") or rate(quick, task):
            own = quick.get((task, config), {}).get("rate")
            base, what = (own, "this cell's quick rate") if own else (float(np.mean(rate(quick, task))),
                                                                      f"{task}'s quick cells")
            speed, source = base * slowdown, f"{what} x {slowdown:.2f} (full against quick)"
        elif rate(full, "HalfCheetah-v4"):
            scale = C_BOUND[task] / C_BOUND["HalfCheetah-v4"]
            speed = float(np.mean(rate(full, "HalfCheetah-v4"))) * scale
            source = f"HalfCheetah-v4's full cells x C speed {scale:.2f}"
        else:
            speed, source = None, "nothing measured yet"
        out.append({"cell": f"{task}-{config}", "rate": speed, "source": source,
                    "hours": (trials * timesteps - done) / speed / 3600 if speed else None})
    return out


def _remaining_lines(by_protocol: dict, parked: dict[str, dict] | None) -> list[str]:
    todo = remaining(by_protocol, parked)
    if not todo:
        return []
    hours = sum(row["hours"] or 0.0 for row in todo)
    lines = ["## What remains", "",
             "`make reproduce PROTOCOL=full JOBS=2` runs every cell at the full protocol in the campaign's order "
             "(manifest.py: Walker2d-v4, Hopper-v4, the alive-shift pair, Humanoid-v4; finished cells are "
             "skipped, an interrupted one resumes from its checkpoint or its parked archive). "
             f"{len(todo)} cell(s) are not yet run at it: about {hours:.0f} cell-hours, {hours / 2:.0f} hours on "
             "this machine with two cells at once (JOBS=2), each from a full cell's measured median generation "
             "rate (see `remaining` in report.py; a rate is as measured, on the one core its cell had, on the "
             "machines of the sessions that ran it, which differed):", "",
             "| cell | env steps/s | measured from | hours left at full |", "|---|---|---|---|"]
    for row in todo:
        rate = f"{row['rate']:,.0f}" if row["rate"] else "-"
        time_text = f"{row['hours']:.1f}" if row["hours"] else "-"
        lines.append(f"| {row['cell']} | {rate} | {row['source']} | {time_text} |")
    lines += ["", "On one GPU: not measured (no GPU was lent to the sessions that ran this). There the cells would "
              "run on MJX (`python experiments/reproduce/run.py protocol=full physics=mjx`), which has no PGS "
              "solver: Humanoid-v4 would step with Newton instead, not Gymnasium's model.", ""]
    return lines


def report(by_protocol: dict[str, dict], parked: dict[str, dict] | None = None) -> str:
    """report.md's text, from the finished cells at each protocol ({protocol: `load_cells(root, protocol)`}) and
    the parked full cells' progress (`parked_progress`)."""
    finals = {p: {k: final(c, "train") for k, c in cells.items()} for p, cells in by_protocol.items()}
    lines = ["# The paper reproduced: Figures 3 to 5 on Gymnasium's v4 tasks", ""]
    original = original_trials()  # the authors' code's rows, read once
    lines += conclusions(by_protocol, finals, original)
    lines += method_lines(by_protocol) + table_lines(by_protocol, finals)
    lines += claims_lines(finals) + agreement_lines(finals.get("full", {}))
    lines += statistic_lines(by_protocol, finals) + selection_lines(by_protocol.get("full", {}))
    lines += original_lines(by_protocol.get("full", {}), original)
    names = [f"`figure{n}_{q}{s}.png`" for s in ("", "_quick") for n in FIGURES for q in ("train", "eval")]
    lines += ["## Figures", "", "Full protocol (the paper's readings drawn as diamonds at 10M on the train "
              "figures): " + ", ".join(names[:6]) + "; quick protocol (1M, apart): " + ", ".join(names[6:]) + ". "
              "Each line is the mean of the median trials, its band the trials' interquartile range.", ""]
    lines += ablation_lines(by_protocol.get("full", {}))
    lines += walk_lines(by_protocol) + future_work_lines(by_protocol)
    return "\n".join(lines + _remaining_lines(by_protocol, parked))


def main() -> int:
    by_protocol = {p: load_cells(HERE / "cells", p) for p in PROTOCOLS}
    draw_all(by_protocol, PAPER, HERE)
    (HERE / "report.md").write_text(report(by_protocol, parked_progress(HERE / "parked" / "full")))
    print(f"report: {sum(len(c) for c in by_protocol.values())} finished cell(s); wrote {HERE / 'report.md'} and "
          "figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
