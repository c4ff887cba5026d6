"""The experiment's config and the launch's settings: frozen dataclasses, presets and validation.

`Config` is what a run computes (config.json holds it); `Launch` is how it is launched (run folder, devices,
processes, checkpointing, compilation cache), which never changes a result. Each checks itself when it is
constructed (a `Config` that exists is valid). Two builders read them: `from_words` (a command line's `key=value`
words, both at once) and `from_dict` (a config.json, or overrides over a config), through `rcnjax.options`, which
takes each field's type, choices and checks from its metadata.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import itertools
import json
import os
import pathlib
from dataclasses import dataclass, field
from typing import Any, Optional

from rcnjax import options
from rcnjax.names import (ACTION_BOUNDS, ARCH_NAMES, DEFAULT_HIDDEN_SIZE, ENV_NAMES, ES_NAMES, EVOSAX_PARAMS,
                          EVOSAX_PREFIX, FITNESS_SHAPINGS, GATES, OPTIMIZERS, PHYSICS, env_choices, resolve_physics)
from rcnjax.options import checked, choice, mapping
from rcnjax import procs

CARRIES = ("reset", "persist")
ALGOS = ("es", "ppo")

ConfigError = options.OptionError
"""A bad key, value or combination in a config; the message names the problem and the valid choices."""


@dataclass(frozen=True)
class ESConfig:
    """Evolution Strategies hyperparameters; `es=openai` (the default), `es=paper` or `es=paper-code` is a preset."""

    name: str = choice("openai", ES_NAMES)
    """Preset these values came from: openai (Salimans et al. 2017), paper (the RCN paper's ES) or paper-code; or
    evosax:<Strategy>, one of evosax's strategies at its default hyperparameters (CMA_ES, Sep_CMA_ES, LM_MA_ES,
    SNES, xNES, PGPE, ARS, Open_ES, SimpleES) with its starting std at es.sigma (and ARS, Open_ES, PGPE stepping
    with es.optimizer at es.learning_rate)."""
    sigma: float = checked(0.02, "positive")
    """Standard deviation of the parameter perturbations (an evosax strategy's starting std)."""
    learning_rate: float = checked(0.01, "positive")
    """Optimiser step size."""
    lr_decay: float = checked(1.0, "unit_interval")
    """Learning rate multiplied by this after every update (the paper's code: 0.999)."""
    weight_decay: float = checked(0.005, "non_negative")
    """L2 coefficient on the parameters, with the meaning it has in OpenAI's ES code."""
    optimizer: str = field(default="adam", metadata={"choices": OPTIMIZERS, "shape": True})
    """Update rule: adam or sgd."""
    antithetic: bool = field(default=True, metadata={"shape": True})
    """Evaluate perturbations in +/- pairs (then population must be even)."""
    fitness_shaping: str = choice("centered_rank", FITNESS_SHAPINGS)
    """How returns become weights: centered_rank or zscore."""
    normalize_obs: bool = True
    """Normalise observations by running mean and std over alive steps."""
    obs_clip: float = checked(5.0, "positive")
    """Normalised observations are clipped to [-obs_clip, obs_clip]."""
    zero_init: bool = False
    """Start from all-zero parameters (the paper's code) instead of Flax's initialisers."""
    explore_timesteps: int = checked(0, "non_negative")
    """Epsilon-random actions, epsilon falling linearly from 1 to 0 over this many timesteps (0: none)."""
    explore: str = choice("per_generation", ("per_generation", "per_step"))
    """per_generation (epsilon fixed per generation, evaluations unexplored) or per_step (the paper's code)."""
    shared_noise: bool = False
    """The trials of a run draw the same perturbations every generation (the paper's code seeds numpy once)."""
    alive_shift: float = 0.0
    """Subtracted from every training step's reward (ARS's shift of the survival bonus; evaluations unshifted)."""
    params: tuple = mapping("number")
    """A hyperparameter of an evosax strategy (es.name=evosax:...), evosax's default unless set; listed below."""

    @property
    def strategy(self) -> Optional[str]:
        """The evosax strategy es.name names (evosax:CMA_ES -> CMA_ES), or None for rcnjax's own ES."""
        return self.name[len(EVOSAX_PREFIX):] if self.name.startswith(EVOSAX_PREFIX) else None

    @property
    def input_clip(self) -> Optional[float]:
        """The clip on policy inputs: obs_clip on normalised observations, none on raw ones (the paper's code)."""
        return self.obs_clip if self.normalize_obs else None


@dataclass(frozen=True)
class PPOConfig:
    """Proximal Policy Optimization (algo=ppo) hyperparameters: CleanRL's `ppo_continuous_action` MuJoCo defaults,
    with its one env of 2048 steps per iteration as 64 envs of 32 (the same batch, in 4x fewer steps of the
    program: on HalfCheetah-v4 a rollout of 16 x 128 took 0.84 s and one of 64 x 32 0.31 s, of which MuJoCo's
    stepping 0.32 s and 0.27 s)."""

    num_envs: int = checked(64, "positive", shape=True)
    """Environments stepped side by side, each continuing its episodes across iterations."""
    num_steps: int = checked(32, "positive", shape=True)
    """Steps of every env per iteration: an iteration trains on num_envs x num_steps of them."""
    window: int = checked(16, "positive", shape=True)
    """Truncated BPTT: the rollout is cut into windows of this many steps, each replayed from its stored carry."""
    num_minibatches: int = checked(32, "positive", shape=True)
    """Minibatches per epoch, each a set of whole windows."""
    update_epochs: int = checked(10, "positive", shape=True)
    """Passes over an iteration's data."""
    learning_rate: float = checked(3e-4, "positive")
    """Adam's step size (eps 1e-5), at the start when annealed."""
    anneal_lr: bool = True
    """Lower the learning rate linearly to 0 over the run's iterations."""
    gamma: float = checked(0.99, "positive")
    """Discount factor."""
    gae_lambda: float = checked(0.95, "non_negative")
    """GAE's lambda (Schulman et al. 2016)."""
    clip_coef: float = checked(0.2, "positive")
    """The surrogate's ratio clip, and the value clip when clip_vloss."""
    clip_vloss: bool = True
    """Clip the value loss around the rollout's values, as CleanRL does."""
    ent_coef: float = checked(0.0, "non_negative")
    """Entropy bonus coefficient."""
    vf_coef: float = checked(0.5, "non_negative")
    """Value loss coefficient."""
    max_grad_norm: float = checked(0.5, "positive")
    """Gradients are clipped to this global norm."""
    norm_adv: bool = True
    """Normalise advantages within each minibatch."""
    normalize_obs: bool = True
    """Normalise observations by running mean and std (updated after each iteration's rollout)."""
    obs_clip: float = checked(10.0, "positive")
    """Normalised observations are clipped to [-obs_clip, obs_clip]."""
    normalize_reward: bool = True
    """Scale rewards by the running std of the discounted return (CleanRL's NormalizeReward)."""
    reward_clip: float = checked(10.0, "positive")
    """Scaled rewards are clipped to [-reward_clip, reward_clip]."""
    init_log_std: float = 0.0
    """The Gaussian head's state-independent log standard deviation at the start."""
    critic_bias: bool = field(default=True, metadata={"shape": True})
    """The critic's layers have biases (whatever use_bias gives the actor): a value function needs its constant,
    which a bias-free network of normalised observations barely reaches (Hopper-v4's alive bonus)."""

    @property
    def input_clip(self) -> Optional[float]:
        """The clip on policy inputs: obs_clip on normalised observations, none on raw ones."""
        return self.obs_clip if self.normalize_obs else None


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
class Config:
    """One training run."""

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
    algo: str = field(default="es", metadata={"choices": ALGOS, "shape": True})
    """Training algorithm: es (Evolution Strategies, es.* settings) or ppo (PPO, ppo.* settings)."""
    physics: str = choice("auto", PHYSICS)
    """Physics backend: mjx (JAX; GPUs, TPUs and CPUs), c (MuJoCo's C engine, CPU only), auto (c on a CPU, else mjx)."""
    es: ESConfig = field(default_factory=ESConfig)
    """Evolution Strategies settings."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO settings (algo=ppo)."""
    solver: SolverConfig = field(default_factory=SolverConfig)
    """MJX solver settings."""

    def __post_init__(self):
        _validate(self)

    @property
    def resolved_physics(self) -> str:
        """The physics backend a run of this config uses on this machine (auto resolved)."""
        return resolve_physics(self.physics)

    @property
    def input_clip(self) -> Optional[float]:
        """The clip on the policy's normalised inputs under the config's algorithm (None: raw inputs, unclipped)."""
        return (self.ppo if self.algo == "ppo" else self.es).input_clip

    @property
    def parallel(self) -> tuple[int, int]:
        """(what a generation splits over devices, the unit a share holds whole): ES's population in members or
        antithetic pairs, PPO's environments."""
        if self.algo == "ppo":
            return self.ppo.num_envs, 1
        return self.population, 2 if self.es.antithetic else 1

    @property
    def parallel_key(self) -> str:
        """The config key of what a generation splits over devices (for errors that say what to change)."""
        return "ppo.num_envs" if self.algo == "ppo" else "population"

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
PRESETS["paper-code"] = {
    # `paper` plus the behaviours of the original code (vliu15/rcn at 933a7db) that `paper` leaves out.
    **PRESETS["paper"],
    "es.name": "paper-code",
    "gates": "original",
    "carry": "persist",
    "es.shared_noise": True,
    "es.explore": "per_step",
}
ORIGINAL_BIASES = ("rnn", "lstm")
"""Architectures whose original code trained biases at ec1b2e7 (`config.py`: `rnn_params['use_bias']: True`,
LSTM's on); `es=paper-code` turns use_bias on for them unless use_bias= is given."""

_ALIVE_SHIFT = {
    # ARS's shift of the survival bonus (Mania et al. 2018: 1 on Hopper, Walker2d and Ant, 5 on Humanoid, the
    # bonus each pays per step), training only. Without it OpenAI's ES first learns to stand: hopper's RCN-32 at
    # 10M stood on 1 of 3 seeds (eval ~1000 at under 1 m), at 2M on every seed (experiments/defaults/).
    **{name: 1.0 for name in ("hopper", "walker2d", "ant", "Hopper-v4", "Hopper-v5", "Walker2d-v4", "Walker2d-v5",
                              "Ant-v4", "Ant-v5")},
    **{name: 5.0 for name in ("humanoid", "Humanoid-v4", "Humanoid-v5")},
}
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    **{name: {"es.alive_shift": shift} for name, shift in _ALIVE_SHIFT.items()},
    # Measured at 1M timesteps with every other key at its default (best eval_return of RCN-32): the pendulums'
    # short early episodes give few generations; at 0.01 RCN reaches 354 / 382 / 381, at 0.03 1000 on all three.
    # At sigma 0.02 MLP-64 stayed near 240 on some seeds (seed=3 alone: best 239.2; seeds 10-19 at lr 0.01: 9 of
    # 10 reach 1000, at population 128: 9 of 10); at 0.05 every seed tried reaches 1000, MLP-64 and RCN-32
    # (experiments/defaults/pendulum_seeds.md). InvertedDoublePendulum-v5 needs nothing: RCN-32 reaches 9347.
    **{name: {"es.learning_rate": 0.03, "es.sigma": 0.05}
       for name in ("inverted_pendulum", "InvertedPendulum-v4", "InvertedPendulum-v5")},
}
"""Per-task defaults of OpenAI's ES (es=openai), used where a command (or the default env) names the task and
leaves the key out; es=paper keeps the paper's settings."""

ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    # PPO evaluates its deterministic policy less often: an iteration is 2048 steps, and evaluation episodes count
    # in timesteps as ES's do (at most 4000 steps per 20 iterations, 9%).
    "ppo": {"eval_every": 20},
}
"""Defaults of an algorithm's run, used where the command sets algo= and leaves the key out."""

