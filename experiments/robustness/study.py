"""`make robustness` (`python experiments/robustness/study.py [cells=A,B] [runs=DIR] [repo=DIR] [commit=true]`):
does an RCN keep more of its return off its training body than an MLP or an RNN?

Trains the study's cells in order (a finished cell is skipped, a stopped one resumed from its checkpoint), each one
run of `python -m rcnjax.train` with its 5 trials in one program (`PROTOCOL`: es=openai at its defaults, physics=c),
into runs/robustness/CELL:

- every architecture on HalfCheetah-v4, Swimmer-v4 and Walker2d-v4 on the plain body;
- RCN-32, RNN-32 and MLP-64 on HalfCheetah-v4 with bodies that vary in training (`VARIED`).

The order puts the question's three architectures first (HalfCheetah-v4's, the varied ones, then Swimmer-v4's and
Walker2d-v4's), then SCN-16, GRU-32 and LSTM-32. As each cell finishes, its record (config, rows compressed, each
trial's best and last policy: `RunFolder.export`) goes to experiments/robustness/cells/CELL/ of `repo`, where
every trial's last policy is evaluated on other bodies (`rcnjax.robustness`, `EVALUATIONS`: mass, friction,
actuator gain, pushes) and, for RCN, RNN and MLP on HalfCheetah-v4, one episode's rhythm is recorded at each mass
(`RHYTHM_MASSES`); with commit=true the folder is committed there, with the report (`experiments/robustness/
report.py`, from every cell found) as it reads then. Ctrl-C stops the cell in training (it saves a checkpoint); run
again to resume.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys

from rcnjax import campaign, options as options_lib
from rcnjax.files import write_atomic
from rcnjax.run_folder import RunFolder

HERE = pathlib.Path(__file__).resolve().parent
TASKS = ("HalfCheetah-v4", "Swimmer-v4", "Walker2d-v4")
FIRST, LATER = ("rcn", "rnn", "mlp"), ("scn", "gru", "lstm")
PROTOCOL = ("physics=c", "trials=5", "seed=0")
TIMESTEPS = {"HalfCheetah-v4": 1_000_000, "Swimmer-v4": 1_000_000, "Walker2d-v4": 2_000_000}
"""Each task's training length: HalfCheetah-v4 and Swimmer-v4 move well by 1M under es=openai; Walker2d-v4 (with
its task default es.alive_shift=1) walks little before 2M."""
VARIED = ("randomize.body_mass=0.3", "randomize.friction=0.5", "randomize.actuator_gain=0.3")
"""The bodies of the varied cells' training: each factor uniform in [1 - S, 1 + S], per member and episode."""
FACTORS = (0.5, 0.75, 1.25, 1.5, 2.0)
EVALUATIONS = {
    "body_mass": FACTORS,
    "friction": (0.25, 0.5, 2.0, 4.0),
    "actuator_gain": (0.5, 0.75, 1.25, 1.5),
    "push": (-1.0, -0.5, 0.5, 1.0),  # in units of the body's weight (total mass x 9.81 N)
}
"""What each cell's policies meet (`rcnjax.robustness`, every trial's last policy, EPISODES episodes per value)."""
EPISODES = 5
PUSH_STEP, PUSH_SECONDS = 100, 0.2
"""The push starts at the episode's 100th control step and lasts about 0.2 s (the task's control steps rounded)."""
RHYTHM_ARCHS, RHYTHM_MASSES = ("rcn", "rnn", "mlp"), (0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
"""HalfCheetah-v4's plain cells whose rhythm is recorded at each mass (one episode, seed 0, every trial)."""


@dataclasses.dataclass(frozen=True)
class Cell:
    task: str
    arch: str
    varied: bool = False

    @property
    def name(self) -> str:
        return f"{self.task}-{self.arch}" + ("-varied" if self.varied else "")

    def words(self, extra: tuple[str, ...] = ()) -> list[str]:
        """The train command's words; `extra` replace the protocol's keys or add others."""
        words = [f"env={self.task}", f"arch={self.arch}", *PROTOCOL, f"timesteps={TIMESTEPS[self.task]}",
                 *(VARIED if self.varied else ())]
        keys = {w.partition("=")[0] for w in extra}
        return [w for w in words if w.partition("=")[0] not in keys] + list(extra)

    def command(self) -> str:
        return "python -m rcnjax.train " + " ".join(self.words())


CELLS = (*(Cell("HalfCheetah-v4", a) for a in FIRST), *(Cell("HalfCheetah-v4", a, True) for a in FIRST),
         *(Cell(t, a) for t in TASKS[1:] for a in FIRST), *(Cell(t, a) for t in TASKS for a in LATER))
"""The study's cells, in the order they train."""


def push(task: str) -> tuple[float, int]:
    """The task's weight in newtons (its model's total mass x 9.81) and the push's control steps."""
    from rcnjax.tasks.registry import make_env

    env = make_env(task, physics="c")
    return float(env.model.body_mass.sum()) * 9.81, max(1, round(PUSH_SECONDS / float(env.dt)))


def evaluate(cell: Cell, folder: pathlib.Path) -> bool:
    """Writes each of EVALUATIONS' JSONs into the cell's folder where it is not there yet; whether it wrote one."""
    from rcnjax.robustness import evaluate_robustness

    weight, steps = push(cell.task)
    wrote = False
    for quantity, values in EVALUATIONS.items():
        path = folder / f"robustness-{quantity}-last.json"
        if path.exists() or (quantity == "friction" and cell.task == "Swimmer-v4"):  # Swimmer-v4 touches nothing
            continue
        wrote = True
        if quantity == "push":
            values = tuple(round(v * weight, 1) for v in values)
        result = evaluate_robustness(folder, quantity, values, EPISODES, "last", 0, PUSH_STEP, steps)
        if quantity == "push":
            result["weights"], result["weight_newtons"] = list(EVALUATIONS["push"]), weight
        write_atomic(path, json.dumps(result, indent=1) + "\n")
        print(f"[robustness] {cell.name} {quantity}: retained "
              + ", ".join(f"{v:g}: {r:.2f}" for v, r in zip(values, result["retained_mean"])), flush=True)
    return wrote


def rhythms(cell: Cell, folder: pathlib.Path) -> bool:
    """Writes rhythm-body_mass.json (where the cell has one and it is not there yet; whether it wrote it): each
    trial's last policy, one episode at each of RHYTHM_MASSES (its return, distance and each action's dominant
    period)."""
    from rcnjax.rhythm import record_all

    path = folder / "rhythm-body_mass.json"
    if path.exists() or cell.varied or cell.task != "HalfCheetah-v4" or cell.arch not in RHYTHM_ARCHS:
        return False
    trials = tuple(range(RunFolder(folder).config().trial_count))
    episodes = [[{k: v for k, v in episode.numbers().items() if k in ("return", "distance", "actions", "steps")}
                 for episode in row] for row in record_all(folder, "last", 0, trials, "body_mass", RHYTHM_MASSES)]
    write_atomic(path, json.dumps({"masses": list(RHYTHM_MASSES), "trials": episodes}, indent=1) + "\n")
    return True


def run_cell(cell: Cell, runs: pathlib.Path, repo: pathlib.Path, commit: bool, extra: tuple[str, ...] = ()) -> int:
    """Trains (or resumes) the cell, then exports, evaluates and (with `commit`, where any of it is new) commits
    it."""
    run_dir, folder = runs / cell.name, repo / "experiments" / "robustness" / "cells" / cell.name
    trained = not (folder / "config.json").exists()
    if trained:
        print(f"[robustness] {cell.name}: {cell.command()}", flush=True)
        status = campaign.train(cell.words(extra), run_dir, quiet=False).status
        if status:
            return status
        RunFolder(run_dir).export(folder)
    evaluated = evaluate(cell, folder)
    if (rhythms(cell, folder) or evaluated or trained) and commit:  # the cell, and the report as it reads with it
        import report

        here = repo / "experiments" / "robustness"
        report.main([f"cells={here / 'cells'}", f"out={here}"])
        campaign.commit_paths(repo, [str(p.relative_to(repo)) for p in (folder, here / "report.md", here / "figures")],
                              f"robustness: {cell.name}")
    return 0


@dataclasses.dataclass(frozen=True)
class StudyOptions:
    cells: str = ""
    """Comma-separated cell names (HalfCheetah-v4-rcn, HalfCheetah-v4-rcn-varied, ...); empty: every cell."""
    runs: str = "runs/robustness"
    """Where the run folders go."""
    repo: str = str(HERE.parents[1])
    """The checkout the cells' records are written to."""
    commit: bool = False
    """Commit each finished cell's folder in `repo`."""


def main(argv: list[str]) -> int:
    fields = {f.name for f in dataclasses.fields(StudyOptions)}
    # Other words go to rcnjax.train (for example population=4 episode_length=20 in tests).
    extra = tuple(w for w in argv if w.partition("=")[0] not in fields)
    try:
        options = options_lib.parse(StudyOptions, [w for w in argv if w not in extra],
                                    example="cells=HalfCheetah-v4-rcn")
    except options_lib.OptionError as error:
        print(f"study.py: error: {error}", file=sys.stderr)
        return 2
    names = {c.name: c for c in CELLS}
    wanted = [c for c in options.cells.split(",") if c] or list(names)
    unknown = [c for c in wanted if c not in names]
    if unknown:
        print(f"study.py: error: unknown cells {', '.join(unknown)}; choose from {', '.join(names)}", file=sys.stderr)
        return 2
    with campaign.stopping_runs() as received:
        for name in wanted:
            status = run_cell(names[name], pathlib.Path(options.runs), pathlib.Path(options.repo), options.commit,
                              extra)
            if status or received:
                print(f"study.py: stopped at {name} (exit {status}); run it again to resume", file=sys.stderr)
                return status or 130
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
