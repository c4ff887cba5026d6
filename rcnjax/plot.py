"""Plots of runs.

`python -m rcnjax.plot runs/a runs/b ... [out=curves.png]`: learning curves (timesteps against the unperturbed
policy's return), runs and trials of the same env and arch grouped: the mean of the median trials (as the paper
reports it) with an interquartile band (min-max below 4 trials) and, up to 12 trials, each trial as a thin line;
one colour per arch, one panel per env.

`python -m rcnjax.plot rhythm run=runs/<name> [checkpoint=best|last] [trial=0] [seed=0] [body=body_mass:1.5]
[out=PNG]`: one deterministic episode's actions and (for recurrent archs) hidden units over time, with each action's
dominant period from its spectrum, on the trained body or one with a quantity scaled; the numbers go to a JSON file
beside the PNG.

`python -m rcnjax.plot sweep run=runs/<name> [out=PNG]`: a sweep's final return (each trial's last evaluation, and
the mean of the median trials) against each swept value, with the trials' spread; the numbers go beside as JSON.

`python -m rcnjax.plot robustness RUN_DIR [RUN_DIR ...] [quantity=body_mass] [checkpoint=best] [out=PNG]`: the return
each run's trials retain against each factor of the quantity (from `rcnjax.eval run=RUN robustness=...`'s JSON),
the mean over trials with their range, one line per run.
"""

from __future__ import annotations

import json
import pathlib
import sys
from collections import defaultdict

from dataclasses import dataclass

from rcnjax import options as options_lib
from rcnjax.files import write_atomic
from rcnjax.names import RANDOMIZE_QUANTITIES
from rcnjax.options import OptionError, checked, choice
from rcnjax.run_folder import RunError, RunFolder


@dataclass(frozen=True)
class RhythmOptions:
    """`python -m rcnjax.plot rhythm`'s keys."""

    run: str = ""
    """The run folder."""
    checkpoint: str = choice("best", ("best", "last"))
    """Which policy: each trial's best evaluated one, or the last checkpoint's."""
    trial: int = checked(0, "non_negative")
    """Which trial of a trials=N run."""
    seed: int = 0
    """Seed of the episode's reset."""
    body: str = ""
    """QUANTITY:FACTOR (body_mass:1.5): the episode on a body with that quantity times FACTOR (physics=c,
    Gymnasium's tasks; quantities as robustness=); empty: the trained body."""
    out: str = ""
    """The PNG (its numbers go beside it as JSON); empty: RUN/rhythm.png."""


@dataclass(frozen=True)
class SweepOptions:
    """`python -m rcnjax.plot sweep`'s keys."""

    run: str = ""
    """The run folder of a sweep (sweep.KEY=...)."""
    out: str = ""
    """The PNG (its numbers go beside it as JSON); empty: RUN/sweep.png."""


@dataclass(frozen=True)
class RobustnessOptions:
    """`python -m rcnjax.plot robustness`'s keys."""

    quantity: str = choice("body_mass", (*RANDOMIZE_QUANTITIES, "push"))
    """Which evaluation of each run: RUN/robustness-QUANTITY-CHECKPOINT.json."""
    checkpoint: str = choice("best", ("best", "last"))
    """Which policies' evaluation."""
    out: str = "robustness.png"
    """The PNG (its numbers go beside it as JSON)."""