SHAPE_KEYS = tuple(k for k, (f, _) in options.leaves(Config).items() if f.metadata.get("shape"))
"""Keys a resumed run may not change: they set the shapes of the saved state or of a generation."""

KEYS = tuple(options.leaves(Config))
"""Every key of the experiment's config."""
LAUNCH_KEYS = tuple(options.leaves(Launch))
"""Every key of the launch's settings."""

flatten = options.flatten


def _build(base: Config, overrides: dict[str, Any]) -> Config:
    """`base` with dotted-key overrides applied, constructed (and so validated) once; `es=NAME` first applies that
    preset's values, and an `env=` whose task has `TASK_DEFAULTS` adds those that the overrides leave out (under
    es=openai and evosax's strategies; es=paper keeps the paper's)."""
    values = flatten(dataclasses.asdict(base))
    overrides = dict(overrides)
    preset = overrides.pop("es", None)
    if preset is not None:
        preset = str(preset)
        if preset not in PRESETS:
            raise ConfigError(f"es={preset!r} is not a preset; {options.choices_text(preset, PRESETS)}")
        values.update({f"es.{k}": v for k, v in flatten(dataclasses.asdict(ESConfig())).items()})
        values.update(PRESETS[preset])
    if "algo" in overrides:
        values.update({k: v for k, v in ALGO_DEFAULTS.get(str(overrides["algo"]), {}).items() if k not in overrides})
    if "env" in overrides and str(overrides.get("es.name", values["es.name"])) not in ("paper", "paper-code"):
        values.update(TASK_DEFAULTS.get(str(overrides["env"]), {}))
    values.update(overrides)
    if preset == "paper-code" and "use_bias" not in overrides:
        values["use_bias"] = str(values["arch"]) in ORIGINAL_BIASES
    return options.build(Config, values, extra_keys=(*LAUNCH_KEYS, "es", "config"))


