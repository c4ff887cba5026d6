"""Per-trial evaluation return, forward distance and episode length at a mark (3M timesteps unless given) and at
the end, from a run's metrics (`python experiments/defaults/trial_table.py FILE.metrics.csv [MARK]`: a file, or a
run folder)."""

import sys

from rcnjax.run_folder import metrics_rows

rows = metrics_rows(sys.argv[1])
mark = int(float(sys.argv[2])) if len(sys.argv) > 2 else 3_000_000
for t in sorted({r["trial"] for r in rows}):
    r = [x for x in rows if x["trial"] == t and x["eval_return"] is not None]
    cells = [f"{x['timesteps']:,} | {x['eval_return']:.1f} | {x['eval_distance']:.2f} | {x['eval_length']:.0f}"
             for x in (next(x for x in r if x["timesteps"] >= mark), r[-1])]
    print(f"| {t} | " + " | ".join(cells) + " |")
