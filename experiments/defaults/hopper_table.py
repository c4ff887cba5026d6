"""Per-trial evaluation return and forward distance at 3M timesteps and at the end, from a run's metrics
(`python experiments/defaults/hopper_table.py FILE.metrics.csv`: a file, or a run folder)."""

import sys

from rcnjax.run_folder import metrics_rows

rows = metrics_rows(sys.argv[1])
for t in sorted({r["trial"] for r in rows}):
    r = [x for x in rows if x["trial"] == t and x["eval_return"] is not None]
    at3 = next(x for x in r if x["timesteps"] >= 3_000_000)
    last = r[-1]
    print(f"| {t} | {at3['timesteps']:,} | {at3['eval_return']:.1f} | {at3['eval_distance']:.2f} | "
          f"{last['timesteps']:,} | {last['eval_return']:.1f} | {last['eval_distance']:.2f} |")
