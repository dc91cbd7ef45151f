"""Every random choice of a run derives from (run seed, generation, index) here.

Both the optimizer and the evaluators compute the same integers from the fields of the
Generation message, which is what makes a candidate's fitness independent of which evaluator
ran it, how many there were and how often a lease was re-issued.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Offset of the post-evaluation seeds (the authors' code uses seed + 1,000,000).
POST_EVAL_OFFSET = 1_000_000
#: Offset of the final test's seeds: disjoint from every seed of the evolution.
FINAL_TEST_OFFSET = 2_000_000
#: The ``generation`` word of a post-evaluation whose episodes are the same every generation.
FIXED = 2**32  # beyond any real generation index (the message field is uint32)
_INT63 = np.uint64(2**63 - 1)


def _draw(words: Sequence[int], count: int) -> np.ndarray:
    state = np.random.SeedSequence([int(w) for w in words]).generate_state(count, dtype=np.uint64)
    return (state & _INT63).astype(np.int64)


def episode_seeds(run_seed: int, generation: int, episodes: int) -> np.ndarray:
    """[episodes] initial-condition seeds of a generation, shared by all its candidates."""
    return _draw([run_seed, generation], episodes)


def candidate_episode_seeds(run_seed: int, generation: int, candidate_ids: Sequence[int],
                            episodes: int) -> np.ndarray:
    """[k, episodes] initial-condition seeds when each candidate has episodes of its own (the
    authors' ``sameenvcond = 0``): a function of (run seed, generation, candidate, episode)."""
    return np.array([_draw([run_seed, generation, int(c), 11], episodes)
                     for c in candidate_ids], dtype=np.int64).reshape(len(candidate_ids), episodes)


def post_eval_seeds(run_seed: int, generation: int, episodes: int) -> np.ndarray:
    """[episodes] held-out seeds for post-evaluating a generation's champion; ``generation``
    :data:`FIXED` gives the same test episodes every generation (the authors' code)."""
    return _draw([run_seed + POST_EVAL_OFFSET, generation], episodes)


def noise_keys(run_seed: int, generation: int, candidate_ids: Sequence[int]) -> np.ndarray:
    """[k] keys of the candidates' private streams (action noise, observation sampling)."""
    return np.array([_draw([run_seed, generation, int(c), 7], 1)[0] for c in candidate_ids],
                    dtype=np.int64)


def post_eval_noise_key(run_seed: int, generation: int) -> int:
    """Key of the post-evaluation's private stream."""
    return int(_draw([run_seed + POST_EVAL_OFFSET, generation, 7], 1)[0])


def post_eval_sample_draws(run_seed: int, generation: int, episodes: int) -> np.ndarray:
    """[episodes] uniforms in [0, 1) that choose which of a generation's post-evaluation
    episodes feed the observation statistics (those below the sampling probability). New every
    generation even where the episodes are not: the authors draw this choice from numpy's
    global stream, which their per-generation re-seeding of the environment leaves alone."""
    return np.random.default_rng([run_seed + POST_EVAL_OFFSET, generation, 13]).random(episodes)


def final_test_seeds(run_seed: int, episodes: int) -> np.ndarray:
    """[episodes] seeds of the final test of the run's best policy."""
    return _draw([run_seed + FINAL_TEST_OFFSET], episodes)


def final_test_noise_key(run_seed: int) -> int:
    """Key of the final test's private stream."""
    return int(_draw([run_seed + FINAL_TEST_OFFSET, 7], 1)[0])
