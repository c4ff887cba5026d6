"""`python benchmarks/bench.py [quick=true] [envs=hopper,...] [archs=mlp,rcn] [population=256] [episode_length=1000]
[out=experiments/bench]`: generation speed side by side with brax's ES trainer and the MuJoCo C bound.

Every measurement runs in its own process (so that its device count is set before JAX starts, and its peak RSS
is its own), one after another, in this run: ratios between columns are measured minutes apart on the same
machine. Episodes never terminate early (termination off), so every generation does the same work: population x
episode_length env steps. Writes OUT/results.json and OUT/results.md and prints the table.
"""

from __future__ import annotations

import json
import os
import pathlib
import resource
import subprocess
import sys
import time

import dataclasses
from dataclasses import dataclass

from rcnjax import options as options_lib
from rcnjax.files import write_atomic
from rcnjax.options import OptionError

ENVS = ("hopper", "halfcheetah", "walker2d", "ant", "swimmer", "humanoid")


@dataclass(frozen=True)
class BenchOptions:
    quick: bool = False
    """A small version: see QUICK."""
    envs: str = ",".join(ENVS)
    """Comma-separated brax tasks."""
    archs: str = "mlp,rcn"
    """Comma-separated policies."""
    population: int = 256
    episode_length: int = 1000
    out: str = "experiments/bench"
    brax: bool = True
    """Measure brax's ES trainer too."""
    brax_defaults: str = "hopper"
    """Tasks where brax's trainer also runs at its own default physics."""
    one_device: bool = True
    """MJX on one device as well as on all."""
    timeout: int = 1800
    """Seconds one measurement may take."""


@dataclass(frozen=True)
class RaceOptions:
    env: str = "hopper"
    timesteps: int = 10_000_000
    population: int = 256
    out: str = "experiments/bench"
    timeout: int = 7200


QUICK = {"envs": "hopper", "archs": "rcn", "population": 64, "episode_length": 200, "out": "experiments/bench/quick",
         "brax_defaults": "", "one_device": False}
"""quick=true: hopper only, small, MJX on all devices only, and brax's trainer at the same physics only (its own
defaults left out)."""


REPEATS = int(os.environ.get("RCNJAX_BENCH_REPEATS", "3"))
"""Timed generations per measurement; the fastest counts (the machine is shared, and slow outliers are noise).
quick=true sets 1 for its measurement processes (through RCNJAX_BENCH_REPEATS)."""


def _peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def measure_rcnjax(env: str, arch: str, physics: str, population: int, episode_length: int,
                   terminate: bool = False, falling: bool = False, solver: tuple | None = None) -> dict:
    """`rcnjax.timing.time_generation` of one bench configuration: no evaluation episodes to speak of, no
    persistent compilation cache (compile times are measured)."""
    import jax

    from rcnjax.config import Config, SolverConfig
    from rcnjax.timing import time_generation

    jax.config.update("jax_enable_compilation_cache", False)
    iterations, ls_iterations = solver or (None, None)
    config = Config(env=env, arch=arch, physics=physics, population=population, episode_length=episode_length,
                    chunk_length=50 if episode_length % 50 == 0 else episode_length, terminate=terminate,
                    eval_every=10**9, eval_episodes=1, solver=SolverConfig(iterations, ls_iterations))
    return time_generation(config, REPEATS, falling)


def measure_c_bound(env: str, population: int, episode_length: int, solver: tuple | None = None) -> dict:
    """`rcnjax.timing.c_bound` (MuJoCo C through mujoco.rollout, one thread per core)."""
    from rcnjax.timing import c_bound

    return c_bound(env, population, episode_length, solver)


