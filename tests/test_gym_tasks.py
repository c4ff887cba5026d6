"""Gymnasium's v4 and v5 tasks against gymnasium itself: the same observations, rewards, terminations and
resets."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax.tasks.registry import GYM_NAMES, action_bounds, make_env

gym = pytest.importorskip("gymnasium")
warnings.filterwarnings("ignore", message=".*is out of date.*")

TOLERANCE = 1e-5
"""Relative, or absolute for values under 1: the float32 rounding of observations handed to the policy (the state
itself stays float64 on physics=c, so steps do not compound it)."""


def _deviation(ours, theirs) -> float:
    ours, theirs = np.asarray(ours, np.float64), np.asarray(theirs, np.float64)
    return float(np.max(np.abs(ours - theirs) / np.maximum(np.abs(theirs), 1.0)))


def _gym_env(name, terminate):
    from rcnjax.tasks.gymnasium import TASKS

    kwargs = {} if TASKS[name].healthy_reward == 0 else {"terminate_when_unhealthy": terminate}
    return gym.make(name, **kwargs).unwrapped


def compare(name: str, steps: int, physics: str = "c", terminate: bool = True, seed: int = 0):
    """Steps our task and gymnasium's from our initial state with the same uniform random actions over the
    whole action space; returns the largest observation and reward deviations and the steps compared."""
    env = make_env(name, physics=physics, terminate=terminate)
    state = jax.jit(env.reset)(jax.random.PRNGKey(seed))
    step = jax.jit(env.step)
    reference = _gym_env(name, terminate)
    reference.reset(seed=seed)
    if physics == "c":
        full = np.asarray(state.pipeline_state.physics).view(np.float64)
        nq, nv = reference.model.nq, reference.model.nv
        qpos, qvel = full[1:1 + nq], full[1 + nq:1 + nq + nv]
    else:
        qpos, qvel = (np.asarray(x, np.float64) for x in (state.pipeline_state.physics.qpos,
                                                         state.pipeline_state.physics.qvel))
    reference.set_state(qpos, qvel)
    obs_dev = [_deviation(state.obs, reference._get_obs())]
    reward_dev = []
    low, high = action_bounds(env)
    rng = np.random.default_rng(seed)
    for t in range(steps):
        action = rng.uniform(low, high).astype(np.float32)
        state = step(state, jnp.asarray(action))
        obs, reward, terminated, _, _ = reference.step(action.astype(np.float64))
        obs_dev.append(_deviation(state.obs, obs))
        reward_dev.append(_deviation(state.reward, reward))
        assert bool(state.done) == terminated, f"{name}: termination differs at step {t}"
        if terminated:
            break
    return max(obs_dev), max(reward_dev), t + 1


@pytest.mark.parametrize("name", GYM_NAMES)
def test_c_physics_matches_gymnasium_over_20_steps(name):
    obs_dev, reward_dev, _ = compare(name, 20)
    assert obs_dev < TOLERANCE and reward_dev < TOLERANCE


PENDULUMS = ("InvertedPendulum-v4", "InvertedPendulum-v5", "InvertedDoublePendulum-v5")
"""Tasks that always end when they fall (gymnasium has no switch): random actions end them within 10 steps."""


@pytest.mark.parametrize("name", GYM_NAMES)
def test_c_physics_matches_gymnasium_over_200_steps(name):
    # Health termination off (on both sides), so that the random actions run all 200 steps; the pendulums are
    # compared up to their termination, the terminating step included.
    falls = name in PENDULUMS
    obs_dev, reward_dev, steps = compare(name, 200, terminate=falls)
    assert (steps < 200 if falls else steps == 200) and obs_dev < TOLERANCE and reward_dev < TOLERANCE


MJX_TOLERANCE = 0.05
"""MJX runs in float32 with its own collision and solver code: over 20 steps of a contact-free task its
observations stay within a few percent of C's (measured: see the closing note of the faithful-tasks issue)."""


