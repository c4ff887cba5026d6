"""A run folder's files, written and read in one place: config.json, metrics.csv (one row per trial and
generation), summary.csv (statistics across trials, written when the run finishes), compile.json (the newest
launch's compile time) and, through `rcnjax.checkpoint`, its policies. A run's rows kept for the record (the
reproduction's cells) are metrics.csv.gz with the policies (`export`), read the same way. Every reader of a run (plot, eval, resume,
the reproduction report, the benchmarks and the experiment scripts) goes through `RunFolder`.

Rows are typed by the schema (`rcnjax.columns.Column.kind`); an empty cell (a generation that did not evaluate, or a
column added after the run started) reads as None. Writes are atomic or row by row, so a kill leaves every
complete row and the previous config.
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import io
import shutil
import json
import pathlib
from typing import IO, Any, Iterable

from rcnjax.columns import Column
from rcnjax import config as config_lib
from rcnjax.config import from_dict, to_dict
from rcnjax.files import write_atomic


MERGED = "generations"
"""The column of a row that holds several consecutive generations of a trial, merged (how many; empty: one). The
reproduction keeps a long trial's early rows so (experiments/reproduce/kept.py); a run resumed from such rows keeps
the column."""


class RunError(ValueError):
    """A run folder that cannot be used as asked (missing, already used, or saved with other shapes)."""


class RunFolder:
    """The files of one run folder (which need not exist yet)."""

    def __init__(self, path: str | pathlib.Path):
        self.path = pathlib.Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    @property
    def config_file(self) -> pathlib.Path:
        return self.path / "config.json"

    @property
    def metrics_file(self) -> pathlib.Path:
        return self.path / "metrics.csv"

    @property
    def compressed_metrics_file(self) -> pathlib.Path:
        return self.path / "metrics.csv.gz"

    def has_metrics(self) -> bool:
        return self.metrics_file.is_file() or self.compressed_metrics_file.is_file()

    @property
    def summary_file(self) -> pathlib.Path:
        return self.path / "summary.csv"

    @property
    def compile_file(self) -> pathlib.Path:
        return self.path / "compile.json"

    def is_run(self) -> bool:
        """Whether the folder holds a run's config (and so can be resumed, evaluated or plotted)."""
        return self.config_file.is_file()

    def check_is_run(self, key: str = "run") -> None:
        """Raises RunError, naming `key=`, where the folder does not exist or holds no run's config."""
        if not self.path.exists():
            raise RunError(f"{key}={str(self.path)!r} does not exist; give the folder of a run (runs/<name>)")
        if not self.is_run():
            raise RunError(f"{key}={str(self.path)!r} is not a run folder (it holds no config.json); give the "
                           f"folder of a run (runs/<name>)")

    @property
    def finished(self) -> bool:
        """Whether the run reached its budget (summary.csv is written only then)."""
        return self.summary_file.is_file()

    # config.json
    def config_dict(self) -> dict[str, Any]:
        return json.loads(self.config_file.read_text())

    def config(self):
        """The run's `rcnjax.config.Config`."""
        return from_dict(self.config_dict())

    def write_config(self, config) -> None:
        write_atomic(self.config_file, json.dumps(to_dict(config), indent=2) + "\n")

    # compile.json: how the newest launch of the run got its program
    def compile_record(self) -> dict[str, Any] | None:
        """{"seconds": compile seconds, "cached": whether the program came from the compilation cache} of the
        newest launch (None before its first compile)."""
        return json.loads(self.compile_file.read_text()) if self.compile_file.is_file() else None

    def write_compile_record(self, seconds: float, cached: bool) -> None:
        write_atomic(self.compile_file, json.dumps({"seconds": seconds, "cached": cached}) + "\n")

    # metrics.csv
    def raw_rows(self) -> list[dict[str, str]]:
        """metrics.csv's complete rows as written (strings; a row cut short by a kill is left out), or
        metrics.csv.gz's where only that is kept."""
        for file in (self.metrics_file, self.compressed_metrics_file):
            if file.exists():
                return raw_metrics(file)
        return []

    def rows(self, columns: Iterable[Column] | None = None) -> list[dict[str, Any]]:
        """metrics.csv's complete rows, each value of its column's type in `columns` (a schema), None where empty.
        Without a schema a value is an int where it was written as one, else a float (the writer writes ints
        as digits and floats with a point, an exponent, nan or inf)."""
        return typed(self.raw_rows(), columns)

    def evaluations(self) -> dict[int, list[tuple[int, float]]]:
        """{trial: [(timesteps, eval_return), ...]} of the generations that evaluated."""
        trials: dict[int, list[tuple[int, float]]] = {}
        for r in self.raw_rows():
            if r.get("eval_return") not in ("", None):
                trials.setdefault(int(r.get("trial") or 0), []).append((int(r["timesteps"]), float(r["eval_return"])))
        return trials

    def kept_rows(self, generations, columns: tuple[str, ...]) -> list[dict]:
        """Complete rows up to each trial's checkpointed generation (`generations[trial]`), in `columns` (a column
        added since the run started is left empty) and `MERGED` where the rows have it: what a resumed run keeps."""
        rows = self.raw_rows()
        complete = [r for r in rows if r.get("generation", "").isdigit() and r.get("trial", "").isdigit()
                    and int(r["trial"]) < len(generations)]
        if rows and MERGED in rows[0]:
            columns = (*columns, MERGED)
        return [{k: r.get(k, "") for k in columns} for r in complete
                if int(r["generation"]) <= generations[int(r["trial"])]]

    def open_metrics(self, columns: tuple[str, ...], kept: list[dict]) -> "MetricsWriter":
        """metrics.csv rewritten whole (atomically) with the `kept` rows, then open for appending row by row; a column
        the kept rows carry beyond `columns` (`MERGED`, from `kept_rows`) stays, left empty in new rows."""
        columns = (*columns, *(k for k in (kept[0] if kept else ()) if k not in columns))
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\r\n")
        writer.writeheader()
        writer.writerows(kept)
        write_atomic(self.metrics_file, text.getvalue())
        return MetricsWriter(self.metrics_file, columns)

    def export(self, out: pathlib.Path) -> None:
        """The run's record into `out`: config.json and summary.csv as they are, metrics.csv gzip-compressed (its
        bytes alone: the archive holds no time or name, so the same rows give the same file), and its policies:
        best/ (each trial's best policy) and the newest checkpoint (each trial's last state), so that
        `rcnjax.eval run=OUT trial=N` and `rcnjax.plot rhythm run=OUT` work on the record."""
        out.mkdir(parents=True, exist_ok=True)
        for name in (self.config_file, self.summary_file, *[self.policy_file] * self.policy_file.is_file()):
            shutil.copy2(name, out / name.name)
        with open(self.metrics_file, "rb") as source:
            RunFolder(out).write_compressed_metrics(source)
        (out / "metrics.csv").unlink(missing_ok=True)
        for folder in ("best", "checkpoints"):
            newest = _newest_step(self.path / folder)
            if newest is not None:
                shutil.rmtree(out / folder, ignore_errors=True)
                shutil.copytree(newest, out / folder / newest.name)

    def write_compressed_metrics(self, source: IO[bytes]) -> None:
        """metrics.csv.gz from the bytes of `source`, atomically (the gzip holds no time or name, so the same rows
        give the same file)."""
        target = self.compressed_metrics_file
        tmp = target.with_name(target.name + ".tmp")
        with open(tmp, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=9, mtime=0) as f:
            shutil.copyfileobj(source, f)
        tmp.replace(target)

    def has_policies(self) -> bool:
        """Whether the folder holds a policy to evaluate (a best policy or a checkpoint)."""
        return any(_newest_step(self.path / folder) is not None for folder in ("best", "checkpoints"))

    def newest_checkpoint(self) -> pathlib.Path | None:
        """The folder of the newest complete checkpoint (checkpoints/GENERATION), or None."""
        return _newest_step(self.path / "checkpoints")

    # summary.csv
    def summary(self) -> list[dict[str, str]] | None:
        """summary.csv's rows, or None while the run has not finished."""
        if not self.finished:
            return None
        with open(self.summary_file, newline="") as f:
            return list(csv.DictReader(f))

    def write_summary(self, rows: list[dict], columns: tuple[str, ...]) -> None:
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
        write_atomic(self.summary_file, text.getvalue())

    # policies
    def load_policy(self, which: str = "best", trial: int = 0, overrides: dict | None = None):
        """(model, params, obs_stats, meta) of one trial, to evaluate it: its `best` policy (falling back to `last`)
        or `last`, read without building the algorithm. `model` (a `rcnjax.model.Model`) holds the config, env
        and policy. `overrides` (dotted config keys that leave the parameter shapes alone, such as `physics` or
        `solver.iterations`) set up the env differently from the run, for example to test a policy on other
        physics."""
        from rcnjax.model import make_model

        config = from_dict(overrides or {}, base=self.config())
        return (make_model(config), *self._restore_policy(which, trial, config.trial_count))

    def policy(self, which: str = "best", trial: int = 0):
        """(policy module, params, obs_stats, meta) of one trial from what the folder holds (policy.json, the
        module's arguments, and its checkpoints), without building the env or the algorithm: `policy.apply(
        {"params": params}, carry, normalize.normalize(obs_stats, obs, clip))` acts. A folder written before
        policy.json (by an older rcnjax) builds the run's env once, for the policy's sizes."""
        from rcnjax.policies import make_policy

        arguments = self.policy_arguments()
        if arguments is None:
            from rcnjax.model import make_model

            policy = make_model(self.config()).policy
        else:
            policy = make_policy(**arguments)
        return (policy, *self._restore_policy(which, trial, self.config().trial_count))

    def _restore_policy(self, which: str, trial: int, trials: int):
        # orbax loads only when a policy is wanted (reading rows needs none of it).
        from rcnjax.checkpoint import Checkpoints

        checkpoints = Checkpoints(self.path)
        try:
            if checkpoints.latest_step() is None and checkpoints.best.latest_step() is None:
                raise FileNotFoundError(f"{self.path} has no checkpoint yet")
            if not 0 <= trial < trials:
                raise ValueError(f"trial={trial} is not valid: the run has trials 0 to {trials - 1}")
            params, obs_stats, meta = checkpoints.restore_policy(which, trial)
        finally:
            checkpoints.close()
        return params, obs_stats, {"checkpoint": which, "trial": trial, **meta}

    # policy.json: the policy module's arguments (`rcnjax.model.policy_arguments`)
    @property
    def policy_file(self) -> pathlib.Path:
        return self.path / "policy.json"

    def policy_arguments(self) -> dict[str, Any] | None:
        """The arguments of `rcnjax.make_policy` for the run's policy (bounds as tuples), or None (older runs)."""
        if not self.policy_file.is_file():
            return None
        arguments = json.loads(self.policy_file.read_text())
        return {k: tuple(v) if isinstance(v, list) else v for k, v in arguments.items()}

    def write_policy_arguments(self, arguments: dict[str, Any]) -> None:
        write_atomic(self.policy_file, json.dumps(arguments, indent=2) + "\n")


