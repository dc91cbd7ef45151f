"""The ROS-free run core: it imports without ROS, and each piece the optimizer node wires
(evaluator registry, leases, admission of results, post-evaluation schedule, the evolution
cycle) behaves as the node relies on, with the time passed in."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import es_tasks
from es_optimizer.dispatch.evaluators import EvaluatorRegistry
from es_optimizer.dispatch.generation import (
    MAX_NAN_STRIKES,
    GenerationInProgress,
    RunAborted,
    Submission,
    admit,
    offer_work,
)
from es_optimizer.dispatch.leases import MAX_EXTENSION, LeaseBook, LeasePace
from es_optimizer.dispatch.rate_limit import RateLimit
from es_optimizer.evaluation import evaluate
from es_optimizer.ros.refusals import Refusals
from es_optimizer.run.config import PARAMETERS, resolve
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.post_eval import EpisodeResults, PostEvalSchedule, post_eval_conditions
from es_optimizer.run.work import work_of

BLOCK_ROS = """
import importlib.abc, sys
class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'rcl_interfaces', 'es_interfaces', 'rosidl_runtime_py',
                                  'builtin_interfaces'):
            raise ImportError(f'{name} is blocked: the core must not need ROS')
        return None
sys.meta_path.insert(0, NoRos())
import pkgutil, importlib
import es_tasks, es_optimizer.algorithms, es_optimizer.run, es_optimizer.dispatch
import es_optimizer.storage
for package in (es_optimizer.run, es_optimizer.dispatch, es_optimizer.storage,
                es_optimizer.algorithms):
    for info in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f'{package.__name__}.{info.name}')
