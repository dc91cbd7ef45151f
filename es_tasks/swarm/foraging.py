"""``swarm/Foraging``: collective foraging of 10 MarXbot-like robots (paper §3, REFERENCE §5).

Ten differential-drive robots in a walled 5 × 5 m arena collect invisible food and bring it to
a grey circular nest (diameter 0.8 m). Sensors (the paper's 19 inputs), actions, motion,
energy and food rules: see :mod:`es_tasks.swarm.world`. All robots run copies of one genome's
network (a homogeneous team), each with its own recurrent state. Reward = food items the team
delivers to the nest during the episode (at most 400); fitness = mean over the episodes.

Calibration. The paper is silent or self-contradictory on much of the simulation; there we
follow the authors' later simulator (evorobotpy3 ``lib/cforaging.cpp`` and ``robot-env.cpp``,
@27935b6) and the experiment files of their C++ ES lineage (``ESsForAggregationInRobotSwarms``:
``evoopenaies.cpp`` and its 81 ``.ini`` files, all with the paper's Table-4 numbers). The
geometry and the early end are options of ``make`` and the budget, episode length and
post-evaluation are settings (run parameters override them), so the other readings can be
run too; the order of events and the energy floor are fixed:

- **Budget** (``SETTINGS["budget_unit"] = "episodes"``). Table 4: 1.5e6 "steps". The lineage's
  ES loop counts that budget in evaluation *episodes* (``ceval += trials`` per candidate, per
  centre and per post-evaluation) and still logs the counter as "Steps"; its files set
  1,500,000 evaluations, 6 episodes, 1000 steps, 20 post-evaluation episodes, 10 robots. We
  count episodes, charging the centre's 6 and the 20 post-evaluation episodes as the lineage
  does: 266 a generation, ≈ 5,640 generations (6,250 if only the 40 × 6 counted). Counting
  1.5e6 team steps of 250-step episodes (our earlier reading) gave 25 generations, ~225×
  less search, and a best of ~12 items.
- **Episode length** (``max_steps``) **1000 steps = 100 s** (was 250): the paper gives none;
  ``cforaging.cpp`` defaults to 1000 and every lineage file sets 1000. A *step* is one control
  step of the whole team (``episode_steps``), not a robot-step.
- **Early end** (``end_when_exhausted``, default True; new): the paper is silent; the later code
  ends an episode at the first step at which every robot has run out of energy. With episodes
  counted as the budget, this changes which teams score (one robot must come home within
  ~10 s), not the budget; it also makes poor early teams cheap to evaluate.
- **Post-evaluation**: 20 episodes (``SETTINGS["post_eval_episodes"]``; the lineage's
  ``ttrials = 20``; the paper gives no number).
- **Food**: 400 cells of **0.25 m** (20 × 20), one item each, all refilled at every episode
  start; a robot takes the item of the cell under its centre when its energy is > 0 and
  carries any number. The paper's "400 … 0.5 × 0.5 m portions" cannot fit 5 × 5 m (that is
  100 cells); ``cforaging.cpp`` uses ``world / 20`` = 250 mm cells, a 400-item reset and no
  carrying limit.
- **Order within a robot's update** (paper silent; ``cforaging.cpp``): move, then in the nest
  deliver and recharge, else lose 0.01 energy, then collect. An item taken inside the nest is
  delivered at the next step there (it was delivered at once before).
- **Energy**: as the paper says, reset to 1 in the nest and −0.01 per 100 ms step outside, so
  a robot collects for 99 steps after leaving the nest. The paper gives no floor and the later
  code has none: the energy input goes negative once exhausted (it was clamped at 0). The
  later code also subtracts 0.01 in the nest step (98 collecting steps, a 0.99 reading at
  home); we keep the paper's wording, one step's difference.
- **Robot**: radius **0.085 m** (diameter 0.17 m, was 0.34) and axle **0.104 m** (was 0.2).
  The paper says 10 *MarXbots* (Bonani et al. 2010), a 17 cm robot, and also "diameter
  0.34 m"; ``robot-env.cpp`` gives the MarXbot radius 85 mm and axle 104 mm. The later code's
  start area (below) is sized for those: ten 0.34 m robots placed one by one without overlap
  within ±0.5 m jam (our placement fails for 82 of 100 seeds). For the paper's figure pass
  ``radius=0.17, axle=0.2, start_half_width=1.0``.
- **Speed**: wheels up to **0.5 m/s**, 5 cm per 100 ms step (``cforaging.cpp`` overrides the
  MarXbot's ``maxSpeed`` to 500 mm/s; the control step is ``robot-env.cpp``'s 0.1 s, the
  paper's 100 ms energy tick). The paper's "desired speeds of the left and right wheels" is
  kept (direct control in [−1, 1]; the later code drives forward-only with speed + turn).
- **Start**: nest centre uniform in [1, 4]² m (``cforaging.cpp``), robots uniform, without
  overlap, within **±0.5 m** of it (``distfromareacenter = 500``; was ±1 m), headings
  uniform.
- **Sensors**: the paper's 19 inputs are kept (the later code has 16: 2 camera sectors, a
  bias). Infrared range 0.1 m, camera range 1 m (``cforaging.cpp`` ignores robots beyond
  1 m).

Initial conditions depend on ``episode_seeds[j]`` alone: ``default_rng(seed)`` draws the nest
centre (2 values), then for each robot in turn (x, y) candidates until one is free, then its
heading. Action noise, if any (Table 4 has none), is N(0, action_noise²) on every network
output, drawn from the candidate's episode stream after the statistics draw, in (step, robot,
output) order.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from es_tasks.base import BatchResult, EvalConditions, Task
from es_tasks.inputs import batch_inputs
from es_tasks.normaliser import ObsSums, normaliser_arrays, stats_episodes
from es_tasks.options import checked
from es_tasks.policies import recurrent_weights
from es_tasks.swarm import rollout, world

SETTINGS: dict[str, Any] = {  # Table 4, plus the lineage's episode length and post-evaluation
    "policy": {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"},
    "normalise": False,
    "episodes": 6,
    "action_noise": 0.0,
    "max_steps": 1000,
    "popsize": 40,
    "total_steps": 1_500_000,
    "budget_unit": "episodes",  # total_steps counts evaluation episodes (see the module doc)
    # What the authors' swarm code did (AGG evoopenaies.cpp), followed by protocol: paper:
    "post_eval_episodes": 20,  # ttrials = 20, on test scenes fixed for the run
    "final_test_episodes": 20,
    "weight_decay": 0.0,  # the paper uses weight decay only on the locomotion problems
    "shared_episodes": True,  # the evaluation scenes are shared by the generation's samples
    "evaluate_centre": True,  # the centroid is evaluated (ceval += trials per centroid)
}
ENERGY_SECONDS = 10.0  # a full battery lasts 100 steps of 100 ms outside the nest
MAX_PLACEMENT_TRIES = 10_000


@dataclass(frozen=True)
class ArenaParams:
    """Geometry and robot parameters (metres, seconds)."""

    robots: int = 10
    side: float = 5.0
    radius: float = 0.085
    axle: float = 0.104
    max_speed: float = 0.5
    dt: float = 0.1
    ir_range: float = 0.1
    camera_range: float = 1.0
    nest_radius: float = 0.4
    ground_offset: float = 0.15
    cell: float = 0.25
    nest_margin: float = 1.0
    start_half_width: float = 0.5
    end_when_exhausted: bool = True

    @property
    def grid(self) -> int:
        return round(self.side / self.cell)

    @property
    def energy_steps(self) -> int:
        return round(ENERGY_SECONDS / self.dt)

    def vector(self) -> np.ndarray:
        """The parameter vector of :mod:`es_tasks.swarm.world` (indices SIDE … CELL)."""
        v = np.empty(world.N_PARAMS)
        v[world.SIDE], v[world.RADIUS], v[world.AXLE] = self.side, self.radius, self.axle
        v[world.MAX_SPEED], v[world.DT], v[world.IR_RANGE] = self.max_speed, self.dt, self.ir_range
        v[world.CAM_RANGE], v[world.NEST_R] = self.camera_range, self.nest_radius
        v[world.GROUND_OFFSET], v[world.CELL] = self.ground_offset, self.cell
        return v


class Foraging(Task):
    """The foraging arena, vectorised over candidates × episodes × robots by numba."""

    name = "swarm/Foraging"
    family = "swarm"
    obs_dim = world.N_OBS
    act_dim = world.N_ACT
    behaviour_names = ("food_collected", "food_delivered", "nest_fraction", "blocked_fraction")

    def __init__(self, params: ArenaParams) -> None:
        if abs(params.grid * params.cell - params.side) > 1e-9:
            raise ValueError(f"cell {params.cell} does not divide the side {params.side}")
        self.params = params
        self.settings = {**SETTINGS, "policy": dict(SETTINGS["policy"])}

    def initial_conditions(
        self, episode_seeds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions [e, N, 2], headings [e, N], nest centres [e, 2]) for the seeds."""
        p = self.params
        e = len(episode_seeds)
        pos = np.empty((e, p.robots, 2))
        heading = np.empty((e, p.robots))
        nests = np.empty((e, 2))
        for j, seed in enumerate(episode_seeds):
            rng = np.random.default_rng(int(seed))
            nest = rng.uniform(p.nest_margin, p.side - p.nest_margin, size=2)
            lo = np.maximum(nest - p.start_half_width, p.radius)
            hi = np.minimum(nest + p.start_half_width, p.side - p.radius)
            for r in range(p.robots):
                for _ in range(MAX_PLACEMENT_TRIES):
                    xy = rng.uniform(lo, hi)
                    if r == 0 or np.min(np.sum((pos[j, :r] - xy) ** 2, axis=1)) > (
                        2 * p.radius
                    ) ** 2:
                        break
                else:
                    raise RuntimeError("no room to place the robots; enlarge start_half_width")
                pos[j, r] = xy
                heading[j, r] = rng.uniform(0.0, 2.0 * math.pi)
            nests[j] = nest
        return pos, heading, nests

    def evaluate(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], conditions: EvalConditions
    ) -> BatchResult:
        seeds = np.asarray(conditions.episode_seeds)
        if seeds.ndim == 2:  # each candidate its own episodes: the kernel shares a scene, so
            genomes = np.atleast_2d(genomes)  # one candidate at a time
            if len(seeds) != len(genomes) or len(conditions.noise_keys) != len(genomes):
                raise ValueError(f"per-candidate episode seeds must be [k={len(genomes)}, e], "
                                 f"got {seeds.shape}")
            return BatchResult.stack([
                self._run(genomes[i:i + 1], policy_spec, dataclasses.replace(
                    conditions, episode_seeds=seeds[i], noise_keys=conditions.noise_keys[i:i + 1]),
                    trace=False)[0]
                for i in range(len(genomes))])
        result, _ = self._run(genomes, policy_spec, conditions, trace=False)
        return result

    def trace(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], *, episode_seeds: np.ndarray,
        max_steps: int,
    ) -> tuple[BatchResult, dict[str, np.ndarray]]:
        """``evaluate`` without noise, plus per-step records: ``pos`` [k, e, T + 1, N, 2],
        ``heading`` and ``energy`` [k, e, T + 1, N], ``obs`` [k, e, T, N, 19] and
        ``delivered`` (cumulative) [k, e, T + 1]. Past an episode's early end (its
        ``episode_steps``) the state records repeat the final state and ``obs`` stays 0."""
        keys = np.zeros(np.atleast_2d(genomes).shape[0], dtype=np.int64)
        return self._run(genomes, policy_spec, EvalConditions(episode_seeds, keys, max_steps),
                         trace=True)

    def _run(self, genomes, policy_spec, conditions, *, trace):
        inputs = batch_inputs(self, genomes, policy_spec, conditions, policy_types=("recurrent",))
        spec, genomes, c = inputs.spec, inputs.genomes, inputs.conditions
        episode_seeds, action_noise = c.episode_seeds, c.action_noise
        k = genomes.shape[0]
        e, n, t_max = len(episode_seeds), self.params.robots, c.max_steps
        wt, b = recurrent_weights(spec, self.obs_dim, self.act_dim, genomes)
        sampled, streams = stats_episodes(
            c.noise_keys, episode_seeds, c.obs_sample_probability, keep_streams=action_noise > 0
        )
        sampled = inputs.sampled(sampled)
        noise = (noise_draws(streams, t_max, n) if action_noise > 0
                 else np.zeros((1, 1, 1, 1, 1)))
        use_norm, mean, std, clip = normaliser_arrays(c.normaliser, self.obs_dim)
        pos, heading, nests = self.initial_conditions(episode_seeds)
        shape = (k, e) if trace else (1, 1)
        steps = t_max if trace else 0
        records = {
            "pos": np.zeros((*shape, steps + 1, n, 2)),
            "heading": np.zeros((*shape, steps + 1, n)),
            "energy": np.zeros((*shape, steps + 1, n)),
            "obs": np.zeros((*shape, steps, n, self.obs_dim)),
            "delivered": np.zeros((*shape, steps + 1), np.int64),
        }
        counters, steps_run, s, sq, counts = rollout.simulate(
            wt, b, spec["hidden"], spec["output"] == "tanh", pos, heading, nests, t_max,
            self.params.vector(), self.params.energy_steps, self.params.grid,
            bool(self.params.end_when_exhausted), noise,
            float(action_noise), use_norm, mean, std, clip, sampled, trace, records["pos"],
            records["heading"], records["energy"], records["obs"], records["delivered"],
        )
        sums = ObsSums(sampled, self.obs_dim)
        sums.add_episode_sums(s, sq, counts)
        robot_steps = n * steps_run.astype(np.float64)
        behaviour = np.stack(
            [
                counters[..., world.COLLECTED].astype(np.float64),
                counters[..., world.DELIVERED].astype(np.float64),
                counters[..., world.IN_NEST] / robot_steps,
                counters[..., world.BLOCKED] / robot_steps,
            ],
            axis=-1,
        )
        result = BatchResult.observed(
            counters[..., world.DELIVERED].astype(np.float64), steps_run, self.behaviour_names,
            behaviour, sums, {"robot_steps": int(n * steps_run.sum())})
        return result, records


def noise_draws(streams: list[list[np.random.Generator]], max_steps: int,
                robots: int) -> np.ndarray:
    """[k, e, max_steps, robots, 4] standard normals of the episode streams (after the
    statistics draw): every network output's action noise, in (step, robot, output) order."""
    return np.array([[rng.standard_normal((max_steps, robots, world.N_ACT)) for rng in row]
                     for row in streams])


def make(**options: Any) -> Foraging:
    """Build the task; options are the fields of :class:`ArenaParams`."""
    valid = set(asdict(ArenaParams()))
    unknown = set(options) - valid
    if unknown:
        raise ValueError(f"unknown options {sorted(unknown)}; valid: {sorted(valid)}")
    defaults = asdict(ArenaParams())
    options = {name: checked("swarm/Foraging", name, value, defaults[name],
                             positive=name in _POSITIVE) for name, value in options.items()}
    return Foraging(ArenaParams(**options))


#: Options that divide or scale the simulation, where 0 is as meaningless as a negative value.
_POSITIVE = frozenset({"side", "radius", "axle", "max_speed", "dt", "cell"})
