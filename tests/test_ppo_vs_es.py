"""experiments/ppo_vs_es.py keeps a finished cell's evaluated rows, and the table reads the same from them as from
the run folder."""

import csv
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))
import ppo_vs_es  # noqa: E402

from rcnjax.run_folder import RunFolder  # noqa: E402

COLUMNS = ["generation", "trial", "timesteps", "train_return", "eval_return", "wall_seconds", "eval_distance"]


def fake_run(path: pathlib.Path, steps: int = 2048) -> RunFolder:
    """A finished run folder of two trials, `steps` an iteration, evaluated every 5 iterations."""
    run = RunFolder(path)
    path.mkdir()
    rows = []
    for iteration in range(1, 13):
        for trial in range(2):
            evaluated = iteration % 5 == 0
            rows.append({"generation": iteration, "trial": trial, "timesteps": steps * iteration,
                         "train_return": float(iteration + trial), "wall_seconds": 1.5 * iteration,
                         "eval_return": float(10 * iteration + trial) if evaluated else "",
                         "eval_distance": float(iteration) if evaluated else ""})
    with open(run.metrics_file, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    run.config_file.write_text(json.dumps({"algo": "ppo"}))
    run.summary_file.write_text("trial,final\n0,1\n")
    assert run.finished
    return run


def test_kept_rows_give_the_run_folders_figures(tmp_path):
    run = fake_run(tmp_path / "HalfCheetah-v4-mlp-20000")
    kept = tmp_path / "out" / "cells" / run.path.name
    ppo_vs_es.keep_cell(run, kept)
    rows = RunFolder(kept).raw_rows()
    assert [int(r["generation"]) for r in rows] == [5, 5, 10, 10, 12, 12]  # evaluations and each trial's last row
    whole = ppo_vs_es.at_budget(run.raw_rows(), 20_000)
    assert ppo_vs_es.at_budget(rows, 20_000) == whole
    assert whole["trials"] == [100.0, 101.0]
    # Without the run folder, the kept copy is what the table reads.
    assert ppo_vs_es.cell_rows(tmp_path / "elsewhere", tmp_path / "out", run.path.name) == rows
    assert ppo_vs_es.cell_rows(tmp_path / "elsewhere", tmp_path / "out", "Hopper-v4-mlp-20000") is None


def quick_reproduction(tmp_path, monkeypatch) -> pathlib.Path:
    """A reproduction of one quick Hopper-v4 MLP cell (to 1.2M timesteps) in the place of the repository's, whose
    cells grow as the campaign runs."""
    cells = tmp_path / "reproduce-cells"
    (cells / "quick").mkdir(parents=True)
    fake_run(cells / "quick" / "Hopper-v4-mlp", steps=100_000)
    monkeypatch.setattr(ppo_vs_es, "ES_CELLS", cells)
    return cells / "quick" / "Hopper-v4-mlp"


def test_es_comes_from_the_reproduction_where_it_reaches_the_budget_else_from_its_own_cell(tmp_path, monkeypatch):
    quick = quick_reproduction(tmp_path, monkeypatch)
    out = tmp_path / "out"
    source, _ = ppo_vs_es.es_source("Hopper-v4", "mlp", 1_000_000, tmp_path, out)
    assert source == str(quick)
    assert ppo_vs_es.es_source("Hopper-v4", "mlp", 3_000_000, tmp_path, out) is None  # the quick cell ends at 1M
    run = fake_run(tmp_path / "es-Hopper-v4-mlp-3000000", steps=300_000)
    ppo_vs_es.keep_cell(run, out / "cells" / run.path.name)
    source, rows = ppo_vs_es.es_source("Hopper-v4", "mlp", 3_000_000, tmp_path / "elsewhere", out)
    assert source == str(out / "cells" / run.path.name) and len(rows) == 6
    assert ppo_vs_es.es_cell("Hopper-v4", "mlp", 3_000_000, tmp_path, out)["trials"] == [100.0, 101.0]


def test_a_finished_es_cell_of_this_machine_is_kept(tmp_path, monkeypatch):
    quick_reproduction(tmp_path, monkeypatch)
    runs, out = tmp_path / "runs", tmp_path / "out"
    runs.mkdir()
    fake_run(runs / "es-Hopper-v4-mlp-3000000", steps=300_000)
    assert ppo_vs_es.folders("Hopper-v4", "mlp", 3_000_000)[-1] == ("es", "es-Hopper-v4-mlp-3000000")
    assert ppo_vs_es.folders("Hopper-v4", "mlp", 1_000_000) == [("ppo", "Hopper-v4-mlp-1000000")]
    ppo_vs_es.main(["cells=Hopper-v4/mlp/3000000", f"runs={runs}", f"out={out}", "train=false"])
    assert len(RunFolder(out / "cells" / "es-Hopper-v4-mlp-3000000").raw_rows()) == 6
    es = next(r["es"] for r in json.loads((out / "compare.json").read_text())
              if (r["task"], r["arch"], r["timesteps"]) == ("Hopper-v4", "mlp", 3_000_000))
    assert es["trials"] == [100.0, 101.0]
