"""`make trials-demo`: hopper RCN, trials=10 at 1M timesteps each in one program, against single runs.

Runs `python -m rcnjax.train env=hopper arch=rcn trials=10 timesteps=1000000`, then the single runs of seeds
0 and 1 (the first two trials), then the trials again as one process per core (procs=N), and writes
experiments/trials/trials.json (wall times, compile times, and whether trials 0 and 1 equal their single runs),
the per-trial metrics, summary.csv and the curves PNG.
"""

import json
import pathlib
import shutil
import subprocess
import sys

from rcnjax import campaign
from rcnjax.procs import cores
from rcnjax.algos.es import WALL_CLOCK_COLUMNS
from rcnjax.run_folder import RunFolder

OUT = pathlib.Path("experiments/trials")
RUNS = pathlib.Path("runs/trials-demo")
TIMESTEPS = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
BASE = ["env=hopper", "arch=rcn", f"timesteps={TIMESTEPS}"]
IGNORED = (*WALL_CLOCK_COLUMNS, "trial")


def run(args, run_dir):
    """(wall seconds, compile seconds, the run's last line) of a fresh run of `args`."""
    done = campaign.train(args, run_dir, reuse=False)
    if done.status:
        sys.exit(done.stderr[-2000:])
    return done.wall_seconds, done.compile_seconds, done.stdout.strip().splitlines()[-1]


def rows(run_dir, trial=None):
    return [{k: v for k, v in r.items() if k not in IGNORED} for r in RunFolder(run_dir).raw_rows()
            if trial is None or int(r["trial"]) == trial]


def close(a, b, rtol=1e-3):
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        for k in x:
            if x[k] != y[k] and not (x[k] and y[k] and abs(float(x[k]) - float(y[k])) <= rtol * max(1.0, abs(float(y[k])))):
                return False
    return True


def alive_steps(run_dir):
    """Alive env steps of every trial (each trial's last timesteps), summed."""
    last = {r["trial"]: int(r["timesteps"]) for r in RunFolder(run_dir).raw_rows()}
    return sum(last.values())


def main():
    shutil.rmtree(RUNS, ignore_errors=True)
    OUT.mkdir(parents=True, exist_ok=True)
    together_wall, together_compile, together_done = run([*BASE, "trials=10"], RUNS / "trials10")
    singles = {}
    for seed in (0, 1):
        singles[seed] = run([*BASE, f"seed={seed}"], RUNS / f"single-s{seed}")
    single_walls = [w for w, _, _ in singles.values()]
    report = {
        "command": f"python -m rcnjax.train env=hopper arch=rcn trials=10 timesteps={TIMESTEPS}",
        "trials10_wall_seconds": together_wall, "trials10_compile_seconds": together_compile,
        "trials10_done": together_done,
        "single_run_wall_seconds": single_walls, "single_run_compile_seconds": [c for _, c, _ in singles.values()],
        "ten_sequential_runs_estimate_seconds": 10 * sum(single_walls) / len(single_walls),
        "trial_equals_single_run": {seed: close(rows(RUNS / "trials10", seed), rows(RUNS / f"single-s{seed}"))
                                    for seed in singles},
    }
    report["speedup_vs_sequential_estimate"] = report["ten_sequential_runs_estimate_seconds"] / together_wall
    # The C bound of the same model at the same solver settings (physics=c keeps brax hopper's own, 4 and 50).
    from rcnjax.timing import c_bound as measure_c_bound

    bound = measure_c_bound("hopper", 256, 1000, solver=(4, 50))["steps_per_second"]
    steps = alive_steps(RUNS / "trials10")
    report.update({"trials10_alive_steps": steps, "c_bound_steps_per_second": bound,
                   "trials10_alive_steps_per_second": steps / (together_wall - together_compile)})
    report["alive_rate_over_c_bound"] = report["trials10_alive_steps_per_second"] / bound
    # The same trials as one process per core (procs=N), past Python's lock on the C stepping.
    procs = len(cores())
    wall, compile_seconds, done = run([*BASE, "trials=10", f"procs={procs}"], RUNS / "trials10-procs")
    steps = alive_steps(RUNS / "trials10-procs")
    report.update({f"trials10_procs{procs}_wall_seconds": wall, f"trials10_procs{procs}_done": done,
                   f"trials10_procs{procs}_alive_rate_over_c_bound": steps / (wall - compile_seconds) / bound,
                   f"trials10_procs{procs}_speedup_vs_sequential_estimate":
                       report["ten_sequential_runs_estimate_seconds"] / wall})
    for name in ("metrics.csv", "summary.csv"):
        shutil.copy(RUNS / "trials10" / name, OUT / f"hopper_rcn_trials10.{name}")
    subprocess.run([sys.executable, "-m", "rcnjax.plot", str(RUNS / "trials10"), f"out={OUT / 'hopper_rcn_trials10.png'}"],
                   check=True)
    (OUT / "trials.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
