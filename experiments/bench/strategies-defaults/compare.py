"""The strategies at their defaults before and after the starting std followed es.sigma (and the gradient
strategies stepped with es.optimizer): `python experiments/bench/strategies-defaults/compare.py` writes
compare.md beside it from ../strategies.json (before: 5 trials a cell) and strategies.json (after: 2 trials a
cell, each trial's last evaluation listed, since the median-trials mean of 2 trials is the lower one)."""

import json
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
TASKS = ("Swimmer-v4", "HalfCheetah-v4")
TARGET = {"Swimmer-v4": 250, "HalfCheetah-v4": 1000}
"""What the issue asks of every strategy at its defaults (RCN-32, 2M timesteps)."""


def main() -> None:
    before = {(r["task"], r["algo"]): r for r in json.loads((HERE.parent / "strategies.json").read_text())}
    after = {(r["task"], r["algo"]): r for r in json.loads((HERE / "strategies.json").read_text())}
    algos = [a for a in dict.fromkeys(a for _, a in before) if a not in ("openai", "paper")]
    lines = ["| algorithm | " + " | ".join(f"{t} before (5 trials) | {t} after: each trial" for t in TASKS) + " |",
             "|---" * (1 + 2 * len(TASKS)) + "|"]
    for algo in ["openai", "paper", *algos]:
        cells = []
        for task in TASKS:
            old, new = before.get((task, algo)), after.get((task, algo))
            cells.append(f"{old['final_return']:.0f}" if old else "not run")
            if new is None:
                cells.append("not run" if algo not in ("openai", "paper") else "(unchanged)")
            else:
                reached = sum(v >= TARGET[task] for v in new["trials"])
                cells.append(f"{', '.join(f'{v:.0f}' for v in sorted(new['trials']))} ({reached} of "
                             f"{len(new['trials'])} at {TARGET[task]}+)")
        lines.append(f"| {algo if algo in ('openai', 'paper') else 'evosax:' + algo} | " + " | ".join(cells) + " |")
    text = ("RCN-32, 2M timesteps, physics=c, each algorithm at its defaults; before: `make bench-strategies` "
            "(experiments/bench/strategies.md), after: `python benchmarks/strategies.py trials=2 "
            "out=experiments/bench/strategies-defaults cells=...` (the cells this machine had time for).\n\n"
            + "\n".join(lines) + "\n")
    (HERE / "compare.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
