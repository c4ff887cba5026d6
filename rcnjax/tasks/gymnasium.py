"""Gymnasium's MuJoCo v4 and v5 tasks, exactly: the same model files, observations, rewards, termination and
resets.

Each task is written once, as functions of MuJoCo's own data fields (`qpos`, `qvel`, `cinert`, ...) over an array
module `xp`: numpy in float64 on the C side (`physics=c`), jax.numpy on MJX. The model files are Gymnasium's
(copied, with its licence, into `rcnjax/assets/gymnasium/`).

On `physics=c` a member's full MuJoCo state stays float64: the program carries it as the raw bits of its float64
values (uint32 pairs), so nothing is rounded between control steps, and each control step is what Gymnasium's
`step` does: `ctrl = action`, `mj_step` frame_skip times, `mj_rnePostConstraint`, then the observation and reward
read from the data as MuJoCo left it (with RK4, the kinematic fields of the last step's final stage, as Gymnasium
reads them), on MuJoCo's C engine inside the program (`rcnjax.tasks.physics_c`). The same task functions run there
in float64 (under `jax.enable_x64`, as Gymnasium computes them: the forward reward differences x positions that
float32 would round by 1e-4) and hand the policy float32.

On MJX the same functions run on `mjx.Data`, in float32, with these differences MJX imposes: Humanoid-v4's PGS
solver does not exist in MJX, so it runs Newton with the model's iteration count; MJX's collision and constraint
code differs from C's in detail, so trajectories drift apart within tens of steps.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any, Callable, Mapping

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from flax import struct

from rcnjax.tasks import randomize as randomize_lib
from rcnjax.tasks.physics import Physics, make_physics
from rcnjax.names import STATIONARY_NAMES
from rcnjax.tasks.protocol import SKIP

ASSETS = pathlib.Path(__file__).parents[1] / "assets" / "gymnasium"
TORSO = 1
"""The body a push pushes: the root body, named torso in every locomotion task."""


def _qpos_qvel(start: int, clip: float | None = None):
    """Gymnasium's usual observation: qpos without its first `start` values, then qvel (clipped in some tasks)."""

    def observation(xp, f):
        qvel = f["qvel"] if clip is None else xp.clip(f["qvel"], -clip, clip)
        return xp.concatenate([f["qpos"][..., start:], qvel], axis=-1)

    return observation


def _flat(x):
    return x.reshape(*x.shape[:-2], -1)


def _humanoid_observation(xp, f):
    return xp.concatenate([f["qpos"][..., 2:], f["qvel"], _flat(f["cinert"]), _flat(f["cvel"]), f["qfrc_actuator"],
                           _flat(f["cfrc_ext"])], axis=-1)


def _square_sum(xp, action):
    return xp.sum(xp.square(action), axis=-1)


def _hopper_healthy(xp, f):
    qpos, qvel = f["qpos"], f["qvel"]
    state = xp.concatenate([qpos, qvel], axis=-1)[..., 2:]
    z, angle = qpos[..., 1], qpos[..., 2]
    return xp.all((-100.0 < state) & (state < 100.0), axis=-1) & (0.7 < z) & (-0.2 < angle) & (angle < 0.2)


def _walker_healthy(xp, f):
    z, angle = f["qpos"][..., 1], f["qpos"][..., 2]
    return (0.8 < z) & (z < 2.0) & (-1.0 < angle) & (angle < 1.0)


def _ant_healthy(xp, f):
    state = xp.concatenate([f["qpos"], f["qvel"]], axis=-1)
    z = f["qpos"][..., 2]
    return xp.all(xp.isfinite(state), axis=-1) & (0.2 <= z) & (z <= 1.0)


def _humanoid_healthy(xp, f):
    z = f["qpos"][..., 2]
    return (1.0 < z) & (z < 2.0)


def _pendulum_healthy(xp, f):
    obs = _qpos_qvel(0)(xp, f)
    return xp.all(xp.isfinite(obs), axis=-1) & (xp.abs(f["qpos"][..., 1]) <= 0.2)


def _ant_v5_observation(xp, f):
    return xp.concatenate([f["qpos"][..., 2:], f["qvel"], _flat(xp.clip(f["cfrc_ext"][..., 1:, :], -1.0, 1.0))],
                          axis=-1)


def _ant_v5_contact_cost(xp, f):
    return 5e-4 * xp.sum(xp.square(xp.clip(f["cfrc_ext"], -1.0, 1.0)), axis=(-2, -1))


