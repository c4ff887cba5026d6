"""`make sweep-demo`: a sweep of es.sigma x 3 trials on HalfCheetah-v4 (RCN-32, 1M timesteps) as one program, against
the same points run one by one.

Runs `python -m rcnjax.train env=HalfCheetah-v4 arch=rcn trials=3 timesteps=1000000 sweep.es.sigma=...` (one process,
one compile), then each point as its own run (`es.sigma=V trials=3`, one process each), and writes
experiments/sweep/sweep.json (wall and compile seconds both ways, how many launches compiled rather than loaded
their program from the persistent compilation cache, and whether each point's trials
equal its single run's, rows within rtol 1e-3), the sweep's summary.csv and its plot (`python -m rcnjax.plot sweep`).
Finished runs are kept in runs/sweep-demo and reused, so a stopped demo continues: `python experiments/sweep_demo.py`.
"""

import json
import pathlib
import shutil
import subprocess
import sys

from rcnjax import campaign
from rcnjax.algos.es import WALL_CLOCK_COLUMNS
from rcnjax.run_folder import RunFolder

OUT = pathlib.Path("experiments/sweep")
RUNS = pathlib.Path("runs/sweep-demo")
SIGMAS = (0.005, 0.01, 0.02, 0.05)
TRIALS = 3
BASE = ["env=HalfCheetah-v4", "arch=rcn", f"trials={TRIALS}", "timesteps=1000000"]
IGNORED = (*WALL_CLOCK_COLUMNS, "trial", "es.sigma")


def run(words, run_dir) -> dict:
    """Trains (or resumes, or reuses) `words` into `run_dir`; its wall seconds (the loop's, over every launch)
    and compile seconds (its newest launch's)."""
    done = campaign.train(words, run_dir)
    if done.status:
        sys.exit(done.stderr[-2000:])
    rows, record = done.folder.raw_rows(), done.folder.compile_record()
    return {"command": "python -m rcnjax.train " + " ".join(words), "run_dir": str(run_dir),
            "loop_seconds": float(rows[-1]["wall_seconds"]), "compile_seconds": record["seconds"],
            "program_from_compilation_cache": record["cached"]}


def rows(run_dir, trials) -> list[dict]:
    return [{**{k: v for k, v in r.items() if k not in IGNORED}, "trial": int(r["trial"]) - trials[0]}
            for r in RunFolder(run_dir).raw_rows() if int(r["trial"]) in trials]


def close(a, b, rtol=1e-3) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        for k in x:
            if x[k] != y[k] and not (x[k] and y[k] and abs(float(x[k]) - float(y[k])) <= rtol * max(1.0, abs(float(y[k])))):
                return False
    return True


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    sweep = run([*BASE, f"sweep.es.sigma={','.join(map(str, SIGMAS))}"], RUNS / "sweep")
    singles = [run([*BASE, f"es.sigma={sigma}"], RUNS / f"sigma-{sigma}") for sigma in SIGMAS]
    total = lambda r: r["loop_seconds"] + r["compile_seconds"]
    report = {
        "sweep": sweep, "one_by_one": singles,
        "sweep_wall_seconds": total(sweep), "one_by_one_wall_seconds": sum(map(total, singles)),
        # each launch compiles its generation program once (tests/test_sweep.py counts it), unless the persistent
        # compilation cache holds it: the points' programs are the same program, their values being data
        "sweep_launches": 1, "one_by_one_launches": len(singles),
        "one_by_one_compiled": sum(not r["program_from_compilation_cache"] for r in singles),
        "point_equals_single_run": {
            str(sigma): close(rows(RUNS / "sweep", range(p * TRIALS, (p + 1) * TRIALS)),
                              rows(RUNS / f"sigma-{sigma}", range(TRIALS)))
            for p, sigma in enumerate(SIGMAS)},
    }
    report["one_by_one_over_sweep_wall"] = report["one_by_one_wall_seconds"] / report["sweep_wall_seconds"]
    shutil.copy(RUNS / "sweep" / "summary.csv", OUT / "HalfCheetah-v4_rcn_sigma.summary.csv")
    subprocess.run([sys.executable, "-m", "rcnjax.plot", "sweep", f"run={RUNS / 'sweep'}",
                    f"out={OUT / 'HalfCheetah-v4_rcn_sigma.png'}"], check=True)
    (OUT / "sweep.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
