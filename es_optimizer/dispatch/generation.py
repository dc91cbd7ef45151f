"""The generation being evaluated: who gets which candidates, and which results are admitted.

Everything an evaluator sends is untrusted: it may be late (another generation), for another
run, of the wrong size, non-finite, a duplicate, or an error report. :meth:`admit` applies
every rule and answers with the reason a result was refused, so the node only translates the
message and logs the verdict. Times are passed in, never read here (as in the lease book).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from es_optimizer.dispatch.leases import Lease, LeaseBook
from es_optimizer.evaluation import GenerationWork
from es_optimizer.run.evolution import GenerationPlan, GenerationResults

#: A candidate whose results are rejected this often for NaN fitness stops the run.
MAX_NAN_STRIKES = 3


class RunAborted(RuntimeError):  # noqa: N818 - it is a state, not an "error" of the caller
    """The run cannot continue (the message says why)."""


@dataclass(frozen=True)
class Submission:
    """The SubmitResults request in values; the arrays are flat, as they travel."""

    run_id: str
    generation: int
    evaluator_id: str
    lease_id: int
    candidate_ids: list[int]
    episodes: int
    fitness: np.ndarray  # [k]
    episode_returns: np.ndarray  # [k * e]
    episode_steps: np.ndarray  # [k * e]
    behaviour: np.ndarray  # [k * e * b]
    obs_sum: np.ndarray  # [k * obs_dim]
    obs_sumsq: np.ndarray  # [k * obs_dim]
    obs_count: np.ndarray  # [k]
    eval_seconds: float = 0.0
    error: str = ""


@dataclass(frozen=True)
class Verdict:
    accepted: bool
    reason: str = ""


@dataclass(frozen=True)
class WorkOffer:
    """The answer to a request for work: ``status`` is work | wait | done | wrong_family."""

    status: str
    reason: str = ""
    lease: Lease | None = None
    generation: int = -1


class GenerationInProgress:
    """One generation's plan, work, leases and results while evaluators fill it."""

    def __init__(self, plan: GenerationPlan, work: GenerationWork, results: GenerationResults,
                 lease_timeout_s: float, started: float) -> None:
        self.plan, self.work, self.results = plan, work, results
        self.leases = LeaseBook(plan.candidate_ids, lease_timeout_s)
        self.started = started
        self.nan_strikes: dict[int, int] = {}

    @property
    def generation(self) -> int:
        return self.plan.generation

    @property
    def complete(self) -> bool:
        return self.results.complete

    def offer(self, evaluator_id: str, capacity: int, alive: int, now: float,
              seconds_per_id: float = 0.0) -> tuple[WorkOffer, list[Lease]]:
        """A lease for ``evaluator_id`` (or why not), and the leases it held before: an
        evaluator that asks for work is not working on them, so its answer was lost.
        ``seconds_per_id``: its pace (:class:`~es_optimizer.dispatch.leases.LeasePace`)."""
        lost = self.leases.release_holder(evaluator_id)
        lease = self.leases.grant(evaluator_id, max(1, capacity), alive, now, seconds_per_id)
        if lease is None:
            return WorkOffer("wait", "every candidate of this generation is leased"), lost
        return WorkOffer("work", lease=lease, generation=self.generation), lost

    def tick(self, now: float, dead_evaluators: set[str]) -> None:
        """Re-issue expired leases and those of dead evaluators; stop a run that cannot go on."""
        self.leases.expire(now, dead_evaluators)
        worst = max(self.nan_strikes.values(), default=0)
        if worst >= MAX_NAN_STRIKES:
            raise RunAborted(f"candidates {sorted(self.nan_strikes)} of generation "
                             f"{self.generation} keep returning non-finite fitness")

    def admit(self, s: Submission) -> Verdict:
        """Store the results of ``s`` if every rule holds; the verdict says which did not."""
        ids = [int(c) for c in s.candidate_ids]
        lease = self.leases.granted.get(int(s.lease_id))
        if lease is None:
            return Verdict(False, f"lease {s.lease_id} was not granted in generation "
                                  f"{self.generation}")
        if lease.evaluator_id != s.evaluator_id:
            return Verdict(False, f"lease {s.lease_id} was granted to {lease.evaluator_id}, "
                                  f"not to {s.evaluator_id}")
        if s.error:
            self.leases.release(s.lease_id)
            return Verdict(False, f"evaluator reported an error: {s.error}")
        if len(s.fitness) != len(ids) or not ids:
            return Verdict(False, f"wrong candidate count: {len(s.fitness)} fitness values for "
                                  f"{len(ids)} candidate ids")
        num_ids = self.work.num_ids
        bad = [c for c in ids if not 0 <= c < num_ids]
        if bad:
            return Verdict(False, f"candidate ids {bad[:5]} outside 0..{num_ids - 1}")
        foreign = sorted(set(ids) - set(lease.candidate_ids))
        if foreign or len(set(ids)) != len(ids):
            return Verdict(False, f"candidate ids {foreign[:5] or ids} are not those of lease "
                                  f"{s.lease_id} ({lease.candidate_ids[:5]}…), each once")
        if int(s.episodes) != self.results.episodes:
            return Verdict(False, f"{s.episodes} episodes per candidate, expected "
                                  f"{self.results.episodes}")
        try:
            arrays = self._shaped(s, len(ids))
        except ValueError as exc:
            return Verdict(False, str(exc))
        finite = np.isfinite(arrays["fitness"]) & np.isfinite(
            arrays["episode_returns"].reshape(len(ids), -1)).all(axis=1)
        nan = [c for c, ok in zip(ids, finite.tolist(), strict=True) if not ok]
        if nan:
            for c in nan:
                self.nan_strikes[c] = self.nan_strikes.get(c, 0) + 1
            self.leases.release(s.lease_id)
            return Verdict(False, f"non-finite fitness or episode returns for candidates "
                                  f"{nan[:5]}")
        implausible = self._implausible(arrays)
        if implausible:
            self.leases.release(s.lease_id)
            return Verdict(False, implausible)
        fresh = set(self.leases.complete(s.lease_id, ids))
        if not fresh:
            return Verdict(False, "duplicate: every candidate already has a result")
        keep = [i for i, c in enumerate(ids) if c in fresh]
        self.results.store([ids[i] for i in keep], **{k: v[keep] for k, v in arrays.items()})
        self.results.eval_seconds += max(0.0, float(s.eval_seconds))
        duplicates = len(ids) - len(keep)
        return Verdict(True, f"{duplicates} duplicate candidate results ignored" if duplicates
                       else "")

    def _implausible(self, arrays: dict[str, np.ndarray]) -> str:
        """Why values no episode can produce were sent (the step counts feed the budget)."""
        steps, limit = arrays["episode_steps"], self.work.max_steps
        if steps.min() < 1 or steps.max() > limit:
            return (f"episode lengths {int(steps.min())}..{int(steps.max())} outside "
                    f"1..{limit} (max_steps)")
        if (arrays["obs_count"] < 0).any():
            return "negative observation counts"
        for name in ("behaviour", "obs_sum", "obs_sumsq", "obs_count"):
            if not np.isfinite(arrays[name]).all():
                return f"non-finite values in {name}"
        if (arrays["obs_sumsq"] < 0).any():
            return "negative sums of squared observations"
        return ""

    def _shaped(self, s: Submission, k: int) -> dict[str, np.ndarray]:
        r = self.results
        e, b, d = r.episodes, len(r.behaviour_names), r.obs_dim
        shapes = {
            "fitness": (k,), "episode_returns": (k, e), "episode_steps": (k, e),
            "behaviour": (k, e, b), "obs_sum": (k, d), "obs_sumsq": (k, d), "obs_count": (k,),
        }
        out = {}
        for name, shape in shapes.items():
            values = np.asarray(getattr(s, name))
            if values.size != int(np.prod(shape)):
                raise ValueError(f"field {name} has {values.size} values, expected "
                                 f"{int(np.prod(shape))} for shape {shape}")
            out[name] = values.reshape(shape)
        out["episode_steps"] = out["episode_steps"].astype(np.int64)
        return out


