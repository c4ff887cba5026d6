"""`python -m rcnjax.train env=hopper arch=rcn [key=value ...]`: trains one policy and writes its run folder.

This module and the other `python -m` entry points are the only ones that parse arguments, print or write files.
"""

from __future__ import annotations

import csv
import datetime
import json
import os
import pathlib
import sys

from rcnjax import config as config_lib

USAGE = """usage: python -m rcnjax.train [key=value ...]

  env=hopper arch=rcn        task and policy (see the keys below)
  es=openai|paper            ES preset; es.KEY=VALUE adjusts one of its values
  config=FILE                load a saved config (JSON or YAML) first; later key=value words adjust it

Writes RUN_DIR/config.json and RUN_DIR/metrics.csv (RUN_DIR: run_dir=, or runs/<env>-<arch>-s<seed>-<time>).
"""


def _fail(message: str) -> int:
    print(f"rcnjax.train: error: {message}", file=sys.stderr)
    return 2


def _help() -> str:
    docs = config_lib.field_docs()
    defaults = config_lib._flatten(config_lib.to_dict(config_lib.Config()))
    lines = [USAGE, "keys (default):"]
    for key in config_lib.KEYS:
        lines.append(f"  {key}={defaults[key]}".ljust(40) + f" {docs.get(key, '')}")
    return "\n".join(lines)


def _write_atomic(path: pathlib.Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _duration(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


def _progress_line(row: dict, total: int) -> str:
    eval_text = f"{row['eval_return']:9.1f}" if row["eval_return"] is not None else " " * 9
    done = row["timesteps"] / max(row["wall_seconds"], 1e-9)
    eta = (total - row["timesteps"]) / max(done, 1e-9)
    return (
        f"gen {row['generation']:5d} | steps {row['timesteps']:>11,} | fitness mean {row['fitness_mean']:9.1f} "
        f"max {row['fitness_max']:9.1f} | eval {eval_text} | {row['steps_per_second']:8,.0f} steps/s "
        f"| ETA {_duration(eta)}"
    )


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help", "help") for a in args):
        print(_help())
        return 0
    try:
        config = config_lib.from_args(args)
    except config_lib.ConfigError as error:
        return _fail(str(error))

    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = pathlib.Path(config.run_dir or f"runs/{config.env}-{config.arch}-s{config.seed}-{stamp}")
    if run_dir.exists() and any(run_dir.iterdir()):
        return _fail(f"run_dir={str(run_dir)!r} already holds files; choose another run_dir= (nothing was changed)")
    run_dir.mkdir(parents=True, exist_ok=True)
    resolved = config_lib.to_dict(config)
    resolved["run_dir"] = str(run_dir)
    _write_atomic(run_dir / "config.json", json.dumps(resolved, indent=2) + "\n")
    print("config:", json.dumps(resolved, sort_keys=False), flush=True)

    from rcnjax.trainer import METRIC_COLUMNS, train  # imports JAX; kept out of the bad-input path

    csv_file = open(run_dir / "metrics.csv", "w", newline="")
    writer = csv.DictWriter(csv_file, fieldnames=METRIC_COLUMNS)
    writer.writeheader()
    csv_file.flush()

    def on_start(setup, compile_seconds):
        print(
            f"env {config.env}: {setup.env.observation_size} observations, {setup.env.action_size} actions | "
            f"policy {config.arch}-{config.resolved_hidden_size}{' with biases' if config.use_bias else ''}: "
            f"{setup.param_count} parameters | es {config.es.name}, population {config.population} | "
            f"compiled in {compile_seconds:.1f}s",
            flush=True,
        )

    def on_generation(row):
        writer.writerow({k: ("" if row[k] is None else row[k]) for k in METRIC_COLUMNS})
        csv_file.flush()
        print(_progress_line(row, config.timesteps), flush=True)

    try:
        result = train(config, on_start=on_start, on_generation=on_generation)
    finally:
        csv_file.close()
    evals = [(r["eval_return"], r["generation"]) for r in result.metrics if r["eval_return"] is not None]
    final = f"{evals[-1][0]:.1f}" if evals else "n/a"
    best = f"{max(evals)[0]:.1f} (generation {max(evals)[1]})" if evals else "n/a"
    print(
        f"done: {len(result.metrics)} generations, {int(result.state.timesteps):,} timesteps in "
        f"{result.wall_seconds:.1f}s (+{result.compile_seconds:.1f}s compile) | final eval_return {final} | "
        f"best eval_return {best} | wrote {run_dir}/metrics.csv",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
