"""The experiment's config and the launch's settings: frozen dataclasses and validation.

`Config` is what a run computes (config.json holds it): the keys every run has, and a section of settings for
each registered algorithm (`rcnjax.algos.ALGORITHMS`, whose declarations also give their presets, defaults and
checks); `Launch` is how it is launched (run folder, devices, processes, checkpointing, compilation cache), which
never changes a result. Each checks itself when it is
constructed (a `Config` that exists is valid). Two builders read them: `from_words` (a command line's `key=value`
words, both at once) and `from_dict` (a config.json, or overrides over a config), through `rcnjax.options`, which
takes each field's type, choices and checks from its metadata.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import os
import pathlib
from dataclasses import dataclass, field
from typing import Any, Optional

from rcnjax import algos, options, procs
from rcnjax.algos.spec import AlgorithmSpec, Parallel
from rcnjax.bodies import RandomizeConfig, check_bodies
from rcnjax.names import (ACTION_BOUNDS, ARCH_NAMES, DEFAULT_HIDDEN_SIZE, ENV_NAMES, GATES, PHYSICS, env_choices,
                          resolve_physics)
from rcnjax.options import checked, choice

CARRIES = ("reset", "persist")
ALGORITHMS: dict[str, AlgorithmSpec] = algos.specs()
"""Every registered algorithm's declaration (`rcnjax.algos.ALGORITHMS`), by its algo= name."""

ConfigError = options.OptionError
"""A bad key, value or combination in a config; the message names the problem and the valid choices."""


@dataclass(frozen=True)
class SolverConfig:
    """MJX constraint-solver settings; none keeps the env registry's default for the task."""

    iterations: Optional[int] = checked(None, "at_least_1")
    """Newton solver iterations (fewer is much faster on CPU)."""
    ls_iterations: Optional[int] = checked(None, "at_least_1")
    """Line-search iterations per solver iteration."""


@dataclass(frozen=True)
class DistConfig:
    """A run over several processes (hosts) with jax.distributed; leave unset for one process, or for a cluster
    (such as SLURM) that `jax.distributed.initialize()` detects by itself (then set dist.auto=true)."""

    coordinator: Optional[str] = None
    """HOST:PORT of process 0, which every process connects to."""
    num_processes: Optional[int] = checked(None, "at_least_1")
    """Number of processes in the run."""
    process_id: Optional[int] = checked(None, "index")
    """This process's index, 0 to num_processes - 1."""
    auto: bool = False
    """Let jax.distributed.initialize() find the coordinator and process ids in the environment (SLURM...)."""

    @property
    def enabled(self) -> bool:
        """Whether the run spans several processes."""
        return self.auto or self.coordinator is not None


