"""`python -m rcnjax.train env=hopper arch=rcn [key=value ...]`: trains one policy and writes its run folder.

`python -m rcnjax.train resume=runs/<name> [key=value ...]` continues a run from its newest checkpoint.
This module and the other `python -m` entry points are the only ones that parse arguments, print or write files.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import io
import json
import pathlib
import shutil
import signal
import sys
import types

from rcnjax import config as config_lib
from rcnjax.cli_args import write_atomic


class _CallableModule(types.ModuleType):
    """`rcnjax.train` names both this CLI module and the package's training function, and importing the module
    rebinds the package attribute to it; calling the module therefore runs `rcnjax.trainer.train`."""

    def __call__(self, *args, **kwargs):
        from rcnjax.trainer import train

        return train(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

USAGE = """usage: python -m rcnjax.train [key=value ...]
       python -m rcnjax.train resume=RUN_DIR [key=value ...]

  env=hopper arch=rcn        task and policy (see the keys below)
  es=openai|paper            ES preset; es.KEY=VALUE adjusts one of its values
  config=FILE                load a saved config (JSON or YAML) first; later key=value words adjust it
  resume=RUN_DIR             continue RUN_DIR from its newest checkpoint (for example with a larger timesteps=)

Writes RUN_DIR/config.json, metrics.csv, TensorBoard events (tb/), checkpoints/ and best/
(RUN_DIR: run_dir=, or runs/<env>-<arch>-s<seed>-<time>). Ctrl-C saves a checkpoint and exits with status 130.
"""


class UsageError(Exception):
    """Bad input that is not a config value (a missing or incompatible run folder)."""


def _fail(message: str) -> int:
    print(f"rcnjax.train: error: {message}", file=sys.stderr)
    return 2


def _help() -> str:
    docs = config_lib.field_docs()
    defaults = config_lib.flatten(config_lib.to_dict(config_lib.Config()))
    lines = [USAGE, "keys (default):"]
    for key in config_lib.KEYS:
        lines.append(f"  {key}={defaults[key]}".ljust(40) + f" {docs.get(key, '')}")
    return "\n".join(lines)


def _duration(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


def _progress_line(row: dict, total: int) -> str:
    eval_text = f"{row['eval_return']:9.1f}" if row["eval_return"] is not None else " " * 9
    if row.get("eval_distance") is not None:
        eval_text += f" ({row['eval_distance']:6.2f} m)"
    else:
        eval_text += " " * 11
    rate = row["timesteps"] / max(row["wall_seconds"], 1e-9)
    eta = (total - row["timesteps"]) / max(rate, 1e-9)
    return (
        f"gen {row['generation']:5d} | steps {row['timesteps']:>11,} | fitness mean {row['fitness_mean']:9.1f} "
        f"max {row['fitness_max']:9.1f} | eval {eval_text} | {row['steps_per_second']:8,.0f} steps/s "
        f"| ETA {_duration(eta)}"
    )


def _bar(fraction: float, width: int = 24) -> str:
    filled = int(round(min(max(fraction, 0.0), 1.0) * width))
    return f"[{'#' * filled}{'.' * (width - filled)}] {100 * min(fraction, 1.0):3.0f}%"


def _keep_rows(path: pathlib.Path, generations, columns) -> list[dict]:
    """Complete rows of metrics.csv up to each trial's checkpointed generation (`generations[trial]`); a row cut
    short by a kill, or any later row, is dropped."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    complete = [r for r in rows if None not in r and None not in r.values() and r.get("generation", "").isdigit()
                and r.get("trial", "").isdigit() and int(r["trial"]) < len(generations)]
    # Columns added since the run started (eval_distance) are left empty.
    return [{k: r.get(k, "") for k in columns} for r in complete
            if int(r["generation"]) <= generations[int(r["trial"])]]


