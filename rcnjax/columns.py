"""The metrics.csv schema's parts: a column, and the columns every algorithm's schema holds."""

from __future__ import annotations

from typing import NamedTuple


class Column(NamedTuple):
    """One column of metrics.csv."""

    name: str
    kind: type  # int or float
    source: str  # "generation": from the generation's metrics; "evaluation": the same, empty when not evaluated;
    # "host": measured around the program ("trial", and the wall-clock columns)
    wall_clock: bool = False  # depends on the machine's speed or on the other trials, not on the seed

    def value(self, x) -> int | float:
        """`x`, one value of a generation's metrics, as this column's Python type; a float32 as the float of its
        shortest decimal form (837.99554, not 837.9955444335938): metrics.csv writes it in about half the digits,
        and it reads back as the same float32."""
        if self.kind is float and str(getattr(x, "dtype", "")) == "float32":  # numpy's or JAX's
            return float(str(x))
        return self.kind(x)


GENERATION = Column("generation", int, "generation")
TRIAL = Column("trial", int, "host")
TIMESTEPS = Column("timesteps", int, "generation")
EVAL_RETURN = Column("eval_return", float, "evaluation")
STEPS_PER_SECOND = Column("steps_per_second", float, "host", wall_clock=True)
WALL_SECONDS = Column("wall_seconds", float, "host", wall_clock=True)
EVAL_LENGTH = Column("eval_length", float, "evaluation")
EVAL_DISTANCE = Column("eval_distance", float, "evaluation")
GENERATION_TIMESTEPS = Column("generation_timesteps", int, "generation")
"""Columns every algorithm of rcnjax writes beside the loop's: its evaluations' length and forward distance, and
the alive steps of the generation (what the loop's rate counts)."""
LOOP_COLUMNS = (GENERATION, TRIAL, TIMESTEPS, EVAL_RETURN, STEPS_PER_SECOND, WALL_SECONDS)
"""The columns every algorithm's schema holds: the loop writes trial and the wall clock, and the run layer reads
eval_return (best policies, summaries)."""



def schema(training: tuple[Column, ...], others: tuple[Column, ...]) -> tuple[Column, ...]:
    """An algorithm's metrics.csv schema, in column order: the loop's columns, with the algorithm's `training`
    columns after `timesteps` and its `others` last."""
    return (GENERATION, TRIAL, TIMESTEPS, *training, EVAL_RETURN, STEPS_PER_SECOND, WALL_SECONDS, *others)

def names(columns: tuple[Column, ...]) -> tuple[str, ...]:
    return tuple(c.name for c in columns)


def wall_clock(columns: tuple[Column, ...]) -> tuple[str, ...]:
    """The columns that depend on the machine's speed, or on the other trials of the program, not on the seed."""
    return tuple(c.name for c in columns if c.wall_clock)
