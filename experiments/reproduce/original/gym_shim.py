"""The old `gym` calls of the authors' code (vliu15/rcn at 933a7db) on Gymnasium's v4 tasks, installed as the module
`gym` before their code is imported (`sys.modules["gym"] = gym_shim`); their checkout is left as it is.

- `make("HalfCheetah-v2")` gives Gymnasium's `HalfCheetah-v4` (any `-vN` is mapped to `-v4`);
- `reset()` returns the observation alone, `step(action)` the old 4-tuple with `done = terminated or truncated`;
- an action is reshaped to the task's action shape (their policies return a (1, n) row, which Gymnasium refuses).

The old gym seeded each env from the operating system's entropy; here the first reset and the action space are seeded
by `SEED` (set by the runner per trial) so that a trial runs the same twice.
"""

from __future__ import annotations

import re

import gymnasium
import numpy as np

SEED = 0


class OldApiEnv:
    """A Gymnasium env behind the 2018 gym interface that the authors' code calls."""

    def __init__(self, env: gymnasium.Env, seed: int):
        self.env, self.seed = env, seed
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.action_space.seed(seed)

    def reset(self):
        observation, _ = self.env.reset(seed=self.seed)
        self.seed = None  # later resets continue the env's own generator
        return observation

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(self.action_space.shape)
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, float(reward), bool(terminated or truncated), info

    def render(self):
        return self.env.render()


def make(name: str) -> OldApiEnv:
    return OldApiEnv(gymnasium.make(re.sub(r"-v\d+$", "-v4", name)), SEED)