def _humanoid_v5_observation(xp, f):
    rows = [_flat(f[name][..., 1:, :]) for name in ("cinert", "cvel")]
    return xp.concatenate([f["qpos"][..., 2:], f["qvel"], *rows, f["qfrc_actuator"][..., 6:],
                           _flat(f["cfrc_ext"][..., 1:, :])], axis=-1)


def _humanoid_v5_contact_cost(xp, f):
    return xp.minimum(5e-7 * xp.sum(xp.square(f["cfrc_ext"]), axis=(-2, -1)), 10.0)


def _double_pendulum_observation(xp, f):
    qpos, qvel = f["qpos"], f["qvel"]
    return xp.concatenate([qpos[..., :1], xp.sin(qpos[..., 1:]), xp.cos(qpos[..., 1:]), xp.clip(qvel, -10.0, 10.0),
                           xp.clip(f["qfrc_constraint"], -10.0, 10.0)[..., :1]], axis=-1)


def _double_pendulum_healthy(xp, f):
    return f["site_xpos"][..., 0, 2] > 1.0  # Gymnasium: terminated = y <= 1, the tip's height


def _double_pendulum_reward(xp, f, healthy):
    """InvertedDoublePendulum-v5's reward: alive bonus 10 (not on the terminating step) minus the tip's distance
    from upright and the joints' velocity penalties."""
    x, y = f["site_xpos"][..., 0, 0], f["site_xpos"][..., 0, 2]
    v1, v2 = f["qvel"][..., 1], f["qvel"][..., 2]
    return 10.0 * healthy - (0.01 * x**2 + (y - 2) ** 2) - (1e-3 * v1**2 + 5e-3 * v2**2)


@dataclasses.dataclass(frozen=True)
class GymTask:
    """One Gymnasium task: its model, frame skip, reset noise, observation, reward terms and health check."""

    name: str  # Gymnasium's ID
    xml: str  # model file in ASSETS
    frame_skip: int
    observation: Callable  # (xp, fields) -> observation
    reset_noise: float  # qpos gets uniform(-s, s) noise; qvel too, or s * normal where qvel_normal
    qvel_normal: bool = False
    forward_weight: float = 1.0
    ctrl_weight: float = 0.0
    healthy_reward: float = 0.0  # 0: the task has no alive bonus
    healthy: Callable | None = None  # (xp, fields) -> bool; None: never terminates
    position: str = "qpos"  # what the forward reward differentiates: qpos[0], a body's xpos or the mass centre
    fields: tuple[str, ...] = ("qpos", "qvel")  # MjData fields read after each step
    constant_reward: float | None = None  # InvertedPendulum: reward 1 per step and nothing else
    # v5: the alive bonus (and InvertedPendulum's constant reward) only while healthy; v4 pays it on the
    # terminating step too (and on every step where health termination is off)
    healthy_only: bool = False
    contact_cost: Callable | None = None  # (xp, fields) -> cost subtracted from the reward (Ant-v5, Humanoid-v5)
    custom_reward: Callable | None = None  # (xp, fields, healthy) -> the whole reward (InvertedDoublePendulum-v5)

    def x_position(self, xp, f, body_mass=None, torso: int = 1):
        """The x coordinate whose change per second is the forward reward (Gymnasium's `x_position`)."""
        if self.position == "xpos":  # Ant: the torso's frame, get_body_com("torso")
            return f["xpos"][..., torso, 0]
        if self.position == "mass_center":  # Humanoid: mass_center(model, data)
            return xp.sum(body_mass * f["xipos"][..., 0], axis=-1) / xp.sum(body_mass)
        return f["qpos"][..., 0]

    def reward(self, xp, f, action, x_velocity, terminate: bool):
        """(reward, healthy) after a step, as Gymnasium's `step` computes them."""
        healthy = xp.ones(x_velocity.shape, bool) if self.healthy is None else self.healthy(xp, f)
        if self.custom_reward is not None:
            return self.custom_reward(xp, f, healthy), healthy
        if self.constant_reward is not None:  # v4 pays it on every step, v5 where not terminated
            return xp.where(healthy | (not self.healthy_only), self.constant_reward, 0.0), healthy
        # Gymnasium v4: healthy_reward = float(is_healthy or terminate_when_unhealthy) * weight; v5: is_healthy only.
        alive = xp.where(healthy if self.healthy_only else healthy | terminate, self.healthy_reward, 0.0)
        # Humanoid charges data.ctrl, which is the action as set (MuJoCo clamps internally only).
        reward = self.forward_weight * x_velocity + alive - self.ctrl_weight * _square_sum(xp, action)
        if self.contact_cost is not None:
            reward = reward - self.contact_cost(xp, f)
        return reward, healthy


