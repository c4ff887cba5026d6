"""`python -m rcnjax.train env=hopper arch=rcn [key=value ...]`: trains one policy and writes its run folder.

`python -m rcnjax.train resume=runs/<name> [key=value ...]` continues a run from its newest checkpoint.
The CLI parses the words, turns Ctrl-C and SIGTERM into a clean stop and prints the progress; the run itself
(its folder, resume, checkpoints, best policies) is `rcnjax.runs.run`, which Python code calls the same way.
"""

from __future__ import annotations

import math
import os
import shlex
import shutil
import signal
import sys

from rcnjax import config as config_lib
from rcnjax import options, procs
from rcnjax.algos.spec import median
from rcnjax.names import ARCH_NAMES, BRAX_NAMES, GYM_NAMES, STATIONARY_NAMES
from rcnjax.run_folder import RunError, RunFolder, resume_config
from rcnjax.signals import two_signal_stop

USAGE = """usage: python -m rcnjax.train [key=value ...]
       python -m rcnjax.train resume=RUN_DIR [key=value ...]

  env=hopper arch=rcn        task and policy (see the keys below)
{algorithms}
  config=FILE                load a saved config (JSON or YAML) first; later key=value words adjust it
  resume=RUN_DIR             continue RUN_DIR from its newest checkpoint (for example with a larger timesteps=)
  procs=N                    train as N processes, one per core

Writes RUN_DIR/config.json, metrics.csv, TensorBoard events (tb/), checkpoints/ and best/
(RUN_DIR: run_dir=, or runs/<env>-<arch>-s<seed>-<time>). Ctrl-C saves a checkpoint and exits with status 130.
"""


def _fail(message: str) -> int:
    print(f"rcnjax.train: error: {message}", file=sys.stderr)
    return 2


def _help() -> str:
    import dataclasses

    docs, algorithms = config_lib.field_docs(), config_lib.ALGORITHMS.values()
    lines = [USAGE.format(algorithms="\n".join(f"  {words}".ljust(28) + f" {what}"
                                                for spec in algorithms for words, what in spec.usage))]
    for title, keys, defaults in (
            ("the experiment's keys (default), saved in config.json:", config_lib.KEYS, config_lib.Config()),
            ("the launch's keys (default), not saved: give them again on resume:", config_lib.LAUNCH_KEYS,
             config_lib.Launch())):
        values = config_lib.flatten(dataclasses.asdict(defaults))
        lines.append(title)
        lines.extend(f"  {_key_words(key, values[key])}".ljust(40) + f" {docs.get(key, '')}" for key in keys)
    lines += ["env= (tasks):", f"  Gymnasium's, exact: {', '.join(GYM_NAMES)}", f"  brax's: {', '.join(BRAX_NAMES)}",
              f"arch= (architectures): {', '.join(ARCH_NAMES)}", "algo= (algorithms):",
              *(f"  {spec.name}: {spec.doc}" for spec in algorithms)]
    lines.extend(line for spec in algorithms for line in spec.help_lines())
    return "\n".join(lines)


def _key_words(key: str, default) -> str:
    """How `--help` shows a key: KEY=DEFAULT, or the words of a mapping key (named values)."""
    if key == "sweep":
        return "sweep.KEY=V1,V2,..."
    return f"{key}.NAME=VALUE" if isinstance(default, dict) else f"{key}={default}"


