"""Frozen config dataclasses, key=value overrides, presets and validation with clear messages."""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import typing
from dataclasses import dataclass, field
from typing import Any, Optional

from rcnjax.envs import ENV_NAMES, PHYSICS, check_physics, unknown_env_message
from rcnjax.es import FITNESS_SHAPINGS, OPTIMIZERS
from rcnjax.policies import ACTION_BOUNDS, ARCH_NAMES, DEFAULT_HIDDEN_SIZE


class ConfigError(ValueError):
    """A bad key, value or combination in a config; the message names the problem and the valid choices."""


@dataclass(frozen=True)
class ESConfig:
    """Evolution Strategies hyperparameters; `es=openai` (the default) or `es=paper` picks a preset."""

    name: str = "openai"
    """Preset these values came from: openai (Salimans et al. 2017) or paper (the RCN paper's code)."""
    sigma: float = 0.02
    """Standard deviation of the parameter perturbations."""
    learning_rate: float = 0.01
    """Optimiser step size."""
    lr_decay: float = 1.0
    """Learning rate multiplied by this after every update (the paper's code: 0.999)."""
    weight_decay: float = 0.005
    """L2 coefficient on the parameters, with the meaning it has in OpenAI's ES code."""
    optimizer: str = "adam"
    """Update rule: adam or sgd."""
    antithetic: bool = True
    """Evaluate perturbations in +/- pairs (then population must be even)."""
    fitness_shaping: str = "centered_rank"
    """How returns become weights: centered_rank or zscore."""
    normalize_obs: bool = True
    """Normalise observations by running mean and std over alive steps."""
    obs_clip: float = 5.0
    """Normalised observations are clipped to [-obs_clip, obs_clip]."""
    zero_init: bool = False
    """Start from all-zero parameters (the paper's code) instead of Flax's initialisers."""
    explore_timesteps: int = 0
    """Epsilon-random actions, epsilon falling linearly from 1 to 0 over this many timesteps (0: none)."""
    alive_shift: float = 0.0
    """Subtracted from every training step's reward (ARS's shift of the survival bonus; evaluations unshifted)."""

    @property
    def input_clip(self) -> Optional[float]:
        """The clip on policy inputs: obs_clip on normalised observations, none on raw ones (the paper's code)."""
        return self.obs_clip if self.normalize_obs else None


@dataclass(frozen=True)
class SolverConfig:
    """MJX constraint-solver settings; none keeps the env registry's default for the task."""

    iterations: Optional[int] = None
    """Newton solver iterations (fewer is much faster on CPU)."""
    ls_iterations: Optional[int] = None
    """Line-search iterations per solver iteration."""


@dataclass(frozen=True)
class DistConfig:
    """A run over several processes (hosts) with jax.distributed; leave unset for one process, or for a cluster
    (such as SLURM) that `jax.distributed.initialize()` detects by itself (then set dist.auto=true)."""

    coordinator: Optional[str] = None
    """HOST:PORT of process 0, which every process connects to."""
    num_processes: Optional[int] = None
    """Number of processes in the run."""
    process_id: Optional[int] = None
    """This process's index, 0 to num_processes - 1."""
    auto: bool = False
    """Let jax.distributed.initialize() find the coordinator and process ids in the environment (SLURM...)."""

    @property
    def enabled(self) -> bool:
        """Whether the run spans several processes."""
        return self.auto or self.coordinator is not None


@dataclass(frozen=True)
class Config:
    """One training run."""

    env: str = "hopper"
    """Task name."""
    arch: str = "rcn"
    """Policy architecture."""
    hidden_size: Optional[int] = None
    """Hidden units; none takes the paper's size for the arch."""
    use_bias: bool = False
    """Add a bias to every affine map of the policy (the paper removes them)."""
    action_bound: str = "tanh"
    """Bound raw policy outputs to the action range by tanh squashing or by clipping."""
    output_tanh: bool = False
    """tanh on MLP's output layer and on SCN's nonlinear branch before the sum (the paper's original code)."""
    population: int = 64
    """Perturbed policies evaluated per generation."""
    timesteps: int = 10_000_000
    """Stop once this many alive env steps have been taken, evaluation episodes included."""
    episode_length: int = 1000
    """Episodes are truncated after this many steps."""
    terminate: bool = True
    """End an episode when the task's health check fails (false: every episode runs episode_length steps)."""
    chunk_length: int = 50
    """A generation stops stepping at the first multiple of this after every episode has ended."""
    eval_every: int = 1
    """Evaluate the unperturbed policy every this many generations."""
    eval_episodes: int = 4
    """Episodes per evaluation of the unperturbed policy."""
    seed: int = 0
    """Seed of every random number in the run (trial i of trials=N uses seed + i)."""
    trials: int = 1
    """Independent runs trained side by side in one program, seeds seed, seed + 1, ..."""
    physics: str = "auto"
    """Physics backend: mjx (JAX; GPUs, TPUs and CPUs), c (MuJoCo's C engine, CPU only), auto (c on a CPU, else mjx)."""
    devices: Optional[int] = None
    """Devices the population is sharded over; none: all devices of all processes (one per process for c)."""
    run_dir: Optional[str] = None
    """Output folder; none makes runs/<env>-<arch>-s<seed>-<time>."""
    checkpoint_every: int = 10
    """Save the whole training state every this many generations (and at the end)."""
    keep_checkpoints: int = 3
    """Number of newest checkpoints kept (the best policy is kept apart)."""
    compile_cache: Optional[str] = None
    """Folder of JAX's persistent compilation cache; none: the user's cache folder (~/.cache/rcnjax/jax); off."""
    es: ESConfig = field(default_factory=ESConfig)
    """Evolution Strategies settings."""
    solver: SolverConfig = field(default_factory=SolverConfig)
    """MJX solver settings."""
    dist: DistConfig = field(default_factory=DistConfig)
    """Multi-process settings."""

    @property
    def resolved_physics(self) -> str:
        """The physics backend a run of this config uses on this machine (auto resolved)."""
        from rcnjax.envs import resolve_physics

        return resolve_physics(self.env, self.physics)

    @property
    def resolved_hidden_size(self) -> int:
        """The hidden size actually used."""
        return DEFAULT_HIDDEN_SIZE[self.arch] if self.hidden_size is None else self.hidden_size


