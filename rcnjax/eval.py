"""`python -m rcnjax.eval run=runs/<name> [episodes=10] [checkpoint=best|last] [trial=0] [video=true]
[physics=mjx|c] [solver.iterations=N] [solver.ls_iterations=N] [backend=rcnjax|gymnasium] [out=PATH]`, or
`python -m rcnjax.eval run=RUN robustness=QUANTITY:V1,V2,... [episodes=10] [checkpoint=best|last] [out=PATH]`.

Deterministic returns of a saved policy (no perturbation, no exploration), printed and written to
RUN_DIR/eval-CHECKPOINT-WHERE[-trialN].json (WHERE: the physics, or gymnasium), or OUT: each kind of evaluation
keeps its own file. `physics` and `solver.*` evaluate the policy on other physics than it trained with (unset:
the run's own), for example a policy trained with the fast MJX solver on brax's default solver.
`video=true` also renders the first evaluation episode offscreen with MuJoCo's renderer to RUN_DIR/episode.mp4
(episode.gif where no MP4 encoder is installed) at `fps=30` frames per second of simulated time: a frame every
few control steps, not one per step, since rendering costs far more than simulating (about 0.2 s a frame without
a GPU); without a display, `import rcnjax` selects MUJOCO_GL=egl.
`backend=gymnasium` runs the policy (its observation statistics and carry included) in gymnasium's own env of
a Gymnasium task (`pip install rcnjax[gym]`), a check of our returns against the reference implementation.
`robustness=body_mass:0.5,1,1.5` (or friction, actuator_gain, damping) evaluates every trial's policy on bodies
scaled by each factor (`rcnjax.robustness`), written to RUN_DIR/robustness-QUANTITY-CHECKPOINT.json or OUT.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import sys
import warnings
from dataclasses import dataclass, field
from typing import Optional

from rcnjax import options as options_lib
from rcnjax.cbuild import BuildError
from rcnjax.config import SolverConfig
from rcnjax.names import GYM_NAMES, PHYSICS, STATIONARY_NAMES
from rcnjax.files import write_atomic
from rcnjax.options import OptionError, checked, choice
from rcnjax.run_folder import RunError, RunFolder


@dataclass(frozen=True)
class EvalOptions:
    """`python -m rcnjax.eval`'s keys."""

    run: str = ""
    """The run folder."""
    episodes: int = checked(10, "eval_episodes")
    """Deterministic episodes."""
    checkpoint: str = choice("best", ("best", "last"))
    """Which policy: each trial's best evaluated one, or the last checkpoint's."""
    trial: int = 0
    """Which trial of a trials=N run."""
    video: bool = False
    """Also render the first evaluation episode to RUN/episode.mp4."""
    fps: int = checked(30, "positive")
    """Video frames per second of simulated time (at most one per control step)."""
    seed: int = 0
    """Seed of the resets."""
    width: int = checked(480, "pixels")
    """Video width in pixels."""
    height: int = checked(360, "pixels")
    """Video height in pixels."""
    physics: Optional[str] = choice(None, PHYSICS)
    """Physics to evaluate on; none: the run's own."""
    solver: SolverConfig = field(default_factory=SolverConfig)
    """Solver settings to evaluate with; none: the run's own."""
    backend: str = choice("rcnjax", ("rcnjax", "gymnasium"))
    """rcnjax's env, or gymnasium's own (Gymnasium tasks)."""
    robustness: str = ""
    """QUANTITY:V1,V2,...: every trial's policy on bodies scaled by each factor (body_mass, friction, ...), or
    push:F1,F2,... pushed along x with each force (newtons)."""
    push_step: int = checked(100, "non_negative")
    """robustness=push: the episode's step at which the push starts."""
    push_steps: int = checked(10, "positive")
    """robustness=push: how many control steps it lasts."""
    out: str = ""
    """Where the JSON goes; empty: RUN/eval-CHECKPOINT-WHERE[-trialN].json (WHERE: physics or gymnasium)."""

    def default_out(self, physics: str) -> pathlib.Path:
        """The evaluation's own file in the run folder, named by what was evaluated where."""
        where = "gymnasium" if self.backend == "gymnasium" else physics
        return pathlib.Path(self.run) / f"eval-{self.checkpoint}-{where}{f'-trial{self.trial}' if self.trial else ''}.json"

    def overrides(self) -> dict:
        """The physics settings that replace the run's own."""
        given = {"physics": self.physics, **options_lib.flatten({"solver": dataclasses.asdict(self.solver)})}
        return {key: value for key, value in given.items() if value is not None}


