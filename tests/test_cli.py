"""Config parsing and the train CLI: overrides, bad input, and the files of a short run."""

import csv
import dataclasses
import json
import pathlib
import shlex
import subprocess
import sys

import numpy as np
import pytest

from rcnjax import config as config_lib
from rcnjax.config import ConfigError, from_words
from rcnjax.train import Eta, main
from rcnjax.algos.es import METRIC_COLUMNS, WALL_CLOCK_COLUMNS

REPO = pathlib.Path(__file__).resolve().parents[1]
REQUIRED_COLUMNS = ["generation", "timesteps", "fitness_mean", "fitness_max", "eval_return", "steps_per_second",
                    "wall_seconds"]


def test_defaults_and_dotted_overrides():
    config = from_words(["env=walker2d", "arch=gru", "es.sigma=0.05", "seed=3", "timesteps=1e7", "use_bias=true",
                        "population=128", "solver.iterations=2", "hidden_size=8"])[0]
    assert (config.env, config.arch, config.es.sigma, config.seed) == ("walker2d", "gru", 0.05, 3)
    assert config.timesteps == 10_000_000 and config.use_bias is True and config.population == 128
    assert config.solver.iterations == 2 and config.resolved_hidden_size == 8
    assert from_words([])[0].resolved_hidden_size == 32  # rcn's default


def test_paper_preset_then_overrides_win():
    config = from_words(["es.sigma=0.2", "es=paper"])[0]
    assert config.es.name == "paper" and config.population == 20 and config.es.sigma == 0.2
    assert config.es.fitness_shaping == "zscore" and config.action_bound == "clip"
    assert config.es.explore_timesteps == 1_000_000 and not config.es.normalize_obs


def test_config_file_then_overrides(tmp_path):
    saved = config_lib.to_dict(from_words(["env=ant", "arch=lstm", "es=paper"])[0])
    (tmp_path / "a.json").write_text(json.dumps(saved))
    (tmp_path / "b.yaml").write_text("env: swimmer\nes:\n  sigma: 0.3\n")
    assert from_words([f"config={tmp_path / 'a.json'}", "seed=9"])[0] == from_words(
        ["env=ant", "arch=lstm", "es=paper", "seed=9"])[0]
    config = from_words([f"config={tmp_path / 'b.yaml'}", "arch=mlp"])[0]
    assert (config.env, config.arch, config.es.sigma) == ("swimmer", "mlp", 0.3)
    assert config_lib.from_dict(saved) == from_words(["env=ant", "arch=lstm", "es=paper"])[0]



def test_a_config_checks_itself_when_it_is_constructed():
    with pytest.raises(ConfigError, match="population=7 is not valid: antithetic pairs"):
        config_lib.Config(population=7)
    with pytest.raises(ConfigError, match="env='nope' is not valid"):
        dataclasses.replace(from_words([])[0], env="nope")
    # Keys given together are checked together: an odd population with antithetic pairs turned off is valid.
    assert from_words(["population=7", "es.antithetic=false"])[0].population == 7
    with pytest.raises(ConfigError, match="checkpoint_every=0 is not valid"):
        config_lib.Launch(checkpoint_every=0)

