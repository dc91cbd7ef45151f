"""es-replay and es_tasks.render: a video of a policy's episode for every simulator family.

- every family's renderer draws pictures that change as the episode goes, of the asked
  size, and drawing them leaves the episode as it is (the same observations, bit for bit, as
  without pictures: PyBullet's camera and MuJoCo's renderer read the simulation only);
- ``es-replay`` writes an MP4 and a GIF per family that decode to the frames it drew (the
  count: one per step, the first and a held last frame), whose pictures differ;
- its default episode is the policy's post-evaluation episode, noise included: the return it
  plays is the return the batch evaluation gives that episode;
- bad input is one line and exit 2.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from PIL import Image, ImageSequence

import es_tasks
from es_optimizer import replay_cli
from es_optimizer.run.config import PARAMETERS, configure
from es_optimizer.run.post_eval import post_eval_conditions
from es_optimizer.storage.policy_file import save_policy
from es_tasks.gym_env import make_env
from es_tasks.policies import initial_genome
from es_tasks.render import make_renderer

TASKS = {"mujoco": "mujoco/HalfCheetah", "pybullet": "pybullet/Hopper",
         "cartpole": "cartpole/LongDoublePole", "swarm": "swarm/Foraging"}
W, H, STEPS, FPS = 64, 48, 20, 10
HOLD = round(replay_cli.HOLD_S * FPS)


def _policy_dir(path: Path, task_name: str, config: dict | None = None) -> tuple[Path, dict]:
    """A run directory with a best_policy.yaml of a fresh genome of the task's Table-4
    network (and config.yaml of ``config`` overrides, when given)."""
    path.mkdir(parents=True, exist_ok=True)
    task = es_tasks.make(task_name)
    spec = task.settings["policy"]
    genome = initial_genome(spec, task.obs_dim, task.act_dim, np.random.default_rng(3))
    meta = {"run_id": path.name, "generation": 4, "task": task_name, "task_options": {},
            "policy": spec, "obs_dim": task.obs_dim, "act_dim": task.act_dim, "fitness": 0.0,
            "normalise": False, "behaviour": {}}
    save_policy(path, meta, genome, None, None, task.action_low, task.action_high)
    if hasattr(task, "close"):
        task.close()
    if config is not None:
        values = {p.name: p.default for p in PARAMETERS}
        values.update(task=task_name, run_id=path.name, **config)
        resolved, built = configure(values)
        (path / "config.yaml").write_text(resolved.as_yaml())
        if hasattr(built, "close"):
            built.close()
    return path, {**meta, "genome": genome}


def _distinct(frames: list[np.ndarray]) -> int:
    return len({frame.tobytes() for frame in frames})


@pytest.mark.parametrize("family", sorted(TASKS))
def test_renderer_pictures_change_and_leave_the_episode_alone(family: str) -> None:
    name = TASKS[family]
    drawn, plain = make_env(name), make_env(name)
    try:
        actions = [drawn.action_space.sample() for _ in range(STEPS)]
        renderer = make_renderer(drawn, W, H)
        obs_drawn, _ = drawn.reset(seed=11)
        obs_plain, _ = plain.reset(seed=11)
        frames = [renderer.frame()]
        for action in actions:
            obs_drawn, _, end_drawn, _, _ = drawn.step(action)
            frames.append(renderer.frame())
            obs_plain, _, end_plain, _, _ = plain.step(action)
            np.testing.assert_array_equal(obs_drawn, obs_plain)
            assert end_drawn == end_plain
            if end_drawn:
                break
        renderer.close()
    finally:
        drawn.close()
        plain.close()
    assert all(f.shape == (H, W, 3) and f.dtype == np.uint8 for f in frames)
    assert frames[0].std() > 0  # not a blank picture
    assert _distinct(frames) >= len(frames) // 2, "the pictures do not follow the episode"
    assert not np.array_equal(frames[0], frames[-1])


@pytest.mark.parametrize("family", sorted(TASKS))
def test_es_replay_writes_an_mp4_and_a_gif_per_family(tmp_path: Path, family: str,
                                                      capsys) -> None:
    run, _ = _policy_dir(tmp_path / f"run-{family}", TASKS[family])
    mp4, gif = tmp_path / f"{family}.mp4", tmp_path / f"{family}.gif"
    rc = replay_cli.main([str(run), "--seed", "3", "--max-steps", str(STEPS), "--every", "1",
                          "--fps", str(FPS), "--width", str(W), "--height", str(H),
                          "-o", str(mp4), "-o", str(gif)])
    out = capsys.readouterr()
    assert rc == 0, out.err
    steps = int(out.out.split(" over ")[1].split()[0])  # "return R over N steps"
    assert 1 <= steps <= STEPS
    with imageio.get_reader(mp4, format="FFMPEG") as reader:
        video = [np.asarray(frame) for frame in reader]
    assert len(video) == steps + 1 + HOLD  # the first picture, one a step, the last held
    assert video[0].shape == (H, W, 3)
    gif_frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(gif))]
    assert len(gif_frames) >= 2 and gif_frames[0].shape == (H, W, 3)
    assert np.abs(video[0].astype(int) - video[steps].astype(int)).mean() > 1.0
    assert not np.array_equal(gif_frames[0], gif_frames[-1])
    assert f"wrote {mp4}" in out.out and f"wrote {gif}" in out.out


@pytest.mark.parametrize(("family", "overrides"), [
    ("cartpole", {"action_noise": 0.1, "task_options": "{variant: eme}"}),
    ("pybullet", {"action_noise": 0.05, "max_steps": 40}),
])
def test_the_default_episode_is_the_post_evaluation_episode(tmp_path: Path, family: str,
                                                            overrides: dict) -> None:
    options = overrides.pop("task_options", "{}")
    run, saved = _policy_dir(tmp_path / "run", TASKS[family],
                             {"task_options": options, **overrides})
    if options != "{}":  # the policy records its task options as the run does
        text = (run / "best_policy.yaml").read_text().replace("task_options: {}",
                                                               f"task_options: {options}")
        (run / "best_policy.yaml").write_text(text)
    args = replay_cli.make_parser().parse_args(
        [str(run), "--width", "32", "--height", "24", "--every", "50", "-o",
         str(tmp_path / "r.mp4")])
    _, (episode,) = replay_cli.replay(args)
    config = replay_cli.load_config(run)
    conditions = post_eval_conditions(config, saved["generation"], None)
    assert conditions.action_noise > 0
    task = es_tasks.make(TASKS[family], **config.task_options)
    try:
        batch = task.evaluate(saved["genome"][None], saved["policy"],
                              dataclasses.replace(conditions,
                                                  episode_seeds=conditions.episode_seeds[:1],
                                                  episodes_sampled=None))
    finally:
        if hasattr(task, "close"):
            task.close()
    assert episode.seed == conditions.episode_seeds[0]
    assert episode.steps == batch.episode_steps[0, 0]
    assert episode.episode_return == pytest.approx(batch.episode_returns[0, 0], abs=1e-12)
    noiseless = replay_cli.replay(replay_cli.make_parser().parse_args(
        [*map(str, (run, "--width", 32, "--height", 24, "--every", 50, "-o",
                    tmp_path / "q.mp4")), "--no-noise"]))[1][0]
    assert noiseless.episode_return != episode.episode_return


@pytest.mark.parametrize(("argv", "message"), [
    (["{tmp}/nowhere"], "no such file or directory"),
    (["{tmp}"], "is not a rosbag2 bag"),
    (["{run}", "-o", "{tmp}/replay.avi"], "must end in .mp4 or .gif"),
    (["{run}", "-o", "{tmp}/no/such/dir/replay.gif"], "does not exist"),
    (["{run}", "--width", "63"], "even number of pixels"),
    (["{run}", "--fps", "0"], "--fps must be a number > 0"),
    (["{run}", "--episodes", "0"], "--episodes must be >= 1"),
    ([], "give a run directory or --policy"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, argv: list[str], message: str,
                                          capsys) -> None:
    run, _ = _policy_dir(tmp_path / "run", TASKS["cartpole"])
    argv = [a.format(tmp=tmp_path, run=run) for a in argv]
    try:
        rc = replay_cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert message in err[-1], err
    assert "Traceback" not in "\n".join(err)


def test_the_installed_command_runs_headless(tmp_path: Path) -> None:
    """The es-replay launcher, without a display or MUJOCO_GL: EGL is chosen by itself."""
    run, _ = _policy_dir(tmp_path / "run", TASKS["mujoco"])
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    result = subprocess.run(
        [str(Path(sys.prefix) / "bin/es-replay"), str(run), "--seed", "1", "--seconds", "0.2",
         "--width", "32", "--height", "24"], env=env, capture_output=True, text=True,
        timeout=120)
    assert result.returncode == 0, result.stderr
    assert (run / "replay.mp4").stat().st_size > 0
    assert "at most 4 steps from seeds 1.." in result.stderr  # 0.2 s of 0.05 s steps
    assert "over 4 steps (cut)" in result.stdout


def test_es_evolve_replay_option(tmp_path: Path, capsys) -> None:
    """``es-evolve --replay SECONDS``: a bad value is refused before anything starts; the
    end-of-run step writes the run's replay.mp4 (the full run: tests/system)."""
    from es_optimizer import evolve_cli

    with pytest.raises(SystemExit) as refused:
        evolve_cli.main([str(Path(evolve_cli.__file__).parents[1] / "params/double_pole.yaml"),
                         "--replay", "0", f"runs_dir:={tmp_path}"])
    assert refused.value.code == 2
    assert "--replay must be a number of seconds > 0, got 0.0" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
    run, _ = _policy_dir(tmp_path / "run", TASKS["cartpole"], {"max_steps": 50})
    evolve_cli.replay_best(run, 0.5)
    with imageio.get_reader(run / "replay.mp4", format="FFMPEG") as reader:
        assert reader.count_frames() >= 2