def _duration(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


class Eta:
    """Seconds left in a run, from its rate of timesteps over about the last `window` seconds of wall time: the
    timesteps over the seconds of its generations, each weighed by how long ago it ran (decaying exponentially), so a
    generation's checkpoint or an evaluation counts for the time it took. A run's rate climbs as its episodes
    lengthen, dips while the machine is busy and drops to nothing while the process is stopped; a generation that
    takes more than `pause` times what the rate expects counts as `pause` times (a stopped process does not set the
    ETA of the hours after it). Smoothing over generations instead misled two ways: the median of the last ten
    generations' rates swung the ETA of a 20-minute hopper run from 50m to 1h12m to 24m (tests/test_cli.py replays
    recorded runs), and the mean of their rates, over a Walker2d-v4 run of 0.2 s generations each tenth of which
    saved a checkpoint, printed 2h07m and two minutes later 1h22m, where its rate over those two minutes left 1h49m
    (the mean of rates overweighs the fast generations: 6,258 steps/s over its last 2,000, against 5,666 over their
    time). `timesteps` counts every trial's, each up to its budget."""

    def __init__(self, total: int, window: float = 120.0, pause: float = 3.0):
        self.total, self.window, self.pause = total, window, pause
        self.steps = self.seconds = 0.0
        self.last = None

    def update(self, timesteps: int, wall_seconds: float) -> float:
        if self.last is not None and wall_seconds > self.last[1]:
            steps, seconds = timesteps - self.last[0], wall_seconds - self.last[1]
            if self.steps:
                seconds = min(seconds, self.pause * steps * self.seconds / self.steps)
            decay = math.exp(-seconds / self.window)
            self.steps, self.seconds = self.steps * decay + steps, self.seconds * decay + seconds
        self.last = (timesteps, wall_seconds)
        # Before two generations (or at a resumed run's first), the run's average rate.
        rate = self.steps / self.seconds if self.steps else timesteps / max(wall_seconds, 1e-9)
        return max(self.total - timesteps, 0) / max(rate, 1e-9)


def _progress_line(algorithm, row: dict, eta: float, distance: bool = True) -> str:
    """One generation's line, its training words `algorithm`'s (`AlgorithmSpec.progress`); `distance`: the task
    goes forward, so the evaluation's forward distance is shown."""
    eval_text = f"{row['eval_return']:9.1f}" if row["eval_return"] is not None else " " * 9
    if distance:
        shown = row.get("eval_distance")
        eval_text += " " * 11 if shown is None else f" ({shown:6.2f} m)"
    return (
        f"{algorithm.unit} {row['generation']:5d} | steps {row['timesteps']:>11,} | {algorithm.progress(row)} | "
        f"eval {eval_text} | "
        f"{row['steps_per_second']:8,.0f} steps/s | {_duration(row['wall_seconds'])} elapsed, ETA {_duration(eta)}"
    )


def _bar(fraction: float, width: int = 24) -> str:
    filled = int(round(min(max(fraction, 0.0), 1.0) * width))
    return f"[{'#' * filled}{'.' * (width - filled)}] {100 * min(fraction, 1.0):3.0f}%"


def _overview(algorithm, rows: list[dict]) -> dict:
    """One progress row for a generation of several trials: medians (the training words' values `algorithm`'s
    `AlgorithmSpec.overview`)."""
    if len(rows) == 1:
        return rows[0]
    return {**rows[0], "generation": max(r["generation"] for r in rows), "timesteps": int(median(rows, "timesteps")),
            **algorithm.overview(rows), "eval_return": median(rows, "eval_return"),
            "eval_distance": median(rows, "eval_distance")}


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if any(a in options.HELP_WORDS for a in args):
        options.print_help(_help())
        return 0
    try:  # the words and folders are checked before JAX and the physics are imported: a mistake fails at once
        pairs = options.split_words(args)
        resume = pairs.pop("resume", None)
        if resume is None:
            config, launch = config_lib.from_words(args)
        else:
            if "run_dir" in pairs or "config" in pairs:
                raise RunError("resume= continues the run in its own folder; drop run_dir= and config=")
            launch_words = [f"{k}={v}" for k, v in pairs.items() if k in config_lib.LAUNCH_KEYS]
            _, launch = config_lib.from_words([*launch_words, f"run_dir={resume}"])
            config = resume_config(resume, {k: v for k, v in pairs.items() if k not in config_lib.LAUNCH_KEYS})
            if _at_budget(resume, config):
                return 0
    except (config_lib.ConfigError, RunError) as error:
        return _fail(str(error))
    if launch.procs > 1:
        return _launch_processes(args, config, launch, resuming=resume is not None)
    from rcnjax.mesh import MeshError, expose_cpu_cores

    expose_cpu_cores()
    import jax

    from rcnjax.cbuild import BuildError

    try:
        return _train(config, launch, resuming=resume is not None)
    except (MeshError, RunError, config_lib.ConfigError) as error:
        return _fail(str(error))
    except BuildError as error:
        return _fail(str(error))
    except jax.errors.JaxRuntimeError as error:
        from rcnjax.tasks.physics_c import engine_failure

        failure = engine_failure(error)
        if failure:  # MuJoCo failed a simulation: its message, on one line
            return _fail(f"{failure} (the run folder keeps its last checkpoint)")
        if "RESOURCE_EXHAUSTED" not in str(error):
            raise
        detail = str(error).split("RESOURCE_EXHAUSTED: ", 1)[-1].splitlines()[0]
        size, _, key = config.parallel
        return _fail(f"{key}={size} with {config.trial_count} trials needs more memory than this machine has "
                     f"({detail}); choose a smaller {key}= or trials=")


def _command() -> str:
    """How this interpreter runs the CLI, for the commands the CLI prints."""
    return f"{shlex.quote(sys.executable)} -m rcnjax.train"


def _at_budget(run_dir: str, config: config_lib.Config) -> bool:
    """Says so where a finished run is resumed at its own budget (nothing would train) and returns True."""
    folder = RunFolder(run_dir)
    if not folder.finished or config.timesteps > folder.config().timesteps:
        return False
    print(f"{run_dir} finished at its budget of timesteps={config.timesteps:,}; nothing to train. To train it "
          f"further, resume with a larger budget:\n  {_command()} resume={run_dir} timesteps={2 * config.timesteps}")
    return True


def _launch_processes(args: list[str], config: config_lib.Config, launch: config_lib.Launch, resuming: bool) -> int:
    """procs=N: the same words in N pinned processes (`rcnjax.procs`), after the checks whose errors every
    process would print."""
    from rcnjax.runs import check_new_run_dir, default_run_dir

    size, pair, key = config.parallel
    if size % (launch.procs * pair):
        return _fail(f"{key}={size} does not split over procs={launch.procs} processes in whole "
                     f"{'antithetic pairs' if pair == 2 else 'members'}; choose a multiple of {launch.procs * pair}, "
                     f"or another procs=")
    if launch.devices not in (None, launch.procs):
        return _fail(f"devices={launch.devices} is not valid with procs={launch.procs} (one device per process): "
                     f"leave devices= out")
    words = [w for w in args if not w.startswith("procs=")]
    if not resuming and launch.run_dir is None:  # every process must write to the same new folder
        words.append(f"run_dir={default_run_dir(config)}")
    elif not resuming:
        try:
            check_new_run_dir(launch.run_dir)
        except RunError as error:
            return _fail(str(error))
    return procs.launch(words, launch.procs)


def _train(config: config_lib.Config, launch: config_lib.Launch, resuming: bool) -> int:
    """The run, with Ctrl-C and SIGTERM as a clean stop and the progress line on the terminal."""
    import jax
    import numpy as np

    from rcnjax import runs
    from rcnjax.mesh import to_host

    stop = {"requested": False}

    def abort():  # a second Ctrl-C: give up at once
        raise KeyboardInterrupt

    # SIGTERM (what SLURM and other schedulers send before preemption) stops a run as Ctrl-C does; under several
    # processes JAX's preemption notifier takes it and the run layer stops every process at one generation.
    signums = (signal.SIGINT,) if launch.dist.enabled else (signal.SIGINT, signal.SIGTERM)
    stopping = two_signal_stop(lambda: stop.update(requested=True), abort, "\ninterrupt: finishing this "
                               "generation, then saving a checkpoint (Ctrl-C again to abort)", signums)
    printing, eta = {"tty": False}, Eta(config.timesteps * config.trial_count)
    distance = config.env not in STATIONARY_NAMES

    def on_start(setup, compile_seconds, cached):
        printing["tty"] = jax.process_index() == 0 and sys.stdout.isatty()
        if jax.process_index() == 0:
            print(_start_line(config, setup, compile_seconds, cached), flush=True)

    def on_generation(rows, state):
        if jax.process_index() == 0:
            # Every trial's timesteps up to the budget, from the state: rows come only from the trials still
            # training, so a resumed run's finished trials are in no row.
            done = int(np.minimum(to_host(state.timesteps), config.timesteps).sum())
            row = _overview(config.algorithm, rows)
            left = eta.update(done, row["wall_seconds"])
            _print_progress(config.algorithm, row, config.timesteps, left, printing["tty"], distance)

    with stopping:
        outcome = runs.run(config, launch=launch, resume=resuming, on_start=on_start, on_generation=on_generation,
                           should_stop=lambda: stop["requested"])
    if printing["tty"]:
        print()
    if jax.process_index() != 0:
        return 130 if outcome.stopped else 0
    if outcome.stopped:
        launched = os.environ.get(procs.LAUNCHED)
        print(f"stopped after {_generation(outcome.result.state)} {config.algorithm.units}; checkpoint saved. "
              f"Resume with:\n  {_command()} resume={outcome.run_dir}{f' procs={launched}' if launched else ''}",
              flush=True)
        return 130
    print(_done_line(config, outcome), flush=True)
    return 0


def _done_line(config: config_lib.Config, outcome) -> str:
    """The summary of a finished run: its length, its final and best evaluations, where its rows are."""
    state = outcome.result.state
    label = "final eval_return" + (" (mean of the median trials' last evaluations)" if config.trials > 1 else "")
    if config.sweep:
        keys = [k for k, _ in config.sweep]
        finals = "; ".join(f"{' '.join(f'{k}={v:g}' for k, v in zip(keys, point))}: {final:.1f}"
                           for point, final in sorted(outcome.finals.items()))
        summary = f"{label} per point: {finals}"
    else:
        final = outcome.final_eval_return
        summary = (f"{label} {'n/a' if final is None else f'{final:.1f}'} | best eval_return "
                   f"{', '.join(f'{b:.1f}' for b in outcome.best.eval_return)}")
    return (f"done: {_generation(state)} {config.algorithm.units}, {_timesteps(state):,} timesteps in "
            f"{outcome.result.wall_seconds:.1f}s (+{outcome.result.compile_seconds:.1f}s compile) | {summary} | "
            f"wrote {outcome.run_dir}/metrics.csv")


def _generation(state) -> int:
    from rcnjax.mesh import to_host

    return int(to_host(state.generation).max())


def _timesteps(state) -> int:
    from rcnjax.mesh import to_host

    return int(to_host(state.timesteps).sum())


def _start_line(config, setup, compile_seconds: float, cached: bool) -> str:
    import jax

    devices = setup.mesh.devices.ravel()
    trials = config.trial_count
    return (
        f"env {config.env} ({config.resolved_physics} physics): {setup.env.observation_size} observations, "
        f"{setup.env.action_size} actions | policy {config.arch}-{config.resolved_hidden_size}"
        f"{' with biases' if config.use_bias else ''}: {setup.param_count} parameters | {config.algorithm.describe(config)}"
        f"{f', {trials} trials' if trials > 1 else ''}"
        f"{f' ({len(config.points)} sweep points)' if config.sweep else ''} | sharded over "
        f"{len(devices)} {devices[0].platform} device(s) in {jax.process_count()} process(es) | "
        f"compiled in {compile_seconds:.1f}s{' (program from the compilation cache)' if cached else ''}"
    )


def _print_progress(algorithm, row: dict, total: int, eta: float, tty: bool, distance: bool = True) -> None:
    line = _progress_line(algorithm, row, eta, distance)
    if tty:  # one line redrawn in place, cut to the terminal's width so that it never wraps
        width = shutil.get_terminal_size().columns - 1
        print(f"\r{_bar(row['timesteps'] / total)} {line}"[: width + 1].ljust(width + 1), end="", flush=True)
    else:
        print(line, flush=True)


if __name__ == "__main__":
    sys.exit(main())
