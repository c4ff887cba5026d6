"""The robustness report's figures: return retained against each factor, plain against varied training, and the
rhythm at each mass (`rcnjax.plot rhythm` and an overlay of one action)."""

from __future__ import annotations

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from retained import ARCH_NAMES, ARCHS, QUANTITY_WORDS, retained, returns  # noqa: E402
from study import EVALUATIONS, TASKS, Cell  # noqa: E402


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


COLORS = {"mlp": "#1f77b4", "scn": "#17becf", "rnn": "#2ca02c", "rcn": "#d62728", "gru": "#9467bd", "lstm": "#8c564b"}


def _factor_axis(ax, quantity: str) -> None:
    """Pushes on a linear axis in body weights; factors on a log2 axis, ticked at the values evaluated."""
    if quantity == "push":
        ax.set_xlabel("push (body weights, +: forwards)")
        return
    ticks = sorted({*EVALUATIONS[quantity], 1.0})
    ax.set_xscale("log", base=2)
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.set_xlabel("factor (1: trained body)")


def robustness_figure(found: dict, out: pathlib.Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(len(TASKS), len(EVALUATIONS), figsize=(4.2 * len(EVALUATIONS), 3.3 * len(TASKS)),
                             squeeze=False)
    for row, task in enumerate(TASKS):
        for col, quantity in enumerate(EVALUATIONS):
            ax = axes[row, col]
            drawn = [arch for arch in ARCHS if quantity in found.get(f"{task}-{arch}", {})]
            if not drawn:
                ax.text(0.5, 0.5, "not evaluated", ha="center", va="center", transform=ax.transAxes, alpha=0.6)
            for arch in drawn:
                entry = found[f"{task}-{arch}"]
                result = entry[quantity]
                r = retained(result, f"{task}-{arch}")
                x = result.get("weights", result["values"])
                base = 0.0 if quantity == "push" else 1.0
                order = np.argsort([*x, base])
                xs = np.array([*x, base])[order]
                ax.plot(xs, np.array([*r["values"], 1.0])[order], "o-", ms=3, color=COLORS[arch],
                        label=ARCH_NAMES[arch])
                ax.fill_between(xs, np.array([*r["low"], 1.0])[order], np.array([*r["high"], 1.0])[order],
                                color=COLORS[arch], alpha=0.12)
            ax.axhline(1.0, color="k", lw=0.6, alpha=0.4)
            ax.set_title(f"{task}: {QUANTITY_WORDS[quantity]}", fontsize=10)
            _factor_axis(ax, quantity)
            if col == 0:
                ax.set_ylabel("return retained")
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Return retained (trials' mean return over their trained-body mean; band: 95% bootstrap interval "
                 "over trials)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def varied_figure(found: dict, out: pathlib.Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(EVALUATIONS), figsize=(4.2 * len(EVALUATIONS), 3.6), squeeze=False)
    for col, quantity in enumerate(EVALUATIONS):
        ax = axes[0, col]
        for arch in ("rcn", "rnn", "mlp"):
            for varied in (False, True):
                entry = found.get(Cell("HalfCheetah-v4", arch, varied).name)
                if not entry or quantity not in entry:
                    continue
                result = entry[quantity]
                at, nominal = returns(result)
                x = [*result.get("weights", result["values"]), 0.0 if quantity == "push" else 1.0]
                order = np.argsort(x)
                ax.plot(np.array(x)[order], np.array([*at.mean(axis=0), nominal.mean()])[order],
                        "o-" if varied else "o--", ms=3, color=COLORS[arch],
                        label=f"{ARCH_NAMES[arch]} {'varied' if varied else 'plain'}")
        ax.set_title(f"HalfCheetah-v4: {QUANTITY_WORDS[quantity]}", fontsize=10)
        _factor_axis(ax, quantity)
        ax.set_ylabel("mean return over trials")
        ax.grid(alpha=0.3)
        if col == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def rhythm_plot(root: pathlib.Path, figures: pathlib.Path) -> pathlib.Path | None:
    """`rcnjax.plot rhythm` of RCN-32 (HalfCheetah-v4, trial 0's last policy) on a body 1.5 times heavier."""
    folder = root / "HalfCheetah-v4-rcn"
    if not (folder / "checkpoints").is_dir():
        return None
    from rcnjax.plot import rhythm

    out = figures / "rhythm-rcn-mass1.5.png"
    rhythm(folder, "last", 0, out, 0, "body_mass:1.5")
    return out


OVERLAY_MASSES, OVERLAY_SECONDS = (1.0, 1.5, 2.0), 3.0


def rhythm_overlay(root: pathlib.Path, figures: pathlib.Path) -> pathlib.Path | None:
    """Trial 0's first action over the first OVERLAY_SECONDS at each of OVERLAY_MASSES, a panel per architecture
    (RCN-32, RNN-32, MLP-64 on HalfCheetah-v4, last policies): does the waveform keep its period?"""
    from rcnjax.rhythm import record_all

    archs = [a for a in ("rcn", "rnn", "mlp") if (root / f"HalfCheetah-v4-{a}" / "checkpoints").is_dir()]
    if not archs:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(archs), figsize=(5.2 * len(archs), 3.4), squeeze=False, sharey=True)
    for ax, arch in zip(axes[0], archs):
        episodes = record_all(root / f"HalfCheetah-v4-{arch}", "last", 0, (0,), "body_mass", OVERLAY_MASSES)[0]
        for episode, mass, shade in zip(episodes, OVERLAY_MASSES, ("#000000", "#d62728", "#1f77b4")):
            steps = min(int(OVERLAY_SECONDS / episode.dt), len(episode.actions))
            period = episode.periods[0]["period_seconds"]
            ax.plot(np.arange(steps) * episode.dt, episode.actions[:steps, 0], color=shade, lw=1.1,
                    label=f"mass x{mass:g}" + (f": period {period:.3f} s" if period else ""))
        ax.set_title(f"HalfCheetah-v4 {ARCH_NAMES[arch]}, trial 0: action 0", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0, 0].set_ylabel("action")
    fig.tight_layout()
    out = figures / "rhythm-by-mass.png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
