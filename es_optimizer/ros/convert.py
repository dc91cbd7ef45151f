"""es_interfaces messages ⇄ the ROS-free values of es_optimizer (run, dispatch) and es_tasks.

Arrays cross as ``array.array`` built from raw bytes (rclpy checks a Python sequence element by
element, which costs seconds for a Humanoid-sized centre) and come back as numpy views.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time

from es_interfaces.msg import FinalTest, Generation, GenerationStats, Policy
from es_interfaces.srv import Evaluate, SubmitResults
from es_optimizer import fast_yaml
from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.dispatch.generation import Submission
from es_optimizer.evaluation import GenerationWork, canonical_yaml
from es_optimizer.run.post_eval import EpisodeResults
from es_optimizer.run.records import MESSAGE_FIELDS, BestPolicy, StatsRow
from es_optimizer.run.records import FinalTest as FinalTestRecord
from es_tasks.base import BatchResult, EvalConditions, Normaliser

_TYPECODES = {np.float64: "d", np.float32: "f", np.int64: "q", np.uint64: "Q", np.uint32: "I"}


def packed(values: Any, dtype: type) -> array.array:
    """``values`` as an array.array of ``dtype``, copied as bytes (no per-element checks)."""
    out = array.array(_TYPECODES[dtype])
    out.frombytes(np.ascontiguousarray(values, dtype=dtype).tobytes())
    return out


def unpacked(values: Any, dtype: type) -> np.ndarray:
    """A message sequence field as a numpy array (a copy, safe to keep)."""
    return np.frombuffer(values, dtype=dtype).copy() if len(values) else np.zeros(0, dtype)


def to_yaml(mapping: dict[str, Any]) -> str:
    return canonical_yaml(mapping, flow=True)


def from_yaml(text: str) -> dict[str, Any]:
    return fast_yaml.load(text) or {}


def stamp(seconds: float) -> Time:
    sec = int(seconds)
    return Time(sec=sec, nanosec=int((seconds - sec) * 1e9))


# --- Generation ---------------------------------------------------------------------------


def generation_msg(work: GenerationWork, now_s: float) -> Generation:
    batch = work.batch
    msg = Generation(
        stamp=stamp(now_s), run_id=work.run_id, run_seed=work.run_seed,
        generation=work.generation, algorithm=work.algorithm, protocol=work.protocol,
        task=work.task,
        family=work.family, task_options_yaml=to_yaml(work.task_options),
        policy_spec_yaml=to_yaml(work.policy), num_candidates=batch.num_candidates,
        num_params=batch.num_params, evaluate_centre=work.evaluate_centre,
        episodes=work.episodes, max_steps=work.max_steps,
        per_candidate_episodes=work.per_candidate_episodes,
        action_noise=work.action_noise, normalise=work.normaliser is not None,
        obs_sample_probability=work.obs_sample_probability, budget_unit=work.budget_unit,
        steps_used=work.steps_used,
        step_budget=work.step_budget, lease_timeout_s=work.lease_timeout_s,
    )
    msg.centre = packed(batch.centre, np.float64)
    msg.episode_seeds = packed(work.episode_seeds, np.int64)
    if batch.seeded:
        msg.candidate_mode = Generation.MODE_SEEDED
        msg.sigma = packed(batch.sigma, np.float64)
        msg.mirrored = batch.mirrored
        msg.noise_seed, msg.noise_table_size = batch.noise_seed, batch.noise_table_size
        msg.noise_indices = packed(batch.noise_indices, np.int64)
    else:
        msg.candidate_mode = Generation.MODE_EXPLICIT
        msg.candidates = packed(batch.explicit, np.float32)
    if work.normaliser is not None:
        msg.obs_mean = packed(work.normaliser.mean, np.float64)
        msg.obs_std = packed(work.normaliser.std, np.float64)
    return msg


def work_from_msg(msg: Generation) -> GenerationWork:
    seeded = msg.candidate_mode == Generation.MODE_SEEDED
    if msg.candidate_mode not in (Generation.MODE_SEEDED, Generation.MODE_EXPLICIT):
        raise ValueError(f"unknown candidate_mode {msg.candidate_mode}")
    batch = CandidateBatch(
        generation=msg.generation, num_candidates=msg.num_candidates, num_params=msg.num_params,
        centre=unpacked(msg.centre, np.float64),
        sigma=unpacked(msg.sigma, np.float64) if seeded else None,
        mirrored=msg.mirrored, noise_seed=msg.noise_seed, noise_table_size=msg.noise_table_size,
        noise_indices=unpacked(msg.noise_indices, np.int64) if seeded else None,
        explicit=None if seeded else unpacked(msg.candidates, np.float32).reshape(
            msg.num_candidates, msg.num_params),
    )
    normaliser = (Normaliser(unpacked(msg.obs_mean, np.float64), unpacked(msg.obs_std, np.float64))
                  if msg.normalise else None)
    episode_seeds = unpacked(msg.episode_seeds, np.int64)
    if msg.per_candidate_episodes:
        num_ids = msg.num_candidates + (1 if msg.evaluate_centre else 0)
        if episode_seeds.size != num_ids * msg.episodes:
            raise ValueError(f"{episode_seeds.size} episode seeds for {num_ids} candidate ids x "
                             f"{msg.episodes} episodes")
        episode_seeds = episode_seeds.reshape(num_ids, msg.episodes)
    elif episode_seeds.size != msg.episodes:
        raise ValueError(f"{episode_seeds.size} episode seeds for {msg.episodes} episodes")
    return GenerationWork(
        run_id=msg.run_id, run_seed=msg.run_seed, generation=msg.generation,
        algorithm=msg.algorithm, protocol=msg.protocol, task=msg.task,
        task_options=from_yaml(msg.task_options_yaml),
        family=msg.family, policy=from_yaml(msg.policy_spec_yaml), batch=batch,
        evaluate_centre=msg.evaluate_centre, episode_seeds=episode_seeds,
        max_steps=msg.max_steps, action_noise=float(msg.action_noise), normaliser=normaliser,
        obs_sample_probability=msg.obs_sample_probability, budget_unit=msg.budget_unit,
        steps_used=msg.steps_used,
        step_budget=msg.step_budget, lease_timeout_s=msg.lease_timeout_s,
    )


# --- results ------------------------------------------------------------------------------


def fill_results(request: SubmitResults.Request, result: BatchResult) -> None:
    """Copy a task's BatchResult into a SubmitResults request (arrays row-major)."""
    _k, e = result.episode_returns.shape
    request.fitness = packed(result.fitness, np.float64)
    request.episodes = e
    request.episode_returns = packed(result.episode_returns, np.float64)
    request.episode_steps = packed(result.episode_steps, np.uint64)
    request.behaviour_names = list(result.behaviour_names)
    request.behaviour = packed(result.behaviour, np.float64)
    request.obs_dim = result.obs_sum.shape[1] if result.obs_sum.ndim == 2 else 0
    request.obs_sum = packed(result.obs_sum, np.float64)
    request.obs_sumsq = packed(result.obs_sumsq, np.float64)
    request.obs_count = packed(result.obs_count, np.float64)