import es_optimizer.run.evolution
es_tasks.make('cartpole/LongDoublePole')
print('ok', sorted(m for m in sys.modules if m.startswith('es_optimizer.')))
"""


def test_core_imports_and_runs_without_ros():
    out = subprocess.run([sys.executable, "-c", BLOCK_ROS], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")
    for module in ("run.evolution", "dispatch.generation", "storage.run_dir"):
        assert f"es_optimizer.{module}" in out.stdout


# --- a tiny double-pole run to exercise the pieces ----------------------------------------


def _config(**changes):
    task = es_tasks.make("cartpole/LongDoublePole")
    values = {spec.name: spec.default for spec in PARAMETERS}
    # the centre among the generation's ids (id 4), evaluated beside the candidates
    values.update({"task": "cartpole/LongDoublePole", "popsize": 4, "episodes": 2,
                   "max_steps": 30, "post_eval_episodes": 3, "run_id": "core",
                   "centre_after_update": False, **changes})
    return resolve(values, task), task


def _submission(current: GenerationInProgress, ids, lease_id, **changes) -> Submission:
    task = es_tasks.make("cartpole/LongDoublePole")
    result = evaluate(task, current.work, ids)
    fields = dict(
        run_id="core", generation=current.generation, evaluator_id="e1", lease_id=lease_id,
        candidate_ids=list(ids), episodes=result.episode_returns.shape[1],
        fitness=result.fitness, episode_returns=result.episode_returns.ravel(),
        episode_steps=result.episode_steps.ravel(), behaviour=result.behaviour.ravel(),
        obs_sum=result.obs_sum.ravel(), obs_sumsq=result.obs_sumsq.ravel(),
        obs_count=result.obs_count, eval_seconds=0.5)
    fields.update(changes)
    return Submission(**fields)


@pytest.fixture
def current():
    config, task = _config()
    evolution = Evolution(config, task)
    plan = evolution.plan()
    return GenerationInProgress(plan, work_of(config, plan), evolution.new_results(plan),
                                lease_timeout_s=10.0, started=0.0)


def test_registry_counts_evaluators_alive_by_heartbeat_and_family():
    registry = EvaluatorRegistry(heartbeat_timeout_s=5.0)
    registry.heard("a", ["cartpole"], now=0.0)
    registry.heard("b", ["mujoco"], now=3.0)
    assert registry.alive(4.0) == ["a", "b"]
    assert registry.alive(4.0, "cartpole") == ["a"]
    assert registry.alive(6.0) == ["b"] and registry.dead(6.0) == {"a"}
    registry.heard("a", ["cartpole"], now=6.5)
    assert registry.alive(7.0, "cartpole") == ["a"] and registry.seen == {"a", "b"}
    assert registry.is_alive("a", 7.0) and not registry.is_alive("b", 8.5)
    assert not registry.is_alive("never", 7.0)
    assert registry.heard_since(3.0) == {"a", "b"} and registry.heard_since(3.1) == {"a"}


def test_registry_is_bounded_and_forgets_the_longest_silent_first():
    registry = EvaluatorRegistry(heartbeat_timeout_s=5.0, capacity=3)
    for i in range(10):
        registry.heard(f"fake{i}", ["cartpole"], now=float(i))
        registry.heard("real", ["cartpole"], now=float(i))
    assert registry.seen == {"real", "fake8", "fake9"} and registry.forgotten == 8


def test_rate_limit_serves_a_real_evaluator_and_stops_a_flood():
    limit = RateLimit(rate=50.0, burst=100.0, max_senders=2)
    assert all(limit.allow("real", now=i * 0.1) for i in range(1000))  # 10 a second
    flood = [limit.allow("flood", now=100.0 + i * 0.001) for i in range(1000)]  # 1000 a second
    assert 100 <= sum(flood) <= 160 and limit.refused == 1000 - sum(flood)
    limit.allow("a", 200.0)
    limit.allow("b", 200.0)
    assert len(limit._buckets) == 2


def test_refusals_log_the_first_senders_once_then_one_line():
    refusals = Refusals(senders_logged=2)
    lines = [refusals.note("results", f"/n{i % 4}", "bad") for i in range(100)]
    logged = [line for line in lines if line]
    assert len(logged) == 3 and "further senders are not logged" in logged[-1]
    assert refusals.counts[("results", "bad")] == 100


def test_lease_book_shares_fairly_and_reissues_what_expires():
    book = LeaseBook([0, 1, 2, 3, 4], timeout_s=10.0)
    first = book.grant("a", capacity=100, alive=2, now=0.0)
    assert first.candidate_ids == [0, 1, 2]  # ceil(5 / 2)
    second = book.grant("b", capacity=1, alive=2, now=0.0)
    assert second.candidate_ids == [3]
    assert book.expire(now=5.0, dead_evaluators={"b"}) == [second]
    assert book.grant("c", 100, 2, now=5.0).candidate_ids == [3, 4]
    assert book.complete(first.lease_id, [0, 1, 2]) == [0, 1, 2]
    assert book.complete(first.lease_id, [0, 1]) == []  # duplicates
    assert [lease.candidate_ids for lease in book.release_holder("c")] == [[3, 4]]
    assert book.free == [3, 4]
    assert book.expire(now=100.0) == [] and book.grant("a", 100, 1, 100.0).deadline == 110.0


def test_a_lease_lasts_as_long_as_its_evaluator_needs_for_it():
    """Two evaluators, 250 ids each at 0.44 s (Humanoid, full episodes): with the plain 60 s
    timeout both leases expired at 60 s and the first evaluator done took the other's ids."""
    pace = LeasePace()
    assert pace.seconds_per_id("a") == 0.0  # unmeasured: the plain timeout
    book = LeaseBook(list(range(500)), timeout_s=60.0)
    first = book.grant("a", 250, 2, now=0.0, seconds_per_id=pace.seconds_per_id("a"))
    assert first.deadline == 60.0
    pace.observe("a", 250, 110.0)
    pace.observe("b", 0, 5.0)  # no ids: nothing learnt
    pace.observe("b", 3, float("nan"))  # an untrusted, meaningless claim: ignored
    assert pace.seconds_per_id("a") == 0.44 and pace.seconds_per_id("b") == 0.0
    lease = book.grant("b", 250, 2, now=1.0, seconds_per_id=pace.seconds_per_id("a"))
    assert lease.deadline == 1.0 + 60.0 + 2 * 110.0
    assert book.expire(now=120.0) == [first]  # the measured one is not re-issued mid-way
    claimed = LeaseBook([0, 1], timeout_s=60.0).grant("liar", 2, 1, now=0.0,
                                                      seconds_per_id=1e9)
    assert claimed.deadline == 60.0 * (1 + MAX_EXTENSION)  # a claimed pace is capped