@dataclass(frozen=True)
class CurveOptions:
    """`python -m rcnjax.plot RUN ...`'s keys."""

    out: str = "curves.png"
    """The PNG."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: pathlib.Path) -> None:
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    _pyplot().close(fig)


def read_run(run_dir: pathlib.Path) -> tuple[dict, dict[int, list[tuple[int, float]]]]:
    """(config dict, {trial: [(timesteps, eval_return), ...]}) of a run folder."""
    folder = RunFolder(run_dir)
    return folder.config_dict(), folder.evaluations()


def group_label(config: dict) -> str:
    """The legend label of a run: arch, hidden size where not the default, bias, PPO or the ES preset where not
    openai, solver settings where set, physics where not MJX."""
    label = config["arch"]
    if config.get("hidden_size"):
        label += f"-{config['hidden_size']}"
    if config.get("use_bias"):
        label += " +bias"
    if config.get("algo", "es") == "ppo":
        label += " (PPO)"
    elif config.get("es", {}).get("name", "openai") != "openai":
        label += f" ({config['es']['name']} ES)"
    solver = config.get("solver") or {}
    if solver.get("iterations") is not None or solver.get("ls_iterations") is not None:
        label += f" solver {solver.get('iterations') or 'default'}/{solver.get('ls_iterations') or 'default'}"
    if config.get("physics", "mjx") != "mjx":
        label += f" ({config['physics']} physics)"
    return label


def learning_curves(run_dirs: list[pathlib.Path], out: pathlib.Path) -> dict:
    """Draws the curves PNG; returns {env: {label: number of trials}}. Each line is the paper's statistic, the
    mean of the median trials, with the interquartile band (the min-max band below 4 trials)."""
    import numpy as np

    from rcnjax.trials import median_trials_mean

    groups: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for run_dir in run_dirs:
        config, trials = read_run(run_dir)
        point_of = RunFolder(run_dir).config().trial_point
        for trial, points in trials.items():
            label = group_label(config) + "".join(f" {k}={v:g}" for k, v in point_of(trial)[0].items())
            groups[config["env"]][label].append(np.asarray(points, dtype=float))
    if not groups:
        raise OptionError("none of the runs has an evaluated generation yet")
    plt = _pyplot()
    envs = sorted(groups)
    fig, axes = plt.subplots(1, len(envs), figsize=(6 * len(envs), 4.2), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for label, runs in sorted(groups[env].items()):
            end = min(r[-1, 0] for r in runs)  # the span every seed covers
            grid = np.linspace(max(r[0, 0] for r in runs), end, 200)
            curves = np.stack([np.interp(grid, r[:, 0], r[:, 1]) for r in runs])
            centre = np.apply_along_axis(median_trials_mean, 0, curves)
            line, = ax.plot(grid, centre, label=f"{label} (n={len(runs)})")
            if len(runs) > 1:
                low, high = np.percentile(curves, [25, 75], axis=0) if len(runs) >= 4 else (curves.min(0), curves.max(0))
                ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2)
            if 1 < len(runs) <= 12:  # few enough to show each trial
                for curve in curves:
                    ax.plot(grid, curve, color=line.get_color(), alpha=0.35, lw=0.6)
        ax.set_title(env)
        ax.set_xlabel("timesteps")
        ax.set_ylabel("eval return (unperturbed policy)")
        ax.grid(alpha=0.3)
        ax.legend()
    _save(fig, out)
    return {env: {label: len(runs) for label, runs in labels.items()} for env, labels in groups.items()}


def rhythm(run_dir: pathlib.Path, checkpoint: str, seed: int, out: pathlib.Path, trial: int = 0,
           body: str = "") -> dict:
    """Draws the rhythm PNG of one deterministic episode (on a body with `body`'s quantity scaled, where given:
    `rcnjax.rhythm.record`); returns the numbers written to JSON."""
    import numpy as np

    from rcnjax.rhythm import record

    episode = record(run_dir, checkpoint, seed, trial, body)
    config, meta = episode.config, episode.meta
    actions, hidden, dt = episode.actions, episode.hidden, episode.dt
    time = np.arange(len(actions)) * dt
    distance, periods = episode.distance, episode.periods

    plt = _pyplot()
    rows = 2 if hidden.shape[1] else 1
    fig, axes = plt.subplots(rows, 1, figsize=(11, 3.6 * rows), squeeze=False, sharex=True)
    ax = axes[0, 0]
    for i in range(actions.shape[1]):
        p = periods[i]["period_seconds"]
        ax.plot(time, actions[:, i], lw=1.2, label=f"action {i}" + (f": period {p:.3f}s" if p else ""))
    ax.set_ylabel("action")
    on = f" on {body.replace(':', ' x')}" if body else ""
    ax.set_title(f"{config.env} {config.arch}{on}, {meta['checkpoint']} policy: one deterministic episode\n"
                 f"{len(actions)} steps, return {episode.total_return:.1f}, forward distance {distance:.2f} m")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    if hidden.shape[1]:
        ax = axes[1, 0]
        image = ax.imshow(hidden.T, aspect="auto", cmap="coolwarm", vmin=-1, vmax=1, interpolation="nearest",
                          extent=(0, time[-1] + dt if len(time) else dt, hidden.shape[1] - 0.5, -0.5))
        fig.colorbar(image, ax=ax, pad=0.01, label="activation")
        ax.set_ylabel("hidden unit")
    axes[-1, 0].set_xlabel("time (s)")
    _save(fig, out)
    return episode.numbers()


def sweep_finals(run_dir: pathlib.Path) -> dict:
    """A sweep's final returns: {"keys": swept keys, "points": [{"values": {key: value}, "trials": [each trial's
    last eval_return], "median_trials_mean": ...}, ...]} in the sweep's order."""
    from rcnjax.trials import median_trials_mean

    folder = RunFolder(run_dir)
    config = folder.config()
    if not config.sweep:
        raise OptionError(f"run={str(run_dir)!r} is not a sweep (its config has no sweep.KEY=)")
    last = {trial: evaluations[-1][1] for trial, evaluations in folder.evaluations().items()}
    if not last:
        raise OptionError(f"run={str(run_dir)!r} has no evaluated generation yet")
    points = []
    for p, values in enumerate(config.points):
        returns = [last[t] for t in range(p * config.trials, (p + 1) * config.trials) if t in last]
        points.append({"values": values, "trials": returns,
                       "median_trials_mean": median_trials_mean(returns) if returns else None})
    return {"run": str(run_dir), "env": config.env, "arch": config.arch, "es": config.es.name,
            "keys": [k for k, _ in config.sweep], "points": points}


