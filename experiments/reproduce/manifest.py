"""The paper's experiments (Figures 3 to 5) as cells, one per (task, configuration), each with its protocol.

A cell trains every trial of one configuration on one task in one program (`trials=`), with the paper's ES
(`es=paper`) on MuJoCo's C engine (`physics=c`; the physics is recorded in the cell's config.json). Beside the
standard cells, the ablations (`ABLATIONS`) restore behaviours of the original code one at a time (or all at once,
`es=paper-code`) on the task where we disagree with the paper's headline.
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
ABLATIONS = {  # name -> (train.py overrides, the standard config it is compared with): the original code's behaviours
    "rcn-paper-code": ({"arch": "rcn", "es": "paper-code"}, "rcn"),
    "lstm-original": ({"arch": "lstm", "gates": "original"}, "lstm"),
    "gru-original": ({"arch": "gru", "gates": "original"}, "gru"),
    "rnn-paper-code": ({"arch": "rnn", "es": "paper-code"}, "rnn"),
    "rcn-persist": ({"arch": "rcn", "carry": "persist"}, "rcn"),
    "rcn-shared-noise": ({"arch": "rcn", "es.shared_noise": "true"}, "rcn"),
    "gru-paper-code": ({"arch": "gru", "es": "paper-code"}, "gru"),
    "lstm-paper-code": ({"arch": "lstm", "es": "paper-code"}, "lstm"),
}
ABLATION_TASKS = ("HalfCheetah-v4",)
"""Where the ablations run: the task whose headline (RCN-32 above RNN-32, GRU/LSTM far below) we do not reproduce."""
WALK = {  # name -> (train.py overrides, the tasks it runs on): can the paper's ES walk once standing no longer pays?
    "rcn-alive-shift": ({"arch": "rcn", "es.alive_shift": "1"}, ("Walker2d-v4",)),
    "mlp-alive-shift": ({"arch": "mlp", "es.alive_shift": "1"}, ("Walker2d-v4",)),
}
"""es=paper with its survival bonus subtracted from the fitness (`es.alive_shift=1`, as ARS does): beside the
protocol, not in the paper; reported apart from the paper's cells."""
FUTURE_WORK = {  # name -> (train.py overrides, the tasks it runs on): the paper's section 7
    "tcn": ({"arch": "tcn"}, ("HalfCheetah-v4", "Swimmer-v4")),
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
        """The train.py key=value settings of this cell (an ablation's `es=` replaces `es=paper`)."""
        extra = {**CONFIGS, **ABLATIONS, **WALK, **FUTURE_WORK}[self.config][0]
        return {"env": self.task, "es": "paper", "physics": "c", "trials": str(self.trials),
                "timesteps": str(self.timesteps), **extra}


def cells(protocol: str | None = None) -> list[Cell]:
    """Every cell in the campaign's order, at `protocol` (default: full): the ablations first (the most
    explanatory first), then the standard cells task by task (HalfCheetah-v4, Swimmer-v4, Walker2d-v4, Hopper-v4),
    then the `WALK` pair, then Humanoid-v4's standard cells (the slowest), then the future work's."""
    protocol = protocol or "full"
    ablations = [Cell(t, a, protocol) for t in ABLATION_TASKS for a in ABLATIONS]
    standard = [Cell(t, c, protocol) for t in TASKS for c in CONFIGS]
    last = [cell for cell in standard if cell.task == "Humanoid-v4"]
    walk = [Cell(t, name, protocol) for name, (_, tasks) in WALK.items() for t in tasks]
    future = [Cell(t, name, protocol) for name, (_, tasks) in FUTURE_WORK.items() for t in tasks]
    return ablations + [cell for cell in standard if cell not in last] + walk + last + future
