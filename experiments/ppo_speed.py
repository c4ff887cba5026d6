"""`make ppo-speed`: where a PPO iteration's time goes, at the defaults (64 envs x 32 steps, 10 epochs of 32
minibatches), physics=c, one process on one device.

`python experiments/ppo_speed.py [cells=TASK/ARCH,...] [repeats=N] [out=DIR]` times, side by side in one process,
each cell's whole iteration (the loop's program: rollout, GAE, update, the evaluation check), its rollout alone
(`PPO.collect`: policy, critic and MuJoCo steps) and its update alone (`PPO.update`: the epochs of minibatch
gradient steps, on the rollout's data), each the median of `repeats` calls after a warm-up call, and MuJoCo's own
stepping of as many env steps (`rcnjax.timing.c_bound`: `mujoco.rollout` of num_envs simulations x num_steps
control steps under random controls, one thread per core, the same model and frame skip); writes
OUT/speed.{json,md}: env steps/s of the iteration, the update's share of it, and the rollout's time over MuJoCo's.
"""

from __future__ import annotations

import json
import pathlib
import statistics
import sys
import time

import jax
import jax.numpy as jnp

from rcnjax import from_words, make_setup
from rcnjax.config import Launch
from rcnjax.loop import compile_generation
from rcnjax.timing import c_bound

CELLS = ("HalfCheetah-v4/mlp", "HalfCheetah-v4/rcn", "HalfCheetah-v4/gru", "Hopper-v4/mlp", "Hopper-v4/rcn",
         "Hopper-v4/gru")


def timed(fn, repeats: int) -> float:
    """The median wall seconds of `fn()` (which blocks until its result is ready) over `repeats` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(cell: str, repeats: int) -> dict:
    task, arch = cell.split("/")
    setup = make_setup(from_words(["algo=ppo", f"env={task}", f"arch={arch}", "physics=c", "timesteps=100000000"])[0],
                       Launch(devices=1))
    config, algo = setup.config, setup.algorithm
    stacked = setup.initial_state()  # the one trial on a leading axis, as the loop holds it
    state = jax.tree_util.tree_map(lambda x: x[0], stacked)
    ids = jnp.arange(config.ppo.num_envs)
    collect = jax.jit(algo.collect)
    update = jax.jit(algo.update)
    prepare = jax.jit(lambda state, records, last: algo.windows(records, *algo.advantages(state, records, last)[:2]))
    generation = compile_generation(setup, stacked)  # the loop's program

    envs, records, last, _ = jax.block_until_ready(collect(state, state.envs, jax.random.PRNGKey(1), ids))
    data = jax.block_until_ready(prepare(state, records, last))
    jax.block_until_ready(update(state, data, jax.random.PRNGKey(2)))

    holder = {"envs": envs, "state": stacked}

    def one_collect():
        holder["envs"] = jax.block_until_ready(collect(state, holder["envs"], jax.random.PRNGKey(3), ids))[0]

    def one_generation():
        holder["state"] = jax.block_until_ready(generation(holder["state"]))[0]

    rollout = timed(one_collect, repeats)
    training = timed(lambda: jax.block_until_ready(update(state, data, jax.random.PRNGKey(4))), repeats)
    iteration = timed(one_generation, repeats)
    steps = config.ppo.num_envs * config.ppo.num_steps
    mujoco_s = statistics.median(c_bound(task, config.ppo.num_envs, config.ppo.num_steps)["generation_seconds"]
                                 for _ in range(repeats))
    return {"mujoco_s": mujoco_s, "rollout_over_mujoco": rollout / mujoco_s, "task": task, "arch": arch, "steps_per_iteration": steps, "iteration_s": iteration,
            "rollout_s": rollout, "update_s": training, "env_steps_per_s": steps / iteration,
            "update_share": training / iteration, "rollout_share": rollout / iteration}


def main(argv: list[str]) -> None:
    args = dict(a.split("=", 1) for a in argv)
    cells = args["cells"].split(",") if "cells" in args else list(CELLS)
    repeats = int(args.get("repeats", 5))
    out = pathlib.Path(args.get("out", "experiments/ppo"))
    results = []
    for cell in cells:
        results.append(measure(cell, repeats))
        print(json.dumps(results[-1]), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "speed.json").write_text(json.dumps(results, indent=1) + "\n")
    lines = [f"# A PPO iteration's time (defaults: 64 envs x 32 steps, 10 epochs x 32 minibatches; physics=c, one "
             f"process, one device; median of {repeats})", "",
             f"Command: `{' '.join(['python experiments/ppo_speed.py', *argv])}`", "",
             "MuJoCo alone: `mujoco.rollout` of the same number of env steps (num_envs x num_steps, random controls, "
             "one thread per core); rollout / MuJoCo is the rollout's time over it (the issue's target: at most "
             "1.15).", "",
             "| task | arch | iteration (s) | rollout (s) | MuJoCo alone (s) | rollout / MuJoCo | update (s) | "
             "env steps/s | update share | rollout share |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['task']} | {r['arch']} | {r['iteration_s']:.3f} | {r['rollout_s']:.3f} | "
                     f"{r['mujoco_s']:.3f} | {r['rollout_over_mujoco']:.2f} | {r['update_s']:.3f} | {r['env_steps_per_s']:,.0f} | {r['update_share']:.2f} | "
                     f"{r['rollout_share']:.2f} |")
    (out / "speed.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