PRESETS: dict[str, dict[str, Any]] = {
    "openai": {},
    # The RCN paper's original code: a simple ES in the style of evostra.
    "paper": {
        "population": 20,
        "eval_episodes": 1,
        "action_bound": "clip",
        "output_tanh": True,
        "es.name": "paper",
        "es.sigma": 0.1,
        "es.learning_rate": 0.01,
        "es.lr_decay": 0.999,
        "es.weight_decay": 0.0,
        "es.optimizer": "sgd",
        "es.antithetic": False,
        "es.fitness_shaping": "zscore",
        "es.normalize_obs": False,
        "es.zero_init": True,
        "es.explore_timesteps": 1_000_000,
    },
}

_CHOICES = {
    "env": ENV_NAMES,
    "arch": ARCH_NAMES,
    "action_bound": ACTION_BOUNDS,
    "physics": PHYSICS,
    "es.name": tuple(PRESETS),
    "es.optimizer": OPTIMIZERS,
    "es.fitness_shaping": FITNESS_SHAPINGS,
}


SHAPE_KEYS = ("env", "arch", "hidden_size", "use_bias", "population", "eval_episodes", "trials", "es.optimizer",
              "es.antithetic")
"""Keys a resumed run may not change: they set the shapes of the saved state or of a generation."""


def _fields(cls) -> dict[str, tuple[Any, Any]]:
    """Dotted key -> (owning dataclass, resolved type) for every leaf field."""
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            out.update({f"{f.name}.{k}": v for k, v in _fields(kind).items()})
        else:
            out[f.name] = (cls, kind)
    return out


KEYS = tuple(_fields(Config))
"""Every key a `key=value` override may set."""


def _coerce(key: str, value: Any, kind: Any) -> Any:
    optional = typing.get_origin(kind) is typing.Union and type(None) in typing.get_args(kind)
    base = next(a for a in typing.get_args(kind) if a is not type(None)) if optional else kind
    text = str(value).strip()
    if optional and (value is None or text.lower() in ("none", "null", "")):
        return None
    expected = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}[base]
    if base is bool:
        if isinstance(value, bool):
            return value
        if text.lower() in ("true", "1", "yes", "on"):
            return True
        if text.lower() in ("false", "0", "no", "off"):
            return False
    elif base is int:
        try:
            number = float(text)  # accepts 1e7 and 10_000_000
            if math.isfinite(number) and number == int(number) and not isinstance(value, bool):
                return int(number)
        except ValueError:
            pass
    elif base is float:
        try:
            number = float(text)
            if math.isfinite(number) and not isinstance(value, bool):
                return number
        except ValueError:
            pass
    else:
        return text
    raise ConfigError(f"{key}={value!r} is not valid: expected {expected}")


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """Nested dict -> flat dict with dotted keys."""
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _with(config: Config, key: str, value: Any) -> Config:
    head, _, rest = key.partition(".")
    if rest:
        return dataclasses.replace(config, **{head: _with(getattr(config, head), rest, value)})
    return dataclasses.replace(config, **{head: value})


def apply_overrides(config: Config, overrides: dict[str, Any]) -> Config:
    """Returns `config` with dotted-key overrides applied; `es=NAME` first applies that preset's values."""
    overrides = dict(overrides)
    leaves = _fields(Config)
    if "es" in overrides:
        preset = str(overrides.pop("es"))
        if preset not in PRESETS:
            raise ConfigError(f"es={preset!r} is not a preset; valid choices: {', '.join(PRESETS)}")
        config = apply_overrides(dataclasses.replace(config, es=ESConfig()), {**PRESETS[preset]})
    for key, value in overrides.items():
        if key not in leaves:
            raise ConfigError(f"unknown key {key!r}; valid keys: {', '.join(KEYS)}, es, config")
        config = _with(config, key, _coerce(key, value, leaves[key][1]))
    return config


