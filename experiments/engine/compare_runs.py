"""`python experiments/engine/compare_runs.py BEFORE AFTER`: for each run folder in BEFORE, its metrics.csv against
the same-named folder's in AFTER: rows, columns, and the cells that differ (the wall-clock columns aside)."""
import csv, pathlib, sys
WALL = {"steps_per_second", "wall_seconds"}
a, b = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
for d in sorted(p.name for p in a.iterdir() if p.is_dir()):
    ra = list(csv.DictReader(open(a / d / "metrics.csv"))); rb = list(csv.DictReader(open(b / d / "metrics.csv")))
    same_cols = list(ra[0]) == list(rb[0])
    diff = [(i, k, x[k], y[k]) for i, (x, y) in enumerate(zip(ra, rb)) for k in x if k not in WALL and x[k] != y.get(k)]
    print(f"{d}: {len(ra)} vs {len(rb)} rows, columns {'identical' if same_cols else 'DIFFER'}, "
          f"{len(diff)} differing non-wall-clock cells" + (f" e.g. {diff[:2]}" if diff else ""))
