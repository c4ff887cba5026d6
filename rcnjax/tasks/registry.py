"""The environment registry: two families of tasks, on either physics backend.

- Gymnasium's MuJoCo v4 tasks (`Hopper-v4`, `HalfCheetah-v4`, ...; `rcnjax.tasks.gymnasium`): exactly Gymnasium's
  models, observations, rewards, termination and resets, so returns compare with published Gym results. Their
  models integrate with RK4 and collide every geom, which costs up to 4x brax's in C.
- brax's tasks (`hopper`, `halfcheetah`, ...) and our `swimmer`: the fast approximate choice. brax's model files
  integrate with Euler, turn most collisions off and tune contacts; humanoid's observation (244 values) and reward
  differ from Gym's; and the solver runs fewer iterations on MJX (`BraxTask.mjx_solver`).

Each brax task is one `BraxTask` record (class, model file, MJX solver, action rescaling, health check); each
Gymnasium task one `rcnjax.tasks.gymnasium.GymTask`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import warnings

import jax
import jax.numpy as jnp
import mujoco

# MJX prints "Failed to import warp" on stdout when its optional GPU backend is absent, as it is on CPU.
with contextlib.redirect_stdout(io.StringIO()):
    from brax.envs import ant, half_cheetah, hopper, humanoid, inverted_double_pendulum, inverted_pendulum, reacher
    from brax.envs import walker2d
    from brax.envs.base import PipelineEnv, State, Wrapper
    from brax.io import mjcf
from etils import epath

from rcnjax.tasks.brax_pipeline import make_on_physics, place_system
from rcnjax.tasks.gymnasium import make_gym_env
# Names re-exported from here too (BRAX_NAMES, PHYSICS: the tests and benchmarks import them from the registry).
from rcnjax.names import BRAX_NAMES, ENV_NAMES, GYM_NAMES, PHYSICS, resolve_physics
from rcnjax.names import unknown_env_message

# brax warns on every System it builds that its pipelines are unmaintained; we only use its MJX path.
warnings.filterwarnings("ignore", message="Brax System, piplines and environments")

EPISODE_LENGTH = 1000
"""Gym-v2 MuJoCo tasks truncate episodes at 1000 steps."""


class Swimmer(PipelineEnv):
    """Swimmer-v2 on MJX: reward is forward velocity minus 1e-4 |a|^2, no termination.

    brax ships the swimmer model but refuses to run it on MJX; MJX itself steps it, viscosity and density
    (MuJoCo's inertia-based fluid model) included. Gym-v2 integrates it with RK4, so we do too.
    """

    def __init__(self, backend: str = "mjx", reset_noise_scale: float = 0.1, ctrl_cost_weight: float = 1e-4):
        model = mujoco.MjModel.from_xml_path(asset_path("swimmer"))
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        super().__init__(sys=mjcf.load_model(model), backend=backend, n_frames=4)
        self._reset_noise_scale = reset_noise_scale
        self._ctrl_cost_weight = ctrl_cost_weight

    def reset(self, rng: jax.Array) -> State:
        """Starts at the model's pose with uniform noise on positions and velocities."""
        key_q, key_qd = jax.random.split(rng)
        scale = self._reset_noise_scale
        qpos = self.sys.init_q + jax.random.uniform(key_q, (self.sys.q_size(),), minval=-scale, maxval=scale)
        qvel = jax.random.uniform(key_qd, (self.sys.qd_size(),), minval=-scale, maxval=scale)
        pipeline_state = self.pipeline_init(qpos, qvel)
        zero = jnp.zeros(())
        return State(pipeline_state, self._get_obs(pipeline_state), zero, zero, {"x_velocity": zero})

    def step(self, state: State, action: jax.Array) -> State:
        """One control step of n_frames physics steps."""
        pipeline_state = self.pipeline_step(state.pipeline_state, action)
        x_velocity = (pipeline_state.q[0] - state.pipeline_state.q[0]) / self.dt
        reward = x_velocity - self._ctrl_cost_weight * jnp.sum(jnp.square(action))
        metrics = {**state.metrics, "x_velocity": x_velocity}
        return state.replace(
            pipeline_state=pipeline_state, obs=self._get_obs(pipeline_state), reward=reward, metrics=metrics
        )

    def _get_obs(self, pipeline_state) -> jax.Array:
        # Gym-v2: joint positions without the two root slides, then all velocities (8 values).
        return jnp.concatenate([pipeline_state.q[2:], pipeline_state.qd])


@dataclasses.dataclass(frozen=True)
class BraxTask:
    """One of brax's tasks (or our swimmer): everything rcnjax needs to know of it in one record."""

    cls: type  # the brax class (a PipelineEnv)
    model_file: str  # in brax's envs/assets
    mjx_solver: tuple[int, int] | None = None  # (iterations, ls_iterations) on MJX; None: the model's own
    rescales_actions: bool = False  # maps actions in [-1, 1] onto the actuators' ctrlrange itself
    health_check: bool = False  # terminates when unhealthy (`terminate=false` turns it off)


# MJX solver settings: a vmapped Newton loop runs until the slowest member of the batch converges, so fewer
# iterations is 2.5-10x faster (measured on hopper on CPU); brax itself uses (1, 4) for ant and humanoid. They apply
# to MJX only: C keeps the task's own values (brax's ant and humanoid constructors set 1 and 4 themselves for brax's
# MJX backend, and C takes those too), and so does every Gymnasium task. halfcheetah keeps its model's
# (4, 50) on MJX too: (1, 4) changed what ES learns there (3 seeds x 1M timesteps: 822, 1421, -1 against 941,
# 2173, 1732 on C at the model's settings).
BRAX_TASKS = {
    "hopper": BraxTask(hopper.Hopper, "hopper.xml", mjx_solver=(1, 4), health_check=True),
    "halfcheetah": BraxTask(half_cheetah.Halfcheetah, "half_cheetah.xml"),
    "walker2d": BraxTask(walker2d.Walker2d, "walker2d.xml", mjx_solver=(1, 4), health_check=True),
    "ant": BraxTask(ant.Ant, "ant.xml", mjx_solver=(1, 4), health_check=True),
    "humanoid": BraxTask(humanoid.Humanoid, "humanoid.xml", mjx_solver=(1, 4), rescales_actions=True,
                         health_check=True),
    "swimmer": BraxTask(Swimmer, "swimmer.xml"),
    "inverted_pendulum": BraxTask(inverted_pendulum.InvertedPendulum, "inverted_pendulum.xml", rescales_actions=True),
    "inverted_double_pendulum": BraxTask(inverted_double_pendulum.InvertedDoublePendulum,
                                         "inverted_double_pendulum.xml"),
    "reacher": BraxTask(reacher.Reacher, "reacher.xml"),
}
"""brax's tasks (and our swimmer), by name (the names are `rcnjax.names.BRAX_NAMES`)."""


def asset_path(name: str) -> str:
    """Path of the MJCF file brax ships for a task (the model both physics backends load)."""
    return str(epath.resource_path("brax") / "envs/assets" / BRAX_TASKS[name].model_file)


class _SizedEnv(Wrapper):
    """A brax task as rcnjax uses it: caches `observation_size` (brax computes it by running `reset` op by op on
    every access, about 20 s for hopper on CPU; here it is found once, from the abstract shape of `reset`'s
    output) and says whether the task rescales its actions itself (`BraxTask.rescales_actions`)."""

    def __init__(self, env, rescales_actions: bool):
        super().__init__(env)
        self._observation_size = int(jax.eval_shape(env.reset, jax.random.PRNGKey(0)).obs.shape[-1])
        self.rescales_actions = rescales_actions

    def reset(self, rng, scales=None):
        """The task's reset; `scales` (the scales of bodies that vary, as data) where it has them."""
        return self.env.reset(rng) if scales is None else self.env.reset(rng, scales)

    @property
    def observation_size(self) -> int:
        return self._observation_size


def make_env(name: str, *, iterations: int | None = None, ls_iterations: int | None = None, physics: str = "mjx",
             terminate: bool = True, **options):
    """Builds a task, its physics stepped by MJX or by MuJoCo's C engine.

    Args:
      name: one of `ENV_NAMES`: a Gymnasium v4 or v5 task (exact) or a brax task (fast, approximate).
      iterations: MJX constraint-solver iterations; None takes this registry's default for the task.
      ls_iterations: MJX line-search iterations; None takes this registry's default for the task.
      physics: "mjx", "c" for MuJoCo's C engine called from inside jit (`rcnjax.tasks.brax_pipeline`, `rcnjax.tasks.gymnasium`)
        with the same model, observations, rewards, termination and resets, or "auto" (`resolve_physics`).
      terminate: False turns off the health-check termination of the tasks that have one (hopper, walker2d,
        ant, humanoid), so that every episode runs its full length (benchmarks).
      **options: passed to the task's constructor (for example `reset_noise_scale`).

    Returns:
      A brax `Env` with `reset(key)`, `step(state, action)`, `observation_size`, `action_size`; episodes are
      truncated at `EPISODE_LENGTH` steps by the rollout, not by the env.
    """
    if name not in ENV_NAMES:
        raise ValueError(unknown_env_message(name))
    physics = resolve_physics(physics)
    if name in GYM_NAMES:
        return make_gym_env(name, physics=physics, terminate=terminate, iterations=iterations,
                            ls_iterations=ls_iterations, **options)
    task = BRAX_TASKS[name]
    if not terminate and task.health_check:
        options = {**options, "terminate_when_unhealthy": False}
    default_iterations, default_ls = task.mjx_solver if physics == "mjx" and task.mjx_solver else (None, None)
    iterations = default_iterations if iterations is None else iterations
    ls_iterations = default_ls if ls_iterations is None else ls_iterations
    solver = {}
    if iterations is not None:
        solver["opt.iterations"] = int(iterations)
    if ls_iterations is not None:
        solver["opt.ls_iterations"] = int(ls_iterations)
    options = {"backend": "mjx", **options}
    if physics == "mjx":  # brax's own pipeline is MJX's
        if options.pop("randomize", None):
            raise ValueError("bodies that vary run on physics=c, whose simulations each have their own model; "
                             "physics=mjx has none")
        env = task.cls(**options)
        env.sys = place_system(env.sys, solver)
    else:
        env = make_on_physics(task.cls, asset_path(name), solver, physics, **options)
    return _SizedEnv(env, task.rescales_actions)


def c_engine(env):
    """The `rcnjax.tasks.physics_c.CEngine` a task built with physics=c steps on."""
    return env.unwrapped.physics.engine


def action_bounds(env) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The task's action interface as (low, high) tuples, one value per action: the actuators' control range,
    or [-1, 1] for the brax tasks that rescale actions onto it themselves (so the range is applied once)."""
    ctrlrange = env.sys.mj_model.actuator_ctrlrange
    if env.rescales_actions:
        return (-1.0,) * len(ctrlrange), (1.0,) * len(ctrlrange)
    return tuple(float(x) for x in ctrlrange[:, 0]), tuple(float(x) for x in ctrlrange[:, 1])
