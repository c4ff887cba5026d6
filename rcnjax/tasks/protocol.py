"""What a task is to the rest of rcnjax: the interface the rollout, the policies and the algorithms use, and the
flag a rollout sets on members that are not alive. It imports neither MuJoCo nor brax (`rcnjax.tasks.registry`
builds the tasks: Gymnasium's in `rcnjax.tasks.gymnasium`, brax's through brax, both on MJX or on MuJoCo's C
engine, `rcnjax.tasks.physics_c`)."""

from __future__ import annotations

from typing import Any, Protocol

SKIP = "skip_physics"
"""`state.info[SKIP]`: the member is not alive, so its step may skip the physics (C physics then steps only the
alive members) and leave its state as it is; the rollout sets it, every task honours it."""


class Task(Protocol):
    """A batched-by-vmap locomotion task with brax's `Env` interface (what `rcnjax.tasks.make_env` returns)."""

    observation_size: int
    action_size: int
    dt: Any  # seconds per control step
    unwrapped: Any  # the task under any wrappers (its `sys` holds the MuJoCo model: `sys.mj_model`)

    def reset(self, key) -> Any:
        """A new episode's state (brax's `State`: obs, reward, done, metrics, info, pipeline_state)."""

    def step(self, state, action) -> Any:
        """One control step; a member with `state.info[SKIP]` set is left as it is."""
