"""One physics interface for both task families, and the registry of its backends.

A `Physics` steps the simulations of one MuJoCo model inside the program: `reset` from positions and velocities,
`step` of the members not skipped, each returning the member's state (a pytree the backend alone reads) and the
MjData fields the task reads, as MuJoCo left them. Gymnasium's tasks (`rcnjax.tasks.gymnasium.GymEnv`) and brax's
on `physics=c` (`rcnjax.tasks.brax_pipeline`) take one at construction and compute their observations and rewards from
those fields; a task's functions run inside `physics.precision()`, the dtype the backend's fields come in.

Adding a backend is one module with a class of this interface and one line in `BACKENDS`.
"""

from __future__ import annotations

import importlib
from typing import Any, ContextManager, Protocol

BACKENDS = {
    "mjx": "rcnjax.tasks.physics_mjx:MJXPhysics",  # MJX (float32, JAX)
    "c": "rcnjax.tasks.physics_c:CPhysics",  # MuJoCo's C engine as an XLA FFI target (float64)
}
"""physics name -> "module:class" of its `Physics` (imported when first built: MJX is not imported on C)."""


class Physics(Protocol):
    """The simulations of one model, for one member (batched by vmap)."""

    model: Any  # the mujoco.MjModel stepped
    fields: tuple[str, ...]  # the MjData fields `reset` and `step` return, besides qpos and qvel

    def precision(self) -> ContextManager:
        """The context the backend's functions, and the task's computations on its fields, run in."""

    def reset(self, qpos, qvel) -> tuple[Any, dict]:
        """(state, fields) at these positions and velocities, the model's defaults for the rest, after
        `mj_forward`."""

    def step(self, state, action, skip) -> tuple[Any, dict]:
        """(state, fields) after one control step: `ctrl = action`, the model's frame skip of `mj_step`s (and
        `mj_rnePostConstraint` where `cfrc_ext` is read); where `skip` is set the state comes back as it was."""

    def pack(self, state, x) -> Any:
        """The state with values `x` (float, last axis) kept to the next step at the backend's precision, as an env
        state carries them (Gymnasium's tasks keep their forward position so)."""

    def unpack(self, packed, x32) -> tuple[Any, Any]:
        """(state, x) of `pack`; `x32` is x as the env state also holds it in float32 (a float32 backend keeps
        only that)."""


def make_physics(name: str, model, frame_skip: int, fields: tuple[str, ...], **options) -> Physics:
    """The `BACKENDS[name]` physics of `model`, returning `fields` (plus qpos and qvel) after each step."""
    if name not in BACKENDS:
        raise ValueError(f"physics={name!r} is not a backend; choose one of {', '.join(BACKENDS)}")
    module, cls = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module), cls)(model, frame_skip, tuple(fields), **options)