def _newest_step(folder: pathlib.Path) -> pathlib.Path | None:
    """The newest complete orbax step folder under `folder` (orbax names each by its step and writes it whole
    before naming it so), or None."""
    steps = [p for p in folder.glob("*") if p.name.isdigit() and p.is_dir()] if folder.is_dir() else []
    return max(steps, key=lambda p: int(p.name), default=None)


def raw_metrics(source: pathlib.Path | IO[bytes]) -> list[dict[str, str]]:
    """The complete rows, as written, of a metrics file: a path (.csv, or .csv.gz where the name says so; a metrics
    file kept on its own, as experiments/ keeps some) or an open binary file (a parked run's archived metrics.csv)."""
    if isinstance(source, pathlib.Path):
        with (gzip.open(source, "rb") if source.suffix == ".gz" else open(source, "rb")) as f:
            return raw_metrics(f)
    text = io.TextIOWrapper(source, encoding="utf-8", newline="")
    return [r for r in csv.DictReader(text) if None not in r and None not in r.values()]


def typed(rows: list[dict[str, str]], columns: Iterable[Column] | None = None) -> list[dict[str, Any]]:
    """`rows` as written, each value of its column's type in `columns` (a schema), None where empty; without a
    schema an int where it was written as one, else a float."""
    kinds = {c.name: c.kind for c in columns or ()}
    return [{k: _typed(v, kinds.get(k)) for k, v in r.items()} for r in rows]