def submission(request: SubmitResults.Request) -> Submission:
    """A SubmitResults request as values; the sizes are checked by the run core."""
    return Submission(
        run_id=request.run_id, generation=int(request.generation),
        evaluator_id=request.evaluator_id, lease_id=int(request.lease_id),
        candidate_ids=[int(c) for c in request.candidate_ids], episodes=int(request.episodes),
        fitness=unpacked(request.fitness, np.float64),
        episode_returns=unpacked(request.episode_returns, np.float64),
        episode_steps=unpacked(request.episode_steps, np.uint64),
        behaviour=unpacked(request.behaviour, np.float64),
        obs_sum=unpacked(request.obs_sum, np.float64),
        obs_sumsq=unpacked(request.obs_sumsq, np.float64),
        obs_count=unpacked(request.obs_count, np.float64),
        eval_seconds=float(request.eval_seconds), error=request.error)


# --- direct evaluation (post-evaluation, tools) -------------------------------------------


def evaluate_request(task: str, task_options: dict[str, Any], spec: dict[str, Any],
                     genome: np.ndarray, conditions: EvalConditions) -> Evaluate.Request:
    """An Evaluate request for one genome under ``conditions`` (one noise key)."""
    if len(conditions.noise_keys) != 1:
        raise ValueError(f"an Evaluate request scores one genome; got "
                         f"{len(conditions.noise_keys)} noise keys")
    normaliser = conditions.normaliser
    request = Evaluate.Request(
        task=task, task_options_yaml=to_yaml(task_options), policy_spec_yaml=to_yaml(spec),
        episodes=len(conditions.episode_seeds), max_steps=int(conditions.max_steps),
        noise_key=int(conditions.noise_keys[0]), action_noise=float(conditions.action_noise),
        normalise=normaliser is not None)
    request.genome = packed(genome, np.float32)
    request.episode_seeds = packed(conditions.episode_seeds, np.int64)
    if normaliser is not None:
        request.obs_mean = packed(normaliser.mean, np.float64)
        request.obs_std = packed(normaliser.std, np.float64)
    if conditions.episodes_sampled is not None:
        request.sampled_episodes = [bool(s) for s in np.asarray(conditions.episodes_sampled)]
    return request


