"""Timing a compiled generation and MuJoCo's C bound: what the benchmarks (in `benchmarks/`) measure with."""

from __future__ import annotations

import time

import jax
import numpy as np

from rcnjax.config import Config
from rcnjax.tasks.registry import c_engine, make_env
from rcnjax.loop import compile_generation, make_setup
from rcnjax.mesh import cpu_count


def time_generation(config: Config, repeats: int = 3, falling: bool = False) -> dict:
    """Compile seconds and the seconds of one generation of `config` (the fastest of `repeats` runs after the
    first run of the compiled program), with its env steps/s: population x the steps the generation stepped.
    `falling` sets every parameter to 0.5: saturated actions that make hopper fall within a few dozen steps."""
    setup = make_setup(config)
    state = setup.initial_state()
    if falling:
        state = state.replace(params=jax.tree_util.tree_map(lambda x: jax.numpy.full_like(x, 0.5), state.params))
    start = time.perf_counter()
    step = compile_generation(setup, state)
    compile_seconds = time.perf_counter() - start
    times = []
    for _ in range(1 + repeats):
        tick = time.perf_counter()
        state, metrics = step(state)
        metrics = jax.device_get(metrics)
        times.append(time.perf_counter() - tick)
    steps = config.population * int(metrics["steps_run"][0])
    best = min(times[1:])
    return {"compile_seconds": compile_seconds, "generation_seconds": best, "steps_per_second": steps / best,
            "generation_seconds_all": times[1:], "steps_run": int(metrics["steps_run"][0]),
            "episode_length_mean": float(metrics["episode_length_mean"][0]), "devices": setup.mesh.size}


def c_bound(env: str, population: int, episode_length: int, solver: tuple | None = None) -> dict:
    """MuJoCo C through `mujoco.rollout`, one thread per core, on the model and frame skip `physics=c` runs for
    task `env` (either family): `population` trajectories of episode_length control steps under uniform random
    controls from the model's reset pose, in one call, at the solver settings physics=c runs with (the model's own
    unless `solver` is given)."""
    import mujoco
    from mujoco import rollout

    iterations, ls_iterations = solver or (None, None)
    engine = c_engine(make_env(env, iterations=iterations, ls_iterations=ls_iterations, physics="c"))
    model, frames = engine.model, engine.frame_skip
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    controls = np.repeat(rng.uniform(low, high, (population, episode_length, model.nu)), frames, axis=1)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, mujoco.MjData(model), state, spec)
    runner = rollout.Rollout(nthread=cpu_count())
    datas = [mujoco.MjData(model) for _ in range(cpu_count())]
    start = time.perf_counter()
    out, _ = runner.rollout(model, datas, np.tile(state, (population, 1)), controls)
    seconds = time.perf_counter() - start
    blown = int(np.sum(~np.all(np.isfinite(out[:, -1]), axis=-1)))
    return {"generation_seconds": seconds, "steps_per_second": population * episode_length / seconds,
            "threads": cpu_count(), "non_finite_trajectories": blown}