def test_admission_stores_good_results_and_names_every_rejection(current):
    offer, _ = current.offer("e1", capacity=10, alive=1, now=0.0)
    assert offer.status == "work" and offer.lease.candidate_ids == [0, 1, 2, 3, 4]
    ids = offer.lease.candidate_ids
    good = _submission(current, ids, offer.lease.lease_id)

    def reason(**changes):
        verdict = admit("core", current, _submission(current, ids, offer.lease.lease_id,
                                                     **changes))
        assert not verdict.accepted
        return verdict.reason

    assert "run id 'other' is not this run" in reason(run_id="other")
    assert "generation 7 is not the one being evaluated" in reason(generation=7)
    assert "wrong candidate count" in reason(fitness=good.fitness[:-1])
    assert "outside 0..4" in reason(candidate_ids=[0, 1, 2, 3, 9])
    assert "3 episodes per candidate, expected 2" in reason(episodes=3)
    assert "field obs_sum has" in reason(obs_sum=good.obs_sum[:-1])
    assert not admit("core", None, good).accepted
    verdict = admit("core", current, good)
    assert verdict.accepted and verdict.reason == ""
    np.testing.assert_array_equal(current.results.fitness[ids], good.fitness)
    assert current.complete and current.results.eval_seconds == 0.5
    again = admit("core", current, good)
    assert not again.accepted and again.reason.startswith("duplicate")


def test_forged_submissions_are_refused_against_the_lease(current):
    """Run id and generation are public (on /es/generation): the lease is what a forger lacks.
    Results must come from the evaluator the lease was granted to, for its ids, with values
    an episode can produce."""
    mine, _ = current.offer("e1", capacity=2, alive=2, now=0.0)
    theirs, _ = current.offer("e2", capacity=2, alive=2, now=0.0)
    ids = mine.lease.candidate_ids

    def reason(submission):
        verdict = admit("core", current, submission)
        assert not verdict.accepted
        return verdict.reason

    good = _submission(current, ids, mine.lease.lease_id)
    assert "was not granted in generation 0" in reason(
        _submission(current, ids, mine.lease.lease_id + 1))
    assert "was granted to e2, not to e1" in reason(
        _submission(current, theirs.lease.candidate_ids, theirs.lease.lease_id))
    assert "are not those of lease" in reason(
        _submission(current, theirs.lease.candidate_ids, mine.lease.lease_id))
    assert "each once" in reason(_submission(current, [ids[0], ids[0]], mine.lease.lease_id,
                                             fitness=good.fitness))
    assert "error: boom" not in reason(_submission(current, theirs.lease.candidate_ids,
                                                   theirs.lease.lease_id, error="boom"))
    assert theirs.lease.lease_id in current.leases.leases, "a forger cannot release a lease"
    fake_steps = good.episode_steps.copy()
    fake_steps[0] = 10**9
    assert "outside 1..30 (max_steps)" in reason(Submission(**{**good.__dict__,
                                                               "episode_steps": fake_steps}))
    nan_return = good.episode_returns.copy()
    nan_return[1] = np.nan
    assert "non-finite fitness or episode returns" in reason(
        Submission(**{**good.__dict__, "episode_returns": nan_return}))
    assert "negative observation counts" in reason(
        Submission(**{**good.__dict__, "obs_count": good.obs_count - 1.0}))
    # a lease that expired while its evaluator worked: its results still count, if first
    again, _ = current.offer("e1", capacity=2, alive=2, now=0.0)
    current.tick(now=100.0, dead_evaluators=set())
    late = _submission(current, again.lease.candidate_ids, again.lease.lease_id)
    assert admit("core", current, late).accepted
    np.testing.assert_array_equal(current.results.fitness[again.lease.candidate_ids],
                                  late.fitness)


