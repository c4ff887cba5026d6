"""`python benchmarks/c_split.py [tasks=HalfCheetah-v4,Hopper-v4] [population=256] [episode_length=200] [repeats=3]
[out=experiments/bench/c_split]`: where a physics=c generation's time goes, on one Gymnasium task, against MuJoCo's
C bound on the very same trajectories.

For each task and repeat, in one process: an rcnjax generation (MLP-64, termination off; the timed one, after a
first run of the compiled program) whose C steps are timed and whose actions are recorded; then the same C step
(`CStepper.host_step`) replaying those actions from the same start states outside JAX; then `mujoco.rollout` (one
thread per core) on the same start states and actions; then the generation again with its C step stubbed out (each
call returns the first call's outputs): the JAX side alone, the callback's own cost included; then the bench's C
bound (`benchmarks/gym_tasks.py`), which drives random controls, whose trajectories cost another amount than the
policy's. Under `taskset -c 0` it shows one core, which is what each process of `procs=N` runs on. Writes OUT.json
and OUT.md (medians over repeats).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import statistics
import sys
import time

import numpy as np

from gym_tasks import c_bound  # benchmarks/gym_tasks.py, beside this file

from rcnjax import options as options_lib


@dataclasses.dataclass(frozen=True)
class SplitOptions:
    tasks: str = "HalfCheetah-v4,Hopper-v4"
    population: int = 256
    episode_length: int = 200
    repeats: int = 3
    out: str = "experiments/bench/c_split"


def measure(task: str, population: int, episode_length: int) -> dict:
    """Milliseconds per control step of the generation, of its C steps, of the same C steps replayed outside JAX,
    of mujoco.rollout on the same trajectories, of the generation with its C step stubbed out, and of
    mujoco.rollout under random controls."""
    import jax
    import mujoco
    from mujoco import rollout

    from rcnjax.tasks import gymnasium as gym_tasks
    from rcnjax.tasks.physics_c import from_bits
    from rcnjax.config import Config
    from rcnjax.mesh import cpu_count
    from rcnjax.timing import time_generation

    jax.config.update("jax_enable_compilation_cache", False)
    host_step, host_reset = gym_tasks.CStepper.host_step, gym_tasks.CStepper.host_reset
    seen = {"actions": [], "start": None, "seconds": 0.0, "calls": 0}

    def timed_step(self, bits, action, skip):
        seen["actions"].append(np.array(action).reshape(-1, action.shape[-1]))
        start = time.perf_counter()
        out = host_step(self, bits, action, skip)
        seen["seconds"] += time.perf_counter() - start
        seen["calls"] += 1
        return out

    def recorded_reset(self, *args):  # a generation starts: keep only the last (the timed) generation's steps
        out = host_reset(self, *args)
        seen.update(actions=[], start=np.array(out[0]).reshape(-1, out[0].shape[-1]), seconds=0.0, calls=0)
        return out

    def stub_step(self, bits, action, skip):
        if "stub" not in seen:
            seen["stub"] = host_step(self, bits, action, skip)
        return seen["stub"]

    config = Config(env=task, arch="mlp", physics="c", population=population, episode_length=episode_length,
                    chunk_length=50 if episode_length % 50 == 0 else episode_length, terminate=False,
                    eval_every=10**9, eval_episodes=1)
    try:
        gym_tasks.CStepper.host_step, gym_tasks.CStepper.host_reset = timed_step, recorded_reset
        generation = time_generation(config, repeats=1)["generation_seconds"] / episode_length
        gym_tasks.CStepper.host_step, gym_tasks.CStepper.host_reset = stub_step, host_reset
        jax_side = time_generation(config, repeats=1)["generation_seconds"] / episode_length
    finally:
        gym_tasks.CStepper.host_step, gym_tasks.CStepper.host_reset = host_step, host_reset

    env = gym_tasks.GymEnv(task, physics="c", terminate=False)
    stepper, model = env._backend, env.model
    actions, start = np.stack(seen["actions"]), seen["start"]
    skip = np.zeros(start.shape[0], bool)
    tick = time.perf_counter()
    bits = start
    for action in actions:
        bits, *_ = stepper.host_step(bits, action, skip)
    replay = (time.perf_counter() - tick) / episode_length

    spec, rows = mujoco.mjtState.mjSTATE_FULLPHYSICS, from_bits(start)[:, :-1]  # a row, then the x position
    states = np.empty((len(rows), mujoco.mj_stateSize(model, spec)))
    for row, state in zip(rows, states):
        mujoco.mj_extractState(model, row, mujoco.mjtState.mjSTATE_INTEGRATION, state, spec)
    controls = np.repeat(np.moveaxis(actions, 0, 1).astype(np.float64), env.task.frame_skip, axis=1)
    runner = rollout.Rollout(nthread=cpu_count())
    datas = [mujoco.MjData(model) for _ in range(cpu_count())]
    tick = time.perf_counter()
    runner.rollout(model, datas, states, controls)
    bound = (time.perf_counter() - tick) / episode_length
    return {"generation_ms": 1e3 * generation, "c_steps_in_generation_ms": 1e3 * seen["seconds"] / seen["calls"],
            "c_steps_replayed_ms": 1e3 * replay, "rollout_same_actions_ms": 1e3 * bound,
            "jax_side_ms": 1e3 * jax_side,
            "rollout_random_controls_ms": 1e3 * population / c_bound(task, population, episode_length)}


def main(argv: list[str]) -> int:
    from rcnjax.mesh import cpu_count

    try:
        options = options_lib.parse(SplitOptions, argv)
    except options_lib.OptionError as error:
        print(f"c_split.py: error: {error}", file=sys.stderr)
        return 2
    results = {}
    for task in options.tasks.split(","):
        runs = [measure(task, options.population, options.episode_length) for _ in range(options.repeats)]
        median = {key: statistics.median(run[key] for run in runs) for key in runs[0]}
        results[task] = {"runs": runs, "median": median}
        print(task, json.dumps(median), flush=True)
    out = pathlib.Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"options": dataclasses.asdict(options), "results": results},
                                                   indent=2) + "\n")
    lines = [f"# physics=c: where a generation's time goes (P={options.population}, T={options.episode_length}, "
             f"MLP-64, median of {options.repeats})", "", f"Command: `python benchmarks/c_split.py {' '.join(argv)}`",
             "", f"ms per control step on {cpu_count()} core(s); the bound is mujoco.rollout on the same start states "
             "and actions, the random bound mujoco.rollout under random controls (the bench's C bound); the JAX side is "
             "the generation with its C step stubbed out.", "",
             "| task | generation | its C steps | C steps replayed | bound | random bound | JAX side | generation / bound "
             "| generation / random bound | replayed / bound |", "|---|---|---|---|---|---|---|---|---|---|"]
    for task, result in results.items():
        m = result["median"]
        lines.append(f"| {task} | {m['generation_ms']:.2f} | {m['c_steps_in_generation_ms']:.2f} | "
                     f"{m['c_steps_replayed_ms']:.2f} | {m['rollout_same_actions_ms']:.2f} | "
                     f"{m['rollout_random_controls_ms']:.2f} | {m['jax_side_ms']:.2f} | "
                     f"{m['rollout_same_actions_ms'] / m['generation_ms']:.2f} | "
                     f"{m['rollout_random_controls_ms'] / m['generation_ms']:.2f} | "
                     f"{m['rollout_same_actions_ms'] / m['c_steps_replayed_ms']:.2f} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