BAD = {
    "env=nope": "env='nope' is not valid; valid choices: Gymnasium's exact tasks (Hopper-v4",
    "env=hoper": "env='hoper' is not valid; did you mean hopper? valid choices:",
    "arch=nope": "arch='nope' is not valid; valid choices: mlp, scn, rnn, rcn, gru, lstm, tcn",
    "es.sigma=abc": "es.sigma='abc' is not valid: expected a number",
    "population=7": "population=7 is not valid: antithetic pairs need an even population",
    "nonexistent=1": "unknown key 'nonexistent'; --help lists them",
    "sigma=0.1": "unknown key 'sigma'; did you mean es.sigma? --help lists them",
    "es.name=evosax:snes": "es.name='evosax:snes' is not valid; did you mean evosax:SNES?",
    "arch=rccn": "arch='rccn' is not valid; did you mean rcn? valid choices: mlp, scn, rnn, rcn, gru, lstm, tcn",
    "es=paperr": "es='paperr' is not a preset; did you mean paper? valid choices: openai, paper, paper-code",
    "sweep.es.sigma=0.1,": "sweep.es.sigma='0.1,' is not valid: give one or more comma-separated numbers, none empty",
    "trials=1e9": "trials=1000000000 x population=64 is 64,000,000,000 simulations per generation; at most",
    "es.name=evosax:PGPE es.params.std_init=-0.1": "es.params.std_init=-0.1 is not valid: it must be positive",
    "run_dir=/dev/null/run": "run_dir='/dev/null/run' cannot be made: '/dev/null' is a file",
    "es=nope": "es='nope' is not a preset; valid choices: openai, paper",
    "timesteps=-5": "timesteps=-5 is not valid: it must be positive",
    "use_bias=maybe": "use_bias='maybe' is not valid: expected true or false",
    "seed=1.5": "seed='1.5' is not valid: expected an integer",
    "config=/no/such.yaml": "config='/no/such.yaml': no such file",
    "hopper": "expected key=value, got 'hopper'",
    "population=99999999999999999999": "population=100000000000000000000 is not valid: it must be at most 2,147,483,647",
    # found by fuzzing every key with bad-looking values (each used to start work, hang or end in a traceback)
    "es.params=abc": "es.params='abc' is not valid: es.params is a group of named values; give es.params.NAME=VALUE",
    "sweep=0.1": "sweep='0.1' is not valid: sweep is a group of named values; give sweep.NAME=VALUE",
    "sweep.es.sigma=0.1,0.1": "sweep.es.sigma=0.1,0.1 is not valid: it repeats a value",
    "eval_episodes=1e9": "trials=1 x eval_episodes=1000000000 is 1,000,000,000 evaluation episodes per generation",
    "episode_length=1e9": "episode_length=1000000000 is not valid: it must be from 1 to 1,000,000 steps",
    "es.lr_decay=1.5": "es.lr_decay=1.5 is not valid: it must be above 0 and at most 1",
    "dist.process_id=-1": "dist.process_id=-1 is not valid: it must not be negative",
}


@pytest.mark.parametrize("word", BAD)
def test_bad_input_is_one_clear_line_and_exit_2(word, capsys):
    with pytest.raises(ConfigError, match=None):
        from_words(word.split())[0]
    assert main(word.split()) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and BAD[word] in err, err