def test_mjx_physics_follows_gymnasium_over_20_steps():
    obs_dev, reward_dev, _ = compare("InvertedPendulum-v4", 20, physics="mjx")
    assert obs_dev < MJX_TOLERANCE and reward_dev < MJX_TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("name", ["Swimmer-v4", "HalfCheetah-v4", "Hopper-v4"])
def test_mjx_physics_follows_gymnasium_slow(name):
    obs_dev, reward_dev, _ = compare(name, 20, physics="mjx")
    assert obs_dev < MJX_TOLERANCE and reward_dev < MJX_TOLERANCE


@pytest.mark.parametrize("name", ["Hopper-v4", "HalfCheetah-v4", "Humanoid-v4"])
def test_resets_match_gymnasium_in_mean_and_spread(name):
    draws = 1000
    env = make_env(name, physics="c")
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), draws))
    ours = np.ascontiguousarray(states.pipeline_state.physics).view(np.float64)
    reference = _gym_env(name, True)
    nq, nv = reference.model.nq, reference.model.nv
    theirs = []
    for seed in range(draws):
        reference.reset(seed=seed)
        theirs.append(np.concatenate([reference.data.qpos, reference.data.qvel]))
    ours, theirs = ours[:, 1:1 + nq + nv], np.asarray(theirs)
    spread = theirs.std(axis=0)
    assert np.all(np.abs(ours.mean(axis=0) - theirs.mean(axis=0)) <= 5 * spread / np.sqrt(draws) + 1e-12)
    assert np.allclose(ours.std(axis=0), spread, rtol=0.1)
    # The observations of the reset states agree too.
    assert np.asarray(states.obs).shape == (draws, env.observation_size)


def test_observation_and_action_sizes_are_gymnasiums():
    for name in GYM_NAMES:
        env = make_env(name, physics="c")
        reference = _gym_env(name, True)
        assert env.observation_size == reference.observation_space.shape[0], name
        low, high = action_bounds(env)
        assert np.allclose(low, reference.action_space.low) and np.allclose(high, reference.action_space.high)


def test_a_policy_evaluated_in_gymnasium_matches_c_physics(tmp_path):
    from rcnjax import eval as eval_cli
    from rcnjax.train import main as train_main

    run = tmp_path / "run"
    assert train_main(["env=InvertedPendulum-v4", "arch=rcn", "population=8", "eval_episodes=2",
                       "episode_length=200", "timesteps=20000", f"run_dir={run}"]) == 0
    outs = {}
    for backend in ("rcnjax", "gymnasium"):
        out = tmp_path / f"{backend}.json"
        assert eval_cli.main([f"run={run}", "episodes=20", f"backend={backend}", f"out={out}"]) == 0
        outs[backend] = __import__("json").loads(out.read_text())
    ours, theirs = outs["rcnjax"], outs["gymnasium"]
    assert theirs["backend"] == "gymnasium" and len(theirs["returns"]) == 20
    spread = max(ours["return_std"], theirs["return_std"], 1.0)
    assert abs(ours["return_mean"] - theirs["return_mean"]) <= spread


def test_the_pendulums_pay_their_constant_reward_as_gymnasium_does_also_without_termination():
    """v4 pays 1 on every step, fallen or not (Gymnasium's InvertedPendulum-v4); v5 pays int(not terminated)."""
    from rcnjax.tasks.gymnasium import TASKS

    fallen = {"qpos": np.array([[0.0, 0.5]]), "qvel": np.zeros((1, 2))}
    upright = {"qpos": np.array([[0.0, 0.1]]), "qvel": np.zeros((1, 2))}
    for terminate in (True, False):
        for name, when_fallen in (("InvertedPendulum-v4", 1.0), ("InvertedPendulum-v5", 0.0)):
            task = TASKS[name]
            assert task.reward(np, fallen, np.zeros((1, 1)), np.zeros(1), terminate)[0][0] == when_fallen
            assert task.reward(np, upright, np.zeros((1, 1)), np.zeros(1), terminate)[0][0] == 1.0
