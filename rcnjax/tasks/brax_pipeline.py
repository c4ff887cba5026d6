"""`physics=c` for brax's tasks: their own observations, rewards, termination and resets, on a
`rcnjax.tasks.physics.Physics` (C's; on MJX brax's tasks run brax's own MJX pipeline).

A brax task reads positions, velocities and body frames (brax's `x` and `xd`) of its pipeline state; here that
state is a `CPipelineState`, which also carries the member's C state row (float64, the solver's warm start
included) as bits, so the physics runs in float64 and continues from one control step to the next exactly as one
`MjData` would. Body frames are the batch's `xpos`/`xquat` and their velocities frame sensors added to the model,
all as MuJoCo leaves them after `mj_step`: computed at the start of the last physics step, as MJX's own step
leaves them. No MJX code runs, so the generation program compiles in seconds.

`OnPhysics` is the mixin that puts a brax `PipelineEnv` class on such a physics, taken at construction
(`make_on_physics`): `pipeline_init` and `pipeline_step` are its methods, and a member whose incoming env state has
`info[SKIP]` set is not stepped (its state passes through unchanged). With `randomize` ({quantity: scale}, as
Gymnasium's tasks take it) each member's body is drawn anew at every reset, from `fold_in(reset key, 1)`, and its
values ride in its physics state; the task's own observations and rewards read the system's nominal values (brax's
humanoid weighs its centre of mass with them).

Differences from MJX, by design: MuJoCo C runs in float64 and with the task's own solver iterations (the registry's
MJX defaults do not apply; brax's ant and humanoid set 1 and 4 themselves, and those apply).
"""

from __future__ import annotations

import functools
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
from brax.base import Motion, Transform
from brax.io import mjcf
from flax import struct

from rcnjax.tasks import randomize as randomize_lib
from rcnjax.tasks.physics import make_physics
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
    """What brax's tasks read of a pipeline state, and the member's physics state (on C its float64 row as bits)."""

    q: jax.Array
    qd: jax.Array
    x: Transform  # body frames (world excluded), at the start of the last physics step
    xd: Motion
    physics: Any
    skip: jax.Array  # () bool, set by `OnPhysics.step` for the length of one step: leave this member as it is


FIELDS = ("xpos", "xquat", "sensordata")
"""The MjData fields a brax task's pipeline state is made of (besides qpos and qvel)."""


class BraxPipeline:
    """brax's pipeline (`init(q, qd)`, `step(state, action)`) of one task on a `rcnjax.tasks.physics.Physics`."""

    def __init__(self, sys, xml_path: str, n_frames: int, physics: str = "c", **options):
        model, self._sensor_start = with_velocity_sensors(xml_path, sys.mj_model)
        # The same solver settings as the MJX system (the registry may have lowered them).
        model.opt.iterations = int(sys.opt.iterations)
        model.opt.ls_iterations = int(sys.opt.ls_iterations)
        self.physics = make_physics(physics, model, n_frames, FIELDS, **options)
        self.model = model
        self._bodies = model.nbody - 1

    def _state(self, physics, fields, skip) -> CPipelineState:
        f32 = lambda x: x.astype(jnp.float32)
        velocities = fields["sensordata"][..., self._sensor_start:].reshape(*fields["qpos"].shape[:-1],
                                                                            self._bodies, 6)
        return CPipelineState(q=f32(fields["qpos"]), qd=f32(fields["qvel"]),
                              x=Transform(pos=f32(fields["xpos"][..., 1:, :]), rot=f32(fields["xquat"][..., 1:, :])),
                              xd=Motion(vel=f32(velocities[..., :3]), ang=f32(velocities[..., 3:])),
                              physics=physics, skip=skip)

    def init(self, q, qd, values: dict | None = None) -> CPipelineState:
        """The state at positions q and velocities qd (the model's defaults for the rest, or the member's own
        model `values`: `rcnjax.tasks.randomize.scaled`), after `mj_forward`."""
        with self.physics.precision():
            physics, fields = self.physics.reset(q, qd) if values is None else self.physics.reset(q, qd, values)
            return self._state(physics, fields, jnp.zeros((), bool))

    def step(self, state: CPipelineState, action) -> CPipelineState:
        """One control step (n_frames physics steps) of one member; none where `state.skip` is set."""
        with self.physics.precision():
            physics, fields = self.physics.step(state.physics, action, state.skip)
            return self._state(physics, fields, state.skip)