def _overview(rows: list[dict]) -> dict:
    """One progress row for a generation of several trials: medians (and the largest fitness_max)."""
    import statistics

    if len(rows) == 1:
        return rows[0]
    median = lambda name: statistics.median(r[name] for r in rows)
    return {**rows[0], "generation": max(r["generation"] for r in rows), "timesteps": int(median("timesteps")),
            "fitness_mean": median("fitness_mean"), "fitness_max": max(r["fitness_max"] for r in rows),
            "eval_return": None if rows[0]["eval_return"] is None else median("eval_return"),
            "eval_distance": None if rows[0].get("eval_distance") is None else median("eval_distance")}


def _resume_config(run_dir: pathlib.Path, overrides: dict[str, str]) -> config_lib.Config:
    if not (run_dir / "config.json").is_file():
        raise UsageError(f"resume={str(run_dir)!r} holds no config.json; give the folder of an earlier run")
    saved = config_lib.from_dict(json.loads((run_dir / "config.json").read_text()))
    # How the earlier run was launched (its processes) is not part of the run: only this command's dist.* count.
    saved = dataclasses.replace(saved, dist=config_lib.DistConfig())
    config = config_lib.apply_overrides(saved, overrides)
    config_lib.validate(config)
    old, new = config_lib.flatten(config_lib.to_dict(saved)), config_lib.flatten(config_lib.to_dict(config))
    changed = [k for k in config_lib.SHAPE_KEYS if old[k] != new[k]]
    if changed:
        raise UsageError(
            f"resume cannot change {', '.join(f'{k} ({old[k]!r} -> {new[k]!r})' for k in changed)}: these set the "
            f"shapes of the saved state; start a new run instead"
        )
    return config


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help", "help") for a in args):
        print(_help())
        return 0
    try:
        overrides = config_lib.parse_args(args)
        resume = overrides.pop("resume", None)
        if resume is not None:
            if "run_dir" in overrides or "config" in overrides:
                raise UsageError("resume= continues the run in its own folder; drop run_dir= and config=")
            run_dir = pathlib.Path(resume)
            config = _resume_config(run_dir, overrides)
            config = config_lib.apply_overrides(config, {"run_dir": str(run_dir)})
        else:
            config = config_lib.from_args(args)
            stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
            run_dir = pathlib.Path(config.run_dir or f"runs/{config.env}-{config.arch}-s{config.seed}-{stamp}")
            if run_dir.exists() and any(run_dir.iterdir()):
                raise UsageError(f"run_dir={str(run_dir)!r} already holds files; choose another run_dir=, or "
                                 f"continue it with resume={run_dir} (nothing was changed)")
            config = config_lib.apply_overrides(config, {"run_dir": str(run_dir)})
    except (config_lib.ConfigError, UsageError) as error:
        return _fail(str(error))
    from rcnjax.mesh import MeshError, expose_cpu_cores

    expose_cpu_cores()
    import jax

    try:
        return _run(config, run_dir, resuming=resume is not None)
    except MeshError as error:
        return _fail(str(error))
    except jax.errors.JaxRuntimeError as error:
        if "RESOURCE_EXHAUSTED" not in str(error):
            raise
        detail = str(error).split("RESOURCE_EXHAUSTED: ", 1)[-1].splitlines()[0]
        return _fail(f"population={config.population} with trials={config.trials} needs more memory than this "
                     f"machine has ({detail}); choose a smaller population= or trials=")


