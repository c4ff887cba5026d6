"""The robustness study's runner, statistics and report (experiments/robustness/)."""

import importlib.util
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments" / "robustness"))
import retained  # noqa: E402
import study  # noqa: E402


def _load(name: str, path: pathlib.Path):
    """The module at `path` under its own name (experiments/reproduce/ has a report.py too)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


report = _load("robustness_report", ROOT / "experiments/robustness/report.py")

SMALL = ["population=4", "episode_length=30", "chunk_length=10", "eval_episodes=1", "timesteps=300"]


def _study(repo: pathlib.Path, *words: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "experiments/robustness/study.py"), f"runs={repo / 'runs'}",
                           f"repo={repo}", *words], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    """Two small HalfCheetah-v4 cells trained, kept and evaluated by the runner."""
    repo = tmp_path_factory.mktemp("repo")
    done = _study(repo, "cells=HalfCheetah-v4-rcn,HalfCheetah-v4-mlp", *SMALL)
    assert done.returncode == 0, done.stderr[-2000:]
    return repo


def test_each_cell_keeps_its_record_policies_and_evaluations(studied):
    folder = studied / "experiments/robustness/cells/HalfCheetah-v4-rcn"
    assert (folder / "metrics.csv.gz").is_file() and (folder / "best").is_dir() and (folder / "checkpoints").is_dir()
    config = json.loads((folder / "config.json").read_text())
    assert (config["env"], config["arch"], config["trials"], config["physics"]) == ("HalfCheetah-v4", "rcn", 5, "c")
    for quantity, values in study.EVALUATIONS.items():
        result = json.loads((folder / f"robustness-{quantity}-last.json").read_text())
        assert len(result["trials"]) == 5 and len(result["values"]) == len(values)
        assert result["episodes"] == study.EPISODES and result["checkpoint"] == "last"
    push = json.loads((folder / "robustness-push-last.json").read_text())
    weight = push["weight_newtons"]
    assert weight == pytest.approx(14.0 * 9.81, rel=1e-3)  # HalfCheetah-v4's 14 kg
    assert push["values"] == [round(w * weight, 1) for w in study.EVALUATIONS["push"]]
    assert push["push_steps"] == 4  # 0.2 s of 0.05 s control steps
    rhythm = json.loads((folder / "rhythm-body_mass.json").read_text())
    assert rhythm["masses"] == list(study.RHYTHM_MASSES) and len(rhythm["trials"]) == 5


def test_a_finished_cell_is_not_trained_again_and_unknown_cells_are_named(studied):
    folder = studied / "experiments/robustness/cells/HalfCheetah-v4-rcn"
    stamp = (folder / "metrics.csv.gz").stat().st_mtime
    done = _study(studied, "cells=HalfCheetah-v4-rcn", *SMALL)
    assert done.returncode == 0 and (folder / "metrics.csv.gz").stat().st_mtime == stamp
    assert "rcnjax.train" not in done.stdout
    bad = _study(studied, "cells=HalfCheetah-v4-tcn")
    assert bad.returncode == 2 and "unknown cells HalfCheetah-v4-tcn; choose from HalfCheetah-v4-rcn" in bad.stderr
    assert bad.stderr.count("\n") == 1


def test_the_report_is_computed_from_the_cells(studied, tmp_path):
    cells = studied / "experiments/robustness/cells"
    assert report.main([f"cells={cells}", f"out={tmp_path}"]) == 0
    text = (tmp_path / "report.md").read_text()
    assert text.index("## The answer") < text.index("## How")
    assert (tmp_path / "figures/robustness.png").stat().st_size > 0
    assert (tmp_path / "figures/rhythm-rcn-mass1.5.png").stat().st_size > 0
    assert (tmp_path / "figures/rhythm-by-mass.png").stat().st_size > 0
    # The mass row of RCN-32 recomputed from its JSON: the trials' mean return at each factor over their mean on
    # the trained body, averaged over the factors.
    result = json.loads((cells / "HalfCheetah-v4-rcn/robustness-body_mass-last.json").read_text())
    at = np.array([t["return_mean"] for t in result["trials"]])
    nominal = np.mean([t["nominal_return"] for t in result["trials"]])
    row = next(line for line in text.splitlines() if line.startswith("| HalfCheetah-v4 | RCN-32 |"))
    assert row.split(" | ")[4].startswith(f"{np.mean(at.mean(axis=0) / nominal):.2f} [")
    distances = retained.last_distances(cells / "HalfCheetah-v4-rcn")
    assert len(distances) == 5 and row.split(" | ")[3] == f"{min(distances):.1f} to {max(distances):.1f}"
    # Every quantity compares RCN-32 with MLP-64 (RNN-32 is not in these cells), with a verdict from P.
    rows = retained.comparisons(retained.load(cells))
    assert {(r["other"], r["quantity"]) for r in rows} == {("mlp", q) for q in study.EVALUATIONS}
    for r in rows:
        assert r["verdict"] == retained.verdict(r["probability"])
        assert f"| {r['probability']:.3f} | {r['verdict']} |" in text


def test_a_comparison_is_the_probability_over_resampled_trials():
    def result(returns, nominal):
        return {"quantity": "body_mass", "trials": [{"return_mean": r, "nominal_return": n}
                                                    for r, n in zip(returns, nominal)]}

    sturdy = result([[90.0, 95.0]] * 5, [100.0] * 5)
    fragile = result([[10.0, 20.0]] * 5, [100.0] * 5)
    found = {"Swimmer-v4-rcn": {"body_mass": sturdy}, "Swimmer-v4-mlp": {"body_mass": fragile},
             "Swimmer-v4-rnn": {"body_mass": sturdy}}
    rows = {r["other"]: r for r in retained.comparisons(found)}
    assert rows["mlp"]["probability"] == 1.0 and rows["mlp"]["verdict"] == "holds"
    assert rows["rnn"]["probability"] == 0.0 and rows["rnn"]["verdict"] == "fails"  # equal draws: never more
    assert retained.retained(sturdy, "x")["off"] == pytest.approx(0.925)
    assert report.answer(list(rows.values()))[0].startswith("- **RCN-32 against MLP-64**: RCN-32 keeps more")
    # Equal retained returns are "sure" (every draw ties, so never more) but not material: the answer counts only
    # the comparison that differs by at least MATERIAL.
    so = report.answer(list(rows.values()))[-1]
    assert so.startswith("- **So**: of the decided comparisons, 1 differ by at least 0.05") and "keeps more" in so