def admit(run_id: str, current: GenerationInProgress | None, s: Submission) -> Verdict:
    """The verdict on ``s`` for run ``run_id`` whose generation ``current`` is open (or None)."""
    if s.run_id != run_id:
        return Verdict(False, f"run id {s.run_id!r} is not this run ({run_id!r})")
    if current is None or s.generation != current.generation:
        now = "none" if current is None else current.generation
        return Verdict(False, f"generation {s.generation} is not the one being evaluated "
                              f"({now}); late results are dropped")
    return current.admit(s)


def offer_work(run_id: str, family: str, task: str, finished: bool,
               current: GenerationInProgress | None, evaluator_id: str,
               families: list[str], capacity: int, alive: int,
               now: float, seconds_per_id: float = 0.0) -> tuple[WorkOffer, list[Lease]]:
    """The answer of run ``run_id`` to an evaluator serving ``families`` that asks for work,
    and the leases it held before (see :meth:`GenerationInProgress.offer`)."""
    if finished:
        return WorkOffer("done", "the run is over"), []
    if family not in families:
        return WorkOffer("wrong_family", f"run {run_id} needs a {family!r} evaluator for task "
                                         f"{task}; {evaluator_id} serves {list(families)}"), []
    if current is None:
        return WorkOffer("wait", "between generations"), []
    return current.offer(evaluator_id, capacity, alive, now, seconds_per_id)