@dataclass(frozen=True)
class RunKeys:
    """The keys every run has, whatever its algorithm (`Config` adds a section for each algorithm)."""

    env: str = field(default="hopper", metadata={"shape": True})
    """Task name."""
    arch: str = field(default="rcn", metadata={"choices": ARCH_NAMES, "shape": True})
    """Policy architecture: mlp, scn, rnn, rcn, gru, lstm, or tcn (convolution in the place of RCN's RNN)."""
    hidden_size: Optional[int] = checked(None, "at_least_1", shape=True)
    """Hidden units; none takes the paper's size for the arch."""
    use_bias: bool = field(default=False, metadata={"shape": True})
    """Add a bias to every affine map of the policy (the paper removes them)."""
    action_bound: str = choice("tanh", ACTION_BOUNDS)
    """Bound raw policy outputs to the action range by tanh squashing or by clipping."""
    output_tanh: bool = False
    """tanh on MLP's output layer and on SCN's nonlinear branch before the sum (the paper's original code)."""
    gates: str = choice("standard", GATES)
    """GRU and LSTM gates: standard (sigmoid) or original (the paper's code: tanh gates; other archs ignore it)."""
    carry: str = field(default="reset", metadata={"choices": CARRIES, "shape": True})
    """Recurrent state: reset every episode, or persist (each member keeps its own, as the paper's code's model)."""
    population: int = checked(64, "positive", shape=True)
    """Perturbed policies evaluated per generation."""
    timesteps: int = checked(10_000_000, "positive")
    """Stop once this many alive env steps have been taken, evaluation episodes included."""
    episode_length: int = checked(1000, "episode_length")
    """Episodes are truncated after this many steps."""
    terminate: bool = True
    """End an episode when the task's health check fails (false: every episode runs episode_length steps)."""
    chunk_length: int = checked(50, "positive")
    """A generation stops stepping at the first multiple of this after every episode has ended."""
    eval_every: int = checked(1, "positive")
    """Evaluate the unperturbed policy every this many generations."""
    eval_episodes: int = checked(4, "positive", shape=True)
    """Episodes per evaluation of the unperturbed policy."""
    seed: int = 0
    """Seed of every random number in the run (trial i of trials=N uses seed + i)."""
    trials: int = checked(1, "positive", shape=True)
    """Independent runs trained side by side in one program, seeds seed, seed + 1, ..."""
    sweep: tuple = field(default=(), metadata={"mapping": "numbers", "shape": True})
    """Hyperparameter values trained side by side in one program (several keys: their grid; trials= at each)."""
    algo: str = field(default=next(iter(ALGORITHMS)), metadata={"choices": tuple(ALGORITHMS), "shape": True})
    """Training algorithm (--help lists them), with its settings under ALGO.KEY=."""
    physics: str = choice("auto", PHYSICS)
    """Physics backend: mjx (JAX; GPUs, TPUs and CPUs), c (MuJoCo's C engine, CPU only), auto (c on a CPU, else mjx)."""
    solver: SolverConfig = field(default_factory=SolverConfig)
    """MJX solver settings."""
    randomize: RandomizeConfig = field(default_factory=RandomizeConfig)
    """Bodies that vary in training: randomize.QUANTITY=SCALE."""

    def __post_init__(self):
        _validate(self)

    @property
    def resolved_physics(self) -> str:
        """The physics backend a run of this config uses on this machine (auto resolved)."""
        return resolve_physics(self.physics)

    @property
    def algorithm(self) -> AlgorithmSpec:
        """The declaration of the algorithm the config trains with (algo=)."""
        return ALGORITHMS[self.algo]

    @property
    def input_clip(self) -> Optional[float]:
        """The clip on the policy's normalised inputs under the config's algorithm (None: raw inputs, unclipped)."""
        return self.algorithm.input_clip(self)

    @property
    def parallel(self) -> Parallel:
        """What a generation splits over devices (ES's population in members or antithetic pairs, PPO's
        environments), and the key that sets it."""
        return self.algorithm.parallel(self)

    @property
    def resolved_hidden_size(self) -> int:
        """The hidden size actually used."""
        return DEFAULT_HIDDEN_SIZE[self.arch] if self.hidden_size is None else self.hidden_size

    @functools.cached_property
    def points(self) -> list[dict[str, float]]:
        """The sweep's points in order ({swept key: value}; keys in alphabetical order, the first varying slowest);
        [{}] without a sweep."""
        return [dict(zip([k for k, _ in self.sweep], values))
                for values in itertools.product(*(v for _, v in self.sweep))]

    @property
    def trial_count(self) -> int:
        """The trials the program trains side by side: `trials` at each point of the sweep."""
        return len(self.points) * self.trials

    def trial_point(self, trial: int) -> tuple[dict[str, float], int]:
        """(the sweep point, the seed) of trial `trial` of the program: trials run point after point, each point's
        trial i with seed + i, as the single run of that point's config (`at`) with that seed."""
        return self.points[trial // self.trials], self.seed + trial % self.trials

    def at(self, point: dict[str, float]) -> "Config":
        """This config at one point of its sweep (the values set, no sweep): what a single run of the point is."""
        return _build(dataclasses.replace(self, sweep=()), point)


Config = dataclasses.make_dataclass(
    "Config", [(name, spec.settings, field(default_factory=spec.settings, metadata={"doc": spec.doc}))
               for name, spec in ALGORITHMS.items()],
    bases=(RunKeys,), frozen=True, namespace={"__module__": __name__, "__doc__": "One training run."})
"""One training run: `RunKeys`, then each registered algorithm's settings under its name (`es`, ...)."""


@dataclass(frozen=True)
class Launch:
    """How a run is launched: where it writes, what it runs on, how often it saves. None of it changes a result,
    and config.json leaves it out (give it again when resuming, where it differs from the default)."""

    devices: Optional[int] = checked(None, "at_least_1")
    """Devices the population is sharded over; none: all devices of all processes (one per process for c)."""
    run_dir: Optional[str] = None
    """Output folder; none makes runs/<env>-<arch>-s<seed>-<time>."""
    checkpoint_every: int = checked(10, "positive")
    """Save the whole training state every this many generations (and at the end)."""
    keep_checkpoints: int = checked(3, "positive")
    """Number of newest checkpoints kept (the best policy is kept apart)."""
    compile_cache: Optional[str] = None
    """Folder of JAX's persistent compilation cache; none: the user's cache folder (~/.cache/rcnjax/jax); off."""
    procs: int = checked(1, "positive")
    """Processes the command line starts on this machine, one per core (physics=c: past Python's lock)."""
    dist: DistConfig = field(default_factory=DistConfig)
    """Multi-process settings."""

    def __post_init__(self):
        _validate_launch(self)


SHAPE_KEYS = tuple(k for k, (f, _) in options.leaves(Config).items() if f.metadata.get("shape"))
"""Keys a resumed run may not change: they set the shapes of the saved state or of a generation."""

KEYS = tuple(options.leaves(Config))
"""Every key of the experiment's config."""
LAUNCH_KEYS = tuple(options.leaves(Launch))
"""Every key of the launch's settings."""

flatten = options.flatten


def _build(base: Config, overrides: dict[str, Any]) -> Config:
    """`base` with dotted-key overrides applied, constructed (and so validated) once: algo=NAME first adds its
    run defaults that the overrides leave out, then each algorithm applies its presets and per-task defaults
    (`AlgorithmSpec.compose`: `es=paper`, the task defaults of OpenAI's ES, ...), then the overrides."""
    values = flatten(dataclasses.asdict(base))
    overrides = dict(overrides)
    if str(overrides.get("algo")) in ALGORITHMS:  # (an unknown name is refused when the config is built)
        defaults = ALGORITHMS[str(overrides["algo"])].run_defaults
        values.update({k: v for k, v in defaults.items() if k not in overrides})
    for spec in ALGORITHMS.values():
        spec.compose(values, overrides)
    values.update(overrides)
    return options.build(Config, values, extra_keys=(*LAUNCH_KEYS, *ALGORITHMS, "config"))


def describe(config: Config, width: int = 116) -> list[str]:
    """The config as a few readable lines for the start of a run: the run's own keys, then the settings of the
    algorithm that runs (and MJX's solver where it steps); config.json holds the whole."""
    import textwrap

    def words(values: dict) -> str:
        return " ".join(f"{k}={v}" for k, v in values.items())

    tree = to_dict(config)
    sections = {*ALGORITHMS, "solver", "randomize"}
    top = {k: v for k, v in tree.items() if k not in sections and not (k == "sweep" and not v)}
    top.update({f"randomize.{k}": v for k, v in config.randomize.scales.items()})
    algorithm = {k: v for k, v in tree[config.algo].items() if v != {}}
    lines = [("config: ", words(top)), (f"{config.algo}: ", words(algorithm))]
    if config.resolved_physics == "mjx" and any(v is not None for v in tree["solver"].values()):
        lines.append(("solver: ", words(tree["solver"])))
    return [wrapped for head, text in lines
            for wrapped in textwrap.wrap(text, width, initial_indent=head, subsequent_indent=" " * len(head))]


def field_docs() -> dict[str, str]:
    """Dotted key -> its one-line docstring, for the config's keys and the launch's (for --help)."""
    return {**options.field_docs(Config), **options.field_docs(Launch)}


def _load_file(path: str) -> dict[str, Any]:
    """A saved config (JSON, or YAML) as flat dotted overrides."""
    file = pathlib.Path(path)
    if not file.is_file():
        raise ConfigError(f"config={path!r}: no such file")
    text = file.read_text()
    try:
        if file.suffix == ".json":
            tree = json.loads(text)
        else:
            import yaml

            tree = yaml.safe_load(text)
    except Exception as error:  # the parsers' own messages say where the syntax breaks
        raise ConfigError(f"config={path!r} could not be parsed: {error}".splitlines()[0]) from None
    if not isinstance(tree, dict):
        raise ConfigError(f"config={path!r} must hold a mapping of keys to values")
    return flatten(tree)


def from_words(words: list[str], base: Config | None = None) -> tuple[Config, Launch]:
    """The config and the launch of a command line's `key=value` words, applied over `base` (default: the
    defaults); `config=FILE` loads a file first (a file's launch keys, written by older versions into
    config.json, are read as launch keys too)."""
    overrides = options.split_words(words)
    loaded = _load_file(overrides.pop("config")) if "config" in overrides else {}
    overrides = {**loaded, **overrides}
    if base is None:  # the default env's own defaults apply as a named env's do
        overrides.setdefault("env", Config.env)
    launch = options.build(Launch, {k: v for k, v in overrides.items() if k in LAUNCH_KEYS})
    return _build(base or Config(), {k: v for k, v in overrides.items() if k not in LAUNCH_KEYS}), launch


def from_dict(tree: dict[str, Any], base: Config | None = None) -> Config:
    """The config of a nested or dotted dict (for example a run's config.json, `to_dict`'s output, or
    {"timesteps": 2_000_000}) applied over `base` (default: the defaults); launch keys that older versions
    wrote into config.json are ignored."""
    return _build(base or Config(), {k: v for k, v in flatten(tree).items() if k not in LAUNCH_KEYS})


def to_dict(config: Config) -> dict[str, Any]:
    """The config as a nested dict of plain values (the sweep and es.params as {name: value} dicts)."""
    return options.as_dict(config)


MAX_MEMBERS = 1_000_000
"""Simulations one generation may step side by side, every trial's together (more does not fit in memory)."""


def _validate(config: Config) -> None:
    """Raises ConfigError naming the first invalid value and what would be valid."""
    options.check(config)
    if config.env not in ENV_NAMES:
        raise ConfigError(f"env={config.env!r} is not valid; {env_choices(config.env)}")
    config.algorithm.check(config)
    check_bodies(config)
    parallel = config.parallel
    for key, size, what in [(parallel.key, parallel.size, "simulations"),
                            ("eval_episodes", config.eval_episodes, "evaluation episodes")]:
        if size * config.trial_count > MAX_MEMBERS:
            raise ConfigError(f"trials={config.trial_count} x {key}={size} is {size * config.trial_count:,} {what} per "
                              f"generation; at most {MAX_MEMBERS:,}: choose fewer trials= or a smaller {key}=")
    swept = sweep_keys(config)
    for key, values in config.sweep:
        if len(set(values)) < len(values):
            raise ConfigError(f"sweep.{key}={','.join(f'{v:g}' for v in values)} is not valid: it repeats a value "
                              f"(trials=N trains several seeds at each)")
        if key not in swept:
            raise ConfigError(f"sweep.{key} is not valid: {config.algorithm.sweep_owner(config)} sweeps its scalar "
                              f"hyperparameters: {', '.join(swept)}")
    for point in config.points if config.sweep else ():
        try:
            config.at(point)  # each point's values must be valid as a single run's
        except ConfigError as error:
            raise ConfigError(f"sweep point {', '.join(f'{k}={v:g}' for k, v in point.items())}: {error}") from None


def sweep_keys(config: Config) -> tuple[str, ...]:
    """The keys `sweep.KEY=` takes under `config`'s algorithm: the scalar hyperparameters its state holds, and the
    scales of the bodies that vary where its rollouts take them as data."""
    bodies = tuple(f"randomize.{f.name}" for f in dataclasses.fields(RandomizeConfig))
    return (*config.algorithm.hyperparameters(config), *(bodies if config.algorithm.sweeps_bodies else ()))


def _check_creatable(run_dir: str | None) -> None:
    """Raises ConfigError where run_dir= could not be made: an ancestor that is a file, or one not writable."""
    if run_dir is None:
        return
    path = pathlib.Path(run_dir).absolute()
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        raise ConfigError(f"run_dir={run_dir!r} cannot be made: {str(existing)!r} is a file; choose another run_dir=")
    if existing != path and not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"run_dir={run_dir!r} cannot be made: {str(existing)!r} is not writable; choose another "
                       f"run_dir=")


