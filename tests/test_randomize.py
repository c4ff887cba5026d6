"""Bodies that vary (randomize.KEY=SCALE, physics=c): each member's own model values, exact to a model of those
values stepped alone; scale 0 is no randomisation; runs resume exactly; bad values end in one line."""

import copy
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from rcnjax import from_words
from rcnjax.config import RandomizeConfig
from rcnjax.tasks import randomize
from rcnjax.tasks.gymnasium import make_gym_env
from rcnjax.tasks.physics_c import STATE_SPEC, from_bits, float64
from rcnjax.train import main

from test_checkpoint import assert_resume_is_exact

ALL = {"body_mass": 0.3, "friction": 0.3, "actuator_gain": 0.2, "damping": 0.5}
STEPS = 15


def _episodes(env, keys, actions):
    """Every member's env states after reset and after each of STEPS steps of `actions`."""
    def run(keys):
        state = jax.vmap(env.reset)(keys)
        states = [state]
        for t in range(STEPS):
            state = jax.vmap(env.step)(state, actions[:, t])
            states.append(state)
        return states
    return jax.device_get(jax.jit(run)(keys))


def _actions(env, members):
    return jax.random.uniform(jax.random.PRNGKey(9), (members, STEPS, env.action_size), minval=-1, maxval=1)


def test_the_quantities_are_the_config_keys():
    assert tuple(randomize.QUANTITIES) == tuple(f.name for f in dataclasses.fields(RandomizeConfig))


def test_randomised_members_differ_and_match_their_model_stepped_alone():
    env = make_gym_env("Walker2d-v4", randomize=ALL)
    _assert_members_match_their_models(env, lambda: make_gym_env("Walker2d-v4").model, frame_skip=4)


def test_a_brax_tasks_randomised_members_match_their_model_stepped_alone():
    from rcnjax.tasks.registry import make_env

    env = make_env("hopper", physics="c", randomize=ALL)
    plain = make_env("hopper", physics="c").unwrapped.physics_pipeline.model
    _assert_members_match_their_models(env.unwrapped, lambda: copy.copy(plain), frame_skip=env.unwrapped._n_frames)


def _assert_members_match_their_models(env, plain_model, frame_skip: int):
    """Three members' bodies differ, and each member's states over STEPS steps equal, bit for bit, those of an
    MjModel given its values (then `mj_setConst`) stepped alone from its reset state."""
    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    actions = _actions(env, 3)
    states = _episodes(env, keys, actions)
    engine = env.physics.engine
    width = 2 * engine.nstate
    with float64():
        packed = [jnp.asarray(s.pipeline_state.physics) for s in states]
        rows = [np.asarray(from_bits(p[..., :width])) for p in packed]
        values = engine.split_values(from_bits(packed[0][..., width:width + 2 * engine.nvalue]))
    values = jax.device_get(values)
    assert not np.array_equal(values["body_mass"][0], values["body_mass"][1])
    assert not np.array_equal(rows[-1][0], rows[-1][1])
    for member in range(3):
        model = plain_model()
        factors = values["body_mass"][member] / np.where(model.body_mass > 0, model.body_mass, 1)
        assert np.all(np.abs(factors[model.body_mass > 0] - 1) <= 0.3 + 1e-6)
        for name, value in values.items():
            getattr(model, name)[:] = value[member]
        data = mujoco.MjData(model)
        mujoco.mj_setConst(model, data)
        mujoco.mj_resetData(model, data)
        nq = model.nq
        data.qpos[:], data.qvel[:] = rows[0][member][1:1 + nq], rows[0][member][1 + nq:1 + nq + model.nv]
        mujoco.mj_forward(model, data)
        for t in range(STEPS):
            data.ctrl[:] = np.asarray(actions[member, t], np.float32)
            for _ in range(frame_skip):
                mujoco.mj_step(model, data)
            alone = np.zeros(mujoco.mj_stateSize(model, STATE_SPEC))
            mujoco.mj_getState(model, data, alone, STATE_SPEC)
            np.testing.assert_array_equal(alone, rows[t + 1][member])


def test_scale_zero_is_no_randomisation_exactly():
    plain, zero = make_gym_env("HalfCheetah-v4"), make_gym_env("HalfCheetah-v4", randomize={"body_mass": 0.0,
                                                                                            "friction": 0.0})
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    actions = _actions(plain, 2)
    for a, b in zip(_episodes(plain, keys, actions), _episodes(zero, keys, actions)):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.reward, b.reward)


