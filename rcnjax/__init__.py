"""rcnjax: recurrent control policies trained by Evolution Strategies (or PPO) on MuJoCo locomotion tasks.

The package is lazy: `import rcnjax` loads nothing heavy, and each public name below loads its module (JAX,
MuJoCo, brax) when first used, so the command line's `--help` and a config's checks answer at once.
"""

import importlib as _importlib
import os as _os

# MuJoCo picks its OpenGL backend when it is first imported; without a display only headless EGL can work.
if not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

_WHERE = {
    "ARCH_NAMES": "rcnjax.names", "ENV_NAMES": "rcnjax.names",
    "Config": "rcnjax.config", "ConfigError": "rcnjax.config", "ESConfig": "rcnjax.config",
    "Launch": "rcnjax.config", "PPOConfig": "rcnjax.config", "SolverConfig": "rcnjax.config",
    "from_dict": "rcnjax.config", "from_words": "rcnjax.config",
    "make_env": "rcnjax.tasks.registry", "make_policy": "rcnjax.policies", "make_rollout": "rcnjax.rollout",
    "RunResult": "rcnjax.runs", "resume": "rcnjax.runs", "run": "rcnjax.runs",
    "TrainResult": "rcnjax.loop", "make_setup": "rcnjax.loop", "ESState": "rcnjax.algos.es",
    "PPOState": "rcnjax.algos.ppo",
}
_MODULES = ("es", "normalize")

__all__ = sorted([*_WHERE, *_MODULES])


_RENAMED = {"TrainState": "ESState"}
"""Old public names that still import: ES's state was `TrainState` before PPO's got its own (`PPOState`)."""


def __getattr__(name):
    name = _RENAMED.get(name, name)
    if name in _WHERE:
        value = getattr(_importlib.import_module(_WHERE[name]), name)
    elif name in _MODULES:
        value = _importlib.import_module(f"rcnjax.{name}")
    else:
        raise AttributeError(f"module 'rcnjax' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return __all__
