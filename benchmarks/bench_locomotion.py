"""Env-steps/s per core of the locomotion tasks, against the simulator and the reference envs.

For every task, measured side by side in one process (one core), interleaved over rounds so
that a busy machine slows every column alike (the median round is printed):

- ``ours``: ``task.evaluate`` on a batch of candidates with the paper's policy (Table 4; the
  initial genome plus OpenAI-ES-sized perturbations, σ = 0.02), a normaliser, action noise 0.01
  and observation sampling 0.01, as in a generation of the paper's runs;
- ``raw``: the bare simulator on the same model and frame skip (MuJoCo ``mj_step`` on one
  ``MjData``; PyBullet ``stepSimulation`` on the task's world) with constant zero controls, no
  policy — the physical limit;
- ``replay``: the bare simulator again, but replaying the reference run's actions and episode
  resets, because the physics costs more when joints move and hit their limits (Swimmer's
  bins drive it hard) than when the robot rests: ours/replay isolates our own overhead;
- ``ref``: gymnasium's ``<Env>-v5`` / ``pybullet_envs_gymnasium``'s env (as ``gymnasium.make``
  builds it) stepping the same policies, normaliser and noise, one env at a time (each episode
  builds its candidate's policy, as an evaluator stepping one env would).

Targets: MuJoCo ours/raw ≥ 0.8 and ours/ref ≥ 2; PyBullet ours/ref ≥ 1.5 (the
authors' rates, from their hardware, are in docs/reference.md §2: figures, not a ratio).
And ours/replay ≥ 0.9 (MuJoCo) and ≥ 0.8 (PyBullet), printed as ``(≥…)`` checks.
Prints figures, asserts nothing. On a machine shared with other work, ``--cpu-time`` times
each column by the process's CPU time, so that time spent waiting for a core counts in no
column. Example::

    .venv/bin/python benchmarks/bench_locomotion.py --tasks mujoco/HalfCheetah pybullet/Hopper \\
        --seconds 1 --rounds 3
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core: no BLAS thread pools

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import es_tasks  # noqa: E402
from es_tasks import EvalConditions  # noqa: E402
from es_tasks.mujoco.assets import mujoco_warnings_to_python  # noqa: E402
from es_tasks.normaliser import RunningStats, normalise  # noqa: E402
from es_tasks.policies import initial_genome, make_policy  # noqa: E402

GYM_IDS = {
    "mujoco": {n: f"{n}-v5" for n in
               ("Swimmer", "Hopper", "HalfCheetah", "Walker2d", "Ant", "Humanoid")},
    "pybullet": {"Hopper": "HopperBulletEnv-v0", "HalfCheetah": "HalfCheetahBulletEnv-v0",
                 "Ant": "AntBulletEnv-v0", "Walker2d": "Walker2DBulletEnv-v0",
                 "Humanoid": "HumanoidBulletEnv-v0"},
}  # fmt: skip
SIGMA = 0.02


CLOCK = time.perf_counter  # --cpu-time: time.process_time


def timed(chunk: Callable[[], int], seconds: float) -> float:
    """Steps per second of repeated ``chunk()`` calls (each returns its step count)."""
    steps, start = 0, CLOCK()
    while True:
        steps += chunk()
        elapsed = CLOCK() - start
        if elapsed >= seconds:
            return steps / elapsed


class Setup:
    """Everything one task's measurements share: task, genomes, normaliser, reference env."""

    def __init__(self, name: str, batch: int, max_steps: int) -> None:
        self.name, self.max_steps = name, max_steps
        self.family, self.robot = name.split("/")
        self.task = es_tasks.make(name)
        spec = self.task.settings["policy"]
        self.spec = spec
        rng = np.random.default_rng(0)
        base = initial_genome(spec, self.task.obs_dim, self.task.act_dim, rng)
        noise = rng.standard_normal((batch, base.size)).astype(np.float32)
        self.genomes = base + SIGMA * noise
        stats = RunningStats(self.task.obs_dim)
        stats.merge(rng.normal(size=self.task.obs_dim), 1.0 + rng.random(self.task.obs_dim), 1.0)
        self.normaliser = stats.normaliser()
        self.generation = 0
        with mujoco_warnings_to_python(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if self.family == "pybullet":
                import pybullet_envs_gymnasium  # noqa: F401 (registers the envs)
            self.ref_env = gymnasium.make(GYM_IDS[self.family][self.robot])
        episodes = getattr(self.task, "episodes", None)  # MuJoCo: bins need the bounds
        self.bounds = (episodes.action_low, episodes.action_high) if episodes else (None, None)
        self.ref_rng = np.random.default_rng(1)
        self.ref_episodes = 0
        self._ref_reset()
        self.replay_log: list[tuple[np.ndarray, bool]] = []  # (action, episode ends)

    def _ref_reset(self) -> None:
        """Next candidate: its policy is built per episode, as a one-env evaluator would."""
        genome = self.genomes[self.ref_episodes % len(self.genomes)]
        self.ref_episodes += 1
        self.ref_policy = make_policy(
            self.spec, self.task.obs_dim, self.task.act_dim, genome[None], *self.bounds
        )
        self.ref_obs, _ = self.ref_env.reset(seed=int(self.ref_rng.integers(1 << 30)))

    def ours(self) -> int:
        """One generation's evaluation of the batch."""
        self.generation += 1
        k = len(self.genomes)
        result = self.task.evaluate(
            self.genomes, self.spec, EvalConditions(episode_seeds=np.array([self.generation]),
            noise_keys=np.arange(k) + 1000 * self.generation, max_steps=self.max_steps,
            action_noise=0.01, normaliser=self.normaliser, obs_sample_probability=0.01),
        )  # fmt: skip
        return int(result.steps.sum())

    def ref(self, steps: int = 200) -> int:
        """``steps`` steps of the reference env with the same policy, one env at a time."""
        env, act_dim = self.ref_env, self.task.act_dim
        record = len(self.replay_log) < 20_000
        for _ in range(steps):
            x = normalise(np.asarray(self.ref_obs, dtype=np.float64), self.normaliser)
            action = self.ref_policy.act(x[None, None])[0, 0]
            action = action + 0.01 * self.ref_rng.standard_normal(act_dim)
            self.ref_obs, _, terminated, truncated, _ = env.step(action)
            if record:
                self.replay_log.append((action, terminated or truncated))
            if terminated or truncated:
                self._ref_reset()
        return steps


class Raw:
    """The bare simulator stepping the task's model (``zero``), or replaying the reference
    run's actions with its episode resets (``replay``): no policy, observation or reward."""

    def __init__(self, setup: Setup) -> None:
        self.setup, self.max_steps, self.t, self.i = setup, setup.max_steps, 0, 0
        if setup.family == "mujoco":
            episodes = setup.task.episodes
            self.model, self.frame_skip = episodes.model, episodes.env.frame_skip
            self.data = mujoco.MjData(self.model)
            self.start = episodes.initial_state(0)
        else:
            import pybullet

            self.world, self.sim_step = setup.task.world, pybullet.stepSimulation
        self.reset()

    def reset(self) -> None:
        if self.setup.family == "mujoco":
            mujoco.mj_resetData(self.model, self.data)
            self.data.qpos[:], self.data.qvel[:] = self.start
            mujoco.mj_forward(self.model, self.data)
        else:
            self.world.reset(0)

    def zero(self, steps: int = 200) -> int:
        zeros = np.zeros(self.setup.task.act_dim)
        for _ in range(steps):
            self._step(zeros)
            self.t += 1
            if self.t >= self.max_steps:
                self.reset()
                self.t = 0
        return steps

    def replay(self, steps: int = 200) -> int:
        log = self.setup.replay_log
        for _ in range(steps):
            action, ends = log[self.i % len(log)]
            self.i += 1
            self._step(action)
            if ends:
                self.reset()
        return steps

    def _step(self, action: np.ndarray) -> None:
        if self.setup.family == "mujoco":
            self.data.ctrl[:] = action
            mujoco.mj_step(self.model, self.data, self.frame_skip)
        else:
            self.world.apply(action)
            self.sim_step(physicsClientId=self.world.client)


def bench(name: str, batch: int, max_steps: int, seconds: float, rounds: int) -> None:
    setup = Setup(name, batch, max_steps)
    setup.ref(50)  # warm up (numba, caches) and record actions for the replay
    setup.ours()
    raw = Raw(setup)
    columns: dict[str, Callable[[], int]] = {
        "ours": setup.ours, "ref": setup.ref, "raw": raw.zero, "replay": raw.replay,
    }  # fmt: skip
    rates: dict[str, list[float]] = {c: [] for c in columns}
    for _ in range(rounds):
        for column, chunk in columns.items():
            rates[column].append(timed(chunk, seconds))
    rate = {c: statistics.median(r) for c, r in rates.items()}
    figures = "  ".join(f"{c} {rate[c]:8.0f}" for c in columns)
    ours = rate["ours"]
    if setup.family == "mujoco":
        checks = [
            _ratio("ours/raw", ours, rate["raw"], 0.8),
            _ratio("ours/replay", ours, rate["replay"], 0.9),
            _ratio("ours/ref", ours, rate["ref"], 2.0),
        ]
    else:
        checks = [
            _ratio("ours/ref", ours, rate["ref"], 1.5),
            _ratio("ours/raw", ours, rate["raw"]),
            _ratio("ours/replay", ours, rate["replay"], 0.8),
        ]
    print(f"{name:22s} {figures}  |  " + "  ".join(checks), flush=True)
    setup.ref_env.close()


def _ratio(label: str, ours: float, other: float, target: float | None = None) -> str:
    text = f"{label} {ours / other:.2f}"
    if target is not None:
        text += f" (≥{target:g} {_ok(ours >= target * other)})"
    return text


def _ok(passed: bool) -> str:
    return "ok" if passed else "MISS"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    locomotion = [n for n in es_tasks.names() if n.split("/")[0] in GYM_IDS]
    parser.add_argument("--tasks", nargs="*", default=locomotion, help="default: all")
    parser.add_argument("--seconds", type=float, default=2.0, help="per measurement and round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median)")
    parser.add_argument("--batch", type=int, default=40, help="MuJoCo candidates per evaluate")
    parser.add_argument(
        "--bullet-batch", type=int, default=2,
        help="PyBullet candidates per evaluate (they run one after another anyway)",
    )  # fmt: skip
    parser.add_argument("--max-steps", type=int, default=1000, help="episode length limit")
    parser.add_argument(
        "--cpu-time", action="store_true",
        help="time with the process's CPU time instead of the wall clock (a machine shared "
             "with other work: time the process waits for a core is not counted)",
    )  # fmt: skip
    args = parser.parse_args()
    global CLOCK
    if args.cpu_time:
        CLOCK = time.process_time
    print(f"env-steps/s on one core; batch {args.batch} (PyBullet {args.bullet_batch}), "
          f"{args.rounds} rounds × "
          f"{args.seconds:g} s {'CPU time' if args.cpu_time else ''} per column, median round",
          flush=True)  # fmt: skip
    for name in args.tasks:
        batch = args.bullet_batch if name.startswith("pybullet/") else args.batch
        bench(name, batch, args.max_steps, args.seconds, args.rounds)


if __name__ == "__main__":
    main()