def _run(config: config_lib.Config, run_dir: pathlib.Path, resuming: bool) -> int:
    from rcnjax import mesh

    mesh.initialize_distributed(config.dist)  # before JAX touches a backend
    import jax
    import numpy as np

    from rcnjax.checkpoint import CheckpointError, Checkpoints
    from rcnjax.trainer import METRIC_COLUMNS, make_setup, train
    from rcnjax.trials import SUMMARY_COLUMNS, median_trials_mean, summarize

    # Every process computes; only process 0 prints and writes files (orbax coordinates the checkpoints).
    main_process = mesh.is_main_process()
    say = print if main_process else (lambda *args, **kwargs: None)
    if main_process:
        run_dir.mkdir(parents=True, exist_ok=True)
    checkpoints = Checkpoints(run_dir, keep=config.keep_checkpoints)
    setup = make_setup(config)
    state, rows, wall_offset = None, [], 0.0
    if resuming and checkpoints.latest_step() is None:
        # Killed before its first checkpoint: the seed fixes every step, so starting over is the exact resume.
        say(f"resuming {run_dir}: no complete checkpoint yet, starting from generation 0", flush=True)
    elif resuming:
        try:
            state, meta, step, skipped = checkpoints.restore_readable(setup.initial_state())
        except CheckpointError as error:
            return _fail(f"resume={run_dir}: {error}")
        for bad, error in skipped:
            say(f"checkpoint of generation {bad} is unreadable ({error}); falling back to an older one", flush=True)
        generations = mesh.to_host(state.generation)
        rows = _keep_rows(run_dir / "metrics.csv", generations, METRIC_COLUMNS)
        wall_offset = float(meta.get("wall_seconds", 0.0))
        say(f"resuming {run_dir} at generation {int(generations.max())}, "
            f"{int(mesh.to_host(state.timesteps).sum()):,} timesteps", flush=True)
    trials = config.trials
    best, best_generation, best_policy = np.full(trials, -np.inf), [0] * trials, None
    saved = checkpoints.best_meta()
    if saved is not None:
        best, best_generation = np.asarray(saved["eval_return"], float), list(saved["generation"])
        template = state if state is not None else setup.initial_state()
        best_policy = mesh.to_host(checkpoints.restore_best({"params": template.params,
                                                             "obs_stats": template.obs_stats}))

    resolved = config_lib.to_dict(config)
    say("config:", json.dumps(resolved), flush=True)
    csv_file = board = None
    if main_process:
        write_atomic(run_dir / "config.json", json.dumps(resolved, indent=2) + "\n")
        # Rewrite metrics.csv whole (atomically) with the rows the checkpoint covers, then append row by row.
        kept = io.StringIO()
        writer = csv.DictWriter(kept, fieldnames=METRIC_COLUMNS, lineterminator="\r\n")
        writer.writeheader()
        writer.writerows(rows)
        write_atomic(run_dir / "metrics.csv", kept.getvalue())
        csv_file = open(run_dir / "metrics.csv", "a", newline="")
        writer = csv.DictWriter(csv_file, fieldnames=METRIC_COLUMNS)

        from tensorboardX import SummaryWriter

        first = int(mesh.to_host(state.generation).max()) + 1 if state is not None else 1
        board = SummaryWriter(str(run_dir / "tb"), purge_step=first if resuming else None)
    tty = main_process and sys.stdout.isatty()
    stop = {"requested": False}

    def request_stop(signum, frame):
        if stop["requested"]:  # a second Ctrl-C: give up at once
            raise KeyboardInterrupt
        stop["requested"] = True
        print("\ninterrupt: finishing this generation, then saving a checkpoint (Ctrl-C again to abort)",
              file=sys.stderr, flush=True)

    previous_handler = signal.signal(signal.SIGINT, request_stop)
    # SIGTERM (what SLURM and other schedulers send before preemption) stops the run as Ctrl-C does.
    previous_term = signal.signal(signal.SIGTERM, request_stop) if jax.process_count() == 1 else None

    def on_start(setup, compile_seconds, cached):
        devices = setup.mesh.devices.ravel()
        say(
            f"env {config.env} ({config.resolved_physics} physics): {setup.env.observation_size} observations, "
            f"{setup.env.action_size} actions | policy {config.arch}-{config.resolved_hidden_size}"
            f"{' with biases' if config.use_bias else ''}: {setup.param_count} parameters | es {config.es.name}, "
            f"population {config.population}{f', {trials} trials' if trials > 1 else ''} | sharded over "
            f"{len(devices)} {devices[0].platform} device(s) in {jax.process_count()} process(es) | "
            f"compiled in {compile_seconds:.1f}s{' (program from the compilation cache)' if cached else ''}",
            flush=True,
        )

    last = {"row": None}

    def on_generation(new_rows, new_state):
        nonlocal best_policy
        row = _overview(new_rows)
        last["row"] = row
        improved = [r["trial"] for r in new_rows if r["eval_return"] is not None and r["eval_return"] > best[r["trial"]]]
        if improved:
            current = mesh.to_host({"params": new_state.params, "obs_stats": new_state.obs_stats})
            if best_policy is None:
                best_policy = current
            mask = np.isin(np.arange(trials), improved)
            best_policy = jax.tree_util.tree_map(
                lambda new, old: np.where(mask.reshape((-1,) + (1,) * (new.ndim - 1)), new, old), current, best_policy)
            for r in new_rows:
                if r["trial"] in improved:
                    best[r["trial"]], best_generation[r["trial"]] = r["eval_return"], r["generation"]
            checkpoints.save_best(best_policy, {"eval_return": best.tolist(), "generation": best_generation})
        if row["generation"] % config.checkpoint_every == 0:
            checkpoints.save(new_state, {"wall_seconds": row["wall_seconds"]})
        if not main_process:
            return
        for r in new_rows:
            writer.writerow({k: ("" if r[k] is None else r[k]) for k in METRIC_COLUMNS})
            for name, value in r.items():
                if value is not None and name not in ("generation", "trial"):
                    board.add_scalar(name if trials == 1 else f"trial{r['trial']}/{name}", value, r["generation"])
        csv_file.flush()
        line = _progress_line(row, config.timesteps)
        if tty:  # one line redrawn in place, cut to the terminal's width so that it never wraps
            width = shutil.get_terminal_size().columns - 1
            print(f"\r{_bar(row['timesteps'] / config.timesteps)} {line}"[: width + 1].ljust(width + 1), end="",
                  flush=True)
        else:
            print(line, flush=True)

    try:
        result = train(config, state=state, on_start=on_start, on_generation=on_generation,
                       should_stop=lambda: stop["requested"], wall_offset=wall_offset, setup=setup)
        wall = last["row"]["wall_seconds"] if last["row"] else wall_offset
        checkpoints.save(result.state, {"wall_seconds": wall})
    finally:
        signal.signal(signal.SIGINT, previous_handler)
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
        if main_process:
            csv_file.close()
            board.close()
        checkpoints.close()
    if tty:
        print()
    generation = int(mesh.to_host(result.state.generation).max())
    if stop["requested"]:
        say(f"stopped at generation {generation}; checkpoint saved. Resume with:\n"
            f"  python -m rcnjax.train resume={run_dir}", flush=True)
        return 130
    final = None
    if main_process:
        with open(run_dir / "metrics.csv", newline="") as f:
            saved_rows = list(csv.DictReader(f))
        summary = summarize(saved_rows)
        last_eval = {r["trial"]: float(r["eval_return"]) for r in saved_rows if r["eval_return"] not in ("", None)}
        final = median_trials_mean(list(last_eval.values())) if last_eval else None
        text = io.StringIO()
        summary_writer = csv.DictWriter(text, fieldnames=SUMMARY_COLUMNS)
        summary_writer.writeheader()
        summary_writer.writerows(summary)
        write_atomic(run_dir / "summary.csv", text.getvalue())
    label = "final eval_return" + (" (mean of the median trials' last evaluations)" if trials > 1 else "")
    say(
        f"done: {generation} generations, {int(mesh.to_host(result.state.timesteps).sum()):,} timesteps in "
        f"{result.wall_seconds:.1f}s (+{result.compile_seconds:.1f}s compile) | {label} "
        f"{'n/a' if final is None else f'{final:.1f}'} | best eval_return "
        f"{', '.join(f'{b:.1f}' for b in best)} | wrote {run_dir}/metrics.csv",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
