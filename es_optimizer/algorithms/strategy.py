"""The common ask/tell base class of the four algorithms.

The base class owns what must behave identically everywhere: option checking, the ask/tell
protocol (ask is idempotent until tell, so a node can re-publish a generation), fitness
validation, best-ever and generation-best bookkeeping (genomes rebuilt with
:func:`build_candidates`, i.e. exactly what the evaluators scored), and the checkpoint format.
Subclasses implement the distribution: ``_setup`` (derived constants and initial state),
``_sample`` (one generation), ``_update`` (the step) and their share of the state.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from dataclasses import asdict
from typing import Any, ClassVar, NamedTuple

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.candidates import build_candidates
from es_optimizer.algorithms.options import Option, integer, parse_options, real, vector

STATE_VERSION = 1


class Scored(NamedTuple):
    """A genome (float32, as evaluated) and its fitness."""

    genome: np.ndarray
    fitness: float


MAX_FULL_COVARIANCE_PARAMS = 30_000  # one n × n float64 matrix is then 7.2 GB


def check_full_covariance_size(algo: str, num_params: int) -> None:
    """Fail clearly where an n × n covariance cannot be held (the paper: Humanoid, n = 166,673)."""
    if num_params > MAX_FULL_COVARIANCE_PARAMS:
        gigabytes = 8 * num_params**2 / 1e9
        raise ValueError(
            f"{algo}: num_params {num_params} needs {gigabytes:.0f} GB per n × n matrix; "
            f"full-covariance algorithms take at most {MAX_FULL_COVARIANCE_PARAMS} parameters "
            "(use snes or openai_es)"
        )


def _frozen(batch: CandidateBatch) -> CandidateBatch:
    """Make the batch's arrays read-only: publishers and evaluators share them, tell reads them."""
    for array in (batch.centre, batch.sigma, batch.noise_indices, batch.explicit):
        if array is not None:
            array.setflags(write=False)
    return batch


def common_options(sigma: float, sigma_doc: str) -> dict[str, Option]:
    """Options every algorithm takes; ``popsize`` None means the algorithm's default."""
    return {
        "popsize": Option(None, integer(2), "candidates per generation (λ)"),
        "seed": Option(0, integer(0, 2**63 - 1), "seed of the algorithm's random stream"),
        "x0": Option(None, vector(), "initial centre (default: zeros)"),
        "sigma": Option(sigma, real(0.0, low_open=True), sigma_doc),
    }


