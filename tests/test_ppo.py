"""PPO (algo=ppo): its loss pieces against hand-computed values, truncated BPTT against the unrolled sequence, the
carry reset where episodes end, exact resume, one device against two, and learning inverted_pendulum."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcnjax import from_words, make_setup
from rcnjax.algos import ppo as ppo_lib
from rcnjax.columns import wall_clock
from rcnjax.config import ConfigError, Launch
from rcnjax import mesh as mesh_lib
from rcnjax.loop import over_mesh, train
from rcnjax.model import make_model
from rcnjax.policies import make_policy
from rcnjax.train import main

from test_checkpoint import assert_resume_is_exact

SMALL = ["algo=ppo", "env=InvertedPendulum-v4", "physics=c", "ppo.num_envs=4", "ppo.num_steps=16", "ppo.window=4",
         "ppo.num_minibatches=4", "ppo.update_epochs=2", "eval_every=2", "eval_episodes=2", "episode_length=50",
         "chunk_length=10"]


def test_gae_on_a_short_sequence():
    rewards, values = jnp.array([1.0, 2.0, 3.0]), jnp.array([0.5, 1.0, 1.5])
    dones, last = jnp.array([False, True, False]), jnp.array(2.0)
    gamma, lam = 0.9, 0.8
    # By hand: delta_t = r_t + gamma V_{t+1} (1 - done_t) - V_t, A_t = delta_t + gamma lam (1 - done_t) A_{t+1}.
    delta = [1.0 + 0.9 * 1.0 - 0.5, 2.0 - 1.0, 3.0 + 0.9 * 2.0 - 1.5]
    a2 = delta[2]
    a1 = delta[1]  # the episode ended at step 1: nothing after it counts
    a0 = delta[0] + 0.9 * 0.8 * a1
    advantages, returns = ppo_lib.gae(rewards, values, dones, last, gamma, lam)
    np.testing.assert_allclose(advantages, [a0, a1, a2], rtol=1e-6)
    np.testing.assert_allclose(returns, np.array([a0, a1, a2]) + values, rtol=1e-6)


def test_the_clipped_surrogate_and_value_losses_by_hand():
    ratio, advantages = jnp.array([0.5, 1.1, 1.5, 0.7]), jnp.array([1.0, 1.0, -2.0, -1.0])
    # max(-A r, -A clip(r, 0.8, 1.2)): 0.5 -> max(-0.5, -0.8) = -0.5; 1.1 -> -1.1; 1.5 with A=-2 -> max(3, 2.4) = 3;
    # 0.7 with A=-1 -> max(0.7, 0.8) = 0.8.
    assert float(ppo_lib.clipped_surrogate(ratio, advantages, 0.2)) == pytest.approx((-0.5 - 1.1 + 3.0 + 0.8) / 4)
    values, old, returns = jnp.array([1.0, 3.0]), jnp.array([0.0, 2.9]), jnp.array([2.0, 2.0])
    # unclipped errors 1 and 1; clipped values 0.2 and 3.0 -> errors 3.24 and 1.
    assert float(ppo_lib.value_loss(values, old, returns, 0.2, clipped=False)) == pytest.approx(0.5 * (1 + 1) / 2)
    assert float(ppo_lib.value_loss(values, old, returns, 0.2, clipped=True)) == pytest.approx(0.5 * (3.24 + 1) / 2)
    x, mean, log_std = jnp.array([0.3, -1.0]), jnp.array([0.0, 0.5]), jnp.array([0.0, math.log(2.0)])
    by_hand = (-0.5 * 0.09 - 0.5 * math.log(2 * math.pi)) + (-0.5 * (1.5 / 2) ** 2 - math.log(2.0)
                                                             - 0.5 * math.log(2 * math.pi))
    assert float(ppo_lib.gaussian_log_prob(x, mean, log_std)) == pytest.approx(by_hand, rel=1e-6)
    assert float(ppo_lib.gaussian_entropy(log_std)) == pytest.approx(
        2 * 0.5 * math.log(2 * math.pi * math.e) + math.log(2.0), rel=1e-6)


@pytest.mark.parametrize("arch", ["rcn", "lstm"])
def test_bptt_over_a_window_equals_the_gradient_of_the_unrolled_sequence(arch):
    policy = make_policy(arch, 2, hidden_size=5)
    key = jax.random.PRNGKey(1)
    params = policy.init(key, policy.initial_carry(()), jnp.zeros(3))["params"]
    params = jax.tree_util.tree_map(lambda x: x + 0.3 * jax.random.normal(key, x.shape), params)  # outputs not zero
    obs = jax.random.normal(jax.random.PRNGKey(2), (2, 6, 3))  # two windows of six steps
    starts = np.array([[False, False, True, False, False, False], [True, False, False, False, False, False]])
    carry = jax.tree_util.tree_map(lambda x: 0.5 * jnp.ones_like(x), policy.initial_carry((2,)))
    target = jax.random.normal(jax.random.PRNGKey(3), (2, 6, 2))

    def windowed(params):
        return jnp.sum(jnp.square(ppo_lib.replay(policy, params, carry, obs, starts) - target))

    def unrolled(params):  # a plain Python loop over each window's steps
        total = 0.0
        for m in range(2):
            c = jax.tree_util.tree_map(lambda x: x[m], carry)
            for t in range(6):
                if starts[m, t]:
                    c = policy.initial_carry(())
                c, out = policy.apply({"params": params}, c, obs[m, t])
                total = total + jnp.sum(jnp.square(out - target[m, t]))
        return total

    assert float(windowed(params)) == pytest.approx(float(jax.jit(unrolled)(params)), rel=1e-5)
    for a, b in zip(jax.tree_util.tree_leaves(jax.jit(jax.grad(windowed))(params)),
                    jax.tree_util.tree_leaves(jax.jit(jax.grad(unrolled))(params))):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def collected(words):
    """One rollout of a fresh state: (the algorithm, the state, the envs after it, its records)."""
    setup = make_setup(from_words(words)[0], Launch(devices=1))
    algo = setup.algorithm
    state = jax.jit(algo.init)(jax.random.PRNGKey(0), algo.hyperparameters(setup.config))
    ids = jnp.arange(setup.config.ppo.num_envs)
    envs, records, _, _ = jax.jit(algo.collect)(state, state.envs, jax.random.PRNGKey(5), ids)
    return algo, state, envs, records


def test_the_carry_is_reset_exactly_where_episodes_end():
    # A short episode_length ends episodes inside the rollout (cut at 10 steps, or fallen).
    algo, state, envs, records = collected(["algo=ppo", "env=InvertedPendulum-v4", "physics=c", "arch=rnn",
                                            "ppo.num_envs=3", "ppo.num_steps=32", "ppo.num_minibatches=2",
                                            "episode_length=10"])
    done, start = np.asarray(records["done"]), np.asarray(records["start"])
    assert done.sum() >= 3 and start[:, 0].all()
    np.testing.assert_array_equal(start[:, 1:], done[:, :-1])  # a step starts an episode iff the last one ended one
    carries = np.asarray(records["actor_carry"])  # (envs, T, hidden) the carry each step began with
    assert np.all(carries[start] == 0)
    assert np.all(np.abs(carries[~start]).sum(axis=-1) > 0)
    # Replaying the whole rollout as one window from its first carry, with the resets, gives the rollout's actions'
    # log-probabilities: every carry the rollout used is the one replay reconstructs.
    mean = ppo_lib.replay(algo.model.policy, state.params, records["actor_carry"][:, 0], records["obs"],
                          records["start"])
    np.testing.assert_allclose(ppo_lib.gaussian_log_prob(records["action"], mean, state.log_std),
                               records["log_prob"], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(envs.step), np.where(done[:, -1], 0, np.asarray(envs.step)))


def test_a_short_ppo_run_resumes_exactly(tmp_path):
    metrics = assert_resume_is_exact(from_words([*SMALL, "arch=gru", "timesteps=100000"])[0], tmp_path,
                                     Launch(devices=1))
    assert any(np.asarray(m["evaluated"]).any() for m in metrics)


def comparable(rows):
    return [{k: v for k, v in r.items() if k not in wall_clock(ppo_lib.METRICS)} for r in rows]


def iterations(config, devices: int, count: int):
    """(metrics of `count` iterations, the state after them) with the envs split over `devices` CPU devices. The
    run layer gives physics=c one device per process, so the mesh is built here: MuJoCo's C engine takes
    callbacks from every device of a process (one at a time)."""
    model = make_model(config)
    mesh = jax.sharding.Mesh(np.asarray(jax.devices()[:devices]), (mesh_lib.AXIS,))
    algo = ppo_lib.PPO(config, model, devices)
    step = jax.jit(over_mesh(algo.generation, mesh, 1))
    state = jax.tree_util.tree_map(lambda x: x[None], algo.init(jax.random.PRNGKey(3), algo.hyperparameters(config)))
    state = jax.device_put(state, mesh_lib.replicated(mesh))  # placed as the step returns it: one compile
    metrics = []
    for _ in range(count):
        state, m = step(state)
        metrics.append(jax.tree_util.tree_map(np.asarray, m))
    return metrics, state


def test_ppo_is_the_same_on_one_device_and_two():
    config = from_words([*SMALL, "arch=rcn", "ppo.num_minibatches=2", "timesteps=100000"])[0]
    (one, state_one), (two, state_two) = (iterations(config, n, 3) for n in (1, 2))
    assert any(m["evaluated"].any() for m in one)
    for a, b in zip(one, two):
        for k in a:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-5, err_msg=k)
    # The C physics state is float64 held as raw uint32 bits: compare the rest (its observations among them).
    for x, y in zip(jax.tree_util.tree_leaves(state_one), jax.tree_util.tree_leaves(state_two)):
        if x.dtype != np.uint32:
            np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_ppo_is_the_same_on_one_mjx_device_and_two():
    args = ["algo=ppo", "env=inverted_pendulum", "physics=mjx", "arch=rcn", "ppo.num_envs=4", "ppo.num_steps=16",
            "ppo.window=4", "ppo.num_minibatches=2", "ppo.update_epochs=2", "eval_every=2", "eval_episodes=2",
            "episode_length=40", "chunk_length=10", "timesteps=300"]
    one, two = (train(from_words(args)[0], launch=Launch(devices=n)) for n in (1, 2))
    assert len(one.metrics) == len(two.metrics) >= 3
    for a, b in zip(comparable(one.metrics), comparable(two.metrics)):
        assert a.keys() == b.keys()
        for k in a:
            if a[k] is not None:
                np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-5, err_msg=k)
    for x, y in zip(jax.tree_util.tree_leaves(one.state), jax.tree_util.tree_leaves(two.state)):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_ppo_learns_inverted_pendulum_at_its_defaults(tmp_path, capsys):
    assert main(["algo=ppo", "env=inverted_pendulum", "arch=rcn", "timesteps=50000", f"run_dir={tmp_path}"]) == 0
    out = capsys.readouterr().out
    best = float(out.split("best eval_return ")[1].split()[0])
    assert best >= 950, out[-2000:]


@pytest.mark.parametrize("words, message", [
    (["ppo.window=5"], "ppo.window=5 is not valid: it must divide ppo.num_steps=32"),
    (["ppo.num_minibatches=3"], "ppo.num_minibatches=3 is not valid"),
    (["ppo.gamma=1.5"], "ppo.gamma=1.5 is not valid: it must be at most 1"),
    (["carry=persist"], "carry=persist is ES's"),
    (["sweep.es.sigma=0.1,0.2"], "sweep.es.sigma is not valid: algo=ppo sweeps its scalar hyperparameters: "
                                 "ppo.learning_rate"),
])
def test_bad_ppo_settings_say_what_to_fix(words, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("=", "=")):
        from_words(["algo=ppo", *words])


def test_algo_ppo_evaluates_every_20_iterations_unless_told():
    assert from_words(["algo=ppo"])[0].eval_every == 20
    assert from_words(["algo=ppo", "eval_every=3"])[0].eval_every == 3
    assert from_words([])[0].eval_every == 1


def test_a_ppo_run_is_labelled_ppo_in_plots():
    from rcnjax.plot import group_label

    assert group_label({"arch": "rcn", "algo": "ppo", "physics": "c"}) == "rcn (PPO) (c physics)"


def test_a_ppo_run_folder_serves_the_run_layer(tmp_path, capsys):
    """A PPO run compiles its iteration once, writes the run folder ES's does, resumes from it, and its best policy
    evaluates on gymnasium's own env and draws its rhythm."""
    from rcnjax import eval as eval_cli
    from rcnjax import plot as plot_cli

    from test_sweep import GenerationCompiles

    run = tmp_path / "run"
    with GenerationCompiles() as compiles:
        assert main([*SMALL, "arch=rcn", "timesteps=400", f"run_dir={run}"]) == 0
    assert compiles.count == 1  # every iteration runs the one program
    assert all((run / name).exists() for name in ("config.json", "metrics.csv", "summary.csv", "best", "tb"))
    with open(run / "metrics.csv") as f:
        last = f.read().splitlines()[-1].split(",")
    assert last[3] and last[4], "the last iteration reports its train return and evaluates the final policy"
    assert main([f"resume={run}", "timesteps=600"]) == 0
    assert "done:" in capsys.readouterr().out
    assert eval_cli.main([f"run={run}", "backend=gymnasium", "episodes=1"]) == 0
    assert "gymnasium's own env" in capsys.readouterr().out
    assert plot_cli.main(["rhythm", f"run={run}", f"out={tmp_path / 'rhythm.png'}"]) == 0
    assert (tmp_path / "rhythm.png").is_file()


