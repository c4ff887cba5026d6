"""Every registered env builds, resets and steps on MJX; solver options reach the model."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax.tasks.registry import BRAX_NAMES, ENV_NAMES, GYM_NAMES, action_bounds, make_env

SIZES = {  # (observations, actions)
    "hopper": (11, 3), "halfcheetah": (17, 6), "walker2d": (17, 6), "ant": (27, 8), "humanoid": (244, 17),
    "swimmer": (8, 2), "inverted_pendulum": (4, 1), "inverted_double_pendulum": (8, 1), "reacher": (11, 2),
}


GYM_SIZES = {"Hopper-v4": (11, 3), "HalfCheetah-v4": (17, 6), "Walker2d-v4": (17, 6), "Swimmer-v4": (8, 2),
             "Ant-v4": (27, 8), "Humanoid-v4": (376, 17), "InvertedPendulum-v4": (4, 1),
             "Hopper-v5": (11, 3), "HalfCheetah-v5": (17, 6), "Walker2d-v5": (17, 6), "Swimmer-v5": (8, 2),
             "Ant-v5": (105, 8), "Humanoid-v5": (348, 17), "InvertedPendulum-v5": (4, 1),
             "InvertedDoublePendulum-v5": (9, 1)}


def test_registry_is_complete():
    from rcnjax.tasks.registry import BRAX_TASKS
    from rcnjax.tasks.gymnasium import TASKS

    assert set(BRAX_NAMES) == set(SIZES) and set(GYM_NAMES) == set(GYM_SIZES)
    assert set(ENV_NAMES) == set(SIZES) | set(GYM_SIZES)
    # The plain names a config checks against (rcnjax.names) are the tables' own.
    assert tuple(TASKS) == GYM_NAMES and tuple(BRAX_TASKS) == BRAX_NAMES


def test_a_config_and_help_load_neither_jax_nor_mujoco_nor_brax():
    import subprocess
    import sys

    code = ("import sys, rcnjax, rcnjax.train; from rcnjax import from_words; from_words(['env=Hopper-v4']); "
            "print(sorted(m for m in ('jax', 'mujoco', 'brax') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("name", GYM_NAMES)
def test_gym_task_builds_and_steps_on_c(name):
    env = make_env(name, physics="c")
    assert (env.observation_size, env.action_size) == GYM_SIZES[name]
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    low, high = action_bounds(env)
    second = jax.jit(env.step)(state, jnp.asarray(high))
    assert np.isfinite(second.obs).all() and not np.array_equal(state.obs, second.obs)


@pytest.mark.parametrize("name", [n if n == "inverted_pendulum" else pytest.param(n, marks=pytest.mark.slow)
                                  for n in BRAX_NAMES])  # each compiles an MJX step: the rest in the slow run
def test_env_builds_and_steps(name):
    env = make_env(name)
    assert (env.observation_size, env.action_size) == SIZES[name]
    low, high = action_bounds(env)
    assert len(low) == len(high) == env.action_size and all(lo < hi for lo, hi in zip(low, high))

    @jax.jit
    def reset_and_step(key):
        state = env.reset(key)
        return state, env.step(state, jnp.full(env.action_size, 0.5) * jnp.asarray(high))

    first, second = reset_and_step(jax.random.PRNGKey(0))
    assert first.obs.shape == second.obs.shape == (env.observation_size,)
    assert np.isfinite(second.obs).all() and np.isfinite(float(second.reward))
    assert not np.array_equal(first.obs, second.obs)  # the physics moved


def test_solver_options_reach_the_model():
    assert make_env("hopper").sys.opt.iterations == 1  # the registry's fast default
    env = make_env("hopper", iterations=3, ls_iterations=7)
    assert (env.sys.opt.iterations, env.sys.opt.ls_iterations) == (3, 7)


def test_unknown_env_names_the_choices():
    with pytest.raises(ValueError, match="Hopper-v4.*brax's faster approximate tasks \\(hopper, halfcheetah"):
        make_env("nope")


def _applied_controls(env, name, action):
    """The controls the physics of `env` (task `name`) receives (then clamped by MuJoCo to ctrlrange) when the
    policy outputs `action`."""
    seen = []
    if name in GYM_NAMES:
        owner, inner = env.physics, env.physics.step
        owner.step = lambda ps, a, skip: (seen.append(a), inner(ps, a, skip))[1]
        state = env.reset(jax.random.PRNGKey(0))
    else:
        owner = env.unwrapped
        owner.pipeline_step = lambda ps, a: (seen.append(a), ps)[1]
        shapes = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
        state = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
    env.step(state, action)
    # the stand-in goes, so the class's method is back for the next call on the same env
    delattr(owner, "step" if name in GYM_NAMES else "pipeline_step")
    ctrlrange = env.sys.mj_model.actuator_ctrlrange
    return np.clip(np.asarray(seen[0]), ctrlrange[:, 0], ctrlrange[:, 1]), ctrlrange


@pytest.mark.parametrize("name", [n if n in GYM_NAMES or n == "humanoid" else pytest.param(n, marks=pytest.mark.slow)
                                  for n in ENV_NAMES])  # brax's tasks step op by op on MJX: humanoid, the one that failed
def test_applied_controls_reach_both_ends_of_ctrlrange(name):
    # The policy's output range is the task's action interface, applied once (brax's humanoid once mapped
    # [-1, 1] onto ctrlrange after the policy had already been bounded to ctrlrange: +-0.16 of +-0.4).
    env = make_env(name, physics="c") if name in GYM_NAMES else make_env(name)
    low, high = action_bounds(env)
    for bound, end in ((high, 1), (low, 0)):
        applied, ctrlrange = _applied_controls(env, name, jnp.asarray(bound, jnp.float32))
        assert np.allclose(applied, ctrlrange[:, end], atol=1e-6), (name, applied, ctrlrange[:, end])


class _CopyOfC:
    """A physics backend written against `rcnjax.tasks.physics.Physics` alone: C's, by delegation."""

    def __init__(self, model, frame_skip, fields):
        from rcnjax.tasks.physics_c import CPhysics

        self.inner = CPhysics(model, frame_skip, fields)
        self.model, self.fields = model, fields

    def __getattr__(self, name):  # precision, reset, step, pack, unpack
        return getattr(self.inner, name)


