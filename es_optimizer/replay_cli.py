"""``es-replay runs/<id> [-o replay.mp4] [-o replay.gif]``: watch a run's best policy.

Plays the best policy of a run directory (or of ``--policy``: a ``best_policy.yaml``, the
directory holding one, or a bag, whose last ``/es/best`` is used) on the task's step-by-step
env (:mod:`es_tasks.gym_env`, the batch evaluation's own simulator code) and writes a
headless MP4 and/or GIF with the return so far and the task's behaviour measure (distance,
displacement, steps balanced, food delivered) on every frame (:mod:`es_tasks.render`).

The episodes default to those of the policy's own post-evaluation, with its action noise:
the first ``--episodes`` held-out seeds of the generation that selected the policy, read
from the run's ``config.yaml``, so the return on the last frame is that episode's score in the
post-evaluation. ``--seed S`` plays seeds S, S+1, ...; ``--no-noise`` drops the noise.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from es_optimizer.ros.foreign import use_own_ros

DEFAULT_NAME = "replay.mp4"
PROGRESS_EVERY = 100  # frames between progress lines on stderr
HOLD_S = 0.5  # the last frame of an episode stays this long


class ReplayError(Exception):
    """Bad input: one line for the user, exit 2."""


@dataclass
class Source:
    """A policy to replay and the run directory it belongs to, if known (its
    ``config.yaml`` gives the post-evaluation's seeds and noise)."""

    best: Any  # es_optimizer.run.records.BestPolicy
    run_dir: Path | None
    described: str
    home: Path  # where the replay goes by default: the run directory or the policy's


def run_dir_of(path: Path, run_id: str) -> Path | None:
    """The run directory of the policy at ``path`` (``runs/<id>``, its ``best_policy.yaml``,
    its ``bag/`` or a file in it): the nearest directory up whose ``config.yaml`` is of the
    policy's run."""
    for candidate in (path, path.parent, path.parent.parent):
        config = candidate / "config.yaml"
        if candidate.is_dir() and config.is_file():
            try:
                if (yaml.safe_load(config.read_text()) or {}).get("run_id") == run_id:
                    return candidate
            except (OSError, yaml.YAMLError, AttributeError):
                return None
    return None


def load_source(path: Path) -> Source:
    """The policy at ``path``: a run directory, its ``best_policy.yaml``, or a bag (its last
    ``/es/best``), read as the controller reads it (:mod:`es_optimizer.controller`)."""
    from es_optimizer.controller import DeployError, load_policy_source

    try:
        best, described = load_policy_source(path)
    except DeployError as exc:
        raise ReplayError(str(exc)) from exc
    from es_optimizer.storage.policy_file import YAML_NAME

    run_dir = run_dir_of(path, best.run_id)
    home = run_dir or next((d for d in (path, path.parent) if (d / YAML_NAME).is_file()),
                           Path("."))
    return Source(best, run_dir, described, home)


def load_config(run_dir: Path | None) -> Any | None:
    """The run's resolved configuration (``config.yaml``), or None without one."""
    from es_optimizer.run.config import RunConfig

    if run_dir is None or not (run_dir / "config.yaml").is_file():
        return None
    try:
        return RunConfig(**yaml.safe_load((run_dir / "config.yaml").read_text()))
    except (TypeError, yaml.YAMLError) as exc:
        raise ReplayError(f"{run_dir / 'config.yaml'} is not a run configuration of this "
                          f"es_ros2: {exc}") from exc


@dataclass(frozen=True)
class Episodes:
    """Which episodes to play and with what noise."""

    seeds: list[int]
    noise_key: int | None  # the post-evaluation's stream, when its noise is replayed
    noise_std: float
    origin: str  # for the user: where the seeds come from


def choose_episodes(config: Any | None, generation: int, count: int, seed: int | None,
                    noise: bool) -> Episodes:
    """``--seed``'s seeds, else the policy's post-evaluation seeds (else its final test's,
    for a run without post-evaluation), else seeds 0, 1, ... without a config."""
    from es_optimizer.run.post_eval import final_test_conditions, post_eval_conditions

    if config is None:
        first = 0 if seed is None else seed
        return Episodes([first + i for i in range(count)], None, 0.0,
                        f"seeds {first}.. (no config.yaml beside the policy)" if seed is None
                        else f"seeds {first}..")
    if config.post_eval_episodes:
        wider = dataclasses.replace(config, post_eval_episodes=max(count,
                                                                   config.post_eval_episodes))
        conditions = post_eval_conditions(wider, generation, None)  # a prefix of the same seeds
        origin = f"the post-evaluation of generation {generation}"
    else:
        conditions = final_test_conditions(config, None, max(count, 1))
        origin = "the final test"
    std = float(config.action_noise) if noise else 0.0
    key = int(conditions.noise_keys[0]) if std > 0 else None
    if seed is not None:
        return Episodes([seed + i for i in range(count)], key, std,
                        f"seeds {seed}.. with the noise of {origin}" if key is not None
                        else f"seeds {seed}..")
    return Episodes([int(s) for s in conditions.episode_seeds[:count]], key, std, origin)


class TeamActor:
    """The controller of ``best`` (:class:`es_optimizer.controller.Controller`, as on a robot):
    one copy per robot of a swarm, each with its own recurrent state, as the batch evaluation
    runs a homogeneous team; one elsewhere.

    A policy with bin outputs but no recorded bounds (PyBullet: the task has none, its
    evaluation spans ±1) gets the env's action bounds, which are the bounds the batch
    evaluation gives the policy in every family.
    """

    def __init__(self, best: Any, env: Any) -> None:
        from es_optimizer.controller import Controller, DeployError

        if best.action_low is None and best.policy_spec.get("output") == "bins":
            low, high = (np.reshape(bound, (-1, best.act_dim))[0].astype(np.float64)
                         for bound in (env.action_space.low, env.action_space.high))
            best = dataclasses.replace(best, action_low=low, action_high=high)
        self.robots = env.task.params.robots if env.task.family == "swarm" else None
        try:
            self.controllers = [Controller(best) for _ in range(self.robots or 1)]
        except DeployError as exc:
            raise ReplayError(str(exc)) from exc

    def reset(self) -> None:
        for controller in self.controllers:
            controller.reset()

    def act(self, observation: np.ndarray) -> np.ndarray:
        if self.robots is None:
            return self.controllers[0].act(observation)
        return np.stack([c.act(row) for c, row in
                         zip(self.controllers, observation, strict=True)])


def output_paths(given: list[Path] | None, home: Path) -> list[Path]:
    """``-o`` as given, else ``<home>/replay.mp4``."""
    return given or [home / DEFAULT_NAME]


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="es-replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, nargs="?",
                        help="run directory, e.g. runs/<run_id> (or a policy, as --policy)")
    parser.add_argument("--policy", type=Path,
                        help="policy to play instead of the run's: best_policy.yaml, its "
                             "directory, or a bag (its last /es/best)")
    parser.add_argument("-o", "--output", type=Path, action="append",
                        help="output .mp4 or .gif; repeat for both (default "
                             "<run>/replay.mp4)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes to play (1)")
    parser.add_argument("--seed", type=int, help="first episode seed (default: the policy's "
                                                 "post-evaluation episodes)")
    parser.add_argument("--no-noise", action="store_true",
                        help="play without the post-evaluation's action noise")
    parser.add_argument("--max-steps", type=int,
                        help="episode length limit (default: the run's max_steps)")
    parser.add_argument("--seconds", type=float,
                        help="cut each episode after this many simulated seconds")
    parser.add_argument("--fps", type=float, default=25.0, help="frames per second (25)")
    parser.add_argument("--every", type=int,
                        help="draw every N-th step (default: real time at --fps)")
    parser.add_argument("--width", type=int, default=480, help="frame width (480)")
    parser.add_argument("--height", type=int, default=360, help="frame height (360)")
    return parser


