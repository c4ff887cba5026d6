"""The reproduction's manifest, runner and report (experiments/reproduce/)."""

import csv
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tarfile
import time

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments" / "reproduce"))
import claims  # noqa: E402
import figures  # noqa: E402
import load  # noqa: E402
import manifest  # noqa: E402
import report  # noqa: E402
import selection  # noqa: E402

from rcnjax.algos.es import WALL_CLOCK_COLUMNS  # noqa: E402
from rcnjax.trials import bootstrap_interval, median_trials_mean  # noqa: E402
from rcnjax.run_folder import RunFolder  # noqa: E402


def test_cells_are_named_and_ordered_by_value():
    cell = manifest.Cell("HalfCheetah-v4", "rcn-bias", "full")
    assert cell.name == "HalfCheetah-v4-rcn-bias"
    assert cell.overrides() == {"env": "HalfCheetah-v4", "es": "paper", "physics": "c", "trials": "10",
                                "timesteps": "10000000", "arch": "rcn", "use_bias": "true"}
    assert manifest.Cell("Humanoid-v4", "mlp", "quick").trials == 3
    assert manifest.Cell("Walker2d-v4", "mlp", "quick").trials == 5
    cells = manifest.cells()
    ablations = len(manifest.ABLATIONS)
    extra = ablations + 2 + 2  # the ablations, the alive-shift pair and the future work's tcn (two tasks each)
    assert len(cells) == 35 + extra and len({c.name for c in cells}) == 35 + extra
    assert [c.name for c in cells[-2:]] == ["HalfCheetah-v4-tcn", "Swimmer-v4-tcn"]
    assert {c.protocol for c in cells} == {"full"}  # the campaign's plan: everything at the full protocol
    # The ablations first, then the standard cells task by task, Swimmer-v4's before Walker2d-v4's.
    assert [c.name for c in cells[:ablations]] == [f"HalfCheetah-v4-{a}" for a in manifest.ABLATIONS]
    names = [c.name for c in cells[ablations:]]
    assert names.index("Swimmer-v4-lstm") < names.index("Walker2d-v4-mlp") < names.index("Hopper-v4-mlp")
    assert (names.index("Hopper-v4-lstm") < names.index("Walker2d-v4-rcn-alive-shift")
            < names.index("Walker2d-v4-mlp-alive-shift") < names.index("Humanoid-v4-mlp"))
    assert manifest.Cell("Walker2d-v4", "rcn-alive-shift", "full").overrides()["es.alive_shift"] == "1"
    assert manifest.Cell("HalfCheetah-v4", "rcn-paper-code", "full").overrides() == {
        "env": "HalfCheetah-v4", "es": "paper-code", "physics": "c", "trials": "10", "timesteps": "10000000",
        "arch": "rcn"}
    assert {c.protocol for c in manifest.cells("quick")} == {"quick"}


TINY = ["population=4", "episode_length=20", "trials=2", "timesteps=6000", "checkpoint_every=5"]


def _run(repo, runs, *extra, cells="Swimmer-v4-mlp", tiny=TINY):
    return subprocess.Popen([sys.executable, str(ROOT / "experiments/reproduce/run.py"), f"cells={cells}",
                             "protocol=quick", f"runs={runs}", f"repo={repo}", *tiny, *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            # Ctrl-C as in a terminal, even where this test runs in a background job (which
                            # ignores SIGINT, and a child started with SIGINT ignored never raises KeyboardInterrupt).
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _rows(cell):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in RunFolder(cell).raw_rows()]


def test_an_interrupted_cell_resumes_and_a_finished_one_is_skipped(tmp_path):
    done = tmp_path / "experiments/reproduce/cells/quick/Swimmer-v4-mlp"
    # Interrupted once its first checkpoint is written (Ctrl-C saves and exits), then run again.
    process = _run(tmp_path, tmp_path / "runs")
    checkpoints = tmp_path / "runs/quick/Swimmer-v4-mlp/checkpoints"
    deadline = time.time() + 240
    while not (checkpoints.is_dir() and any(checkpoints.iterdir())) and time.time() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    assert process.wait(120) != 0 and not (done / "summary.csv").exists()
    # Parked into the repository, then resumed on a "fresh machine" (another runs folder) from the archive alone.
    assert _run(tmp_path, tmp_path / "runs", "park=true").wait(60) == 0
    archive = tmp_path / "experiments/reproduce/parked/quick/Swimmer-v4-mlp.tar.gz"
    assert archive.is_file()
    shutil.rmtree(tmp_path / "runs")
    assert _run(tmp_path, tmp_path / "runs").wait(300) == 0
    assert not archive.exists()
    assert (done / "summary.csv").is_file() and json.loads((done / "config.json").read_text())["physics"] == "c"
    # Every generation once, in order, to the budget (that a resumed run equals an uninterrupted one row for row
    # is test_checkpoint's check of the same run layer).
    assert not (done / "metrics.csv").exists()  # kept compressed
    rows = _rows(done)
    for trial in ("0", "1"):
        ours = [r for r in rows if r["trial"] == trial]
        assert [int(r["generation"]) for r in ours] == list(range(1, len(ours) + 1))
        assert int(ours[-1]["timesteps"]) >= 6000
    # A finished cell is skipped.
    stamp = (done / "metrics.csv.gz").stat().st_mtime
    assert _run(tmp_path, tmp_path / "runs").wait(60) == 0
    assert (done / "metrics.csv.gz").stat().st_mtime == stamp


@pytest.mark.slow  # three cells trained
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two cores")
def test_two_jobs_train_two_cells_at_once_each_on_its_own_core(tmp_path):
    assert _run(tmp_path / "one", tmp_path / "runs-one").wait(300) == 0
    two = _run(tmp_path / "two", tmp_path / "runs-two", "jobs=2", cells="Swimmer-v4-mlp,Swimmer-v4-scn")
    assert two.wait(300) == 0
    cells = tmp_path / "two/experiments/reproduce/cells/quick"
    assert (cells / "Swimmer-v4-scn/summary.csv").is_file()
    # Pinned to one core, a cell trains exactly as it does on all of them.
    assert _rows(cells / "Swimmer-v4-mlp") == _rows(tmp_path / "one/experiments/reproduce/cells/quick/Swimmer-v4-mlp")


def _processes_naming(text: str) -> list[int]:
    pids = []
    for proc in pathlib.Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and text in (proc / "cmdline").read_bytes().decode(errors="replace"):
                pids.append(int(proc.name))
        except OSError:  # ended meanwhile
            pass
    return pids


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2 or not sys.platform.startswith("linux"),
                    reason="needs two cores and /proc")