def metrics_rows(path: str | pathlib.Path) -> list[dict[str, Any]]:
    """The typed rows of a run folder, or of a metrics file kept on its own (X.metrics.csv[.gz])."""
    path = pathlib.Path(path)
    return typed(raw_metrics(path)) if path.is_file() else RunFolder(path).rows()


def _typed(value: str, kind: type | None):
    if value == "":
        return None
    if kind is None:
        kind = int if value.lstrip("-").isdigit() else float
    return kind(value)


class MetricsWriter:
    """metrics.csv opened for appending rows (None written as an empty cell), flushed after each batch."""

    def __init__(self, path: pathlib.Path, columns: tuple[str, ...]):
        self.columns = columns
        self.file = open(path, "a", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=columns)

    def write(self, rows: list[dict]) -> None:
        for r in rows:
            self.writer.writerow({k: ("" if r.get(k) is None else r[k]) for k in self.columns})
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def resume_config(run_dir: str | pathlib.Path, overrides: dict[str, Any] | None = None) -> config_lib.Config:
    """The config saved in `run_dir` with `overrides` applied (timesteps=, for example); overrides that would
    change the saved state's shapes are refused."""
    folder = RunFolder(run_dir)
    folder.check_is_run("resume")
    saved = folder.config()
    config = config_lib.from_dict(overrides or {}, base=saved)
    old, new = (config_lib.flatten(dataclasses.asdict(c)) for c in (saved, config))
    changed = [k for k in config_lib.SHAPE_KEYS if old[k] != new[k]]
    if changed:
        raise RunError(
            f"resume cannot change {', '.join(f'{k} ({old[k]!r} -> {new[k]!r})' for k in changed)}: these set the "
            f"shapes of the saved state; start a new run instead"
        )
    return config
