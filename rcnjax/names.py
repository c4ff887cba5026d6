"""The names a config chooses from, as plain data (this module imports nothing of JAX, MuJoCo or brax,
so a config is checked and `--help` answers without loading them). The modules that define each thing check
their tables against these (tests/test_envs.py, tests/test_policies.py)."""

from __future__ import annotations

from rcnjax.tasks.physics import BACKENDS  # a table of names too (it imports nothing heavy)

GYM_NAMES = ("Hopper-v4", "Walker2d-v4", "HalfCheetah-v4", "Swimmer-v4", "Ant-v4", "Humanoid-v4",
             "InvertedPendulum-v4", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Swimmer-v5", "Ant-v5",
             "Humanoid-v5", "InvertedPendulum-v5", "InvertedDoublePendulum-v5")
"""Gymnasium's MuJoCo v4 and v5 tasks (`rcnjax.tasks.gymnasium`)."""
BRAX_NAMES = ("hopper", "halfcheetah", "walker2d", "ant", "humanoid", "swimmer", "inverted_pendulum",
              "inverted_double_pendulum", "reacher")
"""brax's tasks and our swimmer (`rcnjax.tasks.registry`)."""
ENV_NAMES = GYM_NAMES + BRAX_NAMES
"""Every task: Gymnasium's v4 and v5 tasks, then brax's (and our swimmer)."""
STATIONARY_NAMES = ("InvertedPendulum-v4", "InvertedPendulum-v5", "InvertedDoublePendulum-v5", "inverted_pendulum",
                    "inverted_double_pendulum", "reacher")
"""Tasks that are not about going forward (balancing, reaching): no forward distance is reported for them."""
PHYSICS = ("auto", *BACKENDS)
RANDOMIZE_QUANTITIES = ("body_mass", "friction", "actuator_gain", "damping")
"""What a body that varies varies (`randomize.KEY=`, `robustness=KEY:...`; `rcnjax.tasks.randomize.QUANTITIES`)."""
"""Physics backends (`rcnjax.tasks.physics.BACKENDS`): MuJoCo's C engine inside the program (CPU), MJX (JAX, any
accelerator), or auto: C where JAX runs on a CPU (faster there, and accurate: it keeps the model's own solver
settings) and MJX on accelerators."""

DEFAULT_HIDDEN_SIZE = {"mlp": 64, "scn": 16, "rnn": 32, "rcn": 32, "gru": 32, "lstm": 32, "tcn": 16}
ARCH_NAMES = tuple(DEFAULT_HIDDEN_SIZE)
ACTION_BOUNDS = ("tanh", "clip")
GATES = ("standard", "original")
"""GRU and LSTM gate forms: the textbook ones, or those of the paper's original code (`rcnjax.policies`)."""

EVOSAX_PREFIX = "evosax:"
EVOSAX_STRATEGIES = ("CMA_ES", "Sep_CMA_ES", "LM_MA_ES", "SNES", "xNES", "PGPE", "ARS", "Open_ES", "SimpleES")
"""evosax's distribution-based strategies that `es.name=evosax:<Strategy>` runs (`rcnjax.algos.evosax_es`)."""
_CMA = ("std_init", "std_min", "std_max", "c_mean", "c_std", "d_std", "c_1", "c_mu", "mu_eff", "chi_n")
EVOSAX_PARAMS = {
    "CMA_ES": (*_CMA, "c_c"), "Sep_CMA_ES": (*_CMA, "c_c"), "LM_MA_ES": _CMA, "SNES": ("std_init", "lr_std_init"),
    "xNES": ("std_init", "lr_std_init", "lr_B"), "PGPE": ("std_init", "std_lr", "std_max_change"),
    "ARS": (), "Open_ES": (), "SimpleES": ("std_init", "c_std"),
}
"""Each strategy's scalar hyperparameters (fields of its evosax `Params`), settable as `es.params.NAME=`; the
array ones (the recombination weights, LM-MA-ES's per-vector rates) are derived from the population. std_init
starts at es.sigma unless set. ARS and Open_ES have none that act (evosax 0.3's ARS has a `Params.std_init` that it
never reads): see CONSTRUCTOR_STD."""
CONSTRUCTOR_STD = ("ARS", "Open_ES")
"""Strategies whose std is a constructor argument: es.sigma is their constant std."""
GRADIENT_STRATEGIES = ("ARS", "Open_ES", "PGPE")
"""Strategies that step their mean along an estimated gradient with an optax optimiser: es.optimizer at
es.learning_rate, as rcnjax's ES (evosax's own defaults move a policy's mean too little: Adam or SGD at 1e-3, or
ClipUp at a step of 0.01 in L2 norm, against es=openai's Adam at 0.01 per parameter)."""
ES_NAMES = ("openai", "paper", "paper-code", *(EVOSAX_PREFIX + s for s in EVOSAX_STRATEGIES))
"""`es.name`: rcnjax's own ES presets, or an evosax strategy."""

FITNESS_SHAPINGS = ("centered_rank", "zscore")
OPTIMIZERS = ("adam", "sgd")


def resolve_physics(physics: str) -> str:
    """The backend `physics` means here: auto is C on a CPU, else MJX; an unknown name is a ValueError."""
    if physics not in PHYSICS:
        raise ValueError(f"unknown physics {physics!r}; valid choices: {', '.join(PHYSICS)}")
    if physics != "auto":
        return physics
    import jax  # only when a run resolves it, not when a config is read

    return "c" if jax.default_backend() == "cpu" else "mjx"


def env_choices(name: str) -> str:
    """What an error for the unknown task `name` offers: a near miss, then both families, in one short line."""
    from rcnjax.options import did_you_mean

    return (f"{did_you_mean(name, ENV_NAMES)}valid choices: Gymnasium's exact tasks ({', '.join(GYM_NAMES[:3])}, "
            f"...) or brax's ({', '.join(BRAX_NAMES[:3])}, ...); --help lists all {len(ENV_NAMES)}")


def unknown_env_message(name: str) -> str:
    """The error for an unknown task name from Python (`make_env`): both families in full, and how they differ
    (the CLI's one-line form is `env_choices`)."""
    return (f"unknown env {name!r}; valid choices: Gymnasium's v4 and v5 tasks, exact ({', '.join(GYM_NAMES)}), or "
            f"brax's faster approximate tasks ({', '.join(BRAX_NAMES)})")
