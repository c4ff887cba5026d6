"""`physics=mjx` as a `rcnjax.tasks.physics.Physics`: MJX in float32, a member's state its `mjx.Data`.

MJX has no PGS solver (Humanoid-v4's): such a model runs Newton with its iteration counts.
"""

from __future__ import annotations

import contextlib
import copy
import io

import jax
import jax.numpy as jnp
import mujoco

with contextlib.redirect_stdout(io.StringIO()):  # MJX prints "Failed to import warp" where its GPU backend is absent
    from mujoco import mjx

from rcnjax.tasks.placement import this_process_device


class MJXPhysics:
    """The simulations of one model on MJX (the interface's methods are documented there)."""

    def __init__(self, model: mujoco.MjModel, frame_skip: int, fields: tuple[str, ...]):
        self.model, self.fields, self.frame_skip = model, fields, int(frame_skip)
        if model.opt.solver == mujoco.mjtSolver.mjSOL_PGS:
            model = copy.deepcopy(model)  # the task keeps its own
            model.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
        self.device_model = mjx.put_model(model, device=this_process_device())
        self._post_constraint = "cfrc_ext" in fields

    def precision(self):
        return contextlib.nullcontext()

    def _out(self, data):
        return data, {name: getattr(data, name) for name in ("qpos", "qvel", *self.fields)}

    def reset(self, qpos, qvel):
        data = mjx.make_data(self.device_model)
        return self._out(mjx.forward(self.device_model, data.replace(qpos=qpos, qvel=qvel)))

    def step(self, state, action, skip):
        data = state.replace(ctrl=action)
        data = jax.lax.fori_loop(0, self.frame_skip, lambda _, d: mjx.step(self.device_model, d), data)
        if self._post_constraint:
            data = mjx.rne_postconstraint(self.device_model, data)
        return self._out(jax.tree_util.tree_map(lambda old, new: jnp.where(skip, old, new), state, data))

    def pack(self, state, x):
        return state  # x is float32 here: the env state's own copy is exact

    def unpack(self, packed, x32):
        return packed, x32