def measure_brax_es(env: str, population: int, episode_length: int, solver: tuple | None = None) -> dict:
    """brax's ES trainer for 2 + REPEATS epochs of `population` episodes (brax counts antithetic pairs as its
    population); the fastest epoch after the first two (its second epoch compiles again) is its generation time,
    and the rest of its training wall time, beyond that many such epochs, its compile time."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        from brax.training.agents.es import train as brax_es

    from rcnjax.tasks.registry import make_env

    iterations, ls_iterations = solver or (None, None)
    task = make_env(env, iterations=iterations, ls_iterations=ls_iterations, terminate=False)
    seen = []
    epochs = 2 + REPEATS

    def progress(steps, metrics):
        if steps:
            seen.append(metrics)

    start = time.perf_counter()
    # An evaluation after every epoch, so that every epoch's speed is reported.
    brax_es.train(task, num_timesteps=epochs * population * episode_length, episode_length=episode_length,
                  population_size=population // 2, num_evals=epochs + 1, num_eval_envs=8,
                  normalize_observations=True, progress_fn=progress)
    wall = time.perf_counter() - start
    times = [population * episode_length / float(m["training/sps"]) for m in seen[2:]]
    best = min(times)
    return {"generation_seconds": best, "steps_per_second": population * episode_length / best,
            "generation_seconds_all": times, "compile_seconds": float(seen[-1]["training/walltime"]) - sum(times)
            - 2 * best, "wall_seconds": wall}


def race_rcnjax(env: str, timesteps: int, population: int, seed: int = 0) -> dict:
    """Wall time (compile included) of a whole rcnjax training run with OpenAI-ES defaults, MLP-64 policy (the
    closest to brax's), and its final eval_return (mean of the last evaluation's episodes)."""
    from rcnjax.config import Config
    from rcnjax.loop import train

    start = time.perf_counter()
    result = train(Config(env=env, arch="mlp", timesteps=timesteps, population=population, eval_every=10,
                          eval_episodes=8, seed=seed))
    evals = [r["eval_return"] for r in result.metrics if r["eval_return"] is not None]
    return {"wall_seconds": time.perf_counter() - start, "final_eval_return": evals[-1],
            "best_eval_return": max(evals), "generations": len(result.metrics),
            "timesteps_done": result.metrics[-1]["timesteps"]}


def race_brax_es(env: str, timesteps: int, population: int, seed: int = 0) -> dict:
    """The same with brax's ES trainer: OpenAI-ES hyperparameters (sigma 0.02, Adam at 0.01, centered ranks, L2
    0.005, observation normalisation), the same physics, its own MLP policy and its own eval (8 envs)."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        from brax.training.agents.es import train as brax_es

    from rcnjax.tasks.registry import make_env

    evals = []
    start = time.perf_counter()
    brax_es.train(make_env(env), num_timesteps=timesteps, episode_length=1000, population_size=population // 2,
                  learning_rate=0.01, perturbation_std=0.02, l2coeff=0.005,
                  fitness_shaping=brax_es.FitnessShaping.CENTERED_RANK, normalize_observations=True,
                  num_evals=10, num_eval_envs=8, seed=seed,
                  progress_fn=lambda steps, metrics: evals.append(float(metrics["eval/episode_reward"])))
    return {"wall_seconds": time.perf_counter() - start, "final_eval_return": evals[-1],
            "best_eval_return": max(evals)}


MEASURES = {"rcnjax": measure_rcnjax, "c_bound": measure_c_bound, "brax_es": measure_brax_es,
            "race_rcnjax": race_rcnjax, "race_brax_es": race_brax_es}


def race(options: dict) -> int:
    """`python benchmarks/bench.py race [timesteps=10000000] [population=256] [env=hopper]`: whole training runs of
    rcnjax and of brax's ES trainer, one after the other, on all CPU devices; writes OUT/train.json."""
    from rcnjax.mesh import cpu_count

    results = []
    for kind in ("race_rcnjax", "race_brax_es"):
        spec = {"kind": kind, "env": options["env"], "timesteps": options["timesteps"],
                "population": options["population"], "devices": cpu_count()}
        results.append(run_measure(spec, float(options["timeout"])))
        print(json.dumps(results[-1]), flush=True)
    ours, theirs = results
    if "error" not in ours and "error" not in theirs:
        ratio = theirs["wall_seconds"] / ours["wall_seconds"]
        print(f"{options['env']} {options['timesteps']:,} timesteps: rcnjax {ours['wall_seconds']:.0f}s, final eval "
              f"{ours['final_eval_return']:.1f} | brax ES {theirs['wall_seconds']:.0f}s, final eval "
              f"{theirs['final_eval_return']:.1f} | brax / rcnjax wall time {ratio:.2f}x")
    out = pathlib.Path(options["out"])
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "train.json", json.dumps({"options": options, "results": results}, indent=2) + "\n")
    return 0


