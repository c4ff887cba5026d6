"""Bodies that vary: each member's own model values, drawn per episode from its reset's key, or set to a fixed
scale (a robustness evaluation), for the physics that gives each simulation its own model (`physics=c`, through
MuJoCo's per-simulation model fields: `rcnjax.tasks.physics_c`).

A quantity (`QUANTITIES`) is one factor per body, geom, actuator or dof, multiplying the model's values: drawn
uniform in [1 - scale, 1 + scale] where training randomises it (`randomize.KEY=SCALE`), or a given factor.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class Quantity(NamedTuple):
    """What one factor multiplies: the rows of these mjModel fields (all their columns, or one)."""

    fields: tuple[str, ...]
    column: int | None = None
    doc: str = ""


QUANTITIES: dict[str, Quantity] = {
    "body_mass": Quantity(("body_mass", "body_inertia"), None, "each body's mass, and its inertia with it"),
    "friction": Quantity(("geom_friction",), 0, "each geom's sliding friction"),
    "actuator_gain": Quantity(("actuator_gainprm",), 0, "each actuator's gain (the force per unit of control)"),
    "damping": Quantity(("dof_damping",), None, "each joint dof's damping"),
}
"""randomize.KEY / robustness quantity -> what its factors scale."""


def model_fields(quantities) -> tuple[str, ...]:
    """The mjModel fields that the `quantities` (names of QUANTITIES) vary, in QUANTITIES' order."""
    return tuple(f for name, q in QUANTITIES.items() if name in quantities for f in q.fields)


def scaled(model, factors: Mapping[str, jax.Array]) -> dict[str, jax.Array]:
    """The values of `model_fields(factors)`: the model's, each row times its quantity's factor (`factors`:
    {quantity: (rows,) array}), in the dtype of the precision they are computed in."""
    out = {}
    for name, factor in factors.items():
        quantity = QUANTITIES[name]
        for field in quantity.fields:
            nominal = jnp.asarray(np.asarray(getattr(model, field)))
            column = factor.reshape(-1, *[1] * (nominal.ndim - 1)).astype(nominal.dtype)
            if quantity.column is None:
                out[field] = nominal * column
            else:
                out[field] = nominal.at[:, quantity.column].multiply(column[:, 0])
    return out


def rows(model, name: str) -> int:
    """How many factors quantity `name` has on `model` (its fields' leading size)."""
    return int(np.shape(getattr(model, QUANTITIES[name].fields[0]))[0])


def draw(key: jax.Array, model, scales: Mapping[str, float]) -> dict[str, jax.Array]:
    """One member's factors for one episode ({quantity: (rows,) float32}, for `scaled`): each quantity of `scales`
    with a factor per row uniform in [1 - scale, 1 + scale], from its own key (fold_in(key, its index in
    QUANTITIES)). A scale of 0 gives factors of exactly 1."""
    factors = {}
    for index, name in enumerate(QUANTITIES):
        if name in scales:
            u = jax.random.uniform(jax.random.fold_in(key, index), (rows(model, name),), minval=-1.0, maxval=1.0)
            factors[name] = 1.0 + scales[name] * u
    return factors


def fixed(model, factors: Mapping[str, float]) -> dict[str, jax.Array]:
    """Every row of each quantity at one factor ({quantity: (rows,) float32}, for `scaled`)."""
    return {name: jnp.full((rows(model, name),), factor, jnp.float32) for name, factor in factors.items()}