def evaluate_conditions(request: Evaluate.Request) -> EvalConditions:
    """The conditions an Evaluate request states (checked against the task by the task)."""
    episode_seeds = unpacked(request.episode_seeds, np.int64)
    if episode_seeds.size != request.episodes:
        raise ValueError(f"{episode_seeds.size} episode seeds for {request.episodes} episodes")
    normaliser = (Normaliser(unpacked(request.obs_mean, np.float64),
                             unpacked(request.obs_std, np.float64))
                  if request.normalise else None)
    sampled = None
    if len(request.sampled_episodes):
        sampled = np.array([bool(s) for s in request.sampled_episodes], dtype=bool)
        if sampled.size != request.episodes:
            raise ValueError(f"{sampled.size} sampled_episodes flags for {request.episodes} "
                             f"episodes")
    return EvalConditions(episode_seeds, np.array([request.noise_key], dtype=np.int64),
                          int(request.max_steps), float(request.action_noise), normaliser, 0.0,
                          sampled)


def fill_evaluate_response(response: Evaluate.Response, result: BatchResult) -> None:
    episodes = EpisodeResults.of_batch(result)
    response.fitness = float(result.fitness[0])
    response.episode_returns = packed(episodes.returns, np.float64)
    response.episode_steps = packed(episodes.steps, np.uint64)
    response.behaviour_names = list(result.behaviour_names)
    response.behaviour = packed(episodes.behaviour, np.float64)
    response.obs_dim = int(result.obs_sum.shape[-1])
    response.obs_sum = packed(episodes.obs_sum, np.float64)
    response.obs_sumsq = packed(episodes.obs_sumsq, np.float64)
    response.obs_count = packed(episodes.obs_count, np.float64)


def episode_results(response: Evaluate.Response) -> EpisodeResults:
    """An Evaluate response as values (its behaviour reshaped to [episodes, b])."""
    returns = unpacked(response.episode_returns, np.float64)
    behaviour = unpacked(response.behaviour, np.float64)
    if returns.size == 0 or behaviour.size % returns.size:
        raise ValueError(f"Evaluate response with {returns.size} returns and "
                         f"{behaviour.size} behaviour values")
    if not np.isfinite(returns).all():
        raise ValueError("Evaluate response with non-finite episode returns")
    counts = unpacked(response.obs_count, np.float64)
    rows, d = counts.size, int(response.obs_dim)
    sums = [unpacked(field, np.float64) for field in (response.obs_sum, response.obs_sumsq)]
    if any(s.size != rows * d for s in sums):
        raise ValueError(f"Evaluate response with {rows} observation rows of {d} values and "
                         f"{sums[0].size} and {sums[1].size} sums")
    return EpisodeResults(returns, unpacked(response.episode_steps, np.uint64).astype(np.int64),
                          behaviour.reshape(returns.size, -1), float(response.eval_seconds),
                          sums[0].reshape(rows, d), sums[1].reshape(rows, d), counts)


