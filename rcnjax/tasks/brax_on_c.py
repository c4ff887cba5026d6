"""`physics=c` for brax's tasks: their own observations, rewards, termination and resets, on `rcnjax.tasks.physics_c`.

A brax task reads positions, velocities and body frames (brax's `x` and `xd`) of its pipeline state; here that
state is a `CPipelineState`, which also carries the member's C state row (float64, the solver's warm start
included) as bits, so the physics runs in float64 and continues from one control step to the next exactly as one
`MjData` would. Body frames are the batch's `xpos`/`xquat` and their velocities frame sensors added to the model,
all as MuJoCo leaves them after `mj_step`: computed at the start of the last physics step, as MJX's own step
leaves them. No MJX code runs, so the generation program compiles in seconds.

`OnC` is the mixin that puts a brax `PipelineEnv` class on this physics (`on_c(cls)` makes the subclass):
`pipeline_init` and `pipeline_step` are its methods, and a member whose incoming env state has `info[SKIP]` set
is not stepped (its state passes through unchanged).

Differences from MJX, by design: MuJoCo C runs in float64 and with the task's own solver iterations (the registry's
MJX defaults do not apply; brax's ant and humanoid set 1 and 4 themselves, and those apply).
"""

from __future__ import annotations

import functools
import pathlib

import jax
import jax.numpy as jnp
import mujoco
from brax.base import Motion, Transform
from brax.io import mjcf
from flax import struct

from rcnjax.tasks.physics_c import CEngine, float64, from_bits, to_bits
from rcnjax.tasks.placement import on_this_process
from rcnjax.tasks.protocol import SKIP

_VELOCITY_SENSORS = (mujoco.mjtSensor.mjSENS_FRAMELINVEL, mujoco.mjtSensor.mjSENS_FRAMEANGVEL)


def with_velocity_sensors(xml_path: str, source: mujoco.MjModel) -> tuple[mujoco.MjModel, int]:
    """The task's model as brax loads it (jointless bodies fused into their parents, `mjcf.fuse_bodies`) with,
    after its own sensors, linear and angular velocity sensors on every body's frame (brax's xd), and `source`'s
    options (solver settings, integrator). Returns the model and the index of the first added sensor value."""
    xml = mjcf.fuse_bodies(pathlib.Path(xml_path).read_text())
    spec = mujoco.MjSpec.from_string(xml)
    for i, body in enumerate(spec.bodies[1:], 1):
        if not body.name:
            body.name = f"rcnjax_body_{i}"
        for kind in _VELOCITY_SENSORS:
            spec.add_sensor(type=kind, objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=body.name)
    model = spec.compile()
    start = model.nsensordata - 6 * (model.nbody - 1)  # each body got two 3-value sensors, after the model's own
    for name in dir(source.opt):
        if not name.startswith("_"):
            try:
                setattr(model.opt, name, getattr(source.opt, name))
            except (AttributeError, TypeError):
                pass  # read-only views
    return model, start


@struct.dataclass
class CPipelineState:
    """What brax's tasks read of a pipeline state, and the member's C state row as uint32 bit pairs."""

    q: jax.Array
    qd: jax.Array
    x: Transform  # body frames (world excluded), at the start of the last physics step
    xd: Motion
    physics: jax.Array
    skip: jax.Array  # () bool, set by `OnC.step` for the length of one step: leave this member as it is


class CPhysics:
    """The C physics of one brax task: `init(q, qd)` and `step(state, action)` as brax's pipeline has them."""

    def __init__(self, sys, xml_path: str, n_frames: int, nthread: int | None = None):
        model, self._sensor_start = with_velocity_sensors(xml_path, sys.mj_model)
        # The same solver settings as the MJX system (the registry may have lowered them).
        model.opt.iterations = int(sys.opt.iterations)
        model.opt.ls_iterations = int(sys.opt.ls_iterations)
        self.model = model
        self.engine = CEngine(model, n_frames, ("xpos", "xquat", "sensordata"), nthread)
        self._bodies = model.nbody - 1

    def _state(self, rows, fields, skip) -> CPipelineState:
        qpos, qvel = self.engine.qpos_qvel(rows)
        f32 = lambda x: x.astype(jnp.float32)
        velocities = fields["sensordata"][..., self._sensor_start:].reshape(*rows.shape[:-1], self._bodies, 6)
        return CPipelineState(q=f32(qpos), qd=f32(qvel),
                              x=Transform(pos=f32(fields["xpos"][..., 1:, :]), rot=f32(fields["xquat"][..., 1:, :])),
                              xd=Motion(vel=f32(velocities[..., :3]), ang=f32(velocities[..., 3:])),
                              physics=to_bits(rows), skip=skip)

    def init(self, q, qd) -> CPipelineState:
        """The state at positions q and velocities qd (the model's defaults for the rest), after `mj_forward`."""
        with float64():
            rows, fields = self.engine.reset(q, qd)
            return self._state(rows, fields, jnp.zeros((), bool))

    def step(self, state: CPipelineState, action) -> CPipelineState:
        """One control step (n_frames physics steps) of one member; none where `state.skip` is set."""
        with float64():
            rows, fields = self.engine.step(from_bits(state.physics), action, state.skip)
            return self._state(rows, fields, state.skip)


class OnC:
    """Mixin for a brax `PipelineEnv` class: its physics is `self.c_physics` (set by `on_c`'s constructor)."""

    c_physics: CPhysics

    def pipeline_init(self, q, qd, act=None, ctrl=None):
        return self.c_physics.init(q, qd)

    def pipeline_step(self, pipeline_state, action):
        return self.c_physics.step(pipeline_state, action)

    def step(self, state, action):
        """brax's step, the member's `info[SKIP]` handed to the physics; a skipped member's whole state is kept."""
        skip = jnp.asarray(state.info.get(SKIP, False))
        inner = state.replace(pipeline_state=state.pipeline_state.replace(skip=skip))
        new = super().step(inner, action)
        new = new.replace(pipeline_state=new.pipeline_state.replace(skip=jnp.zeros((), bool)))
        return jax.tree_util.tree_map(lambda old, fresh: jnp.where(skip, old, fresh), state, new)


@functools.cache
def on_c(cls: type) -> type:
    """The subclass of brax env class `cls` whose physics is MuJoCo C (`OnC`)."""
    return type(f"{cls.__name__}OnC", (OnC, cls), {})


def make_on_c(cls: type, xml_path: str, solver: dict, nthread: int | None = None, **options):
    """An instance of `on_c(cls)`: the brax task built with `options`, its system's solver fields replaced by
    `solver` (as `sys.tree_replace` takes them), and its C physics from `xml_path`."""
    env = on_c(cls)(**options)
    env.sys = on_this_process(env.sys)
    if solver:
        env.sys = env.sys.tree_replace(solver)
    env.c_physics = CPhysics(env.sys, xml_path, env._n_frames, nthread)
    return env