TASKS = {task.name: task for task in (
    GymTask("Hopper-v4", "hopper.xml", 4, _qpos_qvel(1, 10.0), 5e-3, ctrl_weight=1e-3, healthy_reward=1.0,
            healthy=_hopper_healthy),
    GymTask("Walker2d-v4", "walker2d.xml", 4, _qpos_qvel(1, 10.0), 5e-3, ctrl_weight=1e-3, healthy_reward=1.0,
            healthy=_walker_healthy),
    GymTask("HalfCheetah-v4", "half_cheetah.xml", 5, _qpos_qvel(1), 0.1, qvel_normal=True, ctrl_weight=0.1),
    GymTask("Swimmer-v4", "swimmer.xml", 4, _qpos_qvel(2), 0.1, ctrl_weight=1e-4),
    GymTask("Ant-v4", "ant.xml", 5, _qpos_qvel(2), 0.1, qvel_normal=True, ctrl_weight=0.5, healthy_reward=1.0,
            healthy=_ant_healthy, position="xpos", fields=("qpos", "qvel", "xpos")),
    GymTask("Humanoid-v4", "humanoid.xml", 5, _humanoid_observation, 1e-2, forward_weight=1.25, ctrl_weight=0.1,
            healthy_reward=5.0, healthy=_humanoid_healthy, position="mass_center",
            fields=("qpos", "qvel", "xipos", "cinert", "cvel", "qfrc_actuator", "cfrc_ext")),
    GymTask("InvertedPendulum-v4", "inverted_pendulum.xml", 2, _qpos_qvel(0), 0.01, healthy=_pendulum_healthy,
            constant_reward=1.0),
    # v5 (Gymnasium's current versions, at their default keyword arguments); see the README for how they differ.
    GymTask("Hopper-v5", "hopper.xml", 4, _qpos_qvel(1, 10.0), 5e-3, ctrl_weight=1e-3, healthy_reward=1.0,
            healthy=_hopper_healthy, healthy_only=True),
    GymTask("Walker2d-v5", "walker2d_v5.xml", 4, _qpos_qvel(1, 10.0), 5e-3, ctrl_weight=1e-3, healthy_reward=1.0,
            healthy=_walker_healthy, healthy_only=True),
    GymTask("HalfCheetah-v5", "half_cheetah.xml", 5, _qpos_qvel(1), 0.1, qvel_normal=True, ctrl_weight=0.1),
    GymTask("Swimmer-v5", "swimmer.xml", 4, _qpos_qvel(2), 0.1, ctrl_weight=1e-4),
    GymTask("Ant-v5", "ant.xml", 5, _ant_v5_observation, 0.1, qvel_normal=True, ctrl_weight=0.5, healthy_reward=1.0,
            healthy=_ant_healthy, position="xpos", fields=("qpos", "qvel", "xpos", "cfrc_ext"), healthy_only=True,
            contact_cost=_ant_v5_contact_cost),
    GymTask("Humanoid-v5", "humanoid.xml", 5, _humanoid_v5_observation, 1e-2, forward_weight=1.25, ctrl_weight=0.1,
            healthy_reward=5.0, healthy=_humanoid_healthy, position="mass_center",
            fields=("qpos", "qvel", "xipos", "cinert", "cvel", "qfrc_actuator", "cfrc_ext"), healthy_only=True,
            contact_cost=_humanoid_v5_contact_cost),
    GymTask("InvertedPendulum-v5", "inverted_pendulum.xml", 2, _qpos_qvel(0), 0.01, healthy=_pendulum_healthy,
            constant_reward=1.0, healthy_only=True),
    GymTask("InvertedDoublePendulum-v5", "inverted_double_pendulum.xml", 5, _double_pendulum_observation, 0.1,
            qvel_normal=True, healthy=_double_pendulum_healthy, custom_reward=_double_pendulum_reward,
            fields=("qpos", "qvel", "site_xpos", "qfrc_constraint")),
)}
NAMES = tuple(TASKS)


@struct.dataclass
class PhysicsState:
    """The physics part of a Gymnasium task's env state."""

    q: jax.Array  # (nq,) float32 positions, for rendering and the forward distance
    x: jax.Array  # () float32, the forward reward's x position (Gymnasium's info["x_position"])
    physics: Any  # the backend's state with x at its precision (`Physics.pack`): on C the float64 row and x as
    # uint32 bit pairs, on MJX its mjx.Data