def describe(config: Config, width: int = 116) -> list[str]:
    """The config as a few readable lines for the start of a run: the run's own keys, then the settings of the
    algorithm that runs (and MJX's solver where it steps); config.json holds the whole."""
    import textwrap

    def words(values: dict) -> str:
        return " ".join(f"{k}={v}" for k, v in values.items())

    tree = to_dict(config)
    sections = {"es", "ppo", "solver"}
    top = {k: v for k, v in tree.items() if k not in sections and not (k == "sweep" and not v)}
    algorithm = {k: v for k, v in tree[config.algo].items() if not (k == "params" and not v)}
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
    tree = dataclasses.asdict(config)
    tree["sweep"] = {k: list(v) for k, v in config.sweep}
    tree["es"]["params"] = dict(config.es.params)
    return tree


MAX_MEMBERS = 1_000_000
"""Simulations one generation may step side by side, every trial's together (more does not fit in memory)."""


def _validate(config: Config) -> None:
    """Raises ConfigError naming the first invalid value and what would be valid."""
    options.check(config)
    if config.env not in ENV_NAMES:
        raise ConfigError(f"env={config.env!r} is not valid; {env_choices(config.env)}")
    if config.algo == "ppo":
        _validate_ppo(config)
    elif config.population < 2:
        raise ConfigError(f"population={config.population} is not valid: ES needs at least 2")
    if config.es.explore == "per_step" and not config.es.explore_timesteps:
        raise ConfigError("es.explore=per_step is not valid with es.explore_timesteps=0 (no exploration): set "
                          "es.explore_timesteps (the paper's code: 1000000) or es.explore=per_generation")
    if config.es.antithetic and config.population % 2:
        raise ConfigError(
            f"population={config.population} is not valid: antithetic pairs need an even population "
            f"(for example {config.population + 1}), or set es.antithetic=false"
        )
    for key, size, what in [(config.parallel_key, config.parallel[0], "simulations"),
                            ("eval_episodes", config.eval_episodes, "evaluation episodes")]:
        if size * config.trial_count > MAX_MEMBERS:
            raise ConfigError(f"trials={config.trial_count} x {key}={size} is {size * config.trial_count:,} {what} per "
                              f"generation; at most {MAX_MEMBERS:,}: choose fewer trials= or a smaller {key}=")
    strategy = config.es.strategy
    if strategy and importlib.util.find_spec("evosax") is None:
        raise ConfigError(f"es.name={config.es.name} needs evosax, which is not installed: pip install "
                          f"'rcnjax[strategies]'")
    settable = EVOSAX_PARAMS.get(strategy, ())
    for name, value in config.es.params:
        if name in settable and not value > 0:
            raise ConfigError(f"es.params.{name}={value:g} is not valid: it must be positive")
        if name not in settable:
            where = (f"evosax:{strategy}'s are: {', '.join(settable) or 'none'}" if strategy else
                     "es.params.* sets an evosax strategy's hyperparameters (es.name=evosax:...); rcnjax's ES takes "
                     "es.sigma, es.learning_rate, ...")
            raise ConfigError(f"es.params.{name} is not valid: {where}")
    swept = sweep_keys(config)
    for key, values in config.sweep:
        if len(set(values)) < len(values):
            raise ConfigError(f"sweep.{key}={','.join(f'{v:g}' for v in values)} is not valid: it repeats a value "
                              f"(trials=N trains several seeds at each)")
        if key not in swept:
            which = "algo=ppo" if config.algo == "ppo" else f"es.name={config.es.name}"
            raise ConfigError(f"sweep.{key} is not valid: {which} sweeps its scalar hyperparameters: "
                              f"{', '.join(swept)}")
    for point in config.points if config.sweep else ():
        try:
            config.at(point)  # each point's values must be valid as a single run's
        except ConfigError as error:
            raise ConfigError(f"sweep point {', '.join(f'{k}={v:g}' for k, v in point.items())}: {error}") from None


