"""Evolution Strategies' declaration (`algo=es`, the default): its settings (`es.*`), presets (`es=openai`,
`es=paper`, `es=paper-code`), per-task defaults, checks, sweepable keys, metrics columns and progress words.
The algorithm itself is `rcnjax.algos.es.ES`, with rcnjax's own strategy or an evosax one
(`es.name=evosax:<Strategy>`)."""

from __future__ import annotations

import dataclasses
import importlib.util
from dataclasses import dataclass, field
from typing import Any, Optional

from rcnjax.algos.spec import AlgorithmSpec, Parallel, fail, median
from rcnjax.columns import EVAL_DISTANCE, EVAL_LENGTH, GENERATION_TIMESTEPS, Column, schema, names, wall_clock
from rcnjax.names import ES_NAMES, EVOSAX_PARAMS, EVOSAX_PREFIX, FITNESS_SHAPINGS, OPTIMIZERS
from rcnjax.options import checked, choice, choices_text, flatten, mapping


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
"""`es=NAME`: the ES settings (every es.* key from its default first) and run keys of each preset."""
PAPER_PRESETS = ("paper", "paper-code")
"""Presets that keep the paper's settings on every task (no `TASK_DEFAULTS`)."""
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

HYPERPARAMETERS = ("es.sigma", "es.learning_rate", "es.lr_decay", "es.weight_decay", "es.alive_shift")
"""The keys of rcnjax's own ES that are data in its training state (`sweep.KEY=`)."""

METRICS = schema((
    Column("fitness_mean", float, "generation"),
    Column("fitness_max", float, "generation"),
), (
    Column("fitness_min", float, "generation"),
    Column("episode_length_mean", float, "generation"),
    EVAL_LENGTH,
    GENERATION_TIMESTEPS,
    # the steps the whole program stepped: the longest episode of any trial
    Column("steps_run", int, "generation", wall_clock=True),
    Column("epsilon", float, "generation"),
    EVAL_DISTANCE,
))
"""The schema of an ES run's metrics.csv, in column order."""
METRIC_COLUMNS = names(METRICS)
"""Columns of an ES run's metrics.csv."""
WALL_CLOCK_COLUMNS = wall_clock(METRICS)
"""Columns that depend on the machine's speed, or on the other trials of the program, rather than on the seed."""


class ESSpec(AlgorithmSpec):
    name = "es"
    settings = ESConfig
    doc = "Evolution Strategies (es.* settings; es=openai, es=paper or es=paper-code sets a preset)"
    implementation = "rcnjax.algos.es:ES"
    columns = METRICS
    usage = (("es=openai|paper", "ES preset; es.KEY=VALUE adjusts one of its values"),)
    sweeps_bodies = True

    def compose(self, values: dict[str, Any], overrides: dict[str, Any]) -> None:
        preset = overrides.pop("es", None)
        if preset is not None:
            preset = str(preset)
            if preset not in PRESETS:
                fail(f"es={preset!r} is not a preset; {choices_text(preset, PRESETS)}")
            values.update({f"es.{k}": v for k, v in flatten(dataclasses.asdict(ESConfig())).items()})
            values.update(PRESETS[preset])
            if preset == "paper-code" and "use_bias" not in overrides:
                values["use_bias"] = str(overrides.get("arch", values["arch"])) in ORIGINAL_BIASES
        if "env" in overrides and str(overrides.get("es.name", values["es.name"])) not in PAPER_PRESETS:
            values.update(TASK_DEFAULTS.get(str(overrides["env"]), {}))

    def check(self, config) -> None:
        es = config.es
        if config.population < 2:
            fail(f"population={config.population} is not valid: ES needs at least 2")
        if es.explore == "per_step" and not es.explore_timesteps:
            fail("es.explore=per_step is not valid with es.explore_timesteps=0 (no exploration): set "
                  "es.explore_timesteps (the paper's code: 1000000) or es.explore=per_generation")
        if es.antithetic and config.population % 2:
            fail(f"population={config.population} is not valid: antithetic pairs need an even population "
                  f"(for example {config.population + 1}), or set es.antithetic=false")
        if es.strategy and importlib.util.find_spec("evosax") is None:
            fail(f"es.name={es.name} needs evosax, which is not installed: pip install 'rcnjax[strategies]'")
        settable = EVOSAX_PARAMS.get(es.strategy, ())
        for name, value in es.params:
            if name in settable and not value > 0:
                fail(f"es.params.{name}={value:g} is not valid: it must be positive")
            if name not in settable:
                where = (f"evosax:{es.strategy}'s are: {', '.join(settable) or 'none'}" if es.strategy else
                         "es.params.* sets an evosax strategy's hyperparameters (es.name=evosax:...); rcnjax's ES "
                         "takes es.sigma, es.learning_rate, ...")
                fail(f"es.params.{name} is not valid: {where}")

    def hyperparameters(self, config) -> tuple[str, ...]:
        strategy = config.es.strategy
        if strategy is None:
            return HYPERPARAMETERS
        return ("es.alive_shift", *(f"es.params.{name}" for name in EVOSAX_PARAMS[strategy]))

    def sweep_owner(self, config) -> str:
        return f"es.name={config.es.name}"

    def parallel(self, config) -> Parallel:
        return Parallel(config.population, 2 if config.es.antithetic else 1, "population")

    def input_clip(self, config) -> float | None:
        return config.es.input_clip

    def describe(self, config) -> str:
        return f"es {config.es.name}, population {config.population}"

    def progress(self, row: dict) -> str:
        return f"fitness mean {row['fitness_mean']:9.1f} max {row['fitness_max']:9.1f}"

    def overview(self, rows: list[dict]) -> dict:
        return {"fitness_mean": median(rows, "fitness_mean"), "fitness_max": max(r["fitness_max"] for r in rows)}

    def help_lines(self) -> list[str]:
        return [f"sweep.KEY= keys under algo=es: {', '.join(HYPERPARAMETERS)} (rcnjax's ES); es.alive_shift, "
                f"es.params.NAME (evosax's); and randomize.KEY (the scales of the bodies that vary)",
                "es.name=evosax:<Strategy> and its es.params.NAME= (evosax's defaults unless set):",
                *(f"  {name}: {', '.join(params) or '(none)'}" for name, params in EVOSAX_PARAMS.items())]


ES_SPEC = ESSpec()