@pytest.mark.parametrize("word", ["env=nope", "arch=nope", "es.sigma=abc", "population=7", "nonexistent=1"])
def test_bad_input_from_the_shell(word, tmp_path):
    done = subprocess.run([sys.executable, "-m", "rcnjax.train", word, f"run_dir={tmp_path / 'r'}"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "r").exists()


def test_a_bad_word_fails_before_jax_is_imported():
    code = "import sys; from rcnjax.train import main; main(['es.sigma=abc']); print('jax' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "False" and "es.sigma='abc' is not valid" in done.stderr, done


@pytest.mark.parametrize("words,message", [
    (["population=2000000000"], "simulations per generation; at most 1,000,000"),
    (["hidden_size=100000", "population=100000"], "too many for 100,000 members per generation in one array"),
])
def test_a_policy_or_population_too_large_is_one_line_and_exit_2(words, message, tmp_path):
    done = subprocess.run([sys.executable, "-m", "rcnjax.train", "env=InvertedPendulum-v4", *words,
                           f"run_dir={tmp_path / 'r'}"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert message in done.stderr and done.stderr.count("\n") == 1
    assert not any(p.is_file() for p in (tmp_path / "r").rglob("*"))  # the folder can be used as it is


def test_the_compilation_cache_keeps_even_a_small_quick_program(tmp_path):
    import jax
    import jax.numpy as jnp

    from rcnjax import compile_cache

    x, program = jnp.ones(3), jax.jit(lambda x: x * 2.0 + 1.0)  # compiles in milliseconds, a few bytes
    folder = compile_cache.enable(str(tmp_path / "cache"))
    try:
        program(x).block_until_ready()
        assert any(folder.iterdir())
        jax.clear_caches()  # as a new process would be
        with compile_cache.count_hits() as hits:
            program(x).block_until_ready()
        assert hits[0] == 1
    finally:
        compile_cache.enable(None)


@pytest.mark.slow  # two launches, the first compiling MJX's generation into an empty cache
def test_a_second_launch_reads_its_program_from_the_compilation_cache(tmp_path):
    args = ["env=inverted_pendulum", "physics=mjx", "population=8", "eval_episodes=2", "episode_length=50",
            "timesteps=100", f"compile_cache={tmp_path / 'cache'}"]
    outs = [subprocess.run([sys.executable, "-m", "rcnjax.train", *args, f"run_dir={tmp_path / str(i)}"],
                           capture_output=True, text=True, timeout=300) for i in range(2)]
    assert all(o.returncode == 0 for o in outs), outs[0].stderr
    assert "from the compilation cache" not in outs[0].stdout
    assert "(program from the compilation cache)" in outs[1].stdout
    assert any((tmp_path / "cache").iterdir())


def test_help_lists_every_key_with_its_docstring(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for key in (*config_lib.KEYS, *config_lib.LAUNCH_KEYS):
        assert f"  {key}=" in out or f"  {key}.NAME=" in out or f"  {key}.KEY=" in out
    assert "Standard deviation of the parameter perturbations" in out
    assert "Hopper-v5" in out and "InvertedDoublePendulum-v5" in out and "HalfCheetah-v4" in out  # the tasks
    assert "arch= (architectures): mlp, scn, rnn, rcn, gru, lstm, tcn" in out


def test_refuses_a_run_dir_that_holds_files(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("precious")
    assert main([f"run_dir={tmp_path}"]) == 2
    assert "already holds files" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "precious"


def test_short_run_writes_config_and_metrics(tmp_path, capsys):
    run_dir = tmp_path / "run"
    args = ["env=inverted_pendulum", "arch=rnn", "population=8", "eval_episodes=2", "episode_length=50",
            "timesteps=1500", "eval_every=2", f"run_dir={run_dir}"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "1472" not in out and "parameters" in out and "done:" in out and "gen     1 |" in out
    saved = json.loads((run_dir / "config.json").read_text())
    assert config_lib.from_dict(saved) == config_lib.from_words(args)[0]
    assert "run_dir" not in saved and "devices" not in saved  # the launch is not part of the config
    with open(run_dir / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(METRIC_COLUMNS) and set(REQUIRED_COLUMNS) <= set(rows[0])
    assert [r["eval_return"] == "" for r in rows[:2]] == [True, False]  # evaluated every 2nd generation
    assert int(rows[-1]["timesteps"]) >= 1500
    assert [int(r["generation"]) for r in rows] == list(range(1, len(rows) + 1))


@pytest.mark.slow  # long (the default run's budget); `make test-slow`
def test_the_python_run_layer_writes_the_cli_folder_and_resumes_exactly(tmp_path, capsys):
    import rcnjax
    import rcnjax.train  # noqa: F401  (the CLI module no longer hides a function of the package)

    words = ["env=inverted_pendulum", "physics=mjx", "population=4", "eval_episodes=2", "episode_length=40",
             "chunk_length=20", "timesteps=600"]
    assert main([*words, "checkpoint_every=2", f"run_dir={tmp_path / 'cli'}"]) == 0
    config, launch = from_words(words)[0], rcnjax.Launch(checkpoint_every=2)
    generations = []
    stopped = rcnjax.run(config, tmp_path / "py", launch=launch,
                         on_generation=lambda rows, state: generations.append(rows),
                         should_stop=lambda: len(generations) >= 3)
    assert stopped.stopped and not (tmp_path / "py" / "summary.csv").exists()
    finished = rcnjax.resume(tmp_path / "py", launch=launch)
    assert not finished.stopped and finished.final_eval_return is not None
    names = lambda d: sorted(p.name for p in d.iterdir())
    assert names(tmp_path / "py") == names(tmp_path / "cli")
    strip = lambda d: [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS}
                       for r in csv.DictReader(open(d / "metrics.csv"))]
    assert strip(tmp_path / "py") == strip(tmp_path / "cli")
    assert (tmp_path / "py" / "summary.csv").read_text() == (tmp_path / "cli" / "summary.csv").read_text()


def test_a_population_that_cannot_split_over_the_devices_is_refused(tmp_path, capsys):
    args = ["env=inverted_pendulum", "physics=mjx", "population=6", "devices=2", f"run_dir={tmp_path / 'run'}"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "population=6 does not split into 2 equal shares of whole antithetic pairs" in err
    assert "multiple of 4" in err and "Traceback" not in err


def test_dist_settings_must_come_together():
    with pytest.raises(ConfigError, match="give dist.num_processes=N and dist.process_id=I too"):
        from_words(["dist.coordinator=127.0.0.1:1234"])[0]
    with pytest.raises(ConfigError, match="dist.process_id=2 is not valid: it must be from 0 to"):
        from_words(["dist.coordinator=127.0.0.1:1234", "dist.num_processes=2", "dist.process_id=2"])[0]


def test_eta_follows_recent_generations_not_a_pause_long_ago():
    eta = Eta(total=1000)
    assert eta.update(100, 10.0) == pytest.approx(90.0)  # one generation: the run's average, 10 steps/s
    eta.update(200, 20.0)
    eta.update(300, 1000.0)  # a generation that took 980 s (the process was stopped)
    for step in range(4, 8):  # then 100 steps per 10 s again
        left = eta.update(100 * step, 1000.0 + 10.0 * (step - 3))
    assert 30.0 < left < 45.0  # 300 steps left at 10 steps/s (30 s); the average rate would say 430 s


def test_the_eta_counts_each_generation_for_the_time_it_took():
    """A run of short generations (0.2 s, each tenth 0.45 s: it saved a checkpoint), as Walker2d-v4's alive-shift
    cells run: the ETA is the time left at the rate over those generations' time, to within 3% of the end, where the
    mean of their rates smoothed over ten generations put it up to 21% off."""
    rng = np.random.default_rng(0)
    seconds = 0.2 * rng.lognormal(0.0, 0.2, 30_000) + 0.25 * (np.arange(30_000) % 10 == 0)
    walls, total = np.cumsum(seconds), 126 * 30_000
    eta, ends = Eta(total), []
    for g, wall in enumerate(walls):
        predicted = wall + eta.update(126 * (g + 1), wall)
        if g > 1500:
            ends.append(predicted)
    assert max(abs(e / walls[-1] - 1) for e in ends) < 0.03


@pytest.mark.parametrize("recorded", ["hopper_10m_shift0", "hopper_10m_shift1"])
def test_the_eta_of_a_recorded_run_never_swings(recorded):
    """Replays a 10M-timestep hopper run's generations (timesteps, wall seconds); its rate climbs 3x as episodes
    lengthen. Past its first 5%, the predicted end moves by at most 15% between generations, where the median of
    ten generations' rates swung it by up to 35% (and 5x between progress lines a user read)."""
    rows = list(csv.DictReader(open(REPO / "experiments" / "defaults" / f"{recorded}.metrics.csv")))
    total, end = int(rows[-1]["timesteps"]), float(rows[-1]["wall_seconds"])
    eta, ends = Eta(total), []
    for r in rows:
        wall = float(r["wall_seconds"])
        predicted = wall + eta.update(int(r["timesteps"]), wall)
        if wall > 0.05 * end:
            ends.append(predicted)
    assert max(max(a, b) / min(a, b) for a, b in zip(ends, ends[1:])) < 1.15
    assert ends[-1] == pytest.approx(end, rel=0.02)


def test_a_resumed_run_counts_its_finished_trials_in_the_eta(tmp_path, monkeypatch, capsys):
    """A resumed run's rows come only from the trials still training; its ETA still counts the finished ones."""
    import rcnjax

    words = ["env=Hopper-v4", "physics=c", "population=4", "eval_episodes=1", "episode_length=40",
             "chunk_length=20", "trials=2", "timesteps=3000"]
    generations = []
    # Stopped once one trial has finished and the other has not.
    stopped = rcnjax.run(from_words(words)[0], tmp_path / "run",
                         on_generation=lambda rows, state: generations.append(rows),
                         should_stop=lambda: bool(generations) and len(generations[-1]) == 1)
    assert stopped.stopped and len(generations[-1]) == 1
    counted = []
    monkeypatch.setattr(Eta, "update", lambda self, timesteps, wall: counted.append(timesteps) or 0.0)
    assert main([f"resume={tmp_path / 'run'}"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    first = len(generations) + 1  # the resumed run's first generation
    reached = {}
    for r in rows:
        if int(r["generation"]) <= first:
            reached[r["trial"]] = min(int(r["timesteps"]), 3000)
    assert len(reached) == 2 and counted[0] == sum(reached.values())
    assert counted[-1] == 6000


@pytest.mark.parametrize("command", [["rcnjax.train", "--help"], ["rcnjax.eval", "--help"], ["rcnjax.plot", "--help"],
                                     ["rcnjax.plot", "rhythm", "--help"], ["rcnjax.plot", "sweep", "-h"]])
def test_every_entry_point_answers_help_fast_without_jax(command):
    module, *words = command
    code = (f"import sys, time; t = time.perf_counter(); from {module} import main; status = main({words!r}); "
            f"print(status, 'jax' in sys.modules, time.perf_counter() - t)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    status, jax_loaded, seconds = done.stdout.split()[-3:]
    assert (status, jax_loaded) == ("0", "False"), done.stdout + done.stderr
    assert float(seconds) < 1.0 and "usage: python -m " + module in done.stdout


@pytest.mark.parametrize("module", ["rcnjax.train", "rcnjax.eval", "rcnjax.plot"])
def test_help_read_only_in_part_is_not_an_error(module):
    """`--help | head -1`: the reader closes the pipe early; no BrokenPipeError traceback."""
    done = subprocess.run(f"{shlex.quote(sys.executable)} -m {module} --help | head -1", shell=True,
                          capture_output=True, text=True, timeout=60)
    assert done.stdout.startswith("usage: ") and done.stderr == "", done.stderr


def test_a_resume_of_a_missing_folder_says_so_before_jax_loads():
    code = ("import sys; from rcnjax.train import main; status = main(['resume=runs/does-not-exist']); "
            "print(status, 'jax' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.split()[-2:] == ["2", "False"]
    assert "resume='runs/does-not-exist' does not exist" in done.stderr and done.stderr.count("\n") == 1


def test_a_finished_run_resumed_says_it_is_at_its_budget(tmp_path, capsys):
    run_dir = tmp_path / "run"
    (run_dir).mkdir()
    config = from_words(["env=inverted_pendulum", "timesteps=1000"])[0]
    (run_dir / "config.json").write_text(json.dumps(config_lib.to_dict(config)))
    (run_dir / "summary.csv").write_text("generation\n1\n")  # what a finished run has
    assert main([f"resume={run_dir}"]) == 0
    out = capsys.readouterr().out
    assert "finished at its budget of timesteps=1,000; nothing to train" in out
    assert f"{sys.executable} -m rcnjax.train resume={run_dir} timesteps=2000" in out


def test_a_failed_simulation_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path):
    import jax

    from rcnjax import train

    def failing(*args, **kwargs):
        raise jax.errors.JaxRuntimeError("INTERNAL: rcnjax C physics: 1 simulation(s) failed; member 3: "
                                         "mj_stackAlloc: out of memory\n  max = 2280 (increase <size memory=\"...\"/>)")

    monkeypatch.setattr(train, "_train", failing)
    assert train.main(["env=Hopper-v4", f"run_dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rcnjax.train: error: MuJoCo: 1 simulation(s) failed; member 3: ")


def test_eval_says_a_failed_simulation_in_one_line(monkeypatch, capsys, tmp_path):
    import jax

    from rcnjax import eval as eval_cli

    def failing(*args, **kwargs):
        raise jax.errors.JaxRuntimeError("INTERNAL: rcnjax C physics: 1 simulation(s) failed; member 0: boom\n  more")

    (tmp_path / "config.json").write_text("{}")
    monkeypatch.setattr(eval_cli, "evaluate", failing)
    assert eval_cli.main([f"run={tmp_path}"]) == 2
    assert capsys.readouterr().err.strip() == "rcnjax.eval: error: MuJoCo: 1 simulation(s) failed; member 0: boom more"