def sweep_plot(run_dir: pathlib.Path, out: pathlib.Path) -> dict:
    """Draws the sweep PNG (one panel per swept key; the other keys' values as separate lines); returns the
    numbers (`sweep_finals`)."""
    import numpy as np

    numbers = sweep_finals(run_dir)
    keys, points = numbers["keys"], [p for p in numbers["points"] if p["trials"]]
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(keys), figsize=(6 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys):
        others = [k for k in keys if k != key]
        lines = defaultdict(list)
        for point in points:
            lines[tuple(point["values"][k] for k in others)].append(point)
        for rest, line_points in sorted(lines.items()):
            line_points.sort(key=lambda p: p["values"][key])
            x = np.array([p["values"][key] for p in line_points])
            centre = np.array([p["median_trials_mean"] for p in line_points])
            label = ", ".join(f"{k}={v:g}" for k, v in zip(others, rest)) or "mean of the median trials"
            drawn, = ax.plot(x, centre, marker="o", label=label)
            for p in line_points:
                ax.scatter([p["values"][key]] * len(p["trials"]), p["trials"], color=drawn.get_color(), alpha=0.4,
                           s=14)
                if len(p["trials"]) > 1:
                    low, high = (np.percentile(p["trials"], [25, 75]) if len(p["trials"]) >= 4
                                 else (min(p["trials"]), max(p["trials"])))
                    ax.vlines(p["values"][key], low, high, color=drawn.get_color(), alpha=0.6, lw=3)
        values = [p["values"][key] for p in points]
        if min(values) > 0 and max(values) / min(values) >= 10:
            ax.set_xscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel("final eval return (last evaluation)")
        ax.set_title(f"{numbers['env']} {numbers['arch']} ({numbers['es']}): dots are trials, bars their "
                     f"{'IQR' if len(points[0]['trials']) >= 4 else 'range'}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    _save(fig, out)
    return numbers


def robustness_plot(run_dirs: list[pathlib.Path], quantity: str, checkpoint: str, out: pathlib.Path) -> dict:
    """Draws the return retained against each factor, a line per run (the trials' mean, their range shaded);
    returns {run: its robustness JSON}."""
    import numpy as np

    results = {}
    for run_dir in run_dirs:
        path = run_dir / f"robustness-{quantity}-{checkpoint}.json"
        if not path.is_file():
            raise OptionError(f"{path} does not exist: evaluate first, python -m rcnjax.eval run={run_dir} "
                              f"robustness={quantity}:0.5,0.75,1,1.25,1.5")
        results[str(run_dir)] = json.loads(path.read_text())
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for run, result in results.items():
        retained = np.array([t["retained"] for t in result["trials"] if t["retained"] is not None])
        order = np.argsort(result["values"])
        x = np.asarray(result["values"])[order]
        drawn, = ax.plot(x, retained.mean(axis=0)[order], marker="o",
                         label=f"{result['env']} {result['arch']} ({len(retained)} trials): {run}")
        ax.fill_between(x, retained.min(axis=0)[order], retained.max(axis=0)[order], color=drawn.get_color(),
                        alpha=0.2)
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.axvline(0.0 if quantity == "push" else 1.0, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("push along x (N)" if quantity == "push" else f"{quantity} factor (1: the trained body)")
    ax.set_ylabel("return retained (mean over trials; band: their range)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    _save(fig, out)
    return results


def _figure_of_a_run(options, name: str, draw) -> tuple[pathlib.Path, pathlib.Path, dict]:
    """A subcommand on one run folder (`options.run`): `draw(run_dir, out)` makes the PNG (`options.out`, default
    RUN/`name`) and returns its numbers, written beside it as JSON. Returns (PNG, JSON, numbers)."""
    run_dir = pathlib.Path(options.run)
    RunFolder(run_dir).check_is_run()
    out = pathlib.Path(options.out or run_dir / name)
    numbers = draw(run_dir, out)
    json_path = out.with_suffix(".json")
    write_atomic(json_path, json.dumps(numbers, indent=2) + "\n")
    return out, json_path, numbers


USAGES = {
    None: ("usage: python -m rcnjax.plot RUN_DIR [RUN_DIR ...] [out=curves.png]\n"
           "       python -m rcnjax.plot rhythm run=RUN_DIR [key=value ...]\n"
           "       python -m rcnjax.plot sweep run=RUN_DIR [out=PNG]\n"
           "       python -m rcnjax.plot robustness RUN_DIR [RUN_DIR ...] [key=value ...]\n\n"
           "Learning curves of runs (the same env and arch grouped: the mean of the median trials, the trials' "
           "interquartile\nband); `rhythm` and `sweep --help` tell theirs. Keys (default):", CurveOptions),
    "rhythm": ("usage: python -m rcnjax.plot rhythm run=RUN_DIR [key=value ...]\n\nOne deterministic episode's "
               "actions and hidden units, with each action's dominant period. Keys (default):", RhythmOptions),
    "sweep": ("usage: python -m rcnjax.plot sweep run=RUN_DIR [out=PNG]\n\nA sweep's final return against each "
              "swept value, trials' spread shown. Keys (default):", SweepOptions),
    "robustness": ("usage: python -m rcnjax.plot robustness RUN_DIR [RUN_DIR ...] [key=value ...]\n\nThe return "
                   "each run's trials retain against each factor of a body's quantity. Keys (default):",
                   RobustnessOptions),
}
"""Each form's usage and its options, for --help."""


def _robustness(args: list[str]) -> int:
    runs = [pathlib.Path(a) for a in args if "=" not in a]
    options = options_lib.parse(RobustnessOptions, [a for a in args if "=" in a])
    if not runs:
        raise OptionError("give one or more run folders evaluated with robustness=, for example: python -m "
                          "rcnjax.plot robustness runs/a runs/b")
    for run in runs:
        RunFolder(run).check_is_run("run folder")
    out = pathlib.Path(options.out)
    results = robustness_plot(runs, options.quantity, options.checkpoint, out)
    write_atomic(out.with_suffix(".json"), json.dumps(results, indent=2) + "\n")
    print(f"wrote {out} and {out.with_suffix('.json')}: " + "; ".join(
        f"{r['arch']} retains " + ", ".join(f"{v:g}: {m:.2f}" for v, m in zip(r["values"], r["retained_mean"]))
        for r in results.values()))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if any(a in options_lib.HELP_WORDS for a in args):
        usage, options = USAGES[args[0] if args[:1] in (["rhythm"], ["sweep"], ["robustness"]) else None]
        options_lib.print_help(usage, options)
        return 0
    try:
        if args[:1] == ["rhythm"]:
            options = options_lib.parse(RhythmOptions, args[1:], example="rhythm run=runs/<name>")
            out, json_path, numbers = _figure_of_a_run(
                options, "rhythm.png", lambda run_dir, out: rhythm(run_dir, options.checkpoint, options.seed, out,
                                                                   options.trial, options.body))
            summary = ", ".join(f"{p['period_seconds']:.3f}s" if p["period_seconds"] else "none"
                                for p in numbers["actions"])
            print(f"wrote {out} and {json_path}; dominant action periods: {summary}")
            return 0
        if args[:1] == ["sweep"]:
            out, json_path, numbers = _figure_of_a_run(
                options_lib.parse(SweepOptions, args[1:], example="sweep run=runs/<name>"), "sweep.png", sweep_plot)
            print(f"wrote {out} and {json_path}: " + "; ".join(
                f"{' '.join(f'{k}={v:g}' for k, v in p['values'].items())}: "
                + ("n/a" if p["median_trials_mean"] is None else f"{p['median_trials_mean']:.1f}")
                for p in numbers["points"]))
            return 0
        if args[:1] == ["robustness"]:
            return _robustness(args[1:])
        runs = [pathlib.Path(a) for a in args if "=" not in a]
        options = options_lib.parse(CurveOptions, [a for a in args if "=" in a])
        if not runs:
            raise OptionError("give one or more run folders, for example: python -m rcnjax.plot runs/a runs/b")
        for run in runs:
            RunFolder(run).check_is_run("run folder")
        missing = [str(r) for r in runs if not RunFolder(r).has_metrics()]
        if missing:
            raise OptionError(f"no metrics.csv yet (the run has not finished a generation): {', '.join(missing)}")
        groups = learning_curves(runs, pathlib.Path(options.out))
        print(f"wrote {options.out}: " + "; ".join(
            f"{env}: " + ", ".join(f"{label} x{n}" for label, n in labels.items()) for env, labels in groups.items()))
        return 0
    except (OptionError, RunError, FileNotFoundError, ValueError) as error:
        print(f"rcnjax.plot: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
