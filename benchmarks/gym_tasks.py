"""`python benchmarks/gym_tasks.py [tasks=Hopper-v4,...] [population=256] [episode_length=1000] [mjx_length=50]
[out=experiments/bench/gym_tasks]`: the speed of Gymnasium's v4 tasks, side by side in one run.

For each task, env steps per second of: an rcnjax generation on physics=c (MLP-64, P members, full-length
episodes: termination off) and on MJX (a shorter episode, MJX being slow on these models on a CPU); MuJoCo's C
bound (`mujoco.rollout`, one thread per core, random controls, the same P and T); gymnasium's own
`SyncVectorEnv` (P=64) and `AsyncVectorEnv` (2 workers, one env each) stepping the task with an MLP-64 evaluated in numpy (P=64, what a
Gymnasium user would reach for); and the brax counterpart on both backends. Ratios are within this one run.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys
import time

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402

from rcnjax import options as options_lib  # noqa: E402

COUNTERPART = {"Hopper-v4": "hopper", "HalfCheetah-v4": "halfcheetah", "Walker2d-v4": "walker2d",
               "Swimmer-v4": "swimmer", "Ant-v4": "ant", "Humanoid-v4": "humanoid"}


@dataclasses.dataclass(frozen=True)
class GymBenchOptions:
    tasks: str = ",".join(COUNTERPART)
    """Comma-separated Gymnasium tasks."""
    population: int = 256
    episode_length: int = 1000
    """Steps of a C generation."""
    mjx_length: int = 50
    """Steps of an MJX generation (brax's tasks on MJX: 4x this)."""
    gym_population: int = 64
    """Envs of gymnasium's SyncVectorEnv."""
    gym_steps: int = 200
    mjx: bool = True
    """Measure the MJX columns too (minutes of compiling per task on a CPU)."""
    out: str = "experiments/bench/gym_tasks"


def generation_rate(env: str, physics: str, population: int, episode_length: int, falling: bool = False) -> dict:
    """env steps/s of the fastest timed generation, its seconds, the compile seconds (benchmarks/bench.py's measure).
    `falling`: termination on and every parameter 0.5 (saturated actions: hopper falls within tens of steps)."""
    from bench import measure_rcnjax  # benchmarks/bench.py, beside this file

    return measure_rcnjax(env, "mlp", physics, population, episode_length, terminate=falling, falling=falling)


def c_bound(task: str, population: int, episode_length: int) -> float:
    """`rcnjax.timing.c_bound`: mujoco.rollout of the task's model (one thread per core), random controls, env
    steps/s."""
    from rcnjax.timing import c_bound as measure

    return measure(task, population, episode_length)["steps_per_second"]


def gymnasium_rate(task: str, population: int, steps: int, asynchronous: bool) -> float:
    """gymnasium's vector env stepping `task` with an MLP-64 (tanh, random weights) in numpy, env steps/s. As in
    rcnjax's generations here, an unhealthy body does not end its episode (`terminate_when_unhealthy=False` where
    the task has it): both step the same fallen bodies, whose contacts cost more than a standing one's."""
    import gymnasium

    kwargs = {} if task in ("HalfCheetah-v4", "Swimmer-v4") else {"terminate_when_unhealthy": False}
    make = lambda: gymnasium.make(task, **kwargs)
    if asynchronous:
        envs = gymnasium.vector.AsyncVectorEnv([make] * population, context="fork")  # a worker process per env
    else:
        envs = gymnasium.vector.SyncVectorEnv([make] * population)
    obs, _ = envs.reset(seed=0)
    rng = np.random.default_rng(0)
    sizes = [obs.shape[-1], 64, 64, envs.single_action_space.shape[0]]
    weights = [rng.normal(0, 1 / np.sqrt(a), (population, a, b)) for a, b in zip(sizes, sizes[1:])]
    low, high = envs.single_action_space.low, envs.single_action_space.high
    start = time.perf_counter()
    for _ in range(steps):
        x = obs
        for i, w in enumerate(weights):
            x = np.einsum("pa,pab->pb", x, w)
            x = np.tanh(x) if i < len(weights) - 1 else low + 0.5 * (np.tanh(x) + 1) * (high - low)
        obs, *_ = envs.step(x)
    rate = population * steps / (time.perf_counter() - start)
    envs.close()
    return rate


def main(argv: list[str]) -> int:
    try:
        options = dataclasses.asdict(options_lib.parse(GymBenchOptions, argv))
    except options_lib.OptionError as error:
        print(f"gym_tasks.py: error: {error}", file=sys.stderr)
        return 2
    P, T = options["population"], options["episode_length"]
    results = []
    for task in options["tasks"].split(","):
        row = {"task": task, "brax": COUNTERPART[task]}
        row["c"] = generation_rate(task, "c", P, T)
        row["c_bound"] = c_bound(task, P, T)
        if options["mjx"] and task != "Humanoid-v4":  # Humanoid-v4 on MJX: minutes per generation on a CPU
            row["mjx"] = generation_rate(task, "mjx", P, options["mjx_length"])
        row["gym_sync"] = gymnasium_rate(task, options["gym_population"], options["gym_steps"], False)
        row["gym_async"] = gymnasium_rate(task, 2, options["gym_steps"] * 8, True)  # 2 workers
        if COUNTERPART[task] != "humanoid":  # brax's humanoid has no C physics
            from rcnjax.timing import c_bound as measure_c_bound

            row["brax_c"] = generation_rate(COUNTERPART[task], "c", P, T)
            row["brax_c_bound"] = measure_c_bound(COUNTERPART[task], P, T)["steps_per_second"]
        if task == "Hopper-v4":  # a generation whose episodes all end early, against a full-length one
            row["early_exit"] = generation_rate(task, "c", P, T, falling=True)
        if options["mjx"]:
            row["brax_mjx"] = generation_rate(COUNTERPART[task], "mjx", P, options["mjx_length"] * 4)
        results.append(row)
        print(json.dumps(row), flush=True)
    out = pathlib.Path(options["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"options": options, "results": results}, indent=2) + "\n")
    rate = lambda r, k: f"{r[k]['steps_per_second']:,.0f}" if k in r else "-"
    lines = [f"# Gymnasium's v4 tasks: env steps/s (P={P}; C at T={T}, MJX at T={options['mjx_length']}, brax MJX "
             f"at T={options['mjx_length'] * 4}; gymnasium P={options['gym_population']})", "",
             f"Command: `python benchmarks/gym_tasks.py {' '.join(argv)}`", "",
             "| task | rcnjax C | C bound | C / bound | rcnjax MJX | gym Sync | gym Async (2) | C / Sync | "
             "brax task C | its C bound | brax C / bound | brax task MJX |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        c = r["c"]["steps_per_second"]
        brax_ratio = (f"{r['brax_c']['steps_per_second'] / r['brax_c_bound']:.2f}" if "brax_c_bound" in r else "-")
        brax_bound = f"{r['brax_c_bound']:,.0f}" if "brax_c_bound" in r else "-"
        lines.append(f"| {r['task']} | {c:,.0f} | {r['c_bound']:,.0f} | {c / r['c_bound']:.2f} | {rate(r, 'mjx')} | "
                     f"{r['gym_sync']:,.0f} | {r['gym_async']:,.0f} | {c / r['gym_sync']:.2f} | "
                     f"{rate(r, 'brax_c')} | {brax_bound} | {brax_ratio} | "
                     f"{rate(r, 'brax_mjx')} |")
    for r in results:
        if "early_exit" in r:
            early, full = r["early_exit"], r["c"]
            lines.append(f"\n{r['task']}, physics=c: a generation whose episodes all end by step "
                         f"{early['steps_run']} takes {early['generation_seconds']:.2f} s against "
                         f"{full['generation_seconds']:.2f} s full-length "
                         f"({early['generation_seconds'] / full['generation_seconds']:.3f}x).")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