def field_docs(cls=None, prefix: str = "") -> dict[str, str]:
    """Dotted key -> the one-line docstring written under that field (read from the source, for --help)."""
    import ast
    import inspect

    cls = Config if cls is None else cls
    docs = {}
    body = ast.parse(inspect.getsource(cls)).body[0].body
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
            docs[f"{prefix}{node.target.id}"] = after.value.value
    for f in dataclasses.fields(cls):
        kind = typing.get_type_hints(cls)[f.name]
        if dataclasses.is_dataclass(kind):
            docs.update(field_docs(kind, f"{prefix}{f.name}."))
    return docs


def load_file(path: str) -> dict[str, Any]:
    """Reads a saved config (JSON, or YAML) as flat dotted overrides."""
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


def parse_args(args: list[str]) -> dict[str, str]:
    """Splits `key=value` words into an ordered dict; anything else is an error."""
    pairs = {}
    for word in args:
        key, sep, value = word.partition("=")
        if not sep or not key:
            raise ConfigError(f"expected key=value, got {word!r} (for example env=hopper arch=rcn)")
        pairs[key.strip()] = value
    return pairs


def from_args(args: list[str], base: Config | None = None) -> Config:
    """Builds and validates a config from `key=value` words; `config=FILE` loads a saved config first."""
    overrides = parse_args(args)
    config = base or Config()
    if "config" in overrides:
        config = apply_overrides(config, load_file(overrides.pop("config")))
    config = apply_overrides(config, overrides)
    validate(config)
    return config


def from_dict(tree: dict[str, Any]) -> Config:
    """Rebuilds a config from `to_dict`'s output (for example a run's config.json)."""
    config = apply_overrides(Config(), flatten(tree))
    validate(config)
    return config


def to_dict(config: Config) -> dict[str, Any]:
    """The config as a nested dict of plain values."""
    return dataclasses.asdict(config)


_INT32_MAX = 2**31 - 1
"""Counts live in int32 arrays inside the generation."""


def validate(config: Config) -> None:
    """Raises ConfigError naming the first invalid value and what would be valid."""
    flat = flatten(to_dict(config))
    if config.env not in ENV_NAMES:
        raise ConfigError(f"env={config.env!r} is not valid: {unknown_env_message(config.env).split('; ', 1)[1]}")
    for key, choices in _CHOICES.items():
        if flat[key] not in choices:
            raise ConfigError(f"{key}={flat[key]!r} is not valid; valid choices: {', '.join(choices)}")
    positive = ["population", "trials", "timesteps", "checkpoint_every", "keep_checkpoints", "episode_length", "chunk_length", "eval_every", "eval_episodes",
                "es.sigma", "es.learning_rate", "es.obs_clip", "es.lr_decay"]
    for key, value in flat.items():
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > _INT32_MAX:
            raise ConfigError(f"{key}={value} is not valid: it must be at most {_INT32_MAX:,}")
    for key in positive:
        if not flat[key] > 0:
            raise ConfigError(f"{key}={flat[key]!r} is not valid: it must be positive")
    for key in ("hidden_size", "solver.iterations", "solver.ls_iterations", "devices", "dist.num_processes"):
        if flat[key] is not None and flat[key] < 1:
            raise ConfigError(f"{key}={flat[key]!r} is not valid: it must be at least 1 (or none)")
    for key in ("es.weight_decay", "es.explore_timesteps"):
        if flat[key] < 0:
            raise ConfigError(f"{key}={flat[key]!r} is not valid: it must not be negative")
    if config.population < 2:
        raise ConfigError(f"population={config.population} is not valid: ES needs at least 2")
    try:
        check_physics(config.env, config.physics)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    if config.es.antithetic and config.population % 2:
        raise ConfigError(
            f"population={config.population} is not valid: antithetic pairs need an even population "
            f"(for example {config.population + 1}), or set es.antithetic=false"
        )
    dist = config.dist
    if dist.coordinator is not None:
        if dist.num_processes is None or dist.process_id is None:
            raise ConfigError("dist.coordinator is set: give dist.num_processes=N and dist.process_id=I too "
                              "(I from 0 to N - 1, a different one on each process)")
        if not 0 <= dist.process_id < dist.num_processes:
            raise ConfigError(f"dist.process_id={dist.process_id} is not valid: it must be from 0 to "
                              f"dist.num_processes - 1 = {dist.num_processes - 1}")
        if ":" not in dist.coordinator:
            raise ConfigError(f"dist.coordinator={dist.coordinator!r} is not valid: give HOST:PORT of process 0")