@dataclasses.dataclass(frozen=True)
class _Sys:
    """What the rest of rcnjax reads of a task's system: the MuJoCo model and its options."""

    mj_model: mujoco.MjModel

    @property
    def opt(self):
        return self.mj_model.opt


TOTAL_MASS = {"half_cheetah.xml": 14.0}
"""Gymnasium's `settotalmass` of a model file, applied after compiling: MuJoCo 4 deprecates the attribute (and
warns on every load), and mj_setTotalmass then mj_setConst give a model equal to it in every array."""


def compile_asset(xml: str) -> mujoco.MjModel:
    """A model file of ASSETS compiled, its total mass set as Gymnasium's file sets it."""
    model = mujoco.MjModel.from_xml_path(str(ASSETS / xml))
    if xml in TOTAL_MASS:
        mujoco.mj_setTotalmass(model, TOTAL_MASS[xml])
        mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def load_model(task: GymTask, iterations: int | None = None, ls_iterations: int | None = None) -> mujoco.MjModel:
    """The task's MuJoCo model, with solver iterations overridden where given."""
    model = compile_asset(task.xml)
    if iterations is not None:
        model.opt.iterations = int(iterations)
    if ls_iterations is not None:
        model.opt.ls_iterations = int(ls_iterations)
    return model


class GymEnv:
    """A Gymnasium task with brax's env interface (`reset(key)`, `step(state, action)`) on a physics backend
    (`rcnjax.tasks.physics.Physics`), which it takes at construction (`make_gym_env` builds both).

    `step` leaves a member whose incoming `state.info[SKIP]` is set untouched (no physics, zero reward).

    `randomize` ({quantity: scale}, `rcnjax.tasks.randomize.QUANTITIES`) gives each member its own body every
    episode, drawn from its reset's key; `scale` ({quantity: factor}) sets every member's body to the model's
    values times the factor. Either needs a physics built with their model fields. `push` (force, start, steps)
    pushes the torso along x with `force` newtons during the episode's steps start to start + steps - 1 (physics=c).
    """

    rescales_actions = False  # actions are the actuators' own controls, as in Gymnasium

    def __init__(self, task: GymTask, physics: Physics, terminate: bool = True,
                 randomize: Mapping[str, float] | None = None, scale: Mapping[str, float] | None = None,
                 push: tuple[float, int, int] | None = None):
        self.task, self.physics, self.terminate = task, physics, terminate
        self.randomize, self.scale, self.push = dict(randomize or {}), dict(scale or {}), push
        self.model = physics.model
        self.sys = _Sys(self.model)
        self.dt = float(self.model.opt.timestep * self.task.frame_skip)
        self.action_size = int(self.model.nu)
        self._body_mass = np.asarray(self.model.body_mass)
        data = mujoco.MjData(self.model)
        self.observation_size = int(np.shape(self.task.observation(np, {n: getattr(data, n) for n in
                                                                         self.task.fields}))[-1])

    @property
    def unwrapped(self):
        return self

    def x_position(self, xp, fields):
        body_mass = fields.get("body_mass", self._body_mass)  # a member's own masses where its body varies
        return self.task.x_position(xp, fields, body_mass if xp is np else jnp.asarray(body_mass))

    def _factors(self, key: jax.Array, scales):
        """The factors of the member's body this episode (`rcnjax.tasks.randomize`; None: the model's own)."""
        if self.randomize:
            return randomize_lib.draw(jax.random.fold_in(key, 1), self.model, scales or self.randomize)
        return randomize_lib.fixed(self.model, self.scale) if self.scale else None

    def outcome(self, xp, fields, action, x_before):
        """(obs, reward, done, x_after) from the data fields after a step (float64 numpy or jax arrays)."""
        x_after = self.x_position(xp, fields)
        reward, healthy = self.task.reward(xp, fields, action, (x_after - x_before) / self.dt, self.terminate)
        done = ~healthy if self.terminate else xp.zeros(reward.shape, bool)
        return self.task.observation(xp, fields), reward, done, x_after

    def _physics_state(self, physics, fields, x) -> PhysicsState:
        return PhysicsState(q=fields["qpos"].astype(jnp.float32), x=x.astype(jnp.float32),
                            physics=self.physics.pack(physics, x[..., None]))

    def reset(self, key: jax.Array, scales: Mapping[str, jax.Array] | None = None) -> State:
        """Gymnasium's `reset_model`: the model's initial pose plus the task's noise, then `mj_forward`; `scales`
        replaces the scales of `randomize` (as data: a sweep's)."""
        key_q, key_v = jax.random.split(key)
        s = self.task.reset_noise
        noise_q = jax.random.uniform(key_q, (self.model.nq,), minval=-s, maxval=s)
        if self.task.qvel_normal:
            noise_v = s * jax.random.normal(key_v, (self.model.nv,))
        else:
            noise_v = jax.random.uniform(key_v, (self.model.nv,), minval=-s, maxval=s)
        factors = self._factors(key, scales)
        with self.physics.precision():  # the positions, fields and x as the backend computes them (C: float64)
            qpos = jnp.asarray(self.model.qpos0) + noise_q.astype(jnp.asarray(self.model.qpos0).dtype)
            physics, fields = (self.physics.reset(qpos, noise_v) if factors is None else
                               self.physics.reset(qpos, noise_v, randomize_lib.scaled(self.model, factors)))
            x = self.x_position(jnp, fields)
            pipeline_state = self._physics_state(physics, fields, x)
            obs = self.task.observation(jnp, fields).astype(jnp.float32)
        zero = jnp.zeros(())
        info = {} if self.push is None else {"steps": jnp.zeros((), jnp.int32)}  # what the push counts
        return State(pipeline_state, obs, zero, zero, {"x_position": pipeline_state.x}, info)

    def step(self, state: State, action: jax.Array) -> State:
        """One control step: `ctrl = action`, frame_skip physics steps, then observation, reward and health, as
        Gymnasium's `step` computes them, at the backend's precision (C: float64, as Gymnasium's)."""
        skip = jnp.asarray(state.info.get(SKIP, False))
        with self.physics.precision():
            physics, x_before = self.physics.unpack(state.pipeline_state.physics, state.pipeline_state.x[..., None])
            x_before = x_before[..., 0]
            if self.push is not None:
                physics = self._pushed(physics, state.info["steps"])
            physics, fields = self.physics.step(physics, action, skip)
            wide = action.astype(jnp.asarray(x_before).dtype)
            obs, reward, done, x_after = self.outcome(jnp, fields, wide, x_before)
            # Skipped members keep their state; their outputs are replaced below.
            pipeline_state = self._physics_state(physics, fields, jnp.where(skip, x_before, x_after))
            obs, reward, done = obs.astype(jnp.float32), reward.astype(jnp.float32), done.astype(jnp.float32)
        # float32, not weak-typed (a constant reward is a Python float on MJX), as reset's: one compile of a step
        info = state.info if self.push is None else {**state.info, "steps": state.info["steps"] + 1}
        return State(pipeline_state, jnp.where(skip, state.obs, obs), jnp.where(skip, 0.0, reward),
                     jnp.where(skip, state.done, done), {**state.metrics, "x_position": pipeline_state.x}, info)

    def _pushed(self, physics, steps):
        """The physics state with the torso's push for this step set (zero outside the push's steps)."""
        force, start, length = self.push
        pushing = (steps >= start) & (steps < start + length)
        wrench = jnp.zeros(6).at[0].set(jnp.where(pushing, jnp.asarray(force, jnp.float64), 0.0))
        return self.physics.apply_force(physics, TORSO, wrench)


