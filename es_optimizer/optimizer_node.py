"""The optimizer node: runs one evolution and hands its candidates out over ROS 2.

Thin shell around :class:`es_optimizer.run.evolution.Evolution`. It publishes each
generation on /es/generation (latched), leases candidate ids to evaluators that pull them
(/es/request_work), takes their results (/es/submit_results), post-evaluates the generation's
champion through an evaluator's ~/evaluate service, publishes /es/stats and /es/best, and
writes an atomic checkpoint after every generation so that ``resume: true`` continues exactly.

Run: ``ros2 run es_optimizer optimizer --ros-args --params-file params/ant.yaml``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

import es_tasks
from es_interfaces.msg import EvaluatorStatus, Generation, GenerationStats, Policy
from es_interfaces.srv import Evaluate, RequestWork, SubmitResults
from es_optimizer.ros import convert, spinning
from es_optimizer.ros.params import ParameterError, declare_parameters
from es_optimizer.ros.qos import HEARTBEAT, LATCHED, STREAM
from es_optimizer.run import checkpoint, seeds
from es_optimizer.run.config import PARAMETERS, ConfigError, RunConfig, resolve
from es_optimizer.run.evolution import Champion, Evolution, GenerationPlan, GenerationResults
from es_optimizer.run.leases import LeaseBook
from es_optimizer.run.policy_file import save_policy
from es_optimizer.run.work import GenerationWork, task_for, work_of

#: A candidate whose results are rejected this often for NaN fitness stops the run.
MAX_NAN_STRIKES = 3


class RunAborted(RuntimeError):  # noqa: N818 - it is a state, not an "error" of the caller
    """The run cannot continue (the message says why)."""


class _Current:
    """The generation being evaluated: its plan, work, leases and results."""

    def __init__(self, plan: GenerationPlan, work: GenerationWork, results: GenerationResults,
                 timeout_s: float) -> None:
        self.plan, self.work, self.results = plan, work, results
        self.leases = LeaseBook(plan.candidate_ids, timeout_s)
        self.started = time.monotonic()
        self.nan_strikes: dict[int, int] = {}


class OptimizerNode(Node):
    def __init__(self) -> None:
        super().__init__("optimizer", automatically_declare_parameters_from_overrides=True)
        values = declare_parameters(self, PARAMETERS)
        if not values["task"]:
            raise ConfigError(f"parameter 'task' is required; valid tasks: "
                              f"{', '.join(es_tasks.names())}")
        options = convert.from_yaml(values["task_options"])
        self.task = task_for(values["task"], options)
        self.config: RunConfig = resolve(values, self.task)
        self.evolution = Evolution(self.config, self.task)
        self.run_dir = Path(self.config.runs_dir) / self.config.run_id
        self.checkpoint_path = self.run_dir / "checkpoint.pkl"
        self._open_run_dir()

        self.pub_generation = self.create_publisher(Generation, "/es/generation", LATCHED)
        self.pub_stats = self.create_publisher(GenerationStats, "/es/stats", STREAM)
        self.pub_best = self.create_publisher(Policy, "/es/best", LATCHED)
        self.create_service(RequestWork, "/es/request_work", self.on_request_work)
        self.create_service(SubmitResults, "/es/submit_results", self.on_submit_results)
        self.create_subscription(EvaluatorStatus, "/es/evaluator_status", self.on_status,
                                 HEARTBEAT)
        self.evaluators: dict[str, tuple[float, list[str]]] = {}  # id -> (last seen, families)
        self.evaluators_seen: set[str] = set()
        self.current: _Current | None = None
        self.finished = False
        self.evaluate_clients: dict[str, Any] = {}
        self._last_log = -math.inf
        self._last_logged_generation = -1
        self.last_row: dict[str, Any] | None = None  # the latest generation's statistics
        self._last_wait_log = -math.inf
        self.get_logger().info(
            f"run {self.config.run_id}: {self.config.algorithm} on {self.config.task} "
            f"({self.evolution.num_params} parameters, popsize {self.config.popsize}, "
            f"budget {self.config.total_steps:.3g} steps) -> {self.run_dir}")

    # --- run directory -------------------------------------------------------------------

    def _open_run_dir(self) -> None:
        if self.config.resume:
            if not self.checkpoint_path.exists():
                raise ConfigError(f"resume: true but {self.checkpoint_path} does not exist")
            self.evolution.load_state_dict(checkpoint.load(self.checkpoint_path))
            self.get_logger().info(f"resumed {self.config.run_id} after generation "
                                   f"{self.evolution.generation - 1} "
                                   f"({self.evolution.steps_used} steps used)")
        elif self.checkpoint_path.exists():
            raise ConfigError(f"run directory {self.run_dir} already holds a run; pass "
                              f"resume:=true to continue it or choose another run_id")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.yaml").write_text(self.config.as_yaml())

    # --- evaluators ----------------------------------------------------------------------

    def on_status(self, msg: EvaluatorStatus) -> None:
        self.evaluators[msg.evaluator_id] = (time.monotonic(), list(msg.families))
        self.evaluators_seen.add(msg.evaluator_id)

    def alive(self, family: str | None = None) -> list[str]:
        horizon = time.monotonic() - self.config.heartbeat_timeout_s
        return sorted(e for e, (seen, fams) in self.evaluators.items()
                      if seen >= horizon and (family is None or family in fams))

    def dead(self) -> set[str]:
        horizon = time.monotonic() - self.config.heartbeat_timeout_s
        return {e for e, (seen, _) in self.evaluators.items() if seen < horizon}

    # --- services ------------------------------------------------------------------------

    def on_request_work(self, req: RequestWork.Request, resp: RequestWork.Response):
        resp.run_id = self.config.run_id
        if self.finished:
            resp.status, resp.reason = RequestWork.Response.STATUS_DONE, "the run is over"
            return resp
        if self.config.family not in req.families:
            resp.status = RequestWork.Response.STATUS_WRONG_FAMILY
            resp.reason = (f"run {self.config.run_id} needs a {self.config.family!r} evaluator "
                           f"for task {self.config.task}; {req.evaluator_id} serves "
                           f"{list(req.families)}")
            return resp
        current = self.current
        if current is None:
            resp.status, resp.reason = RequestWork.Response.STATUS_WAIT, "between generations"
            return resp
        if req.evaluator_id not in self.evaluators:  # pulled before its first heartbeat
            self.evaluators[req.evaluator_id] = (time.monotonic(), list(req.families))
            self.evaluators_seen.add(req.evaluator_id)
        for lost in current.leases.release_holder(req.evaluator_id):
            self.get_logger().info(f"{req.evaluator_id} asks for work while holding lease "
                                   f"{lost.lease_id}: its reply was lost; re-issuing")
        lease = current.leases.grant(req.evaluator_id, max(1, req.capacity),
                                     len(self.alive(self.config.family)), time.monotonic())
        if lease is None:
            resp.status = RequestWork.Response.STATUS_WAIT
            resp.reason = "every candidate of this generation is leased"
            return resp
        resp.status = RequestWork.Response.STATUS_WORK
        self.get_logger().debug(f"lease {lease.lease_id} of generation {current.plan.generation} "
                                f"to {req.evaluator_id}: {len(lease.candidate_ids)} candidates")
        resp.generation = current.plan.generation
        resp.lease_id = lease.lease_id
        resp.candidate_ids = lease.candidate_ids
        resp.lease_timeout_s = self.config.lease_timeout_s
        return resp

    def _reject(self, resp: SubmitResults.Response, req: SubmitResults.Request, reason: str):
        resp.accepted, resp.reason = False, reason
        self.get_logger().warning(f"rejected results from {req.evaluator_id} "
                                  f"(generation {req.generation}, lease {req.lease_id}): {reason}")
        return resp

    def on_submit_results(self, req: SubmitResults.Request, resp: SubmitResults.Response):
        current = self.current
        if req.run_id != self.config.run_id:
            return self._reject(resp, req, f"run id {req.run_id!r} is not this run "
                                           f"({self.config.run_id!r})")
        if current is None or req.generation != current.plan.generation:
            now = "none" if current is None else current.plan.generation
            return self._reject(resp, req, f"generation {req.generation} is not the one being "
                                           f"evaluated ({now}); late results are dropped")
        ids = [int(c) for c in req.candidate_ids]
        if req.error:
            current.leases.release(req.lease_id)
            return self._reject(resp, req, f"evaluator reported an error: {req.error}")
        if len(req.fitness) != len(ids) or not ids:
            return self._reject(resp, req, f"wrong candidate count: {len(req.fitness)} fitness "
                                           f"values for {len(ids)} candidate ids")
        bad = [c for c in ids if not 0 <= c < current.work.num_ids]
        if bad:
            return self._reject(resp, req, f"candidate ids {bad[:5]} outside 0.."
                                           f"{current.work.num_ids - 1}")
        if int(req.episodes) != self.config.episodes:
            return self._reject(resp, req, f"{req.episodes} episodes per candidate, expected "
                                           f"{self.config.episodes}")
        try:
            arrays = convert.results_arrays(req, self.task.obs_dim,
                                            len(self.task.behaviour_names))
        except ValueError as exc:
            return self._reject(resp, req, str(exc))
        nan = [c for c, f in zip(ids, arrays["fitness"], strict=True) if not np.isfinite(f)]
        if nan:
            for c in nan:
                current.nan_strikes[c] = current.nan_strikes.get(c, 0) + 1
            current.leases.release(req.lease_id)
            return self._reject(resp, req, f"non-finite fitness for candidates {nan[:5]}")
        fresh = set(current.leases.complete(req.lease_id, ids))
        if not fresh:
            return self._reject(resp, req, "duplicate: every candidate already has a result")
        keep = [i for i, c in enumerate(ids) if c in fresh]
        current.results.store([ids[i] for i in keep], **{k: v[keep] for k, v in arrays.items()})
        current.results.eval_seconds += float(req.eval_seconds)
        self.get_logger().debug(f"results of lease {req.lease_id} from {req.evaluator_id}: "
                                f"{len(keep)} candidates in {req.eval_seconds:.3f} s")
        resp.accepted = True
        resp.reason = "" if len(keep) == len(ids) else \
            f"{len(ids) - len(keep)} duplicate candidate results ignored"
        return resp

    # --- the generation cycle ------------------------------------------------------------

    def spin_for(self, seconds: float) -> None:
        spinning.spin_once(self, timeout_sec=seconds)

    def evaluate_generation(self) -> _Current:
        plan = self.evolution.plan()
        work = work_of(self.config, plan)
        current = _Current(plan, work, self.evolution.new_results(plan),
                           self.config.lease_timeout_s)
        self.current = current
        self.pub_generation.publish(convert.generation_msg(work, time.time()))
        while not current.results.complete:
            self.spin_for(0.05)
            current.leases.expire(time.monotonic(), self.dead())
            worst = max(current.nan_strikes.values(), default=0)
            if worst >= MAX_NAN_STRIKES:
                raise RunAborted(f"candidates {sorted(current.nan_strikes)} of generation "
                                 f"{plan.generation} keep returning non-finite fitness")
            self._log_waiting()
        self.current = None
        return current

    def _log_waiting(self) -> None:
        now = time.monotonic()
        if self.alive(self.config.family) or now - self._last_wait_log < 5.0:
            return
        self._last_wait_log = now
        self.get_logger().info(f"waiting for evaluators: no {self.config.family!r} evaluator "
                               f"is alive (start e.g. `ros2 run es_evaluators "
                               f"{self.config.family}_evaluator`)")

    def _evaluate_request(self, plan: GenerationPlan, champion: Champion,
                          episode_seeds: np.ndarray) -> Evaluate.Request:
        request = Evaluate.Request(
            task=self.config.task, task_options_yaml=convert.to_yaml(self.config.task_options),
            policy_spec_yaml=convert.to_yaml(self.config.policy),
            episodes=len(episode_seeds), max_steps=self.config.max_steps,
            noise_key=seeds.post_eval_noise_key(self.config.seed, plan.generation),
            action_noise=self.config.action_noise, normalise=plan.normaliser is not None)
        request.genome = convert.packed(champion.genome, np.float32)
        request.episode_seeds = convert.packed(episode_seeds, np.int64)
        if plan.normaliser is not None:
            request.obs_mean = convert.packed(plan.normaliser.mean, np.float64)
            request.obs_std = convert.packed(plan.normaliser.std, np.float64)
        return request

    def _evaluate_client(self, name: str) -> Any:
        if name not in self.evaluate_clients:
            self.evaluate_clients[name] = self.create_client(Evaluate, f"{name}/evaluate")
        return self.evaluate_clients[name]

    def post_evaluate(self, plan: GenerationPlan,
                      champion: Champion) -> tuple[float, Any, int, float]:
        """Evaluate the champion on held-out seeds through the evaluators' ~/evaluate.

        The episodes are split among the evaluators alive and run in parallel. An episode's
        result depends only on its seed and the post-evaluation's noise key, so the split
        changes nothing but the time; a chunk whose evaluator fails or vanishes is re-sent.
        """
        episode_seeds = seeds.post_eval_seeds(self.config.seed, plan.generation,
                                              self.config.post_eval_episodes)
        parts = max(1, min(len(self.alive(self.config.family)), len(episode_seeds)))
        chunks = np.array_split(episode_seeds, parts)
        done: dict[int, Evaluate.Response] = {}
        running: dict[int, tuple[str, Any, float]] = {}  # chunk -> (evaluator, future, deadline)
        while len(done) < len(chunks):
            alive = self.alive(self.config.family)
            busy = {name for name, _, _ in running.values()}
            for i, chunk in enumerate(chunks):
                free = [e for e in alive if e not in busy
                        and self._evaluate_client(e).service_is_ready()]
                if i in done or i in running or not free:
                    continue
                busy.add(free[0])
                future = self._evaluate_client(free[0]).call_async(
                    self._evaluate_request(plan, champion, chunk))
                running[i] = (free[0], future, time.monotonic() + self.config.lease_timeout_s)
            if not alive:
                self._log_waiting()
            self.spin_for(0.05)
            for i, (name, future, deadline) in list(running.items()):
                if future.done():
                    del running[i]
                    response = future.result()
                    if not response.ok:
                        raise RunAborted(f"post-evaluation failed on {name}: {response.error}")
                    done[i] = response
                elif time.monotonic() > deadline or name not in alive:
                    del running[i]
                    self._evaluate_client(name).remove_pending_request(future)
                    self.get_logger().warning(f"post-evaluation on {name} did not answer; "
                                              f"re-sending its episodes")
        responses = [done[i] for i in range(len(chunks))]
        returns = np.concatenate([convert.unpacked(r.episode_returns, np.float64)
                                  for r in responses])
        behaviour = np.concatenate([convert.unpacked(r.behaviour, np.float64).reshape(
            len(r.episode_returns), -1) for r in responses])
        steps = sum(int(sum(r.episode_steps)) for r in responses)
        seconds = sum(r.eval_seconds for r in responses)
        return float(returns.mean()), behaviour.mean(axis=0), steps, seconds

    def step(self) -> None:
        """One whole generation: evaluate, tell, post-evaluate, publish, checkpoint."""
        t0 = time.monotonic()
        current = self.evaluate_generation()
        plan, results = current.plan, current.results
        t_eval = time.monotonic()
        champion = self.evolution.conclude(plan, results)
        post_fit, post_behaviour, post_steps = math.nan, np.zeros(len(self.task.behaviour_names)), 0
        if self.config.post_eval_episodes > 0:
            post_fit, post_behaviour, post_steps, post_seconds = self.post_evaluate(plan,
                                                                                    champion)
            results.eval_seconds += post_seconds
            improved = self.evolution.record_post_eval(plan, champion, post_fit, post_behaviour,
                                                       post_steps)
        else:
            improved = False
        t_post = time.monotonic()
        wall = time.monotonic() - t0
        lam = plan.batch.num_candidates
        gen_steps = int(results.episode_steps.sum()) + post_steps
        centre = plan.batch.centre
        row = {
            "stamp": time.time(), "run_id": self.config.run_id, "generation": plan.generation,
            "algorithm": self.config.algorithm, "task": self.config.task,
            "steps_used": self.evolution.steps_used, "step_budget": self.config.total_steps,
            "fitness_best": float(results.fitness[:lam].max()),
            "fitness_mean": float(results.fitness[:lam].mean()),
            "fitness_best_ever": float(self.evolution.algorithm.best_fitness),
            "centre_fitness": float(results.fitness[lam]) if self.config.evaluate_centre
            else math.nan,
            "post_eval_fitness": post_fit,
            "post_eval_best": self.evolution.best.fitness if self.evolution.best else math.nan,
            "centre_abs_weight_mean": float(np.abs(centre).mean()),
            "sigma_mean": float(self.evolution.algorithm.sigma_mean),
            "evaluators_alive": len(self.alive(self.config.family)),
            "generation_wall_s": wall, "eval_seconds": results.eval_seconds,  # incl. post-eval
            "env_steps_per_s": gen_steps / wall if wall > 0 else 0.0,
            "champion": champion.source,
        }
        self.last_row = row
        if improved:  # before the stats: the recorder closes a bag piece on the stats
            self.publish_best()
        self.pub_stats.publish(convert.stats_msg(
            row, results.fitness[:lam], results.behaviour[:lam].mean(axis=1),
            tuple(self.task.behaviour_names), post_behaviour))
        t_publish = time.monotonic()
        checkpoint.save(self.checkpoint_path, self.evolution.state_dict())
        self.get_logger().debug(
            f"generation {plan.generation}: evaluation {t_eval - t0:.3f} s, post-evaluation "
            f"{t_post - t_eval:.3f} s, publishing {t_publish - t_post:.3f} s, checkpoint "
            f"{time.monotonic() - t_publish:.3f} s")
        self._log_progress(row)

    def publish_best(self) -> None:
        best = self.evolution.best
        msg = convert.policy_msg(self.config.run_id, self.config.task, self.config.task_options,
                                 self.config.policy, self.task.obs_dim, self.task.act_dim, best,
                                 tuple(self.task.behaviour_names), time.time())
        self.pub_best.publish(msg)
        meta = {
            "run_id": self.config.run_id, "generation": best.generation, "task": self.config.task,
            "task_options": self.config.task_options, "policy": self.config.policy,
            "obs_dim": self.task.obs_dim, "act_dim": self.task.act_dim,
            "fitness": best.fitness, "normalise": best.normaliser is not None,
            "behaviour": dict(zip(self.task.behaviour_names, best.behaviour.tolist(),
                                  strict=True)),
        }
        normaliser = best.normaliser
        save_policy(self.run_dir, meta, best.genome,
                    None if normaliser is None else normaliser.mean,
                    None if normaliser is None else normaliser.std,
                    self.task.action_low, self.task.action_high)

    def _log_progress(self, row: dict[str, Any], force: bool = False) -> None:
        now = time.monotonic()
        if row["generation"] == self._last_logged_generation:
            return
        if not force and now - self._last_log < self.config.log_interval_s:
            return
        self._last_log, self._last_logged_generation = now, row["generation"]
        budget = self.config.total_steps
        self.get_logger().info(
            f"gen {row['generation']:>5} | steps {row['steps_used']:.3g}/{budget:.3g} "
            f"({100.0 * row['steps_used'] / budget:5.1f}%) | best {row['fitness_best']:.4g} "
            f"mean {row['fitness_mean']:.4g} | post-eval {row['post_eval_fitness']:.4g} "
            f"(best {row['post_eval_best']:.4g}) | evaluators {row['evaluators_alive']} | "
            f"{row['env_steps_per_s']:.3g} steps/s")

    def wait_for_recorder(self, timeout_s: float = 60.0) -> None:
        """Hold generation 0 until a recorder listens, so the bag misses nothing."""
        deadline = time.monotonic() + timeout_s
        while self.pub_stats.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise RunAborted(f"no recorder subscribed to /es/stats within {timeout_s} s")
            self.spin_for(0.05)

    def run(self) -> None:
        if self.config.wait_for_recorder:
            self.wait_for_recorder()
        while not self.evolution.done:
            self.step()
        if self.last_row is not None:
            self._log_progress(self.last_row, force=True)
        self.finished = True
        best = self.evolution.best
        self.get_logger().info(
            f"finished {self.config.run_id}: {self.evolution.generation} generations, "
            f"{self.evolution.steps_used} steps; best post-evaluated reward "
            f"{best.fitness if best else float('nan'):.6g} (generation "
            f"{best.generation if best else '-'}); results in {self.run_dir}")
        # Let evaluators learn that the run is over (they stop pulling on STATUS_DONE).
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            self.spin_for(0.05)


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = OptimizerNode()
        node.run()
        return 0
    except (ParameterError, ConfigError, KeyError) as exc:
        print(f"optimizer: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    except RunAborted as exc:
        print(f"optimizer: run aborted: {exc}", file=sys.stderr)
        return 3
    except (KeyboardInterrupt, ExternalShutdownException):
        if node is not None:
            print(f"optimizer: interrupted; resume with resume:=true run_id:="
                  f"{node.config.run_id}", file=sys.stderr)
        return 130
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
