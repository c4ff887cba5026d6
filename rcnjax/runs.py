"""Run folders: training into a folder that holds everything a run needs to be continued, plotted and evaluated.

The one run layer behind `python -m rcnjax.train` and `rcnjax.run(...)` from Python. A run folder holds
config.json, metrics.csv (one row per trial and generation), summary.csv (statistics across trials), TensorBoard
events (tb/), checkpoints/ (the whole state, the newest few generations) and best/ (each trial's best evaluated
policy). `run(..., resume=True)` continues a folder exactly where its newest readable checkpoint left it.
Under several processes every process computes; process 0 writes the files (orbax coordinates the checkpoints).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
from typing import Any, Callable, NamedTuple

import jax
import numpy as np

from rcnjax import config as config_lib
from rcnjax import mesh
from rcnjax.checkpoint import CheckpointError, Checkpoints
from rcnjax.columns import names
from rcnjax.loop import AlgorithmFactory, TrainResult, make_setup, train
from rcnjax.model import policy_arguments
from rcnjax.run_folder import RunError, RunFolder, resume_config  # noqa: F401  (part of the run layer's API)
from rcnjax.trials import SUMMARY_COLUMNS, final_returns, summarize


class Best(NamedTuple):
    """Each trial's best evaluation so far and the policy that made it."""

    eval_return: np.ndarray  # (trials,) float, -inf before the first evaluation
    generation: list[int]
    policy: Any  # {"params", "obs_stats"} with a leading trial axis (numpy), or None before the first


def no_best(trials: int) -> Best:
    return Best(np.full(trials, -np.inf), [0] * trials, None)


def pick_best(best: Best, rows: list[dict], policy: Callable[[], Any]) -> tuple[Best, list[int]]:
    """The best policies after a generation's metrics `rows`: a trial whose eval_return beats its best takes the
    current policy (`policy()`: every trial's, leading trial axis; read only when some trial improved).
    Returns the new Best and the trials that improved."""
    improved = [r["trial"] for r in rows if r["eval_return"] is not None and r["eval_return"] > best.eval_return[r["trial"]]]
    if not improved:
        return best, []
    current = policy()
    mask = np.isin(np.arange(len(best.eval_return)), improved)
    old = current if best.policy is None else best.policy
    chosen = jax.tree_util.tree_map(
        lambda new, kept: np.where(mask.reshape((-1,) + (1,) * (np.ndim(new) - 1)), new, kept), current, old)
    eval_return, generation = best.eval_return.copy(), list(best.generation)
    for r in rows:
        if r["trial"] in improved:
            eval_return[r["trial"]], generation[r["trial"]] = r["eval_return"], r["generation"]
    return Best(eval_return, generation, chosen), improved


class RunResult(NamedTuple):
    """What `run` returns."""

    result: TrainResult  # the final states and the metrics of the generations run in this call
    run_dir: pathlib.Path
    stopped: bool  # should_stop (or a preemption) ended it, or should_stop asked during its last generation
    best: Best
    final_eval_return: float | None  # the mean of the median trials' last evaluations (one trial: its last; a
    # sweep: None, see `finals`)
    finals: dict[tuple[float, ...], float] | None = None  # per sweep point (its values, in config.sweep's order)


def _check_processes_agree(config: config_lib.Config, launch: config_lib.Launch) -> None:
    """Every process of a multi-process run must train the same config into the same folder; otherwise orbax's
    first collective save would wait forever."""
    if jax.process_count() == 1:
        return
    from jax.experimental import multihost_utils

    settings = {**dataclasses.asdict(launch), "dist": None, "run_dir": str(pathlib.Path(launch.run_dir).resolve())}
    text = json.dumps([config_lib.to_dict(config), settings], sort_keys=True)
    digest = np.frombuffer(hashlib.sha256(text.encode()).digest(), np.uint8)
    digests = np.asarray(multihost_utils.process_allgather(digest))
    differ = [i for i in range(len(digests)) if not np.array_equal(digests[i], digests[0])]
    if differ:
        raise RunError(f"the processes of this run were given different settings: process(es) "
                       f"{', '.join(map(str, differ))} differ from process 0 (run_dir= or another key); launch every "
                       f"process with the same key=value words apart from dist.process_id")


