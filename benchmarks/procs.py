"""`python benchmarks/procs.py [tasks=Hopper-v4,...] [population=256] [episode_length=1000] [generations=2]
[repeats=2] [out=experiments/bench/procs]`: physics=c trained as one process and as one process per core
(`procs=N`), beside MuJoCo's C bound and gymnasium's SyncVectorEnv, side by side in one run.

Each task trains an MLP-64 with full-length episodes (termination off, no evaluation episodes) for a few
generations through the command line, with procs=1 (one process, its C threads on every core) and with
procs=<cores>; a run's rate is its fastest generation after the first, in env steps/s (metrics.csv). The C bound
and gymnasium's rate are benchmarks/gym_tasks.py's (mujoco.rollout with one thread per core and random controls;
SyncVectorEnv, P=64, an MLP-64 in numpy). This machine's speed drifts by tens of percent from minute to minute, so
the four are measured in turn `repeats` times, and each reported as its best.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import tempfile

from gym_tasks import COUNTERPART, c_bound, gymnasium_rate  # benchmarks/gym_tasks.py, beside this file

from rcnjax import campaign, options as options_lib
from rcnjax.procs import cores


@dataclasses.dataclass(frozen=True)
class ProcsBenchOptions:
    tasks: str = ",".join(COUNTERPART)
    """Comma-separated Gymnasium tasks."""
    population: int = 256
    episode_length: int = 1000
    generations: int = 2
    """Generations per run (the first one is not timed)."""
    repeats: int = 2
    """Runs of each mode, alternating."""
    out: str = "experiments/bench/procs"


def train_rate(task: str, population: int, episode_length: int, generations: int, procs: int) -> float:
    """The fastest generation after the first of a physics=c training run, env steps/s."""
    with tempfile.TemporaryDirectory() as folder:
        run_dir = pathlib.Path(folder) / "run"
        words = [f"env={task}", "arch=mlp", "physics=c", f"population={population}", "terminate=false",
                 f"episode_length={episode_length}", "eval_every=1000000000", "eval_episodes=1",
                 f"timesteps={population * episode_length * generations}", "compile_cache=off", f"procs={procs}"]
        done = campaign.train(words, run_dir)
        if done.status:
            raise RuntimeError(f"{' '.join(words)}: exit {done.status}\n{done.stderr[-2000:]}")
        rows = done.folder.rows()
    return max(r["steps_per_second"] for r in rows[1:])


def main(argv: list[str]) -> int:
    try:
        options = dataclasses.asdict(options_lib.parse(ProcsBenchOptions, argv))
    except options_lib.OptionError as error:
        print(f"procs.py: error: {error}", file=sys.stderr)
        return 2
    P, T, G, N = options["population"], options["episode_length"], options["generations"], len(cores())
    results = []
    for task in options["tasks"].split(","):
        rates = {1: [], N: [], "c_bound": [], "gym_sync": []}
        for _ in range(options["repeats"]):
            rates[1].append(train_rate(task, P, T, G, 1))
            rates["c_bound"].append(c_bound(task, P, T))
            rates[N].append(train_rate(task, P, T, G, N))
            rates["gym_sync"].append(gymnasium_rate(task, 64, 200, False))
        row = {"task": task, "one_process": max(rates[1]), "procs": N, "per_core": max(rates[N]),
               "c_bound": max(rates["c_bound"]), "gym_sync": max(rates["gym_sync"]), "runs": rates}
        results.append(row)
        print(json.dumps(row), flush=True)
    out = pathlib.Path(options["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"options": options, "results": results}, indent=2) + "\n")
    lines = [f"# physics=c as one process and as procs={N} (one per core): env steps/s (P={P}, T={T}, MLP-64, "
             f"termination off; gymnasium SyncVectorEnv P=64)", "",
             f"Command: `python benchmarks/procs.py {' '.join(argv)}`", "",
             f"| task | one process | procs={N} | C bound | one process / bound | procs={N} / bound | "
             f"procs={N} / one process | gym Sync | procs={N} / Sync |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        one, many, bound, sync = r["one_process"], r["per_core"], r["c_bound"], r["gym_sync"]
        lines.append(f"| {r['task']} | {one:,.0f} | {many:,.0f} | {bound:,.0f} | {one / bound:.2f} | "
                     f"{many / bound:.2f} | {many / one:.2f} | {sync:,.0f} | {many / sync:.2f} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
