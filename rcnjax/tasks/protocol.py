"""What a task is to the rest of rcnjax: the interface the rollout, the policies and the algorithms use, and the
flag a rollout sets on members that are not alive. It imports neither MuJoCo nor brax (`rcnjax.tasks.registry`
builds the tasks: Gymnasium's in `rcnjax.tasks.gymnasium`, brax's through brax, each on a physics backend of
`rcnjax.tasks.physics`)."""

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
    sys: Any  # the task's system: `sys.mj_model` is its MuJoCo model (actuator ranges, rendering), `sys.opt` its options
    rescales_actions: bool  # the task maps actions in [-1, 1] onto the actuators' ctrlrange itself
    unwrapped: Any  # the task under any wrappers; on physics=c (and any backend but brax's own MJX pipeline) its
    # `physics` is the `rcnjax.tasks.physics.Physics` it steps on

    def reset(self, key) -> Any:
        """A new episode's state (brax's `State`: obs, reward, done, metrics, info, pipeline_state)."""

    def step(self, state, action) -> Any:
        """One control step; a member with `state.info[SKIP]` set is left as it is."""
