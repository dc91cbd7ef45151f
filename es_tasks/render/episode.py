"""Episodes of a step-by-step env played by a policy, drawn frame by frame into a video.

:func:`play` is the loop: reset the env to an episode seed, then act, step and draw, with
the return so far and the task's behaviour measure written on every frame. The policy is any
:class:`Actor` (``es_optimizer.replay_cli`` makes one of a saved policy); the noise, if any, is
the batch's (:meth:`~es_tasks.gym_env.TaskEnv.batch_noise`), so that a replay of a
post-evaluation episode shows the very episode the post-evaluation scored.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from es_tasks.render.base import Renderer
from es_tasks.render.overlay import write_lines
from es_tasks.render.writer import VideoWriter

Noise = Callable[[int], np.ndarray]


class Actor(Protocol):
    """A policy with its memory: ``reset()`` at an episode's start, then ``act(obs)``."""

    def reset(self) -> None: ...

    def act(self, observation: np.ndarray) -> np.ndarray: ...


@dataclass
class Episode:
    """What one played episode came to (the numbers its last frame shows)."""

    seed: int
    steps: int = 0
    episode_return: float = 0.0
    terminated: bool = False
    end: str = ""  # "ended" (the task's end), "time limit" (max_steps) or "cut" (cut_after)
    info: dict[str, Any] = field(default_factory=dict)
    measure: str = ""


def frame_interval(fps: float, dt: float) -> int:
    """Steps between frames for real time at ``fps``: one frame every ``1 / (fps · dt)``
    control steps of ``dt`` seconds (at least every step)."""
    return max(1, round(1.0 / (fps * dt)))


def play(env: Any, actor: Actor, seeds: Sequence[int], renderer: Renderer,
         writer: VideoWriter, *, every: int = 1, noise: Callable[[int], Noise] | None = None,
         title: str = "", hold_frames: int = 0, cut_after: int | None = None,
         on_frame: Callable[[int, int, int], None] | None = None) -> list[Episode]:
    """Play one episode per seed of ``seeds`` on ``env`` with ``actor``, drawing a frame at
    the start, after every ``every``-th step and after the last one, each ``hold_frames``
    times more at the end. ``cut_after`` steps end an episode early (the env's own limit
    stays, with what depends on it: the double pole's reward per step). ``noise(seed)``
    gives the action noise of an episode (``noise(seed)(t)`` is added to the action of step
    t). ``on_frame(frames, episode, step)`` is called after each frame written (progress)."""
    episodes = []
    for j, seed in enumerate(seeds):
        heading = f"{title}  episode {j + 1}/{len(seeds)}" if len(seeds) > 1 else title
        episode = Episode(seed=int(seed))
        obs, episode.info = env.reset(seed=int(seed))
        actor.reset()
        episode_noise = noise(int(seed)) if noise is not None else None

        def draw(status: str = "", times: int = 1, episode: Episode = episode,
                 heading: str = heading, j: int = j) -> None:
            episode.measure = renderer.describe(episode.info)
            lines = [heading, f"step {episode.steps}  return {episode.episode_return:.5g}"
                     + (f"  {status}" if status else ""), episode.measure]
            picture = write_lines(renderer.frame(), [line for line in lines if line])
            for _ in range(times):
                writer.add(picture)
                if on_frame is not None:
                    on_frame(writer.frames, j, episode.steps)

        draw()
        while True:
            action = np.asarray(actor.act(obs), dtype=np.float64)
            if episode_noise is not None:
                action = action + np.reshape(episode_noise(episode.steps), action.shape)
            obs, reward, terminated, truncated, episode.info = env.step(action)
            episode.steps += 1
            episode.episode_return += reward
            cut = cut_after is not None and episode.steps >= cut_after
            if terminated or truncated or cut:
                episode.terminated = bool(terminated)
                episode.end = "ended" if terminated else "time limit" if truncated else "cut"
                draw(f"({episode.end})", 1 + hold_frames)
                break
            if episode.steps % every == 0:
                draw()
        episodes.append(episode)
    return episodes