def _measure_main(spec: dict) -> None:
    kind = spec.pop("kind")
    spec.pop("devices", None)
    spec.pop("label", None)
    result = MEASURES[kind](**spec)
    result["peak_rss_gb"] = _peak_rss_gb()
    print("RESULT " + json.dumps(result), flush=True)


def run_measure(spec: dict, timeout: float) -> dict:
    """Runs one measurement in a fresh process with `spec["devices"]` CPU devices; its result dict, or an
    `error` entry saying why none came back."""
    from rcnjax.mesh import cpu_count

    env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={spec.get('devices', cpu_count())}"}
    try:
        done = subprocess.run([sys.executable, __file__, "measure", json.dumps(spec)], env=env,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {**spec, "error": f"timed out after {timeout:.0f}s"}
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode or not lines:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        return {**spec, "error": f"exit {done.returncode}: {tail[0][:300]}"}
    return {**spec, **json.loads(lines[-1][len("RESULT "):])}


def plan(envs, archs, population: int, episode_length: int, brax: bool, brax_defaults=(),
         one_device: bool = True) -> list[dict]:
    """The measurements of one bench run, in order; brax's trainer at its own default physics runs for the envs
    in `brax_defaults` only (at brax's solver settings it is slow: 3 epochs of halfcheetah take over 10 minutes),
    and MJX on one device as well as on all of them when `one_device`."""
    from rcnjax.mesh import cpu_count

    cores = cpu_count()
    common = {"population": population, "episode_length": episode_length}
    specs = []
    for env in envs:
        for arch in archs:
            for devices in sorted({1, cores} if one_device else {cores}):
                specs.append({"kind": "rcnjax", "env": env, "arch": arch, "physics": "mjx", "devices": devices,
                              **common})
            specs.append({"kind": "rcnjax", "env": env, "arch": arch, "physics": "c", "devices": 1, **common})
        specs.append({"kind": "c_bound", "env": env, **common})
        if brax:
            specs.append({"kind": "brax_es", "env": env, "devices": cores, **common})
        if brax and env in brax_defaults:
            specs.append({"kind": "brax_es", "env": env, "devices": cores, "solver": [None, None], **common,
                          "label": "brax defaults"})
    if "hopper" in envs:
        # Early exit: a policy of saturated actions falls within 100 steps, and the generation stops stepping.
        specs.append({"kind": "rcnjax", "env": "hopper", "arch": archs[0], "physics": "mjx", "devices": cores,
                      "terminate": True, "falling": True, **common, "label": "early exit"})
    return specs


def brax_default_solver(env: str) -> list:
    """The solver settings of brax's own model of a task (what brax's trainer runs by default)."""
    from rcnjax.tasks.registry import make_env

    sys_ = make_env(env, iterations=None, ls_iterations=None).unwrapped.sys.mj_model
    return [int(sys_.opt.iterations), int(sys_.opt.ls_iterations)]


def table(results: list[dict]) -> str:
    """The Markdown table: one row per env and arch, each column's env steps/s and its ratio to rcnjax MJX on
    all devices, plus the C bound ratio."""
    lines = ["| env | arch | rcnjax MJX 1 dev (s/gen, steps/s) | rcnjax MJX all dev | rcnjax C | MuJoCo C bound | "
             "brax ES same physics | brax ES its defaults | MJX all / C bound | C / C bound | MJX all / brax same | "
             "MJX all / brax defaults | compile MJX / C (s) | peak RSS MJX all (GB) |",
             "|" + "---|" * 14]
    ok = [r for r in results if "error" not in r and r.get("label") != "early exit"]
    find = lambda **kw: next((r for r in ok if all(r.get(k) == v for k, v in kw.items())), None)
    cell = lambda r: f"{r['generation_seconds']:.2f}, {r['steps_per_second']:,.0f}" if r else "n/a"
    ratio = lambda a, b: f"{a['steps_per_second'] / b['steps_per_second']:.2f}x" if a and b else "n/a"
    cores = max([r.get("devices", 1) for r in ok] or [1])
    for env in dict.fromkeys(r["env"] for r in results):
        bound = find(kind="c_bound", env=env)
        brax_same = next((r for r in ok if r["kind"] == "brax_es" and r["env"] == env and "label" not in r), None)
        brax_own = find(kind="brax_es", env=env, label="brax defaults")
        for arch in dict.fromkeys(r["arch"] for r in results if r.get("arch")):
            one = find(kind="rcnjax", env=env, arch=arch, physics="mjx", devices=1)
            every = find(kind="rcnjax", env=env, arch=arch, physics="mjx", devices=cores) or one
            c = find(kind="rcnjax", env=env, arch=arch, physics="c")
            compile_text = (f"{every['compile_seconds']:.1f} / {c['compile_seconds']:.1f}" if every and c else "n/a")
            lines.append(
                f"| {env} | {arch} | {cell(one)} | {cell(every)} | {cell(c)} | {cell(bound)} | {cell(brax_same)} | "
                f"{cell(brax_own)} | {ratio(every, bound)} | {ratio(c, bound)} | {ratio(every, brax_same)} | "
                f"{ratio(every, brax_own)} | {compile_text} | {every['peak_rss_gb']:.2f} |" if every else
                f"| {env} | {arch} | n/a |" + " n/a |" * 12)
    early = next((r for r in results if r.get("label") == "early exit" and "error" not in r), None)
    full = find(kind="rcnjax", env="hopper", arch=early["arch"], physics="mjx", devices=cores) if early else None
    if early and full:
        lines.append("")
        lines.append(f"Early exit (hopper, episodes all ended by step {early['steps_run']}): "
                     f"{early['generation_seconds']:.2f}s against {full['generation_seconds']:.2f}s for a full-length "
                     f"generation, {early['generation_seconds'] / full['generation_seconds']:.3f}x.")
    errors = [r for r in results if "error" in r]
    if errors:
        lines.append("")
        lines.extend(f"- {r['kind']} {r.get('env')} {r.get('arch', '')} {r.get('physics', '')}: {r['error']}"
                     for r in errors)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["measure"]:
        _measure_main(json.loads(args[1]))
        return 0
    if args[:1] == ["race"]:
        try:
            options = dataclasses.asdict(options_lib.parse(RaceOptions, args[1:]))
        except OptionError as error:
            print(f"bench: error: {error}", file=sys.stderr)
            return 2
        return race(options)
    try:
        options = dataclasses.asdict(options_lib.parse(BenchOptions, args))
        if options["quick"]:
            options = {**options, **{k: v for k, v in QUICK.items() if f"{k}=" not in " ".join(args)}}
            os.environ["RCNJAX_BENCH_REPEATS"] = "1"
        envs = [e for e in str(options["envs"]).split(",") if e]
        unknown = [e for e in envs if e not in ENVS]
        if unknown:
            raise OptionError(f"envs: unknown {', '.join(unknown)}; valid choices: {', '.join(ENVS)}")
        archs = [a for a in str(options["archs"]).split(",") if a]
    except OptionError as error:
        print(f"bench: error: {error}", file=sys.stderr)
        return 2
    specs = plan(envs, archs, int(options["population"]), int(options["episode_length"]), bool(options["brax"]),
                 brax_defaults=str(options["brax_defaults"]).split(","), one_device=bool(options["one_device"]))
    for spec in specs:
        if spec.get("label") == "brax defaults":
            spec["solver"] = brax_default_solver(spec["env"])
    results = []
    started = time.time()
    for i, spec in enumerate(specs, 1):
        result = run_measure(spec, float(options["timeout"]))
        results.append(result)
        shown = result.get("error") or f"{result['generation_seconds']:.2f}s/gen, {result['steps_per_second']:,.0f} steps/s"
        print(f"[{i}/{len(specs)} {time.time() - started:5.0f}s] {spec['kind']} {spec['env']} {spec.get('arch', '')} "
              f"{spec.get('physics', '')} devices={spec.get('devices', '')} {spec.get('label', '')}: {shown}",
              flush=True)
    out = pathlib.Path(options["out"])
    out.mkdir(parents=True, exist_ok=True)
    command = "python benchmarks/bench.py " + " ".join(args)
    markdown = f"Command: `{command.strip()}`\n\n" + table(results) + "\n"
    write_atomic(out / "results.json", json.dumps({"command": command.strip(), "results": results}, indent=2) + "\n")
    write_atomic(out / "results.md", markdown)
    print(markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