def test_a_stopped_campaign_stops_every_running_cell_at_a_checkpoint(tmp_path):
    runs = tmp_path / "runs"
    # long enough that neither cell finishes while the other compiles, on a loaded machine too
    long = [w if not w.startswith("timesteps=") else "timesteps=600000" for w in TINY]
    process = _run(tmp_path, runs, "jobs=2", cells="Swimmer-v4-mlp,Swimmer-v4-scn", tiny=long)
    folders = [runs / "quick" / name / "checkpoints" for name in ("Swimmer-v4-mlp", "Swimmer-v4-scn")]
    deadline = time.time() + 240
    while not all(f.is_dir() and any(f.iterdir()) for f in folders) and time.time() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)  # as `kill` sends it: only the runner gets it, not its cells' processes
    assert process.wait(120) == 130
    assert _processes_naming(str(runs)) == []  # no cell trains on after the runner has gone
    for folder in folders:  # each stopped at a checkpoint of its last generation: nothing computed is lost
        last = max(int(row["generation"]) for row in _rows(folder.parent))
        assert max(int(step.name) for step in folder.iterdir()) == last
    assert not (tmp_path / "experiments/reproduce/cells/quick/Swimmer-v4-mlp/summary.csv").exists()


def test_more_jobs_than_cores_is_refused():
    done = subprocess.run([sys.executable, str(ROOT / "experiments/reproduce/run.py"), "jobs=999"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "jobs=999" in done.stderr and "Traceback" not in done.stderr


def test_median_trials_mean_and_its_interval():
    assert median_trials_mean(range(1, 11)) == 5.0  # (3 + 4 + 5 + 6 + 7) / 5
    assert median_trials_mean(range(1, 11), upper=True) == 6.0  # (4 + ... + 8) / 5
    assert median_trials_mean([0, 100, 1, 2, 3]) == median_trials_mean([0, 100, 1, 2, 3], upper=True) == 2.0
    assert bootstrap_interval([7.0] * 10) == (7.0, 7.0)
    low, high = bootstrap_interval(list(range(1, 11)))
    assert 1 <= low <= 5.0 <= high <= 10 and low < high


def test_moving_average_over_episodes():
    # Two generations, each 2 population episodes at their mean and 1 evaluation episode.
    blocks = [(2, 1.0, 1, 4.0), (2, 2.0, 1, 5.0)]
    assert load.moving_average(blocks, 3) == [2.0, 3.0]  # (1 + 1 + 4) / 3, then (2 + 2 + 5) / 3
    assert load.moving_average(blocks, 4) == [2.0, 3.25]  # the second adds gen 1's evaluation: 13 / 4
    assert load.moving_average([(2, 1.0, 0, 0.0)], 10) == [1.0]  # generations without an evaluation


def _fixture_cell(root, task, config, finals, protocol="full", distances=None):
    folder = root / protocol / f"{task}-{config}"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"env": task, "population": 2, "eval_episodes": 1,
                                                    "physics": "c", "timesteps": 1000}))
    with open(folder / "metrics.csv", "w", newline="") as f:
        columns = ["generation", "trial", "timesteps", "fitness_mean", "eval_return"]
        writer = csv.DictWriter(f, fieldnames=columns + ["eval_distance"] * (distances is not None))
        writer.writeheader()
        for trial, value in enumerate(finals):
            row = {"generation": 1, "trial": trial, "timesteps": 1000, "fitness_mean": value, "eval_return": value}
            writer.writerow(row if distances is None else {**row, "eval_distance": distances[trial]})
    (folder / "summary.csv").write_text("generation\n1\n")


def test_curves_reach_the_timestep_every_trial_reached():
    # trial 0 reaches 1000 timesteps in 2 generations, trial 1 in 4: the curve must still end at 1000
    cell = {"train": {0: [(500, 1.0), (1000, 3.0)], 1: [(250, 0.0), (500, 1.0), (750, 2.0), (1000, 5.0)]}}
    steps, centre, q25, q75 = figures.curve(cell, "train", points=5)
    np.testing.assert_allclose(steps, [0, 250, 500, 750, 1000])
    np.testing.assert_allclose(centre, [0.0, 0.0, 1.0, 2.0, 3.0])  # of 2 trials the lower is the median one
    assert q25[-1] == 3.5 and q75[-1] == 4.5


def test_report_marks_claims_from_given_numbers(tmp_path):
    values = {"mlp": 100, "scn": 120, "rnn": 150, "rcn": 140, "rcn-bias": 90, "gru": 160, "lstm": 50}
    for config, value in values.items():
        _fixture_cell(tmp_path, "HalfCheetah-v4", config, [value] * 4)
    cells = load.load_cells(tmp_path)
    text = report.report({"full": cells})
    status = {v["claim"]: v["status"] for v in claims.judge({"full": {k: load.final(c, "train")
                                                                      for k, c in cells.items()}})}
    assert status[claims.CLAIMS[0]].startswith("holds where run")  # rnn 150 >= mlp 100, scn 120
    assert status[claims.CLAIMS[1]].startswith("fails")  # rcn 140 < rnn 150
    assert status[claims.CLAIMS[2]].startswith("holds")  # scn 120 > mlp 100
    assert status[claims.CLAIMS[3]].startswith("holds")  # bias 90 below rcn and both baselines
    assert status[claims.CLAIMS[4]].startswith("fails")  # gru 160 > rnn 150
    assert "| Swimmer-v4 | mlp | not yet run |" in text and "| HalfCheetah-v4 | rcn | full (4 trials) | c |" in text
    assert "  - HalfCheetah-v4: fails, P = 0.00 (rcn 140 [140, 140], rnn 150 [150, 150])" in text
    assert claims.judge({})[0]["status"] == "not yet run"