class EvolutionStrategy(ABC):
    """ask() → CandidateBatch, tell(fitness) (maximisation); checkpointable."""

    name: ClassVar[str]
    OPTIONS: ClassVar[dict[str, Option]]

    def __init__(self, num_params: int, **options: Any) -> None:
        if isinstance(num_params, bool) or not isinstance(num_params, (int, np.integer)):
            raise ValueError(f"{self.name}: num_params must be an integer >= 1, got {num_params!r}")
        if num_params < 1:
            raise ValueError(f"{self.name}: num_params must be an integer >= 1, got {num_params}")
        self.num_params = int(num_params)
        self.options = parse_options(self.name, self.OPTIONS, options, self.num_params)
        self._reset()

    # --- subclass hooks ---------------------------------------------------------------------

    def default_popsize(self) -> int:
        """λ when the popsize option is not given: 4 + ⌊3 ln n⌋ (the authors' default)."""
        return max(4 + int(np.floor(3 * np.log(self.num_params))), 2)

    @abstractmethod
    def _setup(self) -> None:
        """Derive constants from ``self.options`` and set the initial distribution."""

    @abstractmethod
    def _sample(self) -> tuple[CandidateBatch, dict[str, Any]]:
        """Draw generation ``self.generation``: its batch and any private data tell needs."""

    @abstractmethod
    def _update(self, batch: CandidateBatch, extra: dict[str, Any], fitness: np.ndarray) -> None:
        """Move the distribution given the batch's fitness (maximisation)."""

    @abstractmethod
    def _get_state(self) -> dict[str, Any]:
        """The subclass's dynamic state as numpy arrays / python scalars."""

    @abstractmethod
    def _set_state(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`_get_state` (after ``_setup`` has run)."""

    @property
    @abstractmethod
    def centre(self) -> np.ndarray:
        """Centre (mean) of the search distribution, float64 copy."""

    @property
    @abstractmethod
    def sigma_mean(self) -> float:
        """Mean per-parameter standard deviation of the search distribution."""

    # --- ask/tell -----------------------------------------------------------------------------

    def _reset(self) -> None:
        self.popsize = self.options["popsize"] or self.default_popsize()
        self.rng = np.random.default_rng(self.options["seed"])
        self.generation = 0
        self._pending: tuple[CandidateBatch, dict[str, Any]] | None = None
        self._best: Scored | None = None
        self._generation_best: Scored | None = None
        self._setup()

    def ask(self) -> CandidateBatch:
        """This generation's candidates; repeated calls before tell return the same batch."""
        if self._pending is None:
            batch, extra = self._sample()
            self._pending = (_frozen(batch), extra)
        return self._pending[0]

    def tell(self, fitness: np.ndarray | list[float]) -> None:
        """Report the fitness of every candidate of the last ask (higher is better)."""
        if self._pending is None:
            raise RuntimeError(f"{self.name}: tell() without a pending ask()")
        batch, extra = self._pending
        values = np.asarray(fitness, dtype=np.float64)
        if values.shape != (batch.num_candidates,):
            raise ValueError(
                f"{self.name}: expected {batch.num_candidates} fitness values for generation "
                f"{batch.generation}, got shape {values.shape}"
            )
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(
                f"{self.name}: fitness must be finite; candidates {bad[:10].tolist()} are "
                f"{values[bad[:10]].tolist()}"
            )
        winner = int(np.argmax(values))
        genome = build_candidates(batch, [winner])[0]
        self._generation_best = Scored(genome, float(values[winner]))
        if self._best is None or values[winner] > self._best.fitness:
            self._best = self._generation_best
        self._update(batch, extra, values)
        self.generation += 1
        self._pending = None

    @property
    def best_genome(self) -> np.ndarray | None:
        """Best candidate ever told (float32), or None before the first tell."""
        return None if self._best is None else self._best.genome.copy()

    @property
    def best_fitness(self) -> float:
        """Fitness of :attr:`best_genome` (−inf before the first tell)."""
        return -np.inf if self._best is None else self._best.fitness

    @property
    def generation_best(self) -> Scored | None:
        """Best candidate of the last told generation, or None before the first tell."""
        if self._generation_best is None:
            return None
        return Scored(self._generation_best.genome.copy(), self._generation_best.fitness)

    # --- checkpoints --------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically, as a plain picklable dict."""
        pending = None
        if self._pending is not None:
            batch, extra = self._pending
            pending = {"batch": asdict(batch), "extra": copy.deepcopy(extra)}
        return {
            "algorithm": self.name,
            "version": STATE_VERSION,
            "num_params": self.num_params,
            "options": copy.deepcopy(self.options),
            "generation": self.generation,
            "rng": copy.deepcopy(self.rng.bit_generator.state),
            "pending": pending,
            "best": None if self._best is None else tuple(self._best),
            "generation_best": (
                None if self._generation_best is None else tuple(self._generation_best)
            ),
            "algo": self._get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` (options included) into this instance."""
        if state.get("algorithm") != self.name or state.get("version") != STATE_VERSION:
            raise ValueError(
                f"{self.name}: cannot load state of {state.get('algorithm')!r} "
                f"version {state.get('version')!r}"
            )
        if state["num_params"] != self.num_params:
            raise ValueError(
                f"{self.name}: state has num_params {state['num_params']}, not {self.num_params}"
            )
        state = copy.deepcopy(state)
        self.options = parse_options(self.name, self.OPTIONS, state["options"], self.num_params)
        self._reset()
        self.generation = int(state["generation"])
        self.rng.bit_generator.state = state["rng"]
        if state["pending"] is not None:
            batch = CandidateBatch(**state["pending"]["batch"])
            self._pending = (_frozen(batch), state["pending"]["extra"])
        self._best = None if state["best"] is None else Scored(*state["best"])
        gen_best = state["generation_best"]
        self._generation_best = None if gen_best is None else Scored(*gen_best)
        self._set_state(state["algo"])
