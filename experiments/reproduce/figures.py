"""The reproduction's figures, laid out like the paper's Figures 3 to 5: a panel per task, a curve per
configuration, one figure per protocol (a 1M quick cell is never drawn beside a 10M full one), the paper's readings
at 10M drawn on the full figures."""

from __future__ import annotations

import pathlib

import numpy as np

from manifest import PROTOCOLS, TASKS
from rcnjax.trials import median_trials_mean

FIGURES = {3: ("mlp", "scn", "rnn", "rcn"), 4: ("rcn", "rcn-bias"), 5: ("rnn", "gru", "lstm")}
YLABEL = {"eval": "evaluation return", "train": "moving average of training returns"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def curve(cell: dict, quantity: str, points: int = 200) -> tuple[np.ndarray, ...]:
    """(timesteps, mean of the median trials, 25th and 75th percentiles) on a grid up to the timestep every trial
    reached. Trials pass the same timestep at different generations (episodes end early at different times), so
    each trial is interpolated onto the grid rather than compared generation by generation."""
    series = [s for s in cell[quantity].values() if s]
    steps = np.linspace(0, min(s[-1][0] for s in series), points)
    values = np.array([np.interp(steps, [t for t, _ in s], [x for _, x in s]) for s in series])
    q25, q75 = np.percentile(values, [25, 75], axis=0)
    return steps, np.array([median_trials_mean(col) for col in values.T]), q25, q75


def draw(cells: dict, figure: int, quantity: str, protocol: str, paper: dict, out: pathlib.Path) -> None:
    """Figure `figure` of the cells at `protocol` ({(task, config): cell}): per task a panel, per configuration
    the mean of its median trials with the trials' interquartile range as a band, and (at the full protocol, the
    paper's budget) the paper's reading at 10M as a marker of the curve's colour ({task: {config: reading}})."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _pyplot()
    configs = FIGURES[figure]
    fig, grid = plt.subplots(2, 3, figsize=(12, 6.8))
    axes, key = grid.flat[:len(TASKS)], grid.flat[len(TASKS)]
    colours = dict(zip(configs, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, task in zip(axes, TASKS):
        drawn = False
        for config in configs:
            cell = cells.get((task, config))
            if cell is not None:
                steps, centre, q25, q75 = curve(cell, quantity)
                ax.plot(steps, centre, color=colours[config])
                ax.fill_between(steps, q25, q75, color=colours[config], alpha=0.2, linewidth=0)
                drawn = True
            reading = paper.get(task, {}).get(config)
            if protocol == "full" and reading is not None and quantity == "train":
                ax.plot([10_000_000], [reading], marker="D", markersize=7, color=colours[config],
                        markeredgecolor="black", linestyle="none")
        ax.set_xlim(0, 1.05 * PROTOCOLS[protocol][1])
        ax.set_title(task + ("" if drawn else " (not yet run)"), fontsize=10)
        ax.set_xlabel("timesteps", fontsize=8)
        ax.set_ylabel(YLABEL[quantity], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.xaxis.get_offset_text().set_fontsize(7)
    handles = [Line2D([], [], color=colours[c], label=c) for c in configs]
    handles.append(Patch(color="grey", alpha=0.3, label="interquartile range of the trials"))
    if protocol == "full" and quantity == "train":
        handles.append(Line2D([], [], marker="D", color="grey", markeredgecolor="black", linestyle="none",
                              label="the paper's reading at 10M"))
    key.axis("off")
    key.legend(handles=handles, loc="center", fontsize=10, frameon=False,
               title="line: mean of the median trials", title_fontsize=9)
    budget = "10M timesteps, 10 trials" if protocol == "full" else "1M timesteps (quick; not the paper's budget)"
    fig.suptitle(f"Figure {figure} ({quantity}): " + ", ".join(configs) + f" at protocol={protocol}, {budget}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def draw_all(by_protocol: dict[str, dict], paper: dict, folder: pathlib.Path) -> list[pathlib.Path]:
    """Every figure at every protocol with cells: figureN_QUANTITY.png (full) and figureN_QUANTITY_quick.png."""
    written = []
    for protocol, cells in by_protocol.items():
        if not cells:
            continue
        for figure in FIGURES:
            for quantity in ("train", "eval"):
                out = folder / f"figure{figure}_{quantity}{'' if protocol == 'full' else '_' + protocol}.png"
                draw(cells, figure, quantity, protocol, paper, out)
                written.append(out)
    return written
