"""`physics=c`'s one engine: MuJoCo's C physics on `mujoco.batch.Batch`, called from inside the jitted generation.

A member's physics state is the batch's `mjSTATE_INTEGRATION` row (positions, velocities, the solver's warm start,
controls, ...) in float64. It lives in the JAX program as the raw bits of those values (uint32 pairs), so nothing
is rounded or restarted between control steps; each control step loads the members' rows into the batch, writes
their controls, steps the alive ones (`ids`) `frame_skip` times on MuJoCo's own C threads, and hands back the rows
and the derived fields the task reads (bound by name, copied out by the batch after its call). The batch's results
are bit-identical to one `mj_step` loop per member, so this is exactly what a Gymnasium env's own `MjData` does.

Gymnasium's tasks that read `cfrc_ext` (Ant-v5, Humanoid-v4 and -v5) call `mj_rnePostConstraint` after each step;
the batch has no such call, so those tasks run a persistent batch (one `MjData` per member, as the step left it)
and run it on a copy of each stepped member's data (`get_data`), which is exact.

Every callback into the host goes through `host_call`, the one `jax.pure_callback` site of rcnjax.
"""

from __future__ import annotations

import threading

import jax
import mujoco
import numpy as np
from mujoco import batch as mj_batch

from rcnjax.mesh import cpu_count

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
"""What a member's row holds: MuJoCo's whole integration state, the warm start included."""

POST_CONSTRAINT = "cfrc_ext"
"""The one field the batch does not compute: `mj_rnePostConstraint`'s output, as Gymnasium reads it."""


def host_call(fn, shapes, *args):
    """`fn(*numpy arrays)` on the host from inside jit, every argument batched along a leading axis (the callback
    is vectorised by broadcasting: one host call for a whole vmapped batch). `shapes` are the outputs' shapes and
    dtypes for one member."""
    return jax.pure_callback(lambda *xs: fn(*(np.asarray(x) for x in xs)), shapes, *args, vmap_method="broadcast_all")


def to_bits(x: np.ndarray) -> np.ndarray:
    """float64 values as uint32 pairs (exact), along the last axis."""
    return np.ascontiguousarray(x, np.float64).view(np.uint32)


def from_bits(bits: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(bits, np.uint32).view(np.float64)


class CEngine:
    """Batches of one model's simulations: `reset` and `step` take and return members' state rows (numpy, float64,
    a leading batch axis) and the derived `fields` (MjData names) as MuJoCo left them after the call."""

    def __init__(self, model: mujoco.MjModel, frame_skip: int, fields: tuple[str, ...], nthread: int | None = None):
        self.model = model
        self.frame_skip = int(frame_skip)
        self.nthread = nthread or cpu_count()
        self.post_constraint = POST_CONSTRAINT in fields
        self.fields = tuple(fields)
        self.nstate = mujoco.mj_stateSize(model, STATE_SPEC)
        self._batches: dict[int, mj_batch.Batch] = {}
        self._scratch = mujoco.MjData(model)
        self._lock = threading.Lock()  # a Batch takes one caller at a time; devices' callbacks may overlap

    def _batch(self, nsim: int) -> mj_batch.Batch:
        """The batch of `nsim` simulations (one per callback's batch size, made on first use)."""
        if nsim not in self._batches:
            batch = mj_batch.Batch(self.model, nsim=nsim, nthread=self.nthread, persistent=self.post_constraint)
            for name in self.fields:  # a field is copied out from the first call after it is bound
                if name != POST_CONSTRAINT:
                    batch.bind(name)
            self._batches[nsim] = batch
        return self._batches[nsim]

    def _read(self, batch: mj_batch.Batch, stepped: np.ndarray | None) -> tuple[np.ndarray, dict]:
        fields = {name: np.array(batch.bind(name)) for name in self.fields if name != POST_CONSTRAINT}
        if self.post_constraint:
            out = np.zeros((batch.nsim, *self._scratch.cfrc_ext.shape))
            data = self._scratch
            for i in [] if stepped is None else stepped.tolist():
                batch.get_data(i, data)
                mujoco.mj_rnePostConstraint(self.model, data)
                out[i] = data.cfrc_ext
            fields[POST_CONSTRAINT] = out
        return np.array(batch.state), fields

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, dict]:
        """Gymnasium's reset: the model's defaults (`mj_resetData`), these positions and velocities, `mj_forward`.
        `cfrc_ext` is zero, as after `mj_resetData` (`mj_forward` does not compute it)."""
        with self._lock:
            batch = self._batch(len(qpos))
            batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
            batch.bind("qpos")[:] = qpos
            batch.bind("qvel")[:] = qvel
            batch.forward()
            return self._read(batch, None)

    def step(self, rows: np.ndarray, ctrl: np.ndarray, skip: np.ndarray) -> tuple[np.ndarray, dict]:
        """One control step: `ctrl`, then `frame_skip` `mj_step`s of the members where `skip` is not set (the others'
        rows come back as given, their fields meaningless)."""
        with self._lock:
            batch = self._batch(len(rows))
            batch.state[:] = rows
            todo = np.flatnonzero(~skip)
            if len(todo):
                batch.bind("ctrl")[todo] = ctrl[todo]
                batch.step(ids=todo, nstep=self.frame_skip)
            return self._read(batch, todo)

    def qpos_qvel(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities in state rows (layout: time, qpos, qvel, ...)."""
        nq, nv = self.model.nq, self.model.nv
        return rows[..., 1:1 + nq], rows[..., 1 + nq:1 + nq + nv]
