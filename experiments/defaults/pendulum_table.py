"""Per-trial best and last evaluation return, and the first timestep at which it reached 950, of run metrics.

`python experiments/defaults/pendulum_table.py FILE.metrics.csv ...` (a file, or a run folder)."""

import csv
import sys

for run in sys.argv[1:]:
    rows = list(csv.DictReader(open(run if run.endswith(".csv") else f"{run}/metrics.csv")))
    cells = []
    for trial in sorted({r["trial"] for r in rows}, key=int):
        evaluated = [r for r in rows if r["trial"] == trial and r["eval_return"]]
        returns = [float(r["eval_return"]) for r in evaluated]
        first = next((int(r["timesteps"]) for r in evaluated if float(r["eval_return"]) >= 950), None)
        cells.append(f"{trial}: best {max(returns):.0f} last {returns[-1]:.0f} at 950 from "
                     f"{'never' if first is None else f'{first:,}'}")
    print(f"{run} | " + "; ".join(cells))