def run(
    config: config_lib.Config,
    run_dir: str | pathlib.Path | None = None,
    *,
    launch: config_lib.Launch | None = None,
    resume: bool = False,
    on_start: Callable | None = None,
    on_generation: Callable[[list[dict], Any], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    say: Callable[[str], None] = lambda message: print(message, flush=True),
    algorithm: AlgorithmFactory | None = None,
) -> RunResult:
    """Trains `config` into a run folder, or continues one.

    Args:
      config: the run's config (for `resume=True`, usually `resume_config(run_dir)`).
      run_dir: the folder; None takes launch.run_dir, or makes runs/<env>-<arch>-s<seed>-<time>.
      launch: devices, processes, checkpointing and compilation cache (`rcnjax.config.Launch`); None: defaults.
      resume: continue `run_dir` from its newest readable checkpoint (from generation 0 when it has none); a new
        run (False) refuses a folder that already holds files.
      on_start: called as by `rcnjax.loop.train`.
      on_generation: called after each generation, after the run layer's own work (rows written, best policy
        and checkpoint saved), with its rows and the state after it.
      should_stop: polled after every generation; True saves a checkpoint and returns
        (`stopped`). Under several processes a SIGTERM to any of them stops every one at the same generation
        (JAX's preemption sync point).
      say: where the run's messages go (resume and fallback notices); process 0's only.
      algorithm: builds the algorithm (`rcnjax.loop.AlgorithmFactory`); None: the one the config names.
    """
    launch = launch or config_lib.Launch()
    run_dir = pathlib.Path(run_dir or launch.run_dir or default_run_dir(config))
    launch = dataclasses.replace(launch, run_dir=str(run_dir))
    mesh.initialize_distributed(launch.dist)  # before JAX touches a backend
    if launch.procs > 1:
        raise RunError("procs= is the command line's (python -m rcnjax.train ... procs=N); from Python, start one "
                       "process per core with the dist.* settings")
    if not resume:
        check_new_run_dir(run_dir)
    _check_processes_agree(config, launch)
    main_process = mesh.is_main_process()
    if not main_process:
        say = lambda message: None
    if main_process:
        run_dir.mkdir(parents=True, exist_ok=True)
    checkpoints = Checkpoints(run_dir, keep=launch.keep_checkpoints)
    try:
        return _Run(config, launch, checkpoints, main_process, say, algorithm).train(resume, on_start,
                                                                                     on_generation, should_stop)
    finally:
        checkpoints.close()


def resume(run_dir: str | pathlib.Path, overrides: dict[str, Any] | None = None, **kwargs) -> RunResult:
    """Continues the run in `run_dir` (see `run`), with `overrides` such as {"timesteps": 2_000_000}."""
    return run(resume_config(run_dir, overrides), run_dir, resume=True, **kwargs)


def check_new_run_dir(run_dir: str | pathlib.Path) -> None:
    """Raises RunError if a new run may not start in `run_dir` (it holds files; empty folders do not count)."""
    run_dir = pathlib.Path(run_dir)
    if run_dir.exists() and any(not p.is_dir() for p in run_dir.rglob("*")):
        raise RunError(f"run_dir={str(run_dir)!r} already holds files; choose another run_dir=, or continue it "
                       f"with resume={run_dir} (nothing was changed)")


def default_run_dir(config: config_lib.Config) -> str:
    """runs/<env>-<arch>-s<seed>-<time>."""
    import datetime

    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return f"runs/{config.env}-{config.arch}-s{config.seed}-{stamp}"


class _Run:
    """The files of one run while it trains: restored state, metrics rows, best policies, writers."""

    def __init__(self, config, launch, checkpoints, main_process, say, algorithm=None):
        self.config, self.launch, self.checkpoints = config, launch, checkpoints
        self.run_dir = pathlib.Path(launch.run_dir)
        self.folder = RunFolder(self.run_dir)
        self.main_process, self.say = main_process, say
        self.setup = make_setup(config, launch, algorithm)
        self.columns = names(self.setup.columns)
        self.sweep_keys = tuple(k for k, _ in config.sweep)

    def restore(self, resume: bool):
        """(state or None, kept metrics rows, wall seconds already spent) of the folder."""
        if not resume:
            return None, [], 0.0
        if self.checkpoints.latest_step() is None:
            # Killed before its first checkpoint: the seed fixes every step, so starting over is the exact resume.
            self.say(f"resuming {self.run_dir}: no complete checkpoint yet, starting from generation 0")
            return None, [], 0.0
        try:
            state, meta, _, skipped = self.checkpoints.restore_readable(self.setup.state_template())
        except CheckpointError as error:
            raise RunError(f"resume={self.run_dir}: {error}") from None
        for bad, error in skipped:
            self.say(f"checkpoint of generation {bad} is unreadable ({error}); falling back to an older one")
        generations = mesh.to_host(state.generation)
        self.say(f"resuming {self.run_dir} at generation {int(generations.max())}, "
                 f"{int(mesh.to_host(state.timesteps).sum()):,} timesteps")
        return state, self.folder.kept_rows(generations, self.columns), float(meta.get("wall_seconds", 0.0))

    def restore_best(self, state) -> Best:
        saved = self.checkpoints.best_meta()
        if saved is None:
            return no_best(self.config.trial_count)
        template = state if state is not None else self.setup.state_template()
        policy = self.checkpoints.restore_best({"params": template.params, "obs_stats": template.obs_stats})
        return Best(np.asarray(saved["eval_return"], float), list(saved["generation"]), mesh.to_host(policy))

    def open_writers(self, rows: list[dict], first_generation: int, resume: bool):
        """config.json and policy.json; metrics.csv rewritten whole (atomically) with the rows the checkpoint
        covers, then appended row by row; TensorBoard events past the checkpoint purged; a finished run's
        summary.csv removed (it trains on to a larger budget: until it reaches that, it is not finished)."""
        from tensorboardX import SummaryWriter

        self.folder.summary_file.unlink(missing_ok=True)
        self.folder.write_config(self.config)
        self.folder.write_policy_arguments(policy_arguments(self.config, self.setup.model.env))
        self.metrics = self.folder.open_metrics(self.columns, rows)
        self.board = SummaryWriter(str(self.run_dir / "tb"), purge_step=first_generation if resume else None)

    def write_rows(self, rows: list[dict]) -> None:
        self.metrics.write(rows)
        for r in rows:
            for name, value in r.items():
                if value is not None and name not in ("generation", "trial"):
                    tag = name if self.config.trial_count == 1 else f"trial{r['trial']}/{name}"
                    self.board.add_scalar(tag, value, r["generation"])

    def write_summary(self, rows: list[dict]) -> dict[tuple[float, ...], float]:
        """summary.csv from every row of the run (per sweep point); returns the final eval_return statistics."""
        self.folder.write_summary(summarize(rows, self.sweep_keys), (*self.sweep_keys, *SUMMARY_COLUMNS))
        return final_returns(rows, self.sweep_keys)

    def generation_done(self, rows: list[dict], policy: Callable[[], Any], state) -> None:
        """After each generation: the best policies, the periodic checkpoint (at each multiple of
        checkpoint_every), the rows."""
        self.best, improved = pick_best(self.best, rows, lambda: mesh.to_host(policy()))
        if improved:
            self.checkpoints.save_best(self.best.policy, {"eval_return": self.best.eval_return.tolist(),
                                                          "generation": self.best.generation})
        self.generation, self.wall_seconds = max(r["generation"] for r in rows), rows[0]["wall_seconds"]
        every = self.launch.checkpoint_every
        if self.generation // every > self.saved // every:
            self.checkpoints.save(state, {"wall_seconds": self.wall_seconds})
            self.saved = self.generation
        if self.main_process:
            self.write_rows(rows)

    def train(self, resume, on_start, on_generation, should_stop) -> RunResult:
        config = self.config
        state, rows, self.wall_seconds = self.restore(resume)
        self.best, self.generation = self.restore_best(state), None
        self.saved = int(mesh.to_host(state.generation).max()) if state is not None else 0  # last checkpoint's
        for line in config_lib.describe(config):  # the whole config is in config.json
            self.say(line)
        if self.main_process:
            first = int(mesh.to_host(state.generation).max()) + 1 if state is not None else 1
            self.open_writers(rows, first, resume)
        preempted = _preemption_check()

        def started(setup, compile_seconds, cached):
            if self.main_process:
                self.folder.write_compile_record(compile_seconds, cached)
            if on_start:
                on_start(setup, compile_seconds, cached)

        def after_generation(new_rows, policy, new_state):
            self.generation_done(new_rows, policy, new_state)
            if on_generation:
                on_generation(new_rows, new_state)

        def stop() -> bool:  # every process asks the preemption sync point at every generation
            return preempted(self.generation) | bool(should_stop and should_stop())

        try:
            result = train(config, state=state, on_start=started, on_generation=after_generation,
                           should_stop=stop, wall_offset=self.wall_seconds, setup=self.setup, launch=self.launch)
            self.checkpoints.save(result.state, {"wall_seconds": self.wall_seconds})
        finally:
            if self.main_process:
                self.metrics.close()
                self.board.close()
        # Stopped: ended before the budget, or asked to stop during the last generation (no summary then either).
        stopped = bool(np.any(mesh.to_host(result.state.timesteps) < config.timesteps)
                       or (should_stop and should_stop()))
        finals = self.write_summary(rows + result.metrics) if self.main_process and not stopped else None
        final = finals.get(()) if finals is not None and not config.sweep else None
        return RunResult(result, self.run_dir, stopped, self.best, final, finals if config.sweep else None)


def final_eval_return(rows: list[dict]) -> float | None:
    """The mean of the median trials' last evaluations in metrics rows (one trial: its last evaluation)."""
    return final_returns(rows).get(())


def _preemption_check() -> Callable[[int | None], bool]:
    """Under several processes: whether every process has reached JAX's preemption sync point (a SIGTERM to
    any of them, which JAX's preemption notifier catches); one process: never (the caller's should_stop)."""
    if jax.process_count() == 1:
        return lambda generation: False
    from jax.experimental import multihost_utils

    return lambda generation: generation is not None and multihost_utils.reached_preemption_sync_point(generation)