def test_error_reports_and_non_finite_fitness_give_the_candidates_back(current):
    offer, _ = current.offer("e1", capacity=2, alive=1, now=0.0)
    ids = offer.lease.candidate_ids
    verdict = admit("core", current, _submission(current, ids, offer.lease.lease_id,
                                                 error="boom"))
    assert verdict.reason == "evaluator reported an error: boom"
    assert current.leases.free == [0, 1, 2, 3, 4]  # its ids are free again
    for strike in range(MAX_NAN_STRIKES):
        offer, _ = current.offer("e1", capacity=2, alive=1, now=0.0)
        bad = _submission(current, ids, offer.lease.lease_id)
        bad = Submission(**{**bad.__dict__, "fitness": np.full(len(ids), np.nan)})
        assert "non-finite fitness" in admit("core", current, bad).reason
        if strike < MAX_NAN_STRIKES - 1:
            current.tick(now=1.0, dead_evaluators=set())
    with pytest.raises(RunAborted, match="keep returning non-finite fitness"):
        current.tick(now=1.0, dead_evaluators=set())


def test_offers_say_why_there_is_no_work(current):
    args = dict(evaluator_id="e1", families=["cartpole"], capacity=5, alive=1, now=0.0)
    assert offer_work("core", "cartpole", "t", True, current, **args)[0].status == "done"
    wrong = offer_work("core", "cartpole", "t", False, current,
                       **{**args, "families": ["mujoco"]})[0]
    assert wrong.status == "wrong_family" and "needs a 'cartpole' evaluator" in wrong.reason
    assert offer_work("core", "cartpole", "t", False, None, **args)[0].status == "wait"
    first, _ = offer_work("core", "cartpole", "t", False, current, **args)
    assert first.status == "work" and first.generation == 0
    other, _ = offer_work("core", "cartpole", "t", False, current,
                          **{**args, "evaluator_id": "e2"})
    assert other.status == "wait"
    again, lost = offer_work("core", "cartpole", "t", False, current, **args)
    assert lost == [first.lease] and again.lease.candidate_ids == first.lease.candidate_ids


def test_post_evaluation_split_gives_the_whole_evaluation():
    config, task = _config(post_eval_episodes=7)
    conditions = post_eval_conditions(config, generation=3, normaliser=None)
    genome = np.random.default_rng(0).normal(size=(1, Evolution(config, task).num_params))
    whole = EpisodeResults.of_batch(task.evaluate(genome, config.policy, conditions))
    schedule = PostEvalSchedule(conditions, evaluators=3, timeout_s=10.0)
    assert [len(c) for c in schedule.chunks] == [3, 2, 2]
    assert schedule.assign(["a", "b"], now=0.0) == [(0, "a"), (1, "b")]
    assert schedule.assign(["a", "b", "c"], now=0.0) == [(2, "c")]
    assert schedule.lost(now=5.0, alive=["a", "c"]) == [(1, "b")]  # b died
    assert schedule.lost(now=11.0, alive=["a", "c"]) == [(0, "a"), (2, "c")]  # too slow
    for chunk, _evaluator in reversed(schedule.assign(["c", "a"], now=12.0) +
                                schedule.assign(["b"], now=12.0)):
        part = task.evaluate(genome, config.policy, schedule.chunk_conditions(chunk))
        schedule.finished(chunk, EpisodeResults.of_batch(part))
    assert schedule.complete
    result = schedule.result()
    np.testing.assert_array_equal(result.returns, whole.returns)
    np.testing.assert_array_equal(result.behaviour, whole.behaviour)
    assert result.fitness == whole.fitness and result.total_steps == whole.total_steps


