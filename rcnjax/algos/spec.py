"""What an algorithm declares about itself for the config, the command line and the progress line.

A declaration imports nothing of JAX (the config is built from every registered one, and `--help` and a config's
checks answer without JAX); the algorithm that trains (`rcnjax.loop`'s protocol: `hyperparameters`, `init`,
`generation`, `columns`) is named by `implementation` and imported when a run builds it.
"""

from __future__ import annotations

import importlib
import statistics
from typing import Any, Callable, Mapping, NamedTuple

from rcnjax.columns import Column
from rcnjax.options import OptionError


class Parallel(NamedTuple):
    """What a generation splits over devices: `size` things, in whole units of `unit`, set by the config key
    `key` (named in the errors that say what to change)."""

    size: int
    unit: int
    key: str


def fail(message: str):
    """Ends a check: the one line a command prints for a value it cannot run with."""
    raise OptionError(message)


def median(rows: list[dict], name: str):
    """The median of `name` over the rows that have a value (trials that finish apart evaluate apart), or None."""
    values = [r[name] for r in rows if r.get(name) is not None]
    return statistics.median(values) if values else None


class AlgorithmSpec:
    """An algorithm's declaration: subclasses set the attributes and override the methods that differ.

    `name` is both the word `algo=NAME` and the section of the config its `settings` (a frozen dataclass whose
    field docs `--help` prints) fill: `NAME.KEY=VALUE`."""

    name: str
    settings: type
    doc: str
    """One line: what the algorithm is (the `algo=` key's help)."""
    implementation: str | Callable
    """"module:attribute" of the algorithm's factory (config, model, shares) -> algorithm, or the factory."""
    columns: tuple[Column, ...]
    """metrics.csv's schema, in column order (`rcnjax.columns.LOOP_COLUMNS` among them)."""
    unit: str = "gen"
    """The progress line's word for one call of `generation`."""
    units: str = "generations"
    """What the summary lines call those calls."""
    run_defaults: Mapping[str, Any] = {}
    """Run keys (`eval_every`, ...) this algorithm sets where a command gives algo=NAME and leaves them out."""
    usage: tuple[str, ...] = ()
    """(words, what they do) pairs for the command line's usage text."""
    sweeps_bodies: bool = False
    """Whether `sweep.randomize.KEY=` sweeps it (its rollouts take the scales of the bodies as data)."""

    def compose(self, values: dict[str, Any], overrides: dict[str, Any]) -> None:
        """Applies this algorithm's presets and per-task defaults to the flat `values` a config is built from,
        before the command's `overrides` (from which it takes the words it owns, such as a preset's)."""

    def check(self, config) -> None:
        """Raises ConfigError naming the first of this algorithm's values that `config` cannot run with."""

    def hyperparameters(self, config) -> tuple[str, ...]:
        """The keys `sweep.KEY=` takes: the scalar settings the training state holds as data."""
        return ()

    def sweep_owner(self, config) -> str:
        """The words an error names as what decides the sweepable keys."""
        return f"algo={self.name}"

    def parallel(self, config) -> Parallel:
        """What a generation splits over devices (default: the population, in members)."""
        return Parallel(config.population, 1, "population")

    def input_clip(self, config) -> float | None:
        """The clip on the policy's normalised inputs (None: raw inputs, unclipped)."""
        return None

    def describe(self, config) -> str:
        """The start line's words for the algorithm."""
        return self.name

    def progress(self, row: dict) -> str:
        """The progress line's words for the training side of one generation's row."""
        return ""

    def overview(self, rows: list[dict]) -> dict:
        """The values `progress` reads, for a generation of several trials (their medians, say)."""
        return {}

    def help_lines(self) -> list[str]:
        """Lines `--help` adds after the keys (sweepable keys, choices the keys do not list)."""
        return []

    def build(self, config, model, shares: int):
        """The algorithm that trains `config` (`rcnjax.loop`'s protocol)."""
        return resolve(self.implementation)(config, model, shares)


def resolve(target: str | Callable) -> Any:
    """The attribute a "module:attribute" string names (imported now), or `target` itself."""
    if not isinstance(target, str):
        return target
    module, _, attribute = target.partition(":")
    return getattr(importlib.import_module(module), attribute)
