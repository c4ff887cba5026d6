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
    "Config": "rcnjax.config", "ConfigError": "rcnjax.config", "ESConfig": "rcnjax.algos.es_spec",
    "Launch": "rcnjax.config", "PPOConfig": "rcnjax.algos.ppo_spec", "SolverConfig": "rcnjax.config",
    "from_dict": "rcnjax.config", "from_words": "rcnjax.config",
    "make_env": "rcnjax.tasks.registry", "make_policy": "rcnjax.policies", "make_rollout": "rcnjax.rollout",
    "RunResult": "rcnjax.runs", "resume": "rcnjax.runs", "run": "rcnjax.runs",
    "TrainResult": "rcnjax.loop", "make_setup": "rcnjax.loop", "ESState": "rcnjax.algos.es",
    "PPOState": "rcnjax.algos.ppo",
}
_MODULES = {"gradient_es": "rcnjax.algos.gradient_es", "normalize": "rcnjax.normalize"}

__all__ = sorted([*_WHERE, *_MODULES])


_RENAMED = {"TrainState": "ESState", "es": "gradient_es"}
"""Old public names that still import: ES's state was `TrainState` before PPO's got its own (`PPOState`), and
rcnjax's own ES strategy was the module `rcnjax.es` before it moved beside evosax's (`rcnjax.algos`)."""


def __getattr__(name):
    name = _RENAMED.get(name, name)
    if name in _WHERE:
        value = getattr(_importlib.import_module(_WHERE[name]), name)
    elif name in _MODULES:
        value = _importlib.import_module(_MODULES[name])
    else:
        raise AttributeError(f"module 'rcnjax' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return __all__