def _run_generation(evolution: Evolution, task) -> None:
    plan = evolution.plan()
    results = evolution.new_results(plan)
    batch = evaluate(task, work_of(evolution.config, plan), plan.candidate_ids)
    results.store_batch(plan.candidate_ids, batch)
    champion = evolution.conclude(plan, results)
    conditions = post_eval_conditions(evolution.config, plan.generation, plan.normaliser)
    post = EpisodeResults.of_batch(task.evaluate(champion.genome[None], evolution.config.policy,
                                                 conditions))
    before = evolution.best.fitness if evolution.best else -math.inf
    improved = evolution.keep_best(plan, results, champion, post)
    assert improved == (post.fitness > before)
    row = evolution.stats_row(plan, results, champion, post, wall_s=1.0, evaluators_alive=2,
                              stamp=9.0)
    assert row.generation == plan.generation and row.steps_used == evolution.steps_used
    assert row.post_eval_fitness == post.fitness
    assert row.post_eval_best == evolution.best.fitness >= post.fitness
    assert row.env_steps_per_s == int(results.episode_steps.sum()) + post.total_steps


def test_evolution_cycle_counts_every_step_and_resumes_exactly():
    config, task = _config()
    a = Evolution(config, task)
    for _ in range(3):
        _run_generation(a, task)
    assert a.generation == 3 and a.best is not None and a.best.run_id == "core"
    b = Evolution(config, task)
    b.load_state_dict(a.state_dict())
    for evolution in (a, b):
        _run_generation(evolution, task)
    np.testing.assert_array_equal(a.algorithm.centre, b.algorithm.centre)
    assert a.steps_used == b.steps_used and a.best.fitness == b.best.fitness
    np.testing.assert_array_equal(a.best.genome, b.best.genome)
    with pytest.raises(ValueError, match="lacks results"):
        plan = a.plan()
        a.conclude(plan, a.new_results(plan))


def test_a_resent_work_request_gets_its_first_answer_again():
    """Same evaluator, same nonce: the kept answer (no second lease); a new nonce is new."""
    from es_optimizer.dispatch.replies import Answered

    answered = Answered(capacity=2)
    first = answered.keep("e1", 7, "lease A")
    assert answered.get("e1", 7) is first
    assert answered.get("e1", 8) is None and answered.get("e2", 7) is None
    answered.keep("e2", 0, "b")
    assert answered.get("e2", 0) is None  # nonce 0 is no nonce: never matched
    answered.keep("e3", 1, "c")
    assert answered.get("e1", 7) is None and answered.get("e3", 1) == "c"  # bounded


def test_runs_started_in_the_same_second_get_ids_of_their_own(tmp_path):
    """Two es-evolve runs of one params file and seed started within a second wrote into one
    directory and one bag: each now claims its own, atomically."""
    import datetime
    from concurrent.futures import ThreadPoolExecutor

    from es_optimizer.run.records import claim_run_id

    moment = datetime.datetime(2026, 12, 15, 21, 41, 35)
    first = claim_run_id(tmp_path, "hopper_bullet", 1, moment)
    second = claim_run_id(tmp_path, "hopper_bullet", 1, moment)
    assert first == "hopper_bullet-s1-20261215-214135"
    assert second == "hopper_bullet-s1-20261215-214135-2"
    with ThreadPoolExecutor(8) as pool:
        ids = list(pool.map(lambda _: claim_run_id(tmp_path, "ant", 3, moment), range(8)))
    assert len(set(ids)) == 8 and all((tmp_path / i).is_dir() for i in ids)


def test_an_evaluator_that_let_a_chunk_expire_is_set_aside_while_others_are_alive():
    from es_optimizer.run.post_eval import Unanswered

    unanswered = Unanswered(hold_s=30.0)
    unanswered.note("/mute", now=100.0)
    assert unanswered.available(["/mute", "/real"], ["/mute", "/real"], 101.0) == ["/real"]
    assert unanswered.available(["/mute"], ["/mute", "/real"], 101.0) == []  # /real is busy
    assert unanswered.available(["/mute"], ["/mute"], 101.0) == ["/mute"]  # no one else
    assert unanswered.available(["/mute", "/real"], ["/mute", "/real"], 131.0) == [
        "/mute", "/real"]  # the hold is over
