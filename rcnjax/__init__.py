"""rcnjax: recurrent control policies trained by Evolution Strategies on MJX locomotion tasks."""

import os as _os

# MuJoCo picks its OpenGL backend when it is first imported; without a display only headless EGL can work.
if not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

from rcnjax import es, normalize
from rcnjax.config import Config, ConfigError, ESConfig, Launch, SolverConfig, from_args, from_words
from rcnjax.envs import ENV_NAMES, make_env
from rcnjax.policies import ARCH_NAMES, make_policy
from rcnjax.rollout import make_rollout
from rcnjax.runs import RunResult, resume, run
from rcnjax.trainer import TrainResult, TrainState, make_setup

__all__ = [
    "ARCH_NAMES", "ENV_NAMES", "Config", "ConfigError", "ESConfig", "Launch", "RunResult", "SolverConfig",
    "TrainResult", "TrainState", "es", "from_args", "from_words", "make_env", "make_policy", "make_rollout",
    "make_setup", "normalize", "resume", "run",
]
