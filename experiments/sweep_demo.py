"""`make sweep-demo`: a sweep of es.sigma x 3 trials on HalfCheetah-v4 (RCN-32, 1M timesteps) as one program, against
the same points run one by one.

Runs `python -m rcnjax.train env=HalfCheetah-v4 arch=rcn trials=3 timesteps=1000000 sweep.es.sigma=...` (one process,
one compile), then each point as its own run (`es.sigma=V trials=3`, one process each), and writes
experiments/sweep/sweep.json (wall and compile seconds both ways, how many launches compiled rather than loaded
their program from the persistent compilation cache, and how each point's trials compare with its single run's:
the generations identical in every cell, the eval_return difference in the next, the final statistics), the
sweep's summary.csv and its plot (`python -m rcnjax.plot sweep`).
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
from rcnjax.trials import median_trials_mean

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


def compare(ours: list[dict], theirs: list[dict]) -> dict:
    """How a sweep point's rows compare with its single run's: the generations identical in every cell, the
    largest relative eval_return difference in the first generation that differs, and both final statistics."""
    at = lambda rs, g: [r for r in rs if int(r["generation"]) == g]
    identical = 0
    for g in sorted({int(r["generation"]) for r in theirs}):
        if at(ours, g) != at(theirs, g):
            break
        identical = g
    after = [(float(a["eval_return"]), float(b["eval_return"])) for a, b in zip(ours, theirs)
             if int(a["generation"]) == identical + 1 and a["eval_return"] and b["eval_return"]]
    final = lambda rs: median_trials_mean([float([r for r in rs if r["trial"] == t][-1]["eval_return"])
                                           for t in range(TRIALS)])
    return {"identical_generations": identical,
            "eval_return_relative_difference_next": max((abs(x - y) / max(abs(y), 1.0) for x, y in after),
                                                        default=None),
            "final_sweep": final(ours), "final_one_by_one": final(theirs)}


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
        "point_against_single_run": {
            str(sigma): compare(rows(RUNS / "sweep", range(p * TRIALS, (p + 1) * TRIALS)),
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