@pytest.mark.parametrize("name", ["HalfCheetah-v4", "halfcheetah"])
def test_a_backend_is_one_class_and_one_registry_entry(name, monkeypatch):
    from rcnjax import names
    from rcnjax.tasks import physics

    monkeypatch.setitem(physics.BACKENDS, "copy", f"{__name__}:_CopyOfC")
    monkeypatch.setattr(names, "PHYSICS", (*names.PHYSICS, "copy"))
    returns = {}
    for backend in ("c", "copy"):
        env = make_env(name, physics=backend)
        assert type(env.unwrapped.physics).__name__ == {"c": "CPhysics", "copy": "_CopyOfC"}[backend]
        state = jax.jit(env.reset)(jax.random.PRNGKey(1))
        step = jax.jit(env.step)
        rewards = []
        for t in range(5):
            state = step(state, jnp.full((env.action_size,), 0.3 * (-1) ** t))
            rewards.append(float(state.reward))
        returns[backend] = rewards
    assert returns["copy"] == returns["c"]


def test_the_physics_names_are_the_registered_backends():
    from rcnjax import names
    from rcnjax.tasks.physics import BACKENDS

    assert names.PHYSICS == ("auto", *BACKENDS)
    with pytest.raises(ValueError, match="physics='nope' is not a backend; choose one of mjx, c"):
        from rcnjax.tasks.physics import make_physics

        make_physics("nope", None, 1, ())