def test_a_fixed_scale_of_one_is_the_plain_task():
    plain, one = make_gym_env("Swimmer-v4"), make_gym_env("Swimmer-v4", scale={"body_mass": 1.0, "damping": 1.0})
    keys = jax.random.split(jax.random.PRNGKey(1), 2)
    actions = _actions(plain, 2)
    heavy = make_gym_env("Swimmer-v4", scale={"body_mass": 1.5})
    for a, b in zip(_episodes(plain, keys, actions), _episodes(one, keys, actions)):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.reward, b.reward)
    assert not np.array_equal(_episodes(heavy, keys, actions)[-1].obs, _episodes(plain, keys, actions)[-1].obs)


def test_a_randomised_run_resumes_exactly(tmp_path):
    config, _ = from_words(["env=HalfCheetah-v4", "population=8", "episode_length=40", "chunk_length=20",
                            "eval_episodes=2", "randomize.body_mass=0.2", "randomize.friction=0.3",
                            "timesteps=100000"])
    assert_resume_is_exact(config, tmp_path)


@pytest.mark.parametrize("words, expected", [
    (["randomize.body_mass=-0.1"], "randomize.body_mass=-0.1 is not valid: it must be at least 0 and below 1"),
    (["randomize.mass=0.1"], "unknown key 'randomize.mass'; did you mean randomize.body_mass?"),
    (["randomize.friction=0.2", "physics=mjx"], "randomize.friction=0.2 needs physics=c"),
    (["randomize.damping=0.2", "env=hopper", "physics=mjx"], "randomize.damping=0.2 needs physics=c"),
])
def test_bad_randomize_values_end_in_one_line(words, expected, capsys):
    assert main(["env=Walker2d-v4", *words]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


@pytest.fixture(scope="module")
def swimmer_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "swimmer"
    assert main(["env=Swimmer-v4", "trials=2", "population=8", "episode_length=60", "timesteps=3000",
                 f"run_dir={run_dir}"]) == 0
    return run_dir


def test_robustness_at_one_is_the_plain_evaluation_exactly(swimmer_run):
    from rcnjax.eval import evaluate
    from rcnjax.robustness import evaluate_robustness

    result = evaluate_robustness(swimmer_run, "body_mass", (0.5, 1.0, 2.0), episodes=3, seed=4)
    for trial in (0, 1):
        plain = evaluate(swimmer_run, 3, "best", 4, trial)[-1]
        assert result["trials"][trial]["returns"][1] == plain["returns"]
        assert result["trials"][trial]["retained"][1] == 1.0
    assert result["trials"][0]["returns"][0] != result["trials"][0]["returns"][1]


@pytest.mark.parametrize("value, expected", [
    ("mass:0.5,1", "'mass' is not a quantity; choose one of body_mass, friction, actuator_gain, damping"),
    ("body_mass:0.5,x", "give the factors as numbers"),
    ("damping:0,1", "every factor must be positive"),
])
def test_bad_robustness_values_end_in_one_line(swimmer_run, value, expected, capsys):
    from rcnjax.eval import main as eval_main

    assert eval_main([f"run={swimmer_run}", f"robustness={value}"]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


def test_eval_writes_the_robustness_json_and_plot_draws_it(swimmer_run, tmp_path):
    import json

    from rcnjax.eval import main as eval_main
    from rcnjax.plot import main as plot_main

    assert eval_main([f"run={swimmer_run}", "robustness=damping:0.5,1,2", "episodes=2"]) == 0
    written = json.loads((swimmer_run / "robustness-damping-best.json").read_text())
    assert written["values"] == [0.5, 1.0, 2.0] and len(written["trials"]) == 2
    assert [t["retained"][1] for t in written["trials"]] == [1.0, 1.0]
    out = tmp_path / "robustness.png"
    assert plot_main(["robustness", str(swimmer_run), "quantity=damping", f"out={out}"]) == 0
    assert out.stat().st_size > 0
    assert json.loads(out.with_suffix(".json").read_text())[str(swimmer_run)] == written


def test_a_push_changes_the_trajectory_at_its_step_and_not_before():
    plain, pushed = make_gym_env("Walker2d-v4"), make_gym_env("Walker2d-v4", push=(300.0, 5, 3))
    keys = jax.random.split(jax.random.PRNGKey(2), 2)
    actions = _actions(plain, 2)
    a, b = _episodes(plain, keys, actions), _episodes(pushed, keys, actions)
    for t in range(6):  # the states after reset and after steps 0-4: the push acts in step 5
        np.testing.assert_array_equal(a[t].obs, b[t].obs)
    assert not np.array_equal(a[6].obs, b[6].obs)
    assert np.all(b[6].pipeline_state.x > a[6].pipeline_state.x)  # pushed forwards


def test_a_push_of_zero_is_the_plain_evaluation_and_a_push_on_a_task_without_a_torso_is_refused(swimmer_run):
    from rcnjax.eval import evaluate
    from rcnjax.robustness import evaluate_robustness

    result = evaluate_robustness(swimmer_run, "push", (-20.0, 0.0), episodes=2, push_step=10, push_steps=5)
    assert result["trials"][0]["returns"][1] == evaluate(swimmer_run, 2, "best", 0, 0)[-1]["returns"]
    assert result["trials"][0]["returns"][0] != result["trials"][0]["returns"][1]
    with pytest.raises(ValueError, match="a push needs a task with a torso to push"):
        make_gym_env("InvertedPendulum-v4", push=(1.0, 0, 1))


@pytest.mark.parametrize("env", ["HalfCheetah-v4", "halfcheetah"])  # Gymnasium's task and brax's
def test_a_sweep_over_a_scale_is_one_program_whose_zero_point_is_the_plain_run(env, tmp_path):
    from rcnjax.run_folder import RunFolder

    small = [f"env={env}", "physics=c", "population=8", "episode_length=40", "chunk_length=20", "eval_episodes=2",
             "timesteps=1000"]
    assert main([*small, "sweep.randomize.body_mass=0,0.3", f"run_dir={tmp_path / 'sweep'}"]) == 0
    assert main([*small, f"run_dir={tmp_path / 'plain'}"]) == 0
    swept = RunFolder(tmp_path / "sweep").rows()
    plain = RunFolder(tmp_path / "plain").rows()
    zero = [r for r in swept if r["randomize.body_mass"] == 0.0]
    varied = [r for r in swept if r["randomize.body_mass"] == 0.3]
    assert len(zero) == len(varied) == len(plain)
    np.testing.assert_allclose([r["fitness_mean"] for r in zero], [r["fitness_mean"] for r in plain], rtol=1e-4)
    assert [r["fitness_mean"] for r in varied] != [r["fitness_mean"] for r in zero]


def test_ppo_does_not_sweep_the_bodies(capsys):
    assert main(["algo=ppo", "env=Walker2d-v4", "sweep.randomize.body_mass=0,0.3"]) == 2
    assert "sweep.randomize.body_mass is not valid" in capsys.readouterr().err


def test_rhythm_on_a_scaled_body_at_one_is_the_trained_bodys_and_differs_off_it(swimmer_run, tmp_path):
    import json

    from rcnjax.plot import main as plot_main
    from rcnjax.rhythm import record

    plain, one, heavy = (record(swimmer_run, "best", 1, 0, body) for body in ("", "body_mass:1", "body_mass:2"))
    np.testing.assert_array_equal(one.actions, plain.actions)
    assert one.total_return == plain.total_return
    assert not np.array_equal(heavy.actions, plain.actions)
    out = tmp_path / "rhythm.png"
    assert plot_main(["rhythm", f"run={swimmer_run}", "seed=1", "body=body_mass:2", f"out={out}"]) == 0
    numbers = json.loads(out.with_suffix(".json").read_text())
    assert numbers["body"] == "body_mass:2" and numbers["return"] == heavy.total_return


@pytest.mark.parametrize("body, expected", [
    ("body_mass", "give the factors as numbers"),
    ("mass:2", "body='mass:2': 'mass' is not a quantity"),
    ("push:10", "give one quantity of a body and one factor"),
])
def test_bad_rhythm_bodies_end_in_one_line(swimmer_run, body, expected, capsys):
    from rcnjax.plot import main as plot_main

    assert plot_main(["rhythm", f"run={swimmer_run}", f"body={body}"]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


def test_bodies_are_varied_on_gymnasiums_tasks_only_and_a_brax_run_is_refused_in_one_line(tmp_path, capsys):
    from rcnjax.eval import main as eval_main
    from rcnjax.plot import main as plot_main

    run_dir = tmp_path / "brax"
    assert main(["env=hopper", "physics=c", "trials=1", "population=4", "episode_length=10", "timesteps=40",
                 f"run_dir={run_dir}"]) == 0
    capsys.readouterr()
    for command, option in ((lambda: eval_main([f"run={run_dir}", "robustness=body_mass:2"]), "robustness"),
                            (lambda: plot_main(["rhythm", f"run={run_dir}", "body=body_mass:2"]), "body")):
        assert command() == 2
        err = capsys.readouterr().err
        assert f"{option}=: bodies are varied on Gymnasium's tasks" in err and "env=hopper" in err
        assert err.count("\n") == 1