def _validate_launch(launch: Launch) -> None:
    """Raises ConfigError where a launch value, or the multi-process settings together, are not valid."""
    options.check(launch)
    _check_creatable(launch.run_dir)
    dist = launch.dist
    if launch.procs > 1:
        if dist.enabled:
            raise ConfigError("procs= starts and joins its processes itself; drop the dist.* settings")
        usable = len(procs.cores())  # through the module, so that tests can stand in for the machine's cores
        if launch.procs > usable:
            raise ConfigError(f"procs={launch.procs} is not valid: this machine lets the run use {usable} core(s), "
                              f"one process each; choose procs= from 1 to {usable}")
    if dist.coordinator is not None:
        if dist.num_processes is None or dist.process_id is None:
            raise ConfigError("dist.coordinator is set: give dist.num_processes=N and dist.process_id=I too "
                              "(I from 0 to N - 1, a different one on each process)")
        if not 0 <= dist.process_id < dist.num_processes:
            raise ConfigError(f"dist.process_id={dist.process_id} is not valid: it must be from 0 to "
                              f"dist.num_processes - 1 = {dist.num_processes - 1}")
        if ":" not in dist.coordinator:
            raise ConfigError(f"dist.coordinator={dist.coordinator!r} is not valid: give HOST:PORT of process 0")