def test_a_verdict_is_the_bootstrap_probability_of_its_order():
    """Overlapping trials leave an order undecided; trials apart decide it; the probability is reproducible."""
    def result(last):
        return {"value": median_trials_mean(last), "low": min(last), "high": max(last), "last": last}

    apart = {("Swimmer-v4", "scn"): result([300, 301, 302, 303]), ("Swimmer-v4", "mlp"): result([200, 201, 202, 203])}
    close = {("Swimmer-v4", "scn"): result([100, 200, 300, 400]), ("Swimmer-v4", "mlp"): result([150, 250, 350, 450])}
    (holds,) = [v for v in claims.judge({"full": apart}) if v["claim"] == claims.CLAIMS[2]]
    (undecided,) = [v for v in claims.judge({"full": close}) if v["claim"] == claims.CLAIMS[2]]
    assert holds["tasks"][0][:3] == ("Swimmer-v4", "holds", 1.0)
    task, verdict, probability, _ = undecided["tasks"][0]
    assert verdict == "undecided" and claims.FAILS < probability < 0.5 and undecided["status"].startswith("undecided")
    assert claims.judge({"full": close}) == claims.judge({"full": close})


def test_the_table_gives_the_range_of_the_trials_last_forward_distances(tmp_path):
    _fixture_cell(tmp_path, "Walker2d-v4", "mlp", [1000, 990, 1010], distances=[-0.04, 2.43, 0.5])
    _fixture_cell(tmp_path, "Walker2d-v4", "scn", [900, 910])  # written before metrics.csv had eval_distance
    text = report.report({"full": load.load_cells(tmp_path)})
    assert "| 995 [990, 1010] | 995 [990, 1010] | 0.0 to 2.4 | 1000 | 990 |" in text  # -0.04 m written 0.0
    assert "| 900 [900, 910] | 900 [900, 910] | - | 905 | 930 |" in text


def test_a_cell_that_shifts_its_fitness_is_read_as_raw_returns(tmp_path):
    folder = tmp_path / "full" / "Walker2d-v4-rcn-alive-shift"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"env": "Walker2d-v4", "population": 20, "eval_episodes": 1,
                                                    "es": {"name": "paper", "alive_shift": 1.0}}))
    (folder / "summary.csv").write_text("generation\n1\n")
    (folder / "metrics.csv").write_text("generation,trial,timesteps,fitness_mean,episode_length_mean,eval_return\n"
                                        "1,0,126,-8.5,6.0,-2.5\n")  # members' raw return: -8.5 + 6 steps x 1
    cell = load.read_cell(folder)
    assert cell["train"][0] == [(126, (20 * -2.5 + 1 * -2.5) / 21)] and cell["fitness"][0] == [(126, -2.5, 1)]


def test_the_alive_shift_answer_stands_beside_the_es_paper_cell_of_its_architecture(tmp_path):
    _fixture_cell(tmp_path, "Walker2d-v4", "rcn", [900, 1000, 1100], distances=[0.4, 1.5, 4.0])
    _fixture_cell(tmp_path, "Walker2d-v4", "rcn-alive-shift", [-2, -1, 1], distances=[-0.07, -0.06, 0.2])
    folder = tmp_path / "full" / "Walker2d-v4-rcn-alive-shift"
    rows = RunFolder(folder).raw_rows()
    with open(folder / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[*rows[0], "eval_length"])
        writer.writeheader()
        writer.writerows({**r, "eval_length": str(6 + 3 * int(r["trial"]))} for r in rows)
    text = report.report({"full": load.load_cells(tmp_path)})
    top = text[:text.index("## Method")]
    assert ("- **Can the paper's ES walk once standing no longer pays?** (`es.alive_shift=1`, beside the protocol, "
            "section \"Can the paper's ES walk?\"): Walker2d-v4-rcn-alive-shift eval -2 [-2, 1], its trials' last "
            "evaluations -0.07 to 0.20 m forward in 6 to 12 steps, 0 of 3 past 1 m (es=paper's Walker2d-v4-rcn: "
            "0.40 to 4.00 m, 2 of 3 past 1 m).") in top
    assert ("| Walker2d-v4-rcn-alive-shift | full | -2 [-2, 1] | -2 [-2, 1] | -0.07 to 0.20 | 6 to 12 | 0 of 3 | "
            "950 [900, 1100] | 0.40 to 4.00 | - |") in text
    assert "| Walker2d-v4-mlp-alive-shift | not yet run |" in text


def test_claims_compare_cells_at_one_protocol_only():
    def result(value):
        return {"value": value, "low": value - 5, "high": value + 5, "last": [value] * 3}

    full = {("Swimmer-v4", "rnn"): result(300), ("Swimmer-v4", "mlp"): result(350),
            ("HalfCheetah-v4", "rnn"): result(10), ("HalfCheetah-v4", "mlp"): result(20),
            ("HalfCheetah-v4", "scn"): result(30)}
    quick = {("Swimmer-v4", "scn"): result(100),  # Swimmer's rnn 300 < mlp 350 at full, but its scn is quick
             ("Walker2d-v4", "rnn"): result(90), ("Walker2d-v4", "mlp"): result(80),
             ("Walker2d-v4", "scn"): result(70),
             ("HalfCheetah-v4", "rnn"): result(90), ("HalfCheetah-v4", "mlp"): result(80),
             ("HalfCheetah-v4", "scn"): result(70)}
    at_full, at_quick = [v for v in claims.judge({"full": full, "quick": quick}) if v["claim"] == claims.CLAIMS[0]]
    assert (at_full["protocol"], at_quick["protocol"]) == ("full", "quick")
    assert at_full["status"].startswith("fails") and at_quick["status"].startswith("holds")
    assert at_full["missing"] == ["Swimmer-v4", "Walker2d-v4", "Hopper-v4", "Humanoid-v4"]
    assert at_full["tasks"] == [("HalfCheetah-v4", "fails", 0.0, "rnn 10 [5, 15], mlp 20 [15, 25], scn 30 [25, 35]")]
    assert [t[:3] for t in at_quick["tasks"]] == [("HalfCheetah-v4", "holds", 1.0), ("Walker2d-v4", "holds", 1.0)]


