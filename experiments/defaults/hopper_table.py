"""Per-trial evaluation return and forward distance at 3M timesteps and at the end, from a run's metrics.csv."""
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
for t in sorted({r["trial"] for r in rows}, key=int):
    r = [x for x in rows if x["trial"] == t and x["eval_return"]]
    at3 = next(x for x in r if int(x["timesteps"]) >= 3_000_000)
    last = r[-1]
    print(f"| {t} | {int(at3['timesteps']):,} | {float(at3['eval_return']):.1f} | {float(at3['eval_distance']):.2f} | "
          f"{int(last['timesteps']):,} | {float(last['eval_return']):.1f} | {float(last['eval_distance']):.2f} |")