def test_the_progress_line_of_trials_that_evaluate_apart():
    # Trials that reach the budget at different iterations evaluate at different iterations: the line takes the
    # median over the trials that evaluated (it raised TypeError on the None of the others).
    from rcnjax.algos.ppo_spec import PPO_SPEC
    from rcnjax.train import _overview, _progress_line
    rows = [{"generation": 5, "timesteps": 100, "train_return": 3.0, "eval_return": None, "eval_distance": None},
            {"generation": 5, "timesteps": 120, "train_return": 5.0, "eval_return": 7.0, "eval_distance": 2.0},
            {"generation": 5, "timesteps": 110, "train_return": 4.0, "eval_return": 9.0, "eval_distance": 4.0}]
    row = _overview(PPO_SPEC, rows)
    assert (row["train_return"], row["eval_return"], row["eval_distance"], row["timesteps"]) == (4.0, 8.0, 3.0, 110)
    assert _overview(PPO_SPEC, [{**r, "eval_return": None, "eval_distance": None} for r in rows])["eval_return"] is None
    line = _progress_line(PPO_SPEC, {**row, "steps_per_second": 1000.0, "wall_seconds": 90.0}, 60.0)
    assert line.startswith("iter     5 | steps         110 | train return       4.0 | eval       8.0 (  3.00 m)"), line
    assert line.endswith("1m30s elapsed, ETA 1m00s"), line


def test_envs_that_cannot_split_over_the_devices_are_refused_by_their_key(tmp_path, capsys):
    args = ["algo=ppo", "env=InvertedPendulum-v4", "physics=mjx", "ppo.num_envs=3", "ppo.num_minibatches=2",
            "devices=2", f"run_dir={tmp_path / 'run'}"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "ppo.num_envs=3 does not split into 2 equal shares of whole members" in err and "Traceback" not in err
