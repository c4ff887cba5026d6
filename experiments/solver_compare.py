"""`make solver-compare`: does the fast MJX solver setting (1 iteration, 4 line-search steps) change what ES learns?

Each arm trains RCN with the default ES on seeds 0..N-1 (one `trials=N` run) at the same budget:
  mjx-tuned    MJX with the registry's solver for the task, (1, 4): what rcnjax runs by default;
  c-default    MuJoCo's C engine with brax's model solver, (4, 50): the accurate physics, fast on a CPU;
  mjx-default  MJX with (4, 50): brax's own setting, at the smaller budget a CPU can afford (hopper only).
Then every trial's best policy is evaluated (10 deterministic episodes, seed 0) on each arm's physics, so a policy
that only works on the physics it trained with would show. A finished arm (its run folder has summary.csv) is
reused and an interrupted one resumed; delete runs/solver to start over. Writes experiments/solver/compare.{json,md}, the curves PNG and each
arm's metrics and summary CSVs.
"""

import json
import pathlib
import shutil
import subprocess
import sys

from rcnjax import campaign
from rcnjax.run_folder import RunFolder

OUT = pathlib.Path("experiments/solver")
RUNS = pathlib.Path("runs/solver")
DEFAULT_SOLVER = {"solver.iterations": 4, "solver.ls_iterations": 50}
TUNED_SOLVER = {"solver.iterations": 1, "solver.ls_iterations": 4}  # the registry's setting for both envs
PHYSICS = {"mjx-tuned": {"physics": "mjx", **TUNED_SOLVER}, "c-default": {"physics": "c", **DEFAULT_SOLVER},
           "mjx-default": {"physics": "mjx", **DEFAULT_SOLVER}}
# (env, arm, trials, timesteps); mjx-default hopper ran about 350 alive env steps/s here, so 300k for 2 seeds.
ARMS = [
    ("hopper", "mjx-tuned", 3, 1_000_000),
    ("hopper", "c-default", 3, 1_000_000),
    ("hopper", "mjx-default", 2, 300_000),
    ("halfcheetah", "mjx-tuned", 3, 1_000_000),
    ("halfcheetah", "c-default", 3, 1_000_000),
]
EVAL_ON = {"hopper": ("mjx-tuned", "c-default", "mjx-default"), "halfcheetah": ("mjx-tuned", "c-default")}
EPISODES = 10
COMMON = {env: min(t for e, _, _, t in ARMS if e == env) for env, _, _, _ in ARMS}
"""The budget every arm of an env reached: their curves are compared there too."""


def words(overrides: dict) -> list[str]:
    return [f"{key}={value}" for key, value in overrides.items()]


def train(env: str, arm: str, trials: int, timesteps: int) -> dict:
    """Trains one arm (a finished folder is reused, an interrupted one resumed)."""
    run_dir = RUNS / f"{env}-{arm}"
    args = [f"env={env}", "arch=rcn", f"trials={trials}", f"timesteps={timesteps}", *words(PHYSICS[arm])]
    record = {"env": env, "arm": arm, "trials": trials, "timesteps": timesteps, "run_dir": str(run_dir),
              "command": " ".join(["python", *campaign.command(args, run_dir)[1:]])}
    done = campaign.train(args, run_dir)
    if done.status:
        sys.exit(done.stderr[-2000:])
    if done.reused:
        return {**record, "reused": True}
    return {**record, "wall_seconds": done.wall_seconds, "done": done.stdout.strip().splitlines()[-1]}


def last_evals(run_dir: pathlib.Path, budget: int) -> dict[int, float]:
    """Each trial's last eval_return at or before `budget` timesteps."""
    last = {}
    for row in RunFolder(run_dir).rows():
        if row["eval_return"] is not None and row["timesteps"] <= budget:
            last[row["trial"]] = row["eval_return"]
    return last


def main():
    from rcnjax.eval import evaluate

    OUT.mkdir(parents=True, exist_ok=True)
    runs = [train(*arm) for arm in ARMS]
    for run in runs:
        run_dir = pathlib.Path(run["run_dir"])
        run["final_eval_return"] = last_evals(run_dir, 10**12)
        run["eval_return_at_common_budget"] = last_evals(run_dir, COMMON[run["env"]])
        run["best_policy_return"] = {}
        for physics in EVAL_ON[run["env"]]:
            returns = [evaluate(run_dir, EPISODES, "best", 0, trial, PHYSICS[physics])[3]["return_mean"]
                       for trial in range(run["trials"])]
            run["best_policy_return"][physics] = returns
            print(run["env"], run["arm"], "best policies on", physics, [round(r, 1) for r in returns], flush=True)
        for name in ("metrics.csv", "summary.csv"):
            shutil.copy(run_dir / name, OUT / f"{run['env']}-{run['arm']}.{name}")
    subprocess.run([sys.executable, "-m", "rcnjax.plot", *(run["run_dir"] for run in runs),
                    f"out={OUT / 'curves.png'}"], check=True)
    (OUT / "compare.json").write_text(json.dumps({"episodes": EPISODES, "runs": runs}, indent=2) + "\n")
    lines = ["| env | trained on | seeds | timesteps | last eval_return per seed | eval_return per seed at the "
             "common budget | best policy on " + " / ".join(PHYSICS) + " (mean over seeds) |",
             "|---|---|---|---|---|---|---|"]
    per_seed = lambda returns: ", ".join(f"{returns[t]:.0f}" for t in sorted(returns))
    for run in runs:
        on = [f"{sum(r) / len(r):.0f}" if (r := run["best_policy_return"].get(p)) else "-" for p in PHYSICS]
        lines.append(f"| {run['env']} | {run['arm']} | {run['trials']} | {run['timesteps']:,} | "
                     f"{per_seed(run['final_eval_return'])} | {per_seed(run['eval_return_at_common_budget'])} "
                     f"({COMMON[run['env']]:,}) | {' / '.join(on)} |")
    (OUT / "compare.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