def _validate_ppo(config: Config) -> None:
    ppo = config.ppo
    for key in ("gamma", "gae_lambda"):
        if getattr(ppo, key) > 1:
            raise ConfigError(f"ppo.{key}={getattr(ppo, key)} is not valid: it must be at most 1")
    if ppo.num_steps % ppo.window:
        divisors = [str(w) for w in range(1, min(ppo.num_steps, 64) + 1) if not ppo.num_steps % w]
        raise ConfigError(f"ppo.window={ppo.window} is not valid: it must divide ppo.num_steps={ppo.num_steps} "
                          f"(for example {', '.join(divisors)})")
    windows = ppo.num_envs * ppo.num_steps // ppo.window
    if windows % ppo.num_minibatches:
        raise ConfigError(f"ppo.num_minibatches={ppo.num_minibatches} is not valid: the {windows} windows of an "
                          f"iteration (ppo.num_envs x ppo.num_steps / ppo.window) must split into equal minibatches")
    if config.carry == "persist":
        raise ConfigError("carry=persist is ES's (each perturbed member keeps its carry); PPO resets the carry where "
                          "an episode ends: drop carry= with algo=ppo")
    if config.es.strategy:
        raise ConfigError(f"es.name={config.es.name} is an ES strategy; algo=ppo trains by gradient: drop es.name=")


ES_HYPERPARAMETERS = ("es.sigma", "es.learning_rate", "es.lr_decay", "es.weight_decay", "es.alive_shift")
"""The keys of rcnjax's own ES that are data in its training state (`sweep.KEY=`)."""
PPO_HYPERPARAMETERS = ("ppo.learning_rate", "ppo.gamma", "ppo.gae_lambda", "ppo.clip_coef", "ppo.ent_coef",
                       "ppo.vf_coef", "ppo.max_grad_norm")
"""The keys of PPO that are data in its training state (`sweep.KEY=`)."""


def sweep_keys(config: Config) -> tuple[str, ...]:
    """The keys `sweep.KEY=` takes under `config`'s algorithm: the scalar hyperparameters its state holds."""
    if config.algo == "ppo":
        return PPO_HYPERPARAMETERS
    strategy = config.es.strategy
    if strategy is None:
        return ES_HYPERPARAMETERS
    return ("es.alive_shift", *(f"es.params.{name}" for name in EVOSAX_PARAMS[strategy]))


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
