"""`python benchmarks/c_split.py [tasks=HalfCheetah-v4,Hopper-v4] [population=256] [episode_length=200] [repeats=3]
[out=experiments/bench/c_split]`: where a physics=c generation's time goes, on one Gymnasium task, against MuJoCo's
C bound on the very same trajectories.

For each task and repeat, in one process: an rcnjax generation (MLP-64, termination off; the timed one, after a
first run of the compiled program; its C physics inside the program, `rcnjax.tasks.physics_c`); then the same
generation compiled with a host callback that records its start states and actions (the recording program only);
then `mujoco.rollout` (one thread per core) on those start states and actions; then the generation with its C step
stubbed out (rows unchanged, fields zero): the JAX side alone; then the bench's C bound
(`benchmarks/gym_tasks.py`), which drives random controls, whose trajectories cost another amount than the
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
    """Milliseconds per control step of the generation, of mujoco.rollout on the same trajectories, of the
    generation with its C step stubbed out, and of mujoco.rollout under random controls."""
    import jax
    import jax.numpy as jnp
    import mujoco
    from mujoco import rollout

    from rcnjax.config import Config
    from rcnjax.mesh import cpu_count
    from rcnjax.tasks import gymnasium as gym_tasks
    from rcnjax.tasks.physics_c import CEngine, from_bits, to_bits
    from rcnjax.timing import time_generation

    jax.config.update("jax_enable_compilation_cache", False)
    config = Config(env=task, arch="mlp", physics="c", population=population, episode_length=episode_length,
                    chunk_length=50 if episode_length % 50 == 0 else episode_length, terminate=False,
                    eval_every=10**9, eval_episodes=1)
    generation = time_generation(config, repeats=1)["generation_seconds"] / episode_length
    step, reset = CEngine.step, CEngine.reset
    seen = {"actions": [], "start": None}

    def record_start(bits):  # float64 rows as their bits: a callback's float64 arguments arrive as float32
        flat = np.ascontiguousarray(bits.reshape(-1, bits.shape[-1])).view(np.float64)
        if len(flat) >= population:  # the population's reset (not the evaluation's)
            seen.update(start=np.array(flat[:population]), actions=[])
        return bits

    def record_action(ctrl):
        flat = ctrl.reshape(-1, ctrl.shape[-1])
        if len(flat) >= population and seen["start"] is not None and len(seen["actions"]) < episode_length:
            seen["actions"].append(np.array(flat[:population]))
        return ctrl

    def recorded_reset(self, qpos, qvel):  # the recording program (not the timed one) calls back to the host
        rows, fields = reset(self, qpos, qvel)
        bits = to_bits(rows)
        bits = jax.pure_callback(record_start, jax.ShapeDtypeStruct(bits.shape, bits.dtype), bits,
                                 vmap_method="broadcast_all")
        return from_bits(bits), fields

    def recorded_step(self, rows, ctrl, skip):
        ctrl = jax.pure_callback(record_action, jax.ShapeDtypeStruct(ctrl.shape, ctrl.dtype), ctrl,
                                 vmap_method="broadcast_all")
        return step(self, rows, ctrl, skip)

    def stub_step(self, rows, ctrl, skip):  # the JAX side alone: rows unchanged, fields zero
        _, fields = jax.eval_shape(lambda *args: step(self, *args), rows, ctrl, skip)
        return rows + 0 * jnp.sum(ctrl), {k: jnp.zeros(v.shape, v.dtype) for k, v in fields.items()}

    try:
        CEngine.reset, CEngine.step = recorded_reset, recorded_step
        time_generation(config, repeats=1)
        CEngine.reset, CEngine.step = reset, stub_step
        jax_side = time_generation(config, repeats=1)["generation_seconds"] / episode_length
    finally:
        CEngine.reset, CEngine.step = reset, step

    model, frame_skip = gym_tasks.load_model(gym_tasks.TASKS[task]), gym_tasks.TASKS[task].frame_skip
    spec, rows = mujoco.mjtState.mjSTATE_FULLPHYSICS, seen["start"]
    states = np.empty((len(rows), mujoco.mj_stateSize(model, spec)))
    for row, state in zip(rows, states):
        mujoco.mj_extractState(model, row, mujoco.mjtState.mjSTATE_INTEGRATION, state, spec)
    actions = np.stack(seen["actions"])
    controls = np.repeat(np.moveaxis(actions, 0, 1).astype(np.float64), frame_skip, axis=1)
    runner = rollout.Rollout(nthread=cpu_count())
    datas = [mujoco.MjData(model) for _ in range(cpu_count())]
    tick = time.perf_counter()
    runner.rollout(model, datas, states, controls)
    bound = (time.perf_counter() - tick) / episode_length
    return {"generation_ms": 1e3 * generation, "rollout_same_actions_ms": 1e3 * bound, "jax_side_ms": 1e3 * jax_side,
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
             "| task | generation | bound | random bound | JAX side | bound / generation | random bound / generation |",
             "|---|---|---|---|---|---|---|"]
    for task, result in results.items():
        m = result["median"]
        lines.append(f"| {task} | {m['generation_ms']:.2f} | {m['rollout_same_actions_ms']:.2f} | "
                     f"{m['rollout_random_controls_ms']:.2f} | {m['jax_side_ms']:.2f} | "
                     f"{m['rollout_same_actions_ms'] / m['generation_ms']:.2f} | "
                     f"{m['rollout_random_controls_ms'] / m['generation_ms']:.2f} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