class RenderError(RuntimeError):
    """No OpenGL context could be made."""


def render_frames(mj_model, qpos, width: int, height: int, on_frame=None) -> list:
    """RGB frames (height, width, 3) of the model at each row of `qpos`, a camera tracking the root body;
    `on_frame(done, total)` after each."""
    import copy

    import mujoco

    mj_model = copy.copy(mj_model)  # a framebuffer of the asked size, without changing the caller's model
    mj_model.vis.global_.offwidth = max(width, mj_model.vis.global_.offwidth)
    mj_model.vis.global_.offheight = max(height, mj_model.vis.global_.offheight)
    try:
        renderer = mujoco.Renderer(mj_model, height, width)
    except Exception as error:  # the GL stack's own errors vary by platform
        raise RenderError(
            f"no OpenGL context for rendering ({type(error).__name__}: {error}); MUJOCO_GL="
            f"{os.environ.get('MUJOCO_GL', '')!r}. Install EGL or OSMesa (Debian: libegl1 or libosmesa6) and set "
            f"MUJOCO_GL=egl or MUJOCO_GL=osmesa".replace("\n", " ")
        ) from None
    data = mujoco.MjData(mj_model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = 1
    camera.distance = 3.5  # metres; stat.extent is dominated by the floor plane
    camera.elevation = -15.0
    camera.azimuth = 90.0
    frames = []
    try:
        for row in qpos:
            data.qpos[:] = row
            mujoco.mj_forward(mj_model, data)
            renderer.update_scene(data, camera)
            frames.append(renderer.render().copy())
            if on_frame:
                on_frame(len(frames), len(qpos))
    finally:
        renderer.close()
    return frames


def write_video(frames: list, path_stem: pathlib.Path, fps: float) -> pathlib.Path:
    """MP4 through imageio's ffmpeg where installed (`rcnjax[video]`), else an animated GIF through Pillow."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the MP4 encoder)

        path = path_stem.with_suffix(".mp4")
        with warnings.catch_warnings():  # imageio starts ffmpeg by fork and exec, which JAX's fork warning
            # cannot tell from a fork that goes on running Python
            warnings.filterwarnings("ignore", r"os\.fork\(\) was called", RuntimeWarning)
            imageio.mimwrite(path, frames, fps=fps, macro_block_size=1)
        return path
    except ImportError:
        from PIL import Image

        path = path_stem.with_suffix(".gif")
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return path


def deterministic_episodes(rollout, params, obs_stats, episodes: int, seed: int):
    """`rollout`'s result for `episodes` deterministic episodes of one policy (no perturbation, no exploration),
    episode i reset from the i-th key of `seed`: what every evaluation of a saved policy runs."""
    import jax
    import jax.numpy as jnp

    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (episodes, *x.shape)), params)
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    return rollout(batch, obs_stats, keys, jnp.zeros(episodes), jnp.ones(episodes, bool))


def evaluate(run_dir: pathlib.Path, episodes: int, checkpoint: str, seed: int, trial: int = 0,
             overrides: dict | None = None):
    """Returns (model, params, obs_stats, summary dict) for `episodes` deterministic episodes of a saved run,
    on the run's env or on the physics `overrides` give (see `load_policy`)."""
    import jax
    import numpy as np

    from rcnjax.rollout import make_rollout

    model, params, obs_stats, meta = RunFolder(run_dir).load_policy(checkpoint, trial, overrides)
    config = model.config
    rollout = jax.jit(make_rollout(model.env, model.policy, config.episode_length, config.chunk_length,
                                   config.input_clip))
    result = deterministic_episodes(rollout, params, obs_stats, episodes, seed)
    returns, lengths = np.asarray(result.returns), np.asarray(result.lengths)
    summary = {
        "run": str(run_dir), **meta, "episodes": episodes, "seed": seed, "physics": config.resolved_physics,
        "solver": {"iterations": int(model.env.unwrapped.sys.opt.iterations),
                   "ls_iterations": int(model.env.unwrapped.sys.opt.ls_iterations)},
        "return_mean": float(returns.mean()), "return_std": float(returns.std()),
        "return_min": float(returns.min()), "return_max": float(returns.max()),
        "returns": returns.tolist(), "lengths": lengths.tolist(),
        "distance_mean": float(np.mean(result.distances)), "distances": np.asarray(result.distances).tolist(),
    }
    return model, params, obs_stats, summary


def evaluate_in_gymnasium(model, params, obs_stats, episodes: int, seed: int) -> dict:
    """Deterministic episodes of a policy in gymnasium's own env (episode i reset with seed + i), the policy
    applied one observation at a time as in the rollout (normalised, clipped, carry kept within the episode)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from rcnjax import normalize

    config = model.config
    if config.env not in GYM_NAMES:
        raise ValueError(f"backend=gymnasium needs a Gymnasium task; this run trained on env={config.env} (brax's); "
                         f"Gymnasium tasks: {', '.join(GYM_NAMES)}")
    try:
        import gymnasium
    except ImportError:
        raise ValueError("backend=gymnasium needs gymnasium: pip install 'rcnjax[gym]'") from None
    kwargs = {} if not model.env.task.healthy_reward else {"terminate_when_unhealthy": config.terminate}
    with warnings.catch_warnings():  # the v4 tasks are the paper's, and asked for by name
        warnings.filterwarnings("ignore", r".*The environment \S+-v4 is out of date", DeprecationWarning)
        env = gymnasium.make(config.env, max_episode_steps=config.episode_length, **kwargs)
    act = jax.jit(lambda carry, obs: model.policy.apply(
        {"params": params}, carry, normalize.normalize(obs_stats, obs, config.input_clip)))
    returns, lengths, distances = [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        x_start = float(env.unwrapped.data.qpos[0])
        carry, total, length, done = model.policy.initial_carry(()), 0.0, 0, False
        while not done:
            carry, action = act(carry, jnp.asarray(obs, jnp.float32))
            obs, reward, terminated, truncated, _ = env.step(np.asarray(action, np.float64))
            total, length, done = total + float(reward), length + 1, terminated or truncated
        returns.append(total)
        lengths.append(length)
        distances.append(float(env.unwrapped.data.qpos[0]) - x_start)
    returns = np.asarray(returns)
    return {"backend": "gymnasium", "gymnasium_version": gymnasium.__version__, "episodes": episodes,
            "return_mean": float(returns.mean()), "return_std": float(returns.std()),
            "return_min": float(returns.min()), "return_max": float(returns.max()),
            "returns": returns.tolist(), "lengths": lengths, "distance_mean": float(np.mean(distances)),
            "distances": distances}


USAGE = """usage: python -m rcnjax.eval run=RUN_DIR [key=value ...]

Deterministic episodes of a saved policy, printed and written to a JSON file. Keys (default):"""


def main(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if any(a in options_lib.HELP_WORDS for a in args):
        options_lib.print_help(USAGE, EvalOptions)
        return 0
    try:
        options = options_lib.parse(EvalOptions, args, example="run=runs/<name> episodes=10")
        if not options.run:
            raise OptionError("give the run to evaluate: run=RUN_DIR (for example run=runs/hopper-rcn-s0-...)")
        RunFolder(options.run).check_is_run()
    except (OptionError, RunError) as error:
        print(f"rcnjax.eval: error: {error}", file=sys.stderr)
        return 2
    run_dir = pathlib.Path(options.run)
    if options.robustness:
        return _robustness(run_dir, options)
    try:
        overrides = options.overrides()
        episodes = 1 if options.backend == "gymnasium" else options.episodes
        model, params, obs_stats, summary = evaluate(run_dir, episodes, options.checkpoint, options.seed,
                                                     options.trial, overrides)
        if options.backend == "gymnasium":
            summary = {**{k: v for k, v in summary.items() if k not in ("physics", "solver")},
                       **evaluate_in_gymnasium(model, params, obs_stats, options.episodes, options.seed)}
    except (FileNotFoundError, ValueError, BuildError) as error:
        print(f"rcnjax.eval: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # jax's runtime errors are RuntimeErrors
        from rcnjax.tasks.physics_c import engine_failure

        failure = engine_failure(error)
        if not failure:
            raise
        print(f"rcnjax.eval: error: {failure}", file=sys.stderr)
        return 2
    where = ("gymnasium's own env" if options.backend == "gymnasium" else
             f"{summary['physics']} physics, solver {summary['solver']['iterations']}/"
             f"{summary['solver']['ls_iterations']}")
    distance = (f", forward distance {summary['distance_mean']:.2f} m" if model.config.env not in STATIONARY_NAMES
                else "")
    print(f"{run_dir} ({summary['checkpoint']} policy of trial {summary['trial']}, generation "
          f"{summary.get('generation')}): return {summary['return_mean']:.1f} +/- {summary['return_std']:.1f} (min "
          f"{summary['return_min']:.1f}, max {summary['return_max']:.1f}){distance}, over "
          f"{len(summary['returns'])} episodes on {where}; lengths {summary['lengths']}", flush=True)
    status = 0
    if options.video:
        try:
            summary["video"] = video(model, params, obs_stats, options, run_dir / "episode")
        except RenderError as error:
            print(f"rcnjax.eval: error: video=true: {error}", file=sys.stderr)
            status = 1
    out = pathlib.Path(options.out) if options.out else options.default_out(summary.get("physics", ""))
    replaced = out.exists()
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps(summary, indent=2) + "\n")
    print(f"wrote {out}" + (" (replacing the earlier evaluation of the same policy there)" if replaced else ""))
    return status


def _robustness(run_dir: pathlib.Path, options: EvalOptions) -> int:
    """`robustness=`: the run's policies at each factor, a line per trial, the JSON written."""
    from rcnjax.robustness import evaluate_robustness, parse

    try:
        quantity, values = parse(options.robustness)
        result = evaluate_robustness(run_dir, quantity, values, options.episodes, options.checkpoint, options.seed,
                                     options.push_step, options.push_steps)
    except (OptionError, FileNotFoundError, ValueError, BuildError) as error:
        print(f"rcnjax.eval: error: {error}", file=sys.stderr)
        return 2
    pushed = quantity == "push"
    for trial in result["trials"]:
        cells = ", ".join(f"{v:g}{' N' if pushed else ''}: {r:.1f}" for v, r in zip(values, trial["return_mean"]))
        print(f"{run_dir} trial {trial['trial']} ({options.checkpoint} policy), return "
              f"{'under a push of' if pushed else f'at {quantity} x'} {cells} "
              f"({'no push' if pushed else 'trained body'} {trial['nominal_return']:.1f})")
    out = pathlib.Path(options.out) if options.out else run_dir / f"robustness-{quantity}-{options.checkpoint}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


def video(model, params, obs_stats, options: EvalOptions, path_stem: pathlib.Path) -> dict:
    """Renders one deterministic episode at `options.fps` (frames done and time left shown as it goes)."""
    import time

    import jax
    import numpy as np

    from rcnjax.rollout import make_trace

    config = model.config
    trace = jax.jit(make_trace(model.env, model.policy, config.episode_length, config.input_clip))
    first = jax.random.split(jax.random.PRNGKey(options.seed), options.episodes)[0]  # the evaluation's first episode
    records = jax.device_get(trace(params, obs_stats, first))
    dt = float(model.env.dt)
    every = max(1, round(1.0 / (options.fps * dt)))  # control steps per frame
    qpos = np.asarray(records["qpos"])[np.asarray(records["alive"])][::every]
    start, shown = time.perf_counter(), [0.0]

    def on_frame(done, total):  # a line every 5 s, and the last
        spent = time.perf_counter() - start
        if spent - shown[0] >= 5.0 or done == total:
            shown[0] = spent
            print(f"video: {done}/{total} frames, {spent:.0f}s, {spent / done * (total - done):.0f}s left", flush=True)

    print(f"video: rendering {len(qpos)} frames ({options.width}x{options.height}, one every {every} control "
          f"steps: {1.0 / (every * dt):.0f} fps of simulated time)", flush=True)
    frames = render_frames(model.env.sys.mj_model, qpos, options.width, options.height, on_frame)
    path = write_video(frames, path_stem, fps=1.0 / (every * dt))
    hint = "" if path.suffix == ".mp4" else " (a GIF: pip install 'rcnjax[video]' for MP4)"
    print(f"video: {path} ({len(frames)} frames){hint}")
    return {"path": str(path), "frames": len(frames), "steps_per_frame": every,
            "length": int(records["alive"].sum()), "return": float(records["reward"].sum())}


if __name__ == "__main__":
    sys.exit(main())