def make_gym_env(name: str, physics: str = "c", terminate: bool = True, iterations: int | None = None,
                 ls_iterations: int | None = None, nthread: int | None = None,
                 randomize: Mapping[str, float] | None = None, scale: Mapping[str, float] | None = None,
                 push: tuple[float, int, int] | None = None) -> GymEnv:
    """Gymnasium's task `name` on the `physics` backend (`rcnjax.tasks.physics.BACKENDS`), with solver iterations
    overridden where given, its bodies varied by `randomize` or set by `scale`, its torso pushed by `push`
    (`GymEnv`; physics=c only)."""
    task = TASKS[name]
    options = {} if nthread is None else {"nthread": nthread}
    varied = {**(randomize or {}), **(scale or {})}
    if (varied or push is not None) and physics != "c":
        raise ValueError(f"bodies that vary and pushes run on physics=c, whose simulations each have their own "
                         f"model and applied forces; physics={physics} has none")
    if push is not None and name in STATIONARY_NAMES:
        raise ValueError(f"a push needs a task with a torso to push (a locomotion task); {name} has none")
    if varied:
        options["model_fields"] = randomize_lib.model_fields(varied)
    return GymEnv(task, make_physics(physics, load_model(task, iterations, ls_iterations), task.frame_skip,
                                     task.fields, **options), terminate, randomize, scale, push)