# --- policies and statistics ------------------------------------------------------------


def policy_msg(best: BestPolicy, now_s: float) -> Policy:
    msg = Policy(stamp=stamp(now_s), run_id=best.run_id, generation=best.generation,
                 task=best.task, task_options_yaml=to_yaml(best.task_options),
                 policy_spec_yaml=to_yaml(best.policy_spec), obs_dim=best.obs_dim,
                 act_dim=best.act_dim, normalise=best.normaliser is not None,
                 fitness=best.fitness, behaviour_names=list(best.behaviour_names))
    msg.genome = packed(best.genome, np.float32)
    msg.behaviour = packed(best.behaviour, np.float64)
    if best.normaliser is not None:
        msg.obs_mean = packed(best.normaliser.mean, np.float64)
        msg.obs_std = packed(best.normaliser.std, np.float64)
    if best.action_low is not None and best.action_high is not None:
        msg.action_low = packed(best.action_low, np.float64)
        msg.action_high = packed(best.action_high, np.float64)
    return msg


def policy_from_msg(msg: Policy) -> BestPolicy:
    """The inverse of :func:`policy_msg`: a received (rclpy) Policy as the typed record, its
    arrays copied from the message's buffers (a Humanoid genome is 166,673 floats)."""
    normaliser = (Normaliser(unpacked(msg.obs_mean, np.float64),
                             unpacked(msg.obs_std, np.float64))
                  if msg.normalise else None)
    low, high = unpacked(msg.action_low, np.float64), unpacked(msg.action_high, np.float64)
    return BestPolicy(
        run_id=msg.run_id, generation=int(msg.generation), task=msg.task,
        task_options=from_yaml(msg.task_options_yaml),
        policy_spec=from_yaml(msg.policy_spec_yaml), obs_dim=int(msg.obs_dim),
        act_dim=int(msg.act_dim), genome=unpacked(msg.genome, np.float32),
        normaliser=normaliser, fitness=float(msg.fitness),
        behaviour_names=tuple(msg.behaviour_names),
        behaviour=unpacked(msg.behaviour, np.float64),
        action_low=low if low.size else None, action_high=high if high.size else None,
        stamp=msg.stamp.sec + msg.stamp.nanosec * 1e-9)


def stats_msg(row: StatsRow, fitness: np.ndarray, behaviour: np.ndarray,
              behaviour_names: tuple[str, ...], post_behaviour: np.ndarray) -> GenerationStats:
    """GenerationStats from a row (every field of it) and the generation's arrays."""
    scalars = {name: getattr(row, name) for name in MESSAGE_FIELDS if name != "stamp"}
    msg = GenerationStats(stamp=stamp(row.stamp), **scalars)
    msg.fitness = packed(fitness, np.float64)
    msg.behaviour_names = list(behaviour_names)
    msg.behaviour = packed(behaviour, np.float64)
    msg.post_eval_behaviour = packed(post_behaviour, np.float64)
    return msg


def final_test_msg(test: FinalTestRecord) -> FinalTest:
    msg = FinalTest(stamp=stamp(test.stamp), run_id=test.run_id, protocol=test.protocol,
                    generation=test.generation, selection_fitness=test.selection_fitness,
                    episodes=test.episodes, fitness=test.fitness, fitness_std=test.fitness_std,
                    behaviour_names=list(test.behaviour_names),
                    abs_weight_mean=test.abs_weight_mean, num_params=test.num_params)
    msg.episode_seeds = packed(test.episode_seeds, np.int64)
    msg.episode_returns = packed(test.episode_returns, np.float64)
    msg.episode_steps = packed(test.episode_steps, np.uint64)
    msg.behaviour = packed(test.behaviour, np.float64)
    return msg
