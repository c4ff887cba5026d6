"""The config's section of bodies that vary in training (`randomize.KEY=SCALE`), and its check: plain data, no
JAX (the draws are `rcnjax.tasks.randomize`'s)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rcnjax.options import OptionError, checked


@dataclass(frozen=True)
class RandomizeConfig:
    """Bodies that vary in training (physics=c, Gymnasium's and brax's tasks): every episode each member's body
    anew, each value of a quantity times its own factor, uniform in [1 - SCALE, 1 + SCALE]; 0 keeps the model's."""

    body_mass: float = checked(0.0, "scale", shape=True)
    """Scale of each body's mass (its inertia with it)."""
    friction: float = checked(0.0, "scale", shape=True)
    """Scale of each geom's sliding friction."""
    actuator_gain: float = checked(0.0, "scale", shape=True)
    """Scale of each actuator's gain (force per unit of control)."""
    damping: float = checked(0.0, "scale", shape=True)
    """Scale of each joint dof's damping."""

    @property
    def scales(self) -> dict[str, float]:
        """{quantity: scale} of the quantities that vary."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v}

    def varied(self, sweep: tuple) -> dict[str, float]:
        """{quantity: scale} of the quantities that vary here or at a point of `sweep` (there at their points')."""
        swept = {key.removeprefix("randomize."): 0.0 for key, _ in sweep if key.startswith("randomize.")}
        return {k: v for k, v in dataclasses.asdict(self).items() if k in swept or v}


def check_bodies(config) -> None:
    """Raises OptionError where the config varies bodies that its physics cannot vary."""
    varied = ", ".join(f"randomize.{k}{f'={v:g}' if v else ' (swept)'}"
                       for k, v in config.randomize.varied(config.sweep).items())
    if not varied:
        return
    if config.resolved_physics != "c":
        raise OptionError(f"{varied} needs physics=c (MuJoCo's C engine gives each simulation its own model); "
                          f"physics={config.resolved_physics} has none: set physics=c")
