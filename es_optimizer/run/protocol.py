"""``protocol: paper | standard``: the one switch between the authors' code and the textbook.

The paper's numbers come from its authors' code (EfficacyModernES, "EME", for §4; evorobotpy,
"ER", for §5–6). Where that code differs from the textbook algorithm or from the paper's text,
``paper`` does what the code did and ``standard`` keeps the textbook choice. The protocol only
sets *defaults*: a parameter given explicitly (``popsize``, ``post_eval_episodes``, an
``algorithm_options`` entry, …) always wins. ``docs/fidelity.md`` lists every difference with
the authors' file and line; in short:

============================  ===============================  ==============================
what                          paper                            standard
============================  ===============================  ==============================
OpenAI-ES weight decay        task's (0.005 locomotion, 0 on   0.005 everywhere (the
                              double pole and foraging; EME    algorithm's default)
                              ``wdecay`` per .ini)
CMA-ES update                 the authors' classic update      the ``cma`` package (active
                              with resets (EME cmaes.py)       CMA)
sNES centre step              Σ wᵢεᵢ without σ (EME snes.py)   μ += σ ⊙ Σ wᵢεᵢ (Wierstra)
sNES ties                     the later candidate ranks higher  the earlier one (a stable
                              (EME utils.py ascendent_sort)     descending sort)
λ of CMA-ES, xNES, sNES       popsize / 2 (EME setEvoVars:     popsize (the paper's text)
                              batchSize = sampleSize)
episodes per candidate        task's: own episodes per         shared by the generation
                              candidate on locomotion
                              (``sameenvcond = 0``), shared on
                              double pole and foraging
evaluate the centre           task's (EME MuJoCo: no)          yes
centre evaluated              task's: after the update on the  before it (the centre the
                              double pole (EME salimans.py),   candidates were sampled
                              before it elsewhere (ER)         around)
post-evaluation episodes      task's (EME nttrials: MuJoCo 0,  3
                              Humanoid 10, double pole 500;
                              ER: 3; foraging 20)
post-evaluation episodes are  the same every generation        new every generation
post-evaluation episodes      yes, as every rollout (EME/ER    no (evaluation episodes are
feed the normaliser           policy.py)                       not training data)
============================  ===============================  ==============================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

PROTOCOLS = ("paper", "standard")
#: Post-evaluation episodes of the standard protocol (the paper's Table 3 uses 3).
STANDARD_POST_EVAL_EPISODES = 3
#: Algorithms whose λ the authors' code set to the .ini's sampleSize (half the paper's popsize);
#: OpenAI-ES evaluates 2 × sampleSize mirrored candidates, the paper's popsize.
HALF_POPSIZE = frozenset({"cma_es", "xnes", "snes"})
#: Algorithm options the authors' code implies, beyond the task-dependent weight decay.
PAPER_ALGORITHM_OPTIONS: dict[str, dict[str, Any]] = {
    "cma_es": {"update": "authors"},
    "snes": {"authors_centre_step": True, "authors_tie_order": True},
}


@dataclass(frozen=True)
class ProtocolDefaults:
    """What a protocol makes of the parameters a run left unset."""

    algorithm_options: dict[str, Any]
    popsize: int
    evaluate_centre: bool
    shared_episodes: bool
    post_eval_episodes: int
    fixed_post_eval_seeds: bool
    centre_after_update: bool = False
    post_eval_feeds_normaliser: bool = False


def defaults(protocol: str, algorithm: str, settings: dict[str, Any]) -> ProtocolDefaults:
    """The defaults of ``protocol`` for ``algorithm`` on a task with ``settings`` (Table 4 and
    the authors' per-task choices, see ``Task.settings``)."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"parameter 'protocol' is {protocol!r}; valid: {', '.join(PROTOCOLS)}")
    popsize = int(settings["popsize"])
    if protocol == "standard":
        return ProtocolDefaults({}, popsize, True, True, STANDARD_POST_EVAL_EPISODES, False)
    options = dict(PAPER_ALGORITHM_OPTIONS.get(algorithm, {}))
    if algorithm == "openai_es" and "weight_decay" in settings:
        options["weight_decay"] = float(settings["weight_decay"])
    # A task that does not state the authors' choices (one of a user's) gets the standard ones.
    return ProtocolDefaults(
        algorithm_options=options,
        popsize=max(2, popsize // 2) if algorithm in HALF_POPSIZE else popsize,
        evaluate_centre=bool(settings.get("evaluate_centre", True)),
        shared_episodes=bool(settings.get("shared_episodes", True)),
        post_eval_episodes=int(settings.get("post_eval_episodes", STANDARD_POST_EVAL_EPISODES)),
        fixed_post_eval_seeds=True,
        centre_after_update=bool(settings.get("centre_after_update", False)),
        post_eval_feeds_normaliser=True,
    )
