"""`physics=c`: a task's physics stepped by MuJoCo's C engine from inside the jitted generation.

The env keeps its own observations, rewards, termination and resets (they read positions, velocities and body
frames); only its physics changes. Each control step is one `jax.pure_callback`, vectorised over the batch, into
`mujoco.rollout` (MuJoCo's threaded C stepping) for the env's n_frames physics steps. Body frames and their
velocities (brax's `x` and `xd`) come back from frame sensors added to the model, sensed at the start of the last physics step, as MJX's own step leaves them.
No MJX code runs, so the generation program compiles in seconds.

Members whose incoming env state has `info[SKIP]` set (the rollout marks ended episodes so) are not stepped: their physics
state passes through unchanged, so dead members cost nothing.

Differences from MJX, by design: MuJoCo C runs in float64 (the state crosses back as float32 every control
step), and the solver's warm start is not carried from one control step to the next (`mujoco.rollout` does not
return it), only across the n_frames physics steps of one call.
"""

from __future__ import annotations

import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco import rollout as mj_rollout

from rcnjax.gym_tasks import SKIP
from rcnjax.mesh import cpu_count


def _with_frame_sensors(xml_path: str, source: mujoco.MjModel) -> tuple[mujoco.MjModel, int]:
    """The task's model with, after its own sensors, position, orientation and velocity sensors on every body's
    frame (what brax's pipeline state calls x and xd), and `source`'s options (solver settings, integrator).
    Returns the model and the index of the first added sensor value."""
    spec = mujoco.MjSpec.from_file(xml_path)
    sensors = [mujoco.mjtSensor.mjSENS_FRAMEPOS, mujoco.mjtSensor.mjSENS_FRAMEQUAT,
               mujoco.mjtSensor.mjSENS_FRAMELINVEL, mujoco.mjtSensor.mjSENS_FRAMEANGVEL]
    start = mujoco.MjModel.from_xml_path(xml_path).nsensordata
    for i, body in enumerate(spec.bodies[1:], 1):
        if not body.name:
            body.name = f"rcnjax_body_{i}"
        for kind in sensors:
            spec.add_sensor(type=kind, objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=body.name)
    model = spec.compile()
    for name in dir(source.opt):
        if not name.startswith("_"):
            try:
                setattr(model.opt, name, getattr(source.opt, name))
            except (AttributeError, TypeError):
                pass  # read-only views
    return model, start


