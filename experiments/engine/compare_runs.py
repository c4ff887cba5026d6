"""`python experiments/engine/compare_runs.py BEFORE AFTER`: for each run folder in BEFORE, its metrics.csv against
the same-named folder's in AFTER: rows, columns, and the cells that differ (the wall-clock columns aside)."""

import pathlib
import sys

from rcnjax.algos.es import WALL_CLOCK_COLUMNS
from rcnjax.run_folder import RunFolder


def main(before: pathlib.Path, after: pathlib.Path) -> None:
    for name in sorted(p.name for p in before.iterdir() if p.is_dir()):
        ra, rb = RunFolder(before / name).raw_rows(), RunFolder(after / name).raw_rows()
        same_columns = list(ra[0]) == list(rb[0])
        diff = [(i, k, x[k], y.get(k)) for i, (x, y) in enumerate(zip(ra, rb)) for k in x
                if k not in WALL_CLOCK_COLUMNS and x[k] != y.get(k)]
        print(f"{name}: {len(ra)} vs {len(rb)} rows, columns {'identical' if same_columns else 'DIFFER'}, "
              f"{len(diff)} differing non-wall-clock cells" + (f" e.g. {diff[:2]}" if diff else ""))


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]))