def _check(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    if args.run is None and args.policy is None:
        parser.error("give a run directory or --policy")
    for name, value, low in (("--episodes", args.episodes, 1), ("--max-steps", args.max_steps, 1),
                             ("--every", args.every, 1)):
        if value is not None and value < low:
            parser.error(f"{name} must be >= {low}, got {value}")
    for name, value in (("--fps", args.fps), ("--seconds", args.seconds)):
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"{name} must be a number > 0, got {value}")


def replay(args: argparse.Namespace) -> tuple[list[Path], list[Any]]:
    """Play and write: the files written and the episodes played
    (:class:`es_tasks.render.episode.Episode`)."""
    from es_optimizer.controller import ObservationError
    from es_tasks import render
    from es_tasks.gym_env import make_env
    from es_tasks.render.episode import frame_interval, play
    from es_tasks.render.writer import VideoWriter

    source = load_source(args.policy if args.policy is not None else args.run)
    run_dir, home = source.run_dir, source.home
    if args.run is not None and args.policy is not None:  # the run's episodes, another policy
        if not args.run.is_dir():
            raise ReplayError(f"run {args.run}: not a run directory")
        run_dir = args.run if (args.run / "config.yaml").is_file() else None
        home = args.run
    best = source.best
    config = load_config(run_dir)
    if config is not None and config.task != best.task:
        raise ReplayError(f"the policy is for {best.task}, the run {run_dir} for "
                          f"{config.task}")
    paths = output_paths(args.output, home)
    try:
        writer = VideoWriter(paths, args.fps)
    except ValueError as exc:
        raise ReplayError(str(exc)) from exc
    max_steps = args.max_steps or (config.max_steps if config is not None else None)
    try:
        env = make_env(best.task, max_steps=max_steps, **best.task_options)
    except (KeyError, ValueError, TypeError) as exc:
        raise ReplayError(f"cannot make the env of {best.task}: {exc}") from exc
    renderer = None
    try:
        renderer = render.make_renderer(env, args.width, args.height)
        steps = env.max_steps
        if args.seconds is not None:
            steps = min(steps, max(1, math.ceil(args.seconds / renderer.dt)))
        episodes = choose_episodes(config, best.generation, args.episodes, args.seed,
                                   not args.no_noise)
        actor = TeamActor(best, env)
        noise = None
        if episodes.noise_key is not None:
            key, std = episodes.noise_key, episodes.noise_std
            noise = lambda seed: env.batch_noise(key, std, seed)  # noqa: E731
        every = args.every or frame_interval(args.fps, renderer.dt)
        print(f"es-replay: {best.task} policy of generation {best.generation} "
              f"({source.described}); {len(episodes.seeds)} episode(s) of at most "
              f"{steps} steps from {episodes.origin}"
              f"{f', action noise {episodes.noise_std:g}' if noise else ''}; a frame every "
              f"{every} step(s)", file=sys.stderr)

        def progress(frames: int, episode: int, step: int) -> None:
            if frames % PROGRESS_EVERY == 0:
                print(f"es-replay: {frames} frames (episode {episode + 1}, step {step})",
                      file=sys.stderr)

        title = f"{best.task}  gen {best.generation}"
        try:
            played = play(env, actor, episodes.seeds, renderer, writer, every=every,
                          noise=noise, title=title, hold_frames=round(HOLD_S * args.fps),
                          cut_after=steps, on_frame=progress)
        except ObservationError as exc:  # a simulation gone non-finite, say
            raise ReplayError(f"the controller refused an observation: {exc}") from exc
    finally:
        if renderer is not None:
            renderer.close()
        env.close()
    return writer.close(), played


def main(argv: list[str] | None = None) -> int:
    use_own_ros("es-replay")
    parser = make_parser()
    args = parser.parse_args(argv)
    _check(parser, args)
    from es_tasks.render import RenderError

    try:
        written, played = replay(args)
    except (ReplayError, RenderError) as exc:
        print(f"es-replay: error: {exc}", file=sys.stderr)
        return 2
    for episode in played:
        print(f"episode seed {episode.seed}: return {episode.episode_return:.6g} over "
              f"{episode.steps} steps ({episode.end}); {episode.measure}")
    for path in written:
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