def test_report_judges_at_quick_a_task_whose_full_cells_are_incomplete(tmp_path):
    _fixture_cell(tmp_path, "Swimmer-v4", "mlp", [350] * 2)
    for config, value in {"mlp": 30, "scn": 20, "rnn": 40}.items():
        _fixture_cell(tmp_path, "Swimmer-v4", config, [value] * 2, protocol="quick")
    cells = load.load_cells(tmp_path)
    assert cells[("Swimmer-v4", "mlp")]["protocol"] == "full"  # the figures draw the full one
    text = report.report({p: load.load_cells(tmp_path, p) for p in manifest.PROTOCOLS})
    assert "- **RNN-32 matches or beats both baselines (MLP-64, SCN-16) on every task** (protocol=quick)" in text
    assert "  - Swimmer-v4: holds, P = 1.00 (rnn 40 [40, 40], mlp 30 [30, 30], scn 20 [20, 20])" in text
    assert "| Swimmer-v4 | mlp | full (2 trials) |" in text and "| Swimmer-v4 | mlp | quick (2 trials) |" in text


def test_remaining_cells_are_estimated_from_full_cells_rates(tmp_path):
    _fixture_cell(tmp_path, "HalfCheetah-v4", "rnn", [1.0, 2.0])
    _fixture_cell(tmp_path, "Swimmer-v4", "rnn", [1.0, 2.0])
    _fixture_cell(tmp_path, "Swimmer-v4", "rnn", [1.0, 2.0], protocol="quick")
    _fixture_cell(tmp_path, "Hopper-v4", "mlp", [1.0, 2.0], protocol="quick")
    by_protocol = {p: load.load_cells(tmp_path, p) for p in manifest.PROTOCOLS}
    by_protocol["full"][("HalfCheetah-v4", "rnn")]["rate"] = 10_000.0  # env steps/s
    by_protocol["full"][("Swimmer-v4", "rnn")]["rate"] = 8_000.0
    by_protocol["quick"][("Swimmer-v4", "rnn")]["rate"] = 10_000.0  # the full cell ran at 0.8x its quick one
    by_protocol["quick"][("Hopper-v4", "mlp")]["rate"] = 5_000.0
    rows = {row["cell"]: row for row in report.remaining(by_protocol)}
    assert "HalfCheetah-v4-rnn" not in rows  # finished at the full protocol
    assert rows["HalfCheetah-v4-gru"]["hours"] == pytest.approx(1e8 / 10_000 / 3600)  # the task's full cells
    assert rows["Hopper-v4-mlp"]["rate"] == pytest.approx(5_000 * 0.8)  # its quick rate, as fast as full cells run
    assert rows["Hopper-v4-scn"]["rate"] == pytest.approx(5_000 * 0.8)  # its task's quick cells
    scale = report.C_BOUND["Walker2d-v4"] / report.C_BOUND["HalfCheetah-v4"]
    assert rows["Walker2d-v4-rnn"]["rate"] == pytest.approx(10_000 * scale)  # HalfCheetah-v4's, scaled
    walk = sum(len(tasks) for _, tasks in manifest.WALK.values())
    assert len(rows) == 33 + len(manifest.ABLATIONS) + walk and "Walker2d-v4-rcn-alive-shift" in rows
    assert "## What remains" in report.report(by_protocol)
    assert all(row["hours"] is None for row in report.remaining({}))  # nothing measured: no estimate


