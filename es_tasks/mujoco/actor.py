"""The policies of a batch of candidates, evaluated only for the candidates still running.

Episodes of a batch end at different steps. Evaluating the policy for finished candidates
wastes work, and dropping them costs a new policy object (a copy of the live genomes). Two
regimes, chosen by genome size:

- small nets (the 50-unit ones): one batch policy for all running candidates, rebuilt for the
  survivors once a quarter of its candidates have finished (at most ~4× the first build in
  copies, at most 1/3 of the policy work wasted);
- large nets (Humanoid's 2 × 256): one policy per candidate, built once; each step calls the
  running ones. The per-call overhead (microseconds) is small next to their matrix products,
  and neither copies nor wasted rows remain.

Rebuilding is only done for stateless (feed-forward) policies; a recurrent batch keeps all its
candidates to the end.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from es_tasks.policies import BatchPolicy

REBUILD_FRACTION = 0.75  # batch mode: rebuild when running candidates drop to this share
PER_CANDIDATE_PARAMS = 20_000  # genomes at least this long get one policy per candidate


class RunningPolicies:
    """Policies of ``genomes`` [k, n] for episodes laid out as rows ``candidate · e + episode``.

    ``members`` are the candidates whose (normalised) observations :meth:`act` expects, as
    ``[len(members), e, obs_dim]``; :meth:`act` returns the actions of the live rows.
    """

    def __init__(
        self,
        make: Callable[[np.ndarray], BatchPolicy],
        genomes: np.ndarray,
        episodes: int,
        stateless: bool,
    ) -> None:
        self._make, self._genomes, self._e = make, genomes, episodes
        self._stateless = stateless
        k = len(genomes)
        self.per_candidate = stateless and genomes.shape[1] >= PER_CANDIDATE_PARAMS
        self.members = np.arange(k)
        if self.per_candidate:
            self._policies = [make(genomes[i : i + 1]) for i in range(k)]
            for policy in self._policies:
                policy.reset((episodes,))
        else:
            self._policy = make(genomes)
            self._policy.reset((episodes,))
        self._live_rows: np.ndarray | None = None  # None: every row of every member is live

    def act(self, x: np.ndarray) -> np.ndarray:
        """Actions [live rows, act_dim] for observations ``x`` [len(members), e, obs_dim]."""
        if self.per_candidate:
            out = np.concatenate([self._policies[c].act(x[m : m + 1])
                                  for m, c in enumerate(self.members.tolist())])  # fmt: skip
        else:
            out = self._policy.act(x)
        out = out.reshape(-1, out.shape[-1])
        return out if self._live_rows is None else out[self._live_rows]

    def update(self, live: np.ndarray) -> None:
        """Some episodes ended: ``live`` are the rows still running (ascending)."""
        e = self._e
        running = np.unique(live // e)
        if self.per_candidate:
            self.members = running
        elif self._stateless and running.size <= REBUILD_FRACTION * self.members.size:
            self.members = running
            self._policy = self._make(self._genomes[running])
            self._policy.reset((e,))
        slot = np.zeros(len(self._genomes), dtype=np.int64)
        slot[self.members] = np.arange(self.members.size)
        self._live_rows = slot[live // e] * e + live % e
