"""orbax save and restore of the whole training state, the last few generations and the best policy.

orbax writes each checkpoint into a temporary folder and renames it when complete, so a run killed at any moment,
mid-write included, leaves its earlier checkpoints intact and an unfinished one that is never read.
"""

from __future__ import annotations

import pathlib
from typing import Any

import orbax.checkpoint as ocp

from rcnjax.trainer import TrainState


def _manager(folder: pathlib.Path, keep: int) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True, enable_async_checkpointing=False)
    return ocp.CheckpointManager(folder.resolve(), options=options)


class Checkpoints:
    """The checkpoints of one run folder: `checkpoints/` (last `keep` generations) and `best/` (one policy)."""

    def __init__(self, run_dir: str | pathlib.Path, keep: int = 3):
        run_dir = pathlib.Path(run_dir)
        self.last = _manager(run_dir / "checkpoints", keep)
        self.best = _manager(run_dir / "best", 1)

    def save(self, state: TrainState, meta: dict[str, Any]) -> None:
        """Saves the whole state under its generation number, with JSON metadata (config, wall time...)."""
        step = int(state.generation)
        if step in self.last.all_steps():
            return
        self.last.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)))
        self.last.wait_until_finished()

    def save_best(self, state: TrainState, eval_return: float) -> None:
        """Keeps the mean policy (parameters and observation statistics) of the best evaluation so far."""
        policy = {"params": state.params, "obs_stats": state.obs_stats}
        meta = {"generation": int(state.generation), "eval_return": float(eval_return)}
        step = int(state.generation)
        self.best.save(step, args=ocp.args.Composite(policy=ocp.args.StandardSave(policy), meta=ocp.args.JsonSave(meta)),
                       force=True)
        self.best.wait_until_finished()

    def best_meta(self) -> dict[str, Any] | None:
        """Generation and eval_return of the saved best policy, or None."""
        step = self.best.latest_step()
        if step is None:
            return None
        return self.best.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]

    def latest_step(self) -> int | None:
        """Generation of the newest complete checkpoint, or None."""
        return self.last.latest_step()

    def restore(self, template: TrainState, step: int | None = None) -> tuple[TrainState, dict[str, Any]]:
        """The state (shaped like `template`) and metadata of generation `step` (default: the newest)."""
        step = self.last.latest_step() if step is None else step
        restored = self.last.restore(
            step, args=ocp.args.Composite(state=ocp.args.StandardRestore(template), meta=ocp.args.JsonRestore()))
        return restored["state"], restored["meta"]

    def restore_policy(self, template: TrainState, which: str) -> tuple[Any, Any, dict[str, Any]]:
        """(params, obs_stats, meta) of the `best` policy or of the `last` checkpoint."""
        if which == "best" and self.best.latest_step() is not None:
            policy = {"params": template.params, "obs_stats": template.obs_stats}
            restored = self.best.restore(
                self.best.latest_step(),
                args=ocp.args.Composite(policy=ocp.args.StandardRestore(policy), meta=ocp.args.JsonRestore()))
            return restored["policy"]["params"], restored["policy"]["obs_stats"], restored["meta"]
        state, meta = self.restore(template)
        return state.params, state.obs_stats, {"generation": int(state.generation), **meta}

    def close(self) -> None:
        self.last.close()
        self.best.close()


def load_policy(run_dir: str | pathlib.Path, which: str = "best"):
    """(setup, params, obs_stats, meta) of a saved run: its `best` policy (falling back to `last`) or `last`."""
    import json

    import jax

    from rcnjax.config import from_dict
    from rcnjax.trainer import make_setup

    run_dir = pathlib.Path(run_dir)
    setup = make_setup(from_dict(json.loads((run_dir / "config.json").read_text())))
    checkpoints = Checkpoints(run_dir, keep=setup.config.keep_checkpoints)
    try:
        if checkpoints.latest_step() is None and checkpoints.best.latest_step() is None:
            raise FileNotFoundError(f"{run_dir} has no checkpoint yet")
        template = setup.init(jax.random.PRNGKey(setup.config.seed))
        params, obs_stats, meta = checkpoints.restore_policy(template, which)
    finally:
        checkpoints.close()
    return setup, params, obs_stats, {"checkpoint": which, **meta}
