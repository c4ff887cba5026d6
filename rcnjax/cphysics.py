"""`physics=c`: a task's physics stepped by MuJoCo's C engine from inside the jitted generation.

The env keeps its own observations, rewards, termination and resets (they read positions, velocities and body
frames); only its physics changes. Each control step is one `jax.pure_callback`, vectorised over the batch, into
`mujoco.rollout` (MuJoCo's threaded C stepping) for the env's n_frames physics steps; body frames and centres of
mass are then recomputed in JAX (`mjx.kinematics`, `com_pos`, `com_vel`: no contact or constraint solve), from
the state before the last physics step, as MJX's own step leaves them.

Differences from MJX, by design: MuJoCo C runs in float64 (the state crosses back as float32 every control
step), and the solver's warm start is not carried from one control step to the next (`mujoco.rollout` does not
return it), only across the n_frames physics steps of one call.
"""

from __future__ import annotations

import copy
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco import rollout as mj_rollout

from rcnjax.mesh import cpu_count


def _brax_state(sys, data):
    """A brax MJX pipeline state from an mjx.Data whose kinematics and centres of mass are current (as brax's
    own pipeline builds it)."""
    from brax.base import Motion, Transform
    from brax.mjx.base import State

    x = Transform(pos=data.xpos[1:], rot=data.xquat[1:])
    cvel = Motion(vel=data.cvel[1:, 3:], ang=data.cvel[1:, :3])
    offset = Transform.create(pos=data.xpos[1:, :] - data.subtree_com[sys.body_rootid[1:]])
    if isinstance(data, State):
        return data.replace(q=data.qpos, qd=data.qvel, x=x, xd=offset.vmap().do(cvel))
    # Contacts are the C engine's business here; the state carries none.
    return State(q=data.qpos, qd=data.qvel, x=x, xd=offset.vmap().do(cvel), **{**data.__dict__, "contact": None})


def _frames(sys, data):
    return mjx.com_vel(sys, mjx.com_pos(sys, mjx.kinematics(sys, data)))


class CPhysics:
    """The C-engine physics of one brax `PipelineEnv`; `attach` makes the env use it."""

    def __init__(self, env, nthread: int | None = None):
        sys = env.sys
        self.model = copy.copy(sys.mj_model)
        # The same solver settings as the MJX model (the registry may have lowered them).
        self.model.opt.iterations = int(sys.opt.iterations)
        self.model.opt.ls_iterations = int(sys.opt.ls_iterations)
        self.n_frames = int(env._n_frames)
        self.nthread = nthread or cpu_count()
        self._rollout = mj_rollout.Rollout(nthread=self.nthread)
        self._datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
        self._lock = threading.Lock()  # one rollout at a time through the shared thread pool
        data = mujoco.MjData(self.model)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._template = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, data, self._template, spec)
        m = self.model
        # Layout of the full physics state: time, qpos, qvel, act, then the rest (kept from the model's reset).
        self._qpos = slice(1, 1 + m.nq)
        self._qvel = slice(1 + m.nq, 1 + m.nq + m.nv)
        self._act = slice(1 + m.nq + m.nv, 1 + m.nq + m.nv + m.na)

    def _step_host(self, qpos, qvel, act, ctrl):
        """n_frames C physics steps of a batch (numpy arrays with any leading shape)."""
        batch_shape = qpos.shape[:-1]
        batch = int(np.prod(batch_shape, dtype=int))
        state = np.tile(self._template, (batch, 1))
        state[:, self._qpos] = np.asarray(qpos).reshape(batch, -1)
        state[:, self._qvel] = np.asarray(qvel).reshape(batch, -1)
        state[:, self._act] = np.asarray(act).reshape(batch, self.model.na)
        control = np.asarray(ctrl, np.float64).reshape(batch, 1, self.model.nu)
        with self._lock:
            out, _ = self._rollout.rollout(self.model, self._datas, state, control, nstep=self.n_frames)
        final, before = out[:, -1], (out[:, -2] if self.n_frames > 1 else state)
        parts = [(final, self._qpos), (final, self._qvel), (final, self._act), (before, self._qpos),
                 (before, self._qvel)]
        return tuple(x[:, part].astype(np.float32).reshape(*batch_shape, -1) for x, part in parts)

    def step(self, sys, pipeline_state, action):
        """The env's `pipeline_step`: one control step (n_frames physics steps) of one member."""
        ps = pipeline_state
        shapes = tuple(jax.ShapeDtypeStruct(x.shape, jnp.float32) for x in (ps.qpos, ps.qvel, ps.act, ps.qpos, ps.qvel))
        qpos, qvel, act, qpos_before, qvel_before = jax.pure_callback(
            self._step_host, shapes, ps.qpos, ps.qvel, ps.act, action, vmap_method="broadcast_all")
        # As in MJX, whose frames are computed at the start of the last physics step, body frames and centre-of-
        # mass velocities are those of the state before the last step; positions and velocities are the new ones.
        frames = _frames(sys, ps.replace(qpos=qpos_before, qvel=qvel_before))
        data = frames.replace(qpos=qpos, qvel=qvel, act=act, ctrl=action,
                              time=ps.time + self.n_frames * self.model.opt.timestep)
        return _brax_state(sys, data)

    def init(self, sys, q, qd, act=None, ctrl=None):
        """The env's `pipeline_init`: the state at positions q and velocities qd, frames computed in JAX."""
        data = mjx.make_data(sys).replace(qpos=q, qvel=qd)
        if act is not None:
            data = data.replace(act=act)
        if ctrl is not None:
            data = data.replace(ctrl=ctrl)
        return _brax_state(sys, _frames(sys, data))

    def attach(self, env) -> None:
        """Makes `env` (a brax PipelineEnv) step and reset its physics here."""
        env.pipeline_step = lambda state, action: self.step(env.sys, state, action)
        env.pipeline_init = lambda q, qd, act=None, ctrl=None: self.init(env.sys, q, qd, act, ctrl)
