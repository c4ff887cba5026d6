"""The paper's experiments (Figures 3 to 5) as cells, one per (task, configuration), each with its protocol.

A cell trains every trial of one configuration on one task in one program (`trials=`), with the paper's ES
(`es=paper`) on MuJoCo's C engine (`physics=c`; the physics is recorded in the cell's config.json).
"""

from __future__ import annotations

import dataclasses

TASKS = ("HalfCheetah-v4", "Swimmer-v4", "Walker2d-v4", "Hopper-v4", "Humanoid-v4")
CONFIGS = {  # name -> (train.py overrides, figures it appears in)
    "mlp": ({"arch": "mlp"}, (3,)),
    "scn": ({"arch": "scn"}, (3,)),
    "rnn": ({"arch": "rnn"}, (3, 5)),
    "rcn": ({"arch": "rcn"}, (3, 4)),
    "rcn-bias": ({"arch": "rcn", "use_bias": "true"}, (4,)),
    "gru": ({"arch": "gru"}, (5,)),
    "lstm": ({"arch": "lstm"}, (5,)),
}
PROTOCOLS = {  # name -> (trials, timesteps per trial)
    "full": (10, 10_000_000),
    "quick": (5, 1_000_000),
}
QUICK_TRIALS = {"Humanoid-v4": 3}
"""Fewer trials where a quick cell would take too long on a CPU."""


@dataclasses.dataclass(frozen=True)
class Cell:
    """One (task, configuration) at one protocol."""

    task: str
    config: str
    protocol: str

    @property
    def name(self) -> str:
        return f"{self.task}-{self.config}"

    @property
    def trials(self) -> int:
        trials, _ = PROTOCOLS[self.protocol]
        return QUICK_TRIALS.get(self.task, trials) if self.protocol == "quick" else trials

    @property
    def timesteps(self) -> int:
        return PROTOCOLS[self.protocol][1]

    def overrides(self) -> dict[str, str]:
        """The train.py key=value settings of this cell."""
        extra, _ = CONFIGS[self.config]
        return {"env": self.task, "es": "paper", "physics": "c", "trials": str(self.trials),
                "timesteps": str(self.timesteps), **extra}


def planned_protocol(task: str, config: str) -> str:
    """The campaign's plan, by value: HalfCheetah-v4 in full, Swimmer-v4's Figure 3 in full, the rest quick."""
    if task == "HalfCheetah-v4" or (task == "Swimmer-v4" and 3 in CONFIGS[config][1]):
        return "full"
    return "quick"


def cells(protocol: str | None = None) -> list[Cell]:
    """Every cell in the campaign's order (the most valuable first), at `protocol` or at the planned one."""
    ordered = [(t, c) for t in TASKS for c in CONFIGS]
    ordered.sort(key=lambda tc: (planned_protocol(*tc) != "full", TASKS.index(tc[0])))
    return [Cell(t, c, protocol or planned_protocol(t, c)) for t, c in ordered]