def test_a_parked_cell_is_estimated_from_its_own_rate_and_what_it_has_left(tmp_path):
    run_dir = tmp_path / "Walker2d-v4-mlp"
    run_dir.mkdir()
    with open(run_dir / "metrics.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["generation", "trial", "timesteps", "steps_per_second"])
        writer.writerows([[1, 0, 1_000_000, 4_000.0], [1, 1, 2_000_000, 4_000.0],
                          [2, 0, 2_000_000, 5_000.0], [2, 1, 3_000_000, 5_000.0], [3, 0, 3_000_000, 6_000.0]])
    with tarfile.open(tmp_path / "Walker2d-v4-mlp.tar.gz", "w:gz") as archive:
        archive.add(run_dir / "metrics.csv", arcname="metrics.csv")
    parked = load.parked_progress(tmp_path)
    assert parked == {"Walker2d-v4-mlp": {"rate": 5_000.0, "done": 6_000_000}}  # median rate; each trial's newest
    rows = {row["cell"]: row for row in report.remaining({}, parked)}
    assert rows["Walker2d-v4-mlp"]["hours"] == pytest.approx((1e8 - 6e6) / 5_000 / 3600)
    assert "parked at full, 6% run" in rows["Walker2d-v4-mlp"]["source"]
    assert rows["Walker2d-v4-scn"]["hours"] is None  # not parked, nothing else measured


def test_ours_against_the_paper_is_a_ratio_whose_interval_decides():
    def result(value, low, high):
        return {"value": value, "low": low, "high": high}

    rows = {row["cell"]: row for row in claims.agreements({
        ("HalfCheetah-v4", "rcn"): result(600, 500, 1200),  # paper 2230: wholly below 0.8
        ("HalfCheetah-v4", "mlp"): result(1700, 1100, 2400),  # paper 1270: the reading inside a wide interval
        ("HalfCheetah-v4", "lstm"): result(900, 400, 1000),  # paper 290: wholly above 1.25
        ("Humanoid-v4", "mlp"): result(450, 420, 480),  # paper 450: inside the band
        ("Swimmer-v4", "scn"): result(340, 338, 342),  # paper 360: 0.94, inside
        ("Hopper-v4", "mlp"): result(1, 1, 1)})}  # no reading: not compared
    assert {c: r["verdict"] for c, r in rows.items()} == {
        "HalfCheetah-v4-rcn": "ours lower", "HalfCheetah-v4-mlp": "undecided", "HalfCheetah-v4-lstm": "ours higher",
        "Humanoid-v4-mlp": "agrees", "Swimmer-v4-scn": "agrees"}
    mlp = rows["HalfCheetah-v4-mlp"]
    assert mlp["ratio"] == pytest.approx(1700 / 1270)
    assert (mlp["low"], mlp["high"]) == (pytest.approx(1100 / (1270 * 1.03)), pytest.approx(2400 / (1270 * 0.97)))


def test_the_original_train_quantity_averages_every_trial_not_the_median_ones(tmp_path):
    _fixture_cell(tmp_path, "HalfCheetah-v4", "rcn", [100, 100, 100, 1000])
    cell = load.load_cells(tmp_path)[("HalfCheetah-v4", "rcn")]
    assert load.final(cell, "train")["value"] == 100  # the paper's statistic: the 2 median of 4 trials
    assert load.original_final(cell) == (pytest.approx(325), 1000)  # the original's: the mean of all 4


def test_ablations_stand_beside_their_standard_cell_and_the_paper(tmp_path):
    for config, value in {"rnn": 1800, "rcn": 650, "lstm": 2300, "rcn-paper-code": 3000, "rnn-paper-code": 2000,
                          "lstm-original": 290}.items():
        _fixture_cell(tmp_path, "HalfCheetah-v4", config, [value] * 4)
    _fixture_cell(tmp_path, "Swimmer-v4", "tcn", [300] * 2, protocol="quick")
    _fixture_cell(tmp_path, "HalfCheetah-v4", "tcn", [100] * 2, protocol="quick")
    _fixture_cell(tmp_path, "Swimmer-v4", "rcn", [280] * 2, protocol="quick")
    text = report.report({p: load.load_cells(tmp_path, p) for p in manifest.PROTOCOLS})
    assert ("| HalfCheetah-v4-lstm-original | gates=original (tanh gates, sigmoid candidate) | 290 [290, 290] | "
            "290 [290, 290] | 290 | 2300 [2300, 2300] | 2300 [2300, 2300] | 2300 | 290 |") in text
    assert "  - rcn-paper-code 3000 [3000, 3000] > rnn-paper-code 2000 [2000, 2000]: holds, P = 1.00" in text
    assert "  - lstm-original 290 [290, 290] against the paper's 290: agrees, 1.00 [0.97, 1.03]" in text
    assert "| HalfCheetah-v4-gru-original | gates=original (tanh gates) | not yet run |" in text
    assert "| Swimmer-v4 | quick | tcn | 300 [300, 300] | 300 [300, 300] |" in text
    assert "| Swimmer-v4 | quick | rnn | not yet run | |" in text
    # No quick rcn on HalfCheetah-v4: its full cell stands in, cut at the quick cell's timesteps.
    assert "| HalfCheetah-v4 | full, its first 1,000 timesteps | rcn | 650 [650, 650] | 650 [650, 650] |" in text


def test_the_original_train_quantity_reads_every_trial_at_the_same_timesteps():
    # trial 1's episodes ended early, so it passed 10M later in its generations than trial 0 did
    cell = {"train": {0: [(9_000_000, 100.0), (10_001_000, 200.0)],
                      1: [(9_500_000, 300.0), (9_999_000, 500.0), (10_004_000, 700.0)]}}
    assert load.original_final(cell) == (pytest.approx((200 + 500) / 2), 10_001_000)


def test_the_report_opens_with_its_conclusions_from_the_cells(tmp_path):
    values = {"mlp": [1270] * 4, "scn": [1050] * 4, "rnn": [2110] * 4, "rcn": [600] * 3 + [2300],
              "gru": [2000] * 4, "lstm": [2500] * 4, "gru-original": [700] * 4, "rcn-persist": [650] * 4}
    for config, last in values.items():
        _fixture_cell(tmp_path, "HalfCheetah-v4", config, last)
    text = report.report({p: load.load_cells(tmp_path, p) for p in manifest.PROTOCOLS})
    sections = [line for line in text.splitlines() if line.startswith("## ")]
    assert sections[0] == "## Conclusions" and sections[1] == "## Method"
    top = text[:text.index("## Method")]
    assert "- **Reproduced** (3): HalfCheetah-v4-mlp 1.00 [0.97, 1.03]; HalfCheetah-v4-rnn" in top
    assert "- **Not reproduced, ours lower** (0): none." in top
    assert "ours higher** (2): HalfCheetah-v4-gru 2.86 [2.77, 2.95]; HalfCheetah-v4-lstm 8.62" in top
    assert "uncertain to say** (1; the trials spread too widely): HalfCheetah-v4-rcn 0.27 [0.26, 1.06]." in top
    assert "  - RCN-32 consistently beats RNN-32: fails where run" in top
    assert ("GRU-32 from 2.86x the paper's 700 with sigmoid gates to 1.00 [0.97, 1.03] with the original's tanh "
            "gates (agrees; 100% of the gap closed") in top
    assert "the highest, rcn-persist, reaches 650 [650, 650], 0.29 [0.28, 0.30] of the paper (ours lower)" in top
    assert "per RCN cell: rcn 1 of 4, rcn-persist 0 of 4. For the rcn cell, the best of 4 runs reaches it" in top
    assert "- **Open**: 31 cells are not yet run at full" in top and "Walker2d-v4-rcn-alive-shift" in top


def test_run_selection_probabilities():
    last = [450, 460, 526, 625, 625, 645, 809, 1469, 1532, 2453]  # HalfCheetah-v4's RCN-32, one trial above 2230
    p = selection.reach_probabilities(last, 2230, "HalfCheetah-v4-rcn")
    assert p["best"] == pytest.approx(1 - 0.9 ** 10, abs=0.01)  # the best of 10 draws is that trial
    assert p["paper"] == 0 and 0 < p["best half"] < 0.05
    assert selection.probability_text(p["paper"]) == "< 1e-05"
    stats = selection.statistics(last)
    assert stats["best trial"] == 2453 and stats["top 3"] == pytest.approx((1469 + 1532 + 2453) / 3)
    assert stats["median trials (the paper's)"] == median_trials_mean(last) and stats["mean"] == np.mean(last)


def test_the_other_five_of_ten_is_shown_beside_and_where_it_changes_a_verdict(tmp_path, monkeypatch):
    _fixture_cell(tmp_path, "Swimmer-v4", "scn", [100] * 5 + [400] * 5)
    _fixture_cell(tmp_path, "Swimmer-v4", "mlp", [250] * 10)
    by_protocol = {"full": load.load_cells(tmp_path)}
    finals = {"full": {k: load.final(c, "train") for k, c in by_protocol["full"].items()}}
    section = "\n".join(report.statistic_lines(by_protocol, finals))
    assert "| Swimmer-v4-scn | 220 [" in section and "] | 280 [" in section  # 3rd-7th: 100 x 3 + 400 x 2
    assert "\n- none\n" in section  # both undecided (SCN > MLP), so no verdict changed

    def judged(cells, upper=False):  # as if the order held under the upper middle alone
        outcome = ("holds", 0.97) if upper else ("undecided", 0.6)
        return [{"claim": claims.CLAIMS[2], "protocol": "full", "tasks": [("Swimmer-v4", *outcome, "")]}]

    monkeypatch.setattr(report, "judge", judged)
    section = "\n".join(report.statistic_lines(by_protocol, finals))
    assert ("- SCN-16 improves on MLP-64 (protocol=full), Swimmer-v4: undecided (P = 0.60) with the lower middle, "
            "holds (P = 0.97) with the upper") in section


def test_figures_keep_the_protocols_apart(tmp_path):
    _fixture_cell(tmp_path, "Swimmer-v4", "mlp", [350] * 2)
    _fixture_cell(tmp_path, "Swimmer-v4", "mlp", [200] * 2, protocol="quick")
    written = figures.draw_all({p: load.load_cells(tmp_path, p) for p in manifest.PROTOCOLS}, claims.PAPER,
                               tmp_path)
    names = sorted(path.name for path in written)
    assert "figure3_train.png" in names and "figure3_train_quick.png" in names and len(names) == 12
    assert all(path.stat().st_size > 10_000 for path in written)


def test_a_kept_cell_is_compressed_and_reads_the_same(tmp_path):
    _fixture_cell(tmp_path, "Swimmer-v4", "mlp", [350, 340])
    run = RunFolder(tmp_path / "full" / "Swimmer-v4-mlp")
    run.export(tmp_path / "kept")
    kept = RunFolder(tmp_path / "kept")
    assert not (tmp_path / "kept" / "metrics.csv").exists() and kept.compressed_metrics_file.is_file()
    assert kept.raw_rows() == run.raw_rows() and kept.has_metrics() and kept.finished
    again = tmp_path / "again"
    run.export(again)  # the same rows give the same bytes (no time or name in the archive)
    assert (again / "metrics.csv.gz").read_bytes() == kept.compressed_metrics_file.read_bytes()


def test_a_cell_with_a_file_over_the_limit_is_left_uncommitted(tmp_path, capsys, monkeypatch):
    import run

    for who in ("AUTHOR", "COMMITTER"):  # a machine without a git identity commits too
        monkeypatch.setenv(f"GIT_{who}_NAME", "test")
        monkeypatch.setenv(f"GIT_{who}_EMAIL", "test@example.com")
    repo = tmp_path / "repo"
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run(["git", "-C", str(repo), "commit", "-q", "--allow-empty", "-m", "start"], check=True)
    small, big = manifest.Cell("Swimmer-v4", "mlp", "full"), manifest.Cell("Swimmer-v4", "rnn", "full")
    for cell, size in ((small, 100), (big, run.COMMIT_LIMIT + 1)):
        folder = run.result_dir(cell, repo)
        folder.mkdir(parents=True)
        (folder / "summary.csv").write_text("generation\n1\n")
        (folder / "metrics.csv.gz").write_bytes(b"x" * size)
    assert not run.commit(big, repo)
    assert "Swimmer-v4-rnn (full): not committed: experiments/reproduce/cells/full/Swimmer-v4-rnn/metrics.csv.gz is" \
        in capsys.readouterr().out
    assert run.commit(small, repo)
    committed = subprocess.run(["git", "-C", str(repo), "ls-files"], capture_output=True, text=True).stdout.split()
    assert sorted(committed) == ["experiments/reproduce/cells/full/Swimmer-v4-mlp/metrics.csv.gz",
                                 "experiments/reproduce/cells/full/Swimmer-v4-mlp/summary.csv"]


def test_a_kept_cell_of_many_generations_is_coarsened_with_its_final_values_exact(tmp_path):
    import kept

    rng, run_dir = np.random.default_rng(0), tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps({"env": "Walker2d-v4", "population": 20, "eval_episodes": 1,
                                                     "physics": "c", "timesteps": 10_000}))
    (run_dir / "summary.csv").write_text("generation\n1\n")
    columns = ["generation", "trial", "timesteps", "fitness_mean", "fitness_max", "eval_return", "generation_timesteps",
               "eval_distance"]
    with open(run_dir / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for trial, generations in enumerate((3000, 2600, 900)):  # the third needs no merging
            steps = np.diff(np.linspace(0, 10_000, generations + 1).astype(int))  # each trial ends at the budget
            for g in range(generations):
                writer.writerow({"generation": g + 1, "trial": trial, "timesteps": int(steps[:g + 1].sum()),
                                 "fitness_mean": f"{rng.normal(g / 100, 1):.5f}", "fitness_max": f"{g / 10:.5f}",
                                 "eval_return": f"{rng.normal(g / 50, 1):.5f}", "generation_timesteps": int(steps[g]),
                                 "eval_distance": f"{g / 1000:.3f}"})
    raw, coarse = tmp_path / "raw" / "Walker2d-v4-mlp", tmp_path / "full" / "Walker2d-v4-mlp"
    RunFolder(run_dir).export(raw)
    RunFolder(run_dir).export(coarse)
    assert kept.coarsen_kept(coarse) and not kept.coarsen_kept(coarse)  # once: then it is within the limit
    assert not kept.coarsen_kept(raw.parent / "none")  # no rows
    rows, every = RunFolder(coarse).raw_rows(), RunFolder(raw).raw_rows()
    per_trial = lambda rs, t: [r for r in rs if r["trial"] == str(t)]
    assert [len(per_trial(rows, t)) for t in range(3)] == [1600, 1400, 900]  # 2800 and 2400 merged in twos
    for t in range(3):
        ours, theirs = per_trial(rows, t), per_trial(every, t)
        assert [{k: v for k, v in r.items() if k != "generations"} for r in ours[-kept.RAW_TAIL:]] == \
            theirs[-kept.RAW_TAIL:]
        assert sum(int(r["generations"]) for r in ours) == len(theirs)
        assert sum(int(r["generation_timesteps"]) for r in ours) == sum(int(r["generation_timesteps"]) for r in theirs)
        assert max(float(r["fitness_max"]) for r in ours) == max(float(r["fitness_max"]) for r in theirs)
    a, b = load.read_cell(raw), load.read_cell(coarse)
    for quantity in ("train", "eval"):
        assert load.final(a, quantity) == load.final(b, quantity)
    assert a["distance"] == b["distance"] and load.original_final(a) == load.original_final(b)
    # Mid-run, the train quantity is the moving average over the same window of episodes to within a block's cut
    # (a block counted as one generation would average twice the window: up to 0.6 off here).
    exact = dict(a["train"][0])
    assert max(abs(x - exact[t]) for t, x in b["train"][0]) < 0.05
    # The run-selection window (the last 10 generations' members here) spans 5 blocks of 2 where a block ends at
    # the mark: the same mean (10 blocks, 20 generations, if a block counted as one).
    mark = int(per_trial(rows, 0)[500]["timesteps"])
    assert int(per_trial(rows, 0)[500]["generations"]) == 2
    ours, theirs = load.members_at(b, mark), load.members_at(a, mark)
    assert ours[0] == pytest.approx(theirs[0], abs=1e-5) and ours[2] == theirs[2]
    assert (coarse / "metrics.csv.gz").stat().st_size < (raw / "metrics.csv.gz").stat().st_size
    said = report.merged_text({"full": {("Walker2d-v4", "mlp"): b}}) + report.merged_text({"full": {"raw": a}})
    assert said[0].startswith("**Rows merged**: Walker2d-v4-mlp (full) ran more than 2,000") and len(said) == 2


def test_a_kept_cell_keeps_a_subset_of_its_summary_rows_with_the_last(tmp_path):
    import kept

    _fixture_cell(tmp_path, "Walker2d-v4", "mlp", [1.0])
    folder = tmp_path / "full" / "Walker2d-v4-mlp"
    rows = [{"generation": str(g), "trials": "1", "eval_return_mean": str(g / 7)} for g in range(1, 2501)]
    RunFolder(folder).write_summary(rows, tuple(rows[0]))
    assert kept.coarsen_kept(folder)
    thinned = RunFolder(folder).summary()
    assert len(thinned) == kept.ROWS_PER_TRIAL and thinned[0] == rows[0] and thinned[-1] == rows[-1]
    assert all(r in rows for r in thinned)
    assert not kept.coarsen_kept(folder)


def _generation_rows(trial, generations, first=1, seed=0):
    rng = np.random.default_rng(seed)
    return [{"generation": str(g), "trial": str(trial), "timesteps": str(10 * g), "fitness_mean": f"{rng.normal():.5f}",
             "fitness_max": "1.0", "eval_return": f"{rng.normal():.5f}", "generation_timesteps": "10"}
            for g in range(first, first + generations)]


def test_merged_rows_merge_again_by_the_generations_they_hold():
    import kept

    every = _generation_rows(0, 6000)
    once = kept.coarsen(every[:3000])  # a parked run's rows, then 3,000 more generations after its resume
    twice = kept.coarsen(once + [{**r, "generations": ""} for r in every[3000:]])
    assert len(twice) <= kept.ROWS_PER_TRIAL and twice[-kept.RAW_TAIL:] == [{**r, "generations": "1"}
                                                                               for r in every[-kept.RAW_TAIL:]]
    assert sum(int(r["generations"]) for r in twice) == 6000
    for name in ("fitness_mean", "eval_return"):  # a block's mean over its generations, however it was merged
        weighed = sum(float(r[name]) * int(r["generations"]) for r in twice)
        assert weighed == pytest.approx(sum(float(r[name]) for r in every), abs=0.05)
    finished = kept.coarsen(_generation_rows(1, 3000))  # a trial that finished before the park keeps its rows
    mixed = kept.coarsen(finished + once + every[3000:])
    assert [r for r in mixed if r["trial"] == "1"] == finished


def test_a_parked_run_of_many_generations_keeps_them_merged_and_resumes_with_them(tmp_path):
    import run

    cell = manifest.Cell("Walker2d-v4", "mlp", "quick")
    run_dir = tmp_path / "runs" / "quick" / cell.name
    (run_dir / "checkpoints" / "3000").mkdir(parents=True)
    (run_dir / "checkpoints" / "3000" / "state").write_text("saved")
    (run_dir / "config.json").write_text(json.dumps({"env": "Walker2d-v4"}))
    every = _generation_rows(0, 3000)
    with open(run_dir / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(every[0]))
        writer.writeheader()
        writer.writerows(every)
    assert run.park(cell, tmp_path / "runs", tmp_path)
    assert run.parked(cell, tmp_path).stat().st_size < 100_000  # 3,000 rows merged to 2,000
    shutil.rmtree(tmp_path / "runs")
    run.unpark(cell, tmp_path / "runs", tmp_path)
    folder = RunFolder(run_dir)
    assert (run_dir / "checkpoints" / "3000" / "state").read_text() == "saved"
    rows = folder.raw_rows()
    assert len(rows) == 1600 and sum(int(r["generations"]) for r in rows) == 3000  # 2,800 merged in twos
    # The resumed run keeps the merged rows with their counts and appends its own, one generation each.
    columns = tuple(every[0])
    kept_rows = folder.kept_rows([3000], columns)
    assert kept_rows == [{k: r[k] for k in (*columns, "generations")} for r in rows]
    writer = folder.open_metrics(columns, kept_rows)
    writer.write(_generation_rows(0, 1, first=3001))
    writer.close()
    again = folder.raw_rows()
    assert again[:-1] == rows and again[-1]["generation"] == "3001" and again[-1]["generations"] == ""


def test_the_report_names_the_cells_that_keep_policies(tmp_path):
    _fixture_cell(tmp_path, "Swimmer-v4", "mlp", [350, 340])
    _fixture_cell(tmp_path, "Swimmer-v4", "rcn", [360, 330])
    (tmp_path / "full" / "Swimmer-v4-rcn" / "best" / "7").mkdir(parents=True)
    text = report.policies_text({"full": load.load_cells(tmp_path, "full")})
    assert "Swimmer-v4-rcn (full)" in text and "Swimmer-v4-mlp" not in text


def test_the_authors_code_is_read_at_each_mark_over_its_last_episodes(tmp_path):
    import gzip

    rows = tmp_path / "trials.csv.gz"
    with gzip.open(rows, "wt", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["stream", "trial", "timesteps", "episode_return"])
        for trial in range(2):
            for episode in range(1, 2101):  # 1000-step episodes to 2.1M; trial 1 earns 1 more per episode
                writer.writerow(["shared", trial, episode * 1000, episode + trial])
    original = load.original_trials(rows)
    assert sorted(original) == ["shared"] and len(original["shared"][1]) == 2100
    # at 1M: the episodes ending at 801k to 1M, returns 801..1000 (trial 0), mean 900.5
    assert load.episodes_at(original["shared"], 1_000_000) == [900.5, 901.5]
    assert load.episodes_at(original["shared"], 3_000_000) == []  # no trial reached it
    cell = {"config": {"population": 20}, "fitness": {0: [(t * 20_000, float(t), 1) for t in range(1, 101)]}}
    assert load.members_at(cell, 1_000_000) == [45.5]  # generations 41..50: the last 10 before 1M (200 episodes)
    lines = report.original_lines({("HalfCheetah-v4", "rcn"): cell}, original)
    table = [line for line in lines if line.startswith("| authors' code, shared noise | 1M | 2 |")]
    assert len(table) == 1 and "| 901 |" in table[0]  # best trial
    assert any(line.startswith("| rcnjax HalfCheetah-v4-rcn | 1M | 1 |") for line in lines)
    assert report.original_lines({}, {})[-2].startswith("Not run yet")


def test_the_original_runner_skips_without_a_checkout_and_names_a_wrong_one(tmp_path):
    runner = ROOT / "experiments" / "reproduce" / "original" / "run.py"
    done = subprocess.run([sys.executable, str(runner)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr.count("\n") == 1 and "no checkout given" in done.stderr
    done = subprocess.run([sys.executable, str(runner), f"checkout={tmp_path}"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "not a clone of github.com/vliu15/rcn" in done.stderr


FAKE_WRAPPER = '''
import csv, os, sys
import gym
import numpy as np
import es.evostra  # noqa: F401  (the authors' module seeds numpy at import)
from config import rcn_params


class EvolutionaryStrategyWrapper:
    def __init__(self, args):
        self.env, self.steps = gym.make(args.env), args.num_timesteps
        os.makedirs("data", exist_ok=True)
        self.path = os.path.join("data", f"env_{args.env}_model_{args.model}.csv")

    def train(self, iterations):
        if rcn_params["n_use_bias"]:  # the runner turns Figure 3's bias off before the model is built
            sys.exit(3)
        done_steps = 0
        while True:
            obs, done, total, n = self.env.reset(), False, 0.0, 0
            while not done and n < 5:
                obs, reward, done, _ = self.env.step(np.zeros((1, 6)) + np.random.randn() * 0.01)
                total, n = total + reward, n + 1
            done_steps += n
            with open(self.path, "a") as f:
                csv.writer(f).writerow((done_steps, total))
            if done_steps > self.steps:
                sys.exit(0)
'''


def _fake_checkout(root):
    (root / "es").mkdir(parents=True)
    (root / "utils").mkdir()
    (root / "config.py").write_text("rcn_params = {'n_use_bias': True}\n")
    (root / "es" / "evostra.py").write_text("import numpy as np\nnp.random.seed(0)\n")
    (root / "es" / "wrapper.py").write_text(FAKE_WRAPPER)
    (root / "utils" / "cli_parser.py").write_text(
        "import argparse\n\ndef arg_parser():\n    p = argparse.ArgumentParser()\n"
        "    p.add_argument('--env'); p.add_argument('--model'); p.add_argument('--num_timesteps', type=int)\n"
        "    p.add_argument('--collect_data', action='store_true'); p.add_argument('--num_iters', default=10)\n"
        "    return p\n")
    return root


def test_the_original_runner_runs_each_trial_apart_and_keeps_its_rows(tmp_path):
    """On a stand-in for the authors' checkout (same module names and calls): each trial in its own process
    through the gym adapter, their bias switched off from outside, shared noise equal across trials and own
    noise not, the rows gathered compressed; a finished trial is not run again."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("original_run", ROOT / "experiments/reproduce/original/run.py")
    original = sys.modules["original_run"] = importlib.util.module_from_spec(spec)  # (its dataclass looks it up)
    spec.loader.exec_module(original)

    checkout, work, out = _fake_checkout(tmp_path / "rcn"), tmp_path / "work", tmp_path / "trials.csv.gz"
    for stream in ("shared", "own"):
        for trial in range(2):
            assert original.run_trial(checkout, work, stream, trial, timesteps=12) == 0
    assert original.write_rows(work, out) == 4
    trials = load.original_trials(out)
    assert sorted(trials) == ["own", "shared"] and sorted(trials["shared"]) == [0, 1]
    returns = {(s, t): [r for _, r in rows] for s, by_trial in trials.items() for t, rows in by_trial.items()}
    assert all(len(rows) == 3 and rows[-1][0] > 12 for by_trial in trials.values() for rows in by_trial.values())
    assert returns[("shared", 0)] != returns[("own", 0)]  # another noise stream
    assert returns[("own", 0)] != returns[("own", 1)]
    before = (work / "shared-0" / "data" / "env_HalfCheetah-v2_model_rcn.csv").stat().st_mtime_ns
    assert original.run_trial(checkout, work, "shared", 0, timesteps=12) == 0  # finished: skipped
    assert (work / "shared-0" / "data" / "env_HalfCheetah-v2_model_rcn.csv").stat().st_mtime_ns == before