def place_system(sys, solver: dict | None):
    """A brax task's system on this process's device, its solver fields replaced by `solver` (as
    `sys.tree_replace` takes them; none: as it is)."""
    sys = on_this_process(sys)
    return sys.tree_replace(solver) if solver else sys


class OnPhysics:
    """Mixin for a brax `PipelineEnv` class: its pipeline is a `BraxPipeline`, built at construction from the task's
    system (`pipeline=`: a function of the system and frame count, after `solver` replaced its solver fields)."""

    physics_pipeline: BraxPipeline

    def __init__(self, *, pipeline, solver: dict | None = None, randomize: dict | None = None, **options):
        super().__init__(**options)
        self.sys = place_system(self.sys, solver)
        self.physics_pipeline = pipeline(self.sys, self._n_frames)
        self.randomize = dict(randomize or {})
        self._values = None  # the member's model values, while its reset is traced (`reset`)

    @property
    def physics(self):
        """The `rcnjax.tasks.physics.Physics` the task steps on."""
        return self.physics_pipeline.physics

    def reset(self, rng, scales=None):
        """brax's reset; where bodies vary, the member's body drawn from `fold_in(rng, 1)` (`scales` replacing the
        scales of `randomize`, as data: a sweep's) and handed to `pipeline_init` for the length of this call."""
        if not self.randomize:
            return super().reset(rng)
        model = self.physics_pipeline.model
        factors = randomize_lib.draw(jax.random.fold_in(rng, 1), model, scales or self.randomize)
        with self.physics.precision():
            self._values = randomize_lib.scaled(model, factors)
        try:
            return super().reset(rng)
        finally:
            self._values = None

    def pipeline_init(self, q, qd, act=None, ctrl=None):
        return self.physics_pipeline.init(q, qd, self._values)

    def pipeline_step(self, pipeline_state, action):
        return self.physics_pipeline.step(pipeline_state, action)

    def step(self, state, action):
        """brax's step, the member's `info[SKIP]` handed to the physics; a skipped member's whole state is kept."""
        skip = jnp.asarray(state.info.get(SKIP, False))
        inner = state.replace(pipeline_state=state.pipeline_state.replace(skip=skip))
        new = super().step(inner, action)
        new = new.replace(pipeline_state=new.pipeline_state.replace(skip=jnp.zeros((), bool)))
        return jax.tree_util.tree_map(lambda old, fresh: jnp.where(skip, old, fresh), state, new)


@functools.cache
def on_physics(cls: type) -> type:
    """The subclass of brax env class `cls` whose pipeline is a `BraxPipeline` (`OnPhysics`)."""
    return type(f"{cls.__name__}OnPhysics", (OnPhysics, cls), {})


def make_on_physics(cls: type, xml_path: str, solver: dict, physics: str = "c", nthread: int | None = None,
                    randomize: dict | None = None, **options):
    """An instance of `on_physics(cls)`: the brax task built with `options`, its system's solver fields replaced by
    `solver` (as `sys.tree_replace` takes them), on the `physics` backend of the model in `xml_path`, its bodies
    varied by `randomize` where given."""
    extra = {} if nthread is None else {"nthread": nthread}
    if randomize:
        extra["model_fields"] = randomize_lib.model_fields(randomize)
    pipeline = lambda sys, n_frames: BraxPipeline(sys, xml_path, n_frames, physics, **extra)
    return on_physics(cls)(pipeline=pipeline, solver=solver, randomize=randomize, **options)
