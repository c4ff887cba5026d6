"""Per-trial best and last evaluation return, and the first timestep at which it reached 950, of run metrics.

`python experiments/defaults/pendulum_table.py FILE.metrics.csv ...` (a file, or a run folder)."""

import sys

from rcnjax.run_folder import metrics_rows

for run in sys.argv[1:]:
    rows = metrics_rows(run)
    cells = []
    for trial in sorted({r["trial"] for r in rows}):
        evaluated = [r for r in rows if r["trial"] == trial and r["eval_return"] is not None]
        returns = [r["eval_return"] for r in evaluated]
        first = next((r["timesteps"] for r in evaluated if r["eval_return"] >= 950), None)
        cells.append(f"{trial}: best {max(returns):.0f} last {returns[-1]:.0f} at 950 from "
                     f"{'never' if first is None else f'{first:,}'}")
    print(f"{run} | " + "; ".join(cells))
