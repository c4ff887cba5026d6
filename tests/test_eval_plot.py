"""rcnjax.eval and rcnjax.plot on a small saved run."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from rcnjax import eval as eval_cli
from rcnjax import plot
from rcnjax.rhythm import dominant_period
from rcnjax.train import main as train_main
from test_distributed import with_devices

SMALL = ["env=inverted_pendulum", "physics=c", "population=8", "eval_episodes=2", "episode_length=100", "chunk_length=20"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "small"
    assert train_main([*SMALL, "timesteps=3000", f"run_dir={run_dir}"]) == 0
    return run_dir


@pytest.mark.slow  # long (the default run's budget); `make test-slow`
def test_a_run_trained_on_two_devices_evaluates_on_one(tmp_path):
    run_dir = tmp_path / "two"  # MJX shards the population over both test devices (C runs one per process)
    assert train_main([*SMALL, "physics=mjx", "timesteps=3000", "devices=2", f"run_dir={run_dir}"]) == 0
    assert eval_cli.main([f"run={run_dir}", "episodes=2", f"out={tmp_path / 'two.json'}"]) == 0
    env = with_devices(1)
    done = subprocess.run([sys.executable, "-m", "rcnjax.eval", f"run={run_dir}", "episodes=2",
                           f"out={tmp_path / 'one.json'}"], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    returns = lambda name: json.loads((tmp_path / name).read_text())["returns"]
    assert returns("one.json") == returns("two.json")


def test_eval_writes_finite_returns(run_dir, capsys):
    assert eval_cli.main([f"run={run_dir}", "episodes=3", "checkpoint=last"]) == 0
    summary = json.loads((run_dir / "eval-last-c.json").read_text())
    assert summary["episodes"] == 3 and len(summary["returns"]) == 3
    assert np.isfinite([summary["return_mean"], summary["return_std"], summary["return_min"]]).all()
    assert all(1 <= n <= 100 for n in summary["lengths"])
    assert "over 3 episodes" in capsys.readouterr().out


def test_eval_is_deterministic(run_dir):
    assert eval_cli.main([f"run={run_dir}", "episodes=2"]) == 0
    first = json.loads((run_dir / "eval-best-c.json").read_text())["returns"]
    assert eval_cli.main([f"run={run_dir}", "episodes=2"]) == 0
    assert json.loads((run_dir / "eval-best-c.json").read_text())["returns"] == first


def test_a_saved_policy_loads_without_the_env_or_the_algorithm(run_dir, tmp_path):
    # In a fresh process, so that what it imports shows: no task library, no physics, no algorithm.
    code = ("import sys, jax.numpy as jnp; from rcnjax import normalize; from rcnjax.run_folder import RunFolder; "
            f"policy, params, stats, meta = RunFolder({str(run_dir)!r}).policy('best', 0); "
            "carry = policy.initial_carry(()); obs = jnp.ones(4); "
            "carry, action = policy.apply({'params': params}, carry, normalize.normalize(stats, obs, 5.0)); "
            "print([float(a) for a in action], meta['checkpoint'], "
            "sorted(m for m in ('mujoco', 'brax', 'rcnjax.tasks.registry', 'rcnjax.algos.es') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    action, which, imported = done.stdout.strip().rsplit(" ", 2)
    assert which == "best" and imported == "[]", done.stdout

    import jax.numpy as jnp
    from rcnjax import normalize
    from rcnjax.run_folder import RunFolder

    model, params, stats, _ = RunFolder(run_dir).load_policy("best", 0)  # the policy eval builds with its env
    _, expected = model.policy.apply({"params": params}, model.policy.initial_carry(()),
                                     normalize.normalize(stats, jnp.ones(4), 5.0))
    assert action == str([float(a) for a in expected])
    # A folder written before policy.json builds its env for the sizes, and gives the same policy.
    old = tmp_path / "old"
    RunFolder(run_dir).export(old)
    (old / "policy.json").unlink()
    policy, old_params, _, _ = RunFolder(old).policy("best", 0)
    assert policy == model.policy and str(old_params) == str(params)


def test_video_has_one_frame_per_step(run_dir):
    try:
        import mujoco
        from etils import epath

        model = mujoco.MjModel.from_xml_path(str(epath.resource_path("brax") / "envs/assets/inverted_pendulum.xml"))
        mujoco.Renderer(model, 32, 32).close()
    except Exception as error:
        pytest.skip(f"no OpenGL context on this machine ({type(error).__name__}); video cannot be rendered")
    assert eval_cli.main([f"run={run_dir}", "episodes=1", "video=true", "width=64", "height=48"]) == 0
    summary = json.loads((run_dir / "eval-best-c.json").read_text())
    video = summary["video"]
    assert os.path.getsize(video["path"]) > 0
    import imageio.v2 as imageio

    frames = imageio.mimread(video["path"], memtest=False)
    assert len(frames) == video["frames"] == video["length"] >= 1
    # The rendered episode is the evaluation's first, not another reset.
    assert video["length"] == summary["lengths"][0] and video["return"] == pytest.approx(summary["returns"][0], rel=1e-4)


def test_eval_on_other_physics_writes_out_and_keeps_the_run_eval(run_dir, tmp_path):
    assert eval_cli.main([f"run={run_dir}", "episodes=2"]) == 0
    own = json.loads((run_dir / "eval-best-c.json").read_text())
    out = tmp_path / "mjx" / "eval.json"
    assert eval_cli.main([f"run={run_dir}", "episodes=2", "physics=mjx", "solver.iterations=4",
                          "solver.ls_iterations=50", f"out={out}"]) == 0
    other = json.loads(out.read_text())
    assert (other["physics"], other["solver"]) == ("mjx", {"iterations": 4, "ls_iterations": 50})
    assert own["physics"] == "c" and own["solver"] != other["solver"]
    assert json.loads((run_dir / "eval-best-c.json").read_text()) == own
    # The same policy from the same resets on the other engine and solver: close, not equal.
    np.testing.assert_allclose(other["returns"], own["returns"], rtol=0.05)


def test_a_second_eval_does_not_overwrite_the_first(run_dir, capsys):
    assert eval_cli.main([f"run={run_dir}", "episodes=2"]) == 0
    first = (run_dir / "eval-best-c.json").read_text()
    assert eval_cli.main([f"run={run_dir}", "episodes=2", "physics=mjx"]) == 0
    assert eval_cli.main([f"run={run_dir}", "episodes=2", "checkpoint=last"]) == 0
    assert (run_dir / "eval-best-c.json").read_text() == first
    assert json.loads((run_dir / "eval-best-mjx.json").read_text())["physics"] == "mjx"
    assert json.loads((run_dir / "eval-last-c.json").read_text())["checkpoint"] == "last"
    assert "eval-last-c.json" in capsys.readouterr().out


@pytest.mark.parametrize("words,message", [
    (["episodes=3"], "give the run to evaluate: run=RUN_DIR"),
    (["run=/nope"], "run='/nope' does not exist"),
    (["checkpoint=first", "run=x"], "checkpoint='first' is not valid; valid choices: best, last"),
    (["bogus=1"], "unknown key 'bogus'"),
    (["physics=gpu", "run=x"], "physics='gpu' is not valid; valid choices: auto, mjx, c"),
    (["episodes=1e9", "run=x"], "episodes=1000000000 is not valid: it must be from 1 to 100,000"),
    (["width=1e9", "run=x"], "width=1000000000 is not valid: it must be from 16 to 4096 pixels"),
])
def test_eval_bad_input(words, message, capsys):
    assert eval_cli.main(words) == 2
    assert message in capsys.readouterr().err


def test_learning_curve_png(run_dir, tmp_path):
    out = tmp_path / "curves.png"
    assert plot.main([str(run_dir), str(run_dir), f"out={out}"]) == 0
    assert out.stat().st_size > 10_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rhythm_png_and_json(run_dir, tmp_path):
    out = tmp_path / "rhythm.png"
    assert plot.main(["rhythm", f"run={run_dir}", f"out={out}"]) == 0
    assert out.stat().st_size > 10_000
    numbers = json.loads(out.with_suffix(".json").read_text())
    assert len(numbers["actions"]) == 1 and len(numbers["hidden"]) == 32 and numbers["steps"] >= 1


def test_plot_bad_input(tmp_path, capsys):
    assert plot.main([]) == 2
    assert plot.main([str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


@pytest.mark.parametrize("period", [0.3, 1.7])
def test_rhythm_recovers_a_known_period(period):
    dt = 0.008
    t = np.arange(800) * dt
    rng = np.random.default_rng(0)
    signal = np.tanh(2.0 * np.sin(2 * np.pi * t / period)) + 0.2 * rng.normal(size=t.size)
    found = dominant_period(signal, dt)
    assert found["period_seconds"] == pytest.approx(period, rel=0.03)
    assert found["period_steps"] == pytest.approx(period / dt, rel=0.03)
    assert dominant_period(np.ones(100), dt)["period_seconds"] is None


def test_trials_run_writes_per_trial_rows_summary_and_best(tmp_path, capsys):
    run_dir = tmp_path / "trials"
    assert train_main([*SMALL, "timesteps=2000", "trials=3", f"run_dir={run_dir}"]) == 0
    assert "3 trials" in capsys.readouterr().out
    import csv

    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["trial"] for r in rows} == {"0", "1", "2"}
    with open(run_dir / "summary.csv", newline="") as f:
        summary = list(csv.DictReader(f))
    # Trials that have used their budget drop out of the later generations' statistics.
    assert summary[0]["trials"] == "3" and all(1 <= int(s["trials"]) <= 3 for s in summary)
    # Each trial's best policy is its own; eval picks a trial and refuses one the run does not have.
    assert eval_cli.main([f"run={run_dir}", "episodes=2", "trial=2"]) == 0
    assert json.loads((run_dir / "eval-best-c-trial2.json").read_text())["trial"] == 2
    assert eval_cli.main([f"run={run_dir}", "trial=3"]) == 2
    assert "trial=3 is not valid: the run has trials 0 to 2" in capsys.readouterr().err
    assert plot.main([str(run_dir), f"out={tmp_path / 'curves.png'}"]) == 0
    assert "x3" in capsys.readouterr().out


def test_an_exported_record_evaluates_and_plots_as_its_run(run_dir, tmp_path):
    from rcnjax.run_folder import RunFolder

    kept = tmp_path / "kept"
    RunFolder(run_dir).export(kept)
    assert RunFolder(kept).has_policies() and not (kept / "metrics.csv").exists()
    for checkpoint in ("best", "last"):
        out = {name: tmp_path / f"{name}-{checkpoint}.json" for name in ("run", "kept")}
        for name, folder in (("run", run_dir), ("kept", kept)):
            assert eval_cli.main([f"run={folder}", "episodes=2", f"checkpoint={checkpoint}", f"out={out[name]}"]) == 0
        returns = [json.loads(path.read_text())["returns"] for path in out.values()]
        assert returns[0] == returns[1]
    assert plot.main(["rhythm", f"run={kept}", f"out={tmp_path / 'rhythm.png'}"]) == 0
    assert (tmp_path / "rhythm.png").stat().st_size > 0