class CPhysics:
    """The C-engine physics of one brax `PipelineEnv`; `attach` makes the env use it."""

    def __init__(self, env, xml_path: str, nthread: int | None = None):
        sys = env.sys
        self.model, self._sensor_start = _with_frame_sensors(xml_path, sys.mj_model)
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
        self._bodies = m.nbody - 1
        self._skip = None  # while an env step is traced: its members' info[SKIP], read by `step` (see `attach`)

    def full_states(self, qpos, qvel, act) -> np.ndarray:
        """MuJoCo full physics states (batch, nstate) with these positions, velocities and activations (arrays
        with any leading shape) and the model's reset values for the rest."""
        batch = int(np.prod(np.shape(qpos)[:-1], dtype=int))
        state = np.tile(self._template, (batch, 1))
        state[:, self._qpos] = np.asarray(qpos).reshape(batch, -1)
        state[:, self._qvel] = np.asarray(qvel).reshape(batch, -1)
        state[:, self._act] = np.asarray(act).reshape(batch, self.model.na)
        return state

    def _run(self, qpos, qvel, act, ctrl, skip, nstep):
        """`nstep` C physics steps of a batch (numpy arrays with any leading shape): the final qpos, qvel and act,
        and the body frames (pos, quat, linear and angular velocity) sensed at the start of the last step.
        Members where `skip` is set are not stepped: their qpos, qvel and act come back as given, frames zero."""
        batch_shape = qpos.shape[:-1]
        state = self.full_states(qpos, qvel, act)
        batch = state.shape[0]
        control = np.asarray(ctrl, np.float64).reshape(batch, 1, self.model.nu)
        todo = np.flatnonzero(~np.asarray(skip, bool).reshape(batch))
        final = state.copy()
        frames = np.zeros((batch, self._bodies, 13))
        if len(todo):
            with self._lock:
                out, sensed = self._rollout.rollout(self.model, self._datas, state[todo], control[todo], nstep=nstep)
            final[todo] = out[:, -1]
            frames[todo] = sensed[:, -1, self._sensor_start:].reshape(len(todo), self._bodies, 13)
        parts = [final[:, self._qpos], final[:, self._qvel], final[:, self._act], frames[..., 0:3],
                 frames[..., 3:7], frames[..., 7:10], frames[..., 10:13]]
        return tuple(x.astype(np.float32).reshape(*batch_shape, *x.shape[1:]) for x in parts)

    def _call(self, data, ctrl, nstep, skip=None):
        bodies = self._bodies
        shapes = [data.qpos.shape, data.qvel.shape, data.act.shape, (bodies, 3), (bodies, 4), (bodies, 3),
                  (bodies, 3)]
        skip = jnp.zeros((), bool) if skip is None else skip
        host = lambda *args: self._run(*args, nstep)
        return jax.pure_callback(host, tuple(jax.ShapeDtypeStruct(s, jnp.float32) for s in shapes), data.qpos,
                                 data.qvel, data.act, ctrl, skip, vmap_method="broadcast_all")

    def _state(self, sys, data, qpos, qvel, act, pos, quat, vel, ang):
        from brax.base import Motion, Transform
        from brax.mjx.base import State

        world_pos, world_quat = data.xpos[:1], data.xquat[:1]
        data = data.replace(qpos=qpos, qvel=qvel, act=act, xpos=jnp.concatenate([world_pos, pos]),
                            xquat=jnp.concatenate([world_quat, quat]))
        x, xd = Transform(pos=pos, rot=quat), Motion(vel=vel, ang=ang)
        if isinstance(data, State):
            return data.replace(q=qpos, qd=qvel, x=x, xd=xd)
        # Contacts are the C engine's business here; the state carries none.
        return State(q=qpos, qd=qvel, x=x, xd=xd, **{**data.__dict__, "contact": None})

    def step(self, sys, pipeline_state, action):
        """The env's `pipeline_step`: one control step (n_frames physics steps) of one member. As in MJX, whose
        frames are computed at the start of the last physics step, the body frames are those of the state
        before the last step; positions and velocities are the new ones."""
        outs = self._call(pipeline_state, action, self.n_frames, self._skip)
        data = pipeline_state.replace(ctrl=action, time=pipeline_state.time + self.n_frames * self.model.opt.timestep)
        return self._state(sys, data, *outs)

    def init(self, sys, q, qd, act=None, ctrl=None):
        """The env's `pipeline_init`: the state at positions q and velocities qd, its frames sensed by C."""
        data = mjx.make_data(sys).replace(qpos=q, qvel=qd)
        if act is not None:
            data = data.replace(act=act)
        if ctrl is not None:
            data = data.replace(ctrl=ctrl)
        # One physics step senses the frames of the state it starts from; its result is dropped.
        _, _, _, *frames = self._call(data, data.ctrl, 1)
        return self._state(sys, data, data.qpos, data.qvel, data.act, *frames)

    def attach(self, env) -> None:
        """Makes `env` (a brax PipelineEnv) step and reset its physics here, and pass members that are done."""
        env.pipeline_step = lambda state, action: self.step(env.sys, state, action)
        env.pipeline_init = lambda q, qd, act=None, ctrl=None: self.init(env.sys, q, qd, act, ctrl)
        inner_step = env.step

        def step(state, action):
            # brax's step hands the physics only the pipeline state; the member's info[SKIP] reaches `self.step`
            # through `_skip` for the length of this trace, and a skipped member's whole state is kept.
            skip = jnp.asarray(state.info.get(SKIP, False))
            self._skip = skip
            try:
                new = inner_step(state, action)
            finally:
                self._skip = None
            return jax.tree_util.tree_map(lambda old, fresh: jnp.where(skip, old, fresh), state, new)

        env.step = step
