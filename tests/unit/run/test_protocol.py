"""``protocol: paper | standard``: each of the authors' choices the paper protocol follows,
pinned against the value or rule of their code (docs/fidelity.md gives file and line)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import es_tasks
from conftest import REPO
from es_optimizer import algorithms
from es_optimizer.evaluation import candidate_conditions, evaluate
from es_optimizer.evolve_cli import read_params
from es_optimizer.run import seeds
from es_optimizer.run.config import PARAMETERS, ConfigError, resolve
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.post_eval import (
    EpisodeResults,
    final_test_conditions,
    post_eval_conditions,
)
from es_optimizer.run.work import work_of
from es_tasks import EvalConditions, policies


def config_of(params_stem: str, **overrides):
    """The resolved configuration of ``params/<stem>.yaml`` with ``overrides``."""
    params = {**read_params(REPO / "params" / f"{params_stem}.yaml"), **overrides}
    task = es_tasks.make(params["task"], **yaml.safe_load(params.get("task_options", "{}")))
    return resolve({**{s.name: s.default for s in PARAMETERS}, **params}, task), task


def test_every_params_file_runs_the_paper_protocol():
    for path in sorted((REPO / "params").glob("*.yaml")):
        assert read_params(path)["protocol"] == "paper", path.name


def test_unknown_protocol_is_named():
    with pytest.raises(ConfigError, match="'protocol' is 'authors'; valid: paper, standard"):
        config_of("hopper", protocol="authors")


def test_weight_decay_only_on_locomotion():
    """EME: wdecay = 1 in every MuJoCo .ini, 0 in ErDpole.ini (Table 2's caption)."""
    assert config_of("hopper")[0].algorithm_options == {"weight_decay": 0.005}
    assert config_of("ant")[0].algorithm_options == {"weight_decay": 0.005}
    assert config_of("double_pole")[0].algorithm_options == {"weight_decay": 0.0}
    assert config_of("foraging")[0].algorithm_options == {"weight_decay": 0.0}
    assert config_of("double_pole", protocol="standard")[0].algorithm_options == {}
    explicit = config_of("double_pole", algorithm_options="{weight_decay: 0.01}")[0]
    assert explicit.algorithm_options == {"weight_decay": 0.01}  # an explicit option wins


def test_double_pole_adam_step_has_no_weight_decay():
    config, task = config_of("double_pole", popsize=6, episodes=2, max_steps=50)
    evolution = Evolution(config, task)
    theta = evolution.algorithm.centre.copy()
    plan = evolution.plan()
    results = evolution.new_results(plan)
    batch = evaluate(task, work_of(config, plan), plan.candidate_ids)
    results.store_batch(plan.candidate_ids, batch)
    evolution.conclude(plan, results)
    reference = algorithms.make("openai_es", evolution.num_params, popsize=6, seed=config.seed,
                                x0=theta, weight_decay=0.0)
    reference.ask()
    reference.tell(results.fitness[:6])
    np.testing.assert_array_equal(evolution.algorithm.adam_input, reference.adam_input)


def test_double_pole_runs_the_authors_asymmetric_force():
    """EME dpole.cpp: F = (a − 0.5) · 10 · 2, i.e. −30 N at a = −1 and +10 N at a = +1."""
    _, task = config_of("double_pole")
    scale, offset = task.variant.force_affine
    assert ((-1 - offset) * scale, (1 - offset) * scale) == (-30.0, 10.0)
    _, symmetric = config_of("double_pole", task_options="{variant: evorobotpy}")
    scale, offset = symmetric.variant.force_affine
    assert ((-1 - offset) * scale, (1 - offset) * scale) == (-10.0, 10.0)


def test_snes_moves_its_centre_without_sigma_under_the_paper_protocol():
    """EME snes.py: centre += Σ wᵢ zᵢ (no σ)."""
    config, _ = config_of("hopper", algorithm="snes")
    assert config.algorithm_options == {"authors_centre_step": True, "authors_tie_order": True}
    snes = algorithms.make("snes", 5, popsize=4, seed=3, sigma=0.25, x0=np.zeros(5),
                           authors_centre_step=True, noise_table_size=1000)
    batch = snes.ask()
    eps = (np.asarray(build(batch)) - 0.0) / 0.25
    fitness = np.array([4.0, 3.0, 2.0, 1.0])
    snes.tell(fitness)
    weights = np.zeros(4)
    weights[[0, 1]] = [2 / 3, 1 / 3]  # linear ranks on the best μ = 2, normalised to 1
    np.testing.assert_allclose(snes.centre, weights @ eps, rtol=1e-5, atol=1e-6)


def _authors_snes_step(centre, sigmas, samples, fitness):
    """EME snes.py's update (lines 50-57, 108-120) in its own terms: an ascending selection
    sort taking the first of equal values (utils.py ascendent_sort), weights 1/μ … 1 on the
    top μ of that order, normalised; centre += w·S (no σ), σ ·= exp(0.5 η_σ w·(S² − 1))."""
    n, lam = centre.size, len(fitness)
    mu = lam // 2
    weights = np.zeros(lam)
    weights[lam - mu:] = np.arange(1, mu + 1) / mu
    weights /= weights.sum()
    left, index = list(fitness), []
    for _ in range(lam):
        smallest = 0
        for j in range(1, lam):
            if left[j] < left[smallest]:
                smallest = j
        index.append(smallest)
        left[smallest] = np.inf
    ordered = samples[index]
    eta = 0.6 * (3 + np.log(n)) / 3.0 / np.sqrt(n)
    return (centre + weights @ ordered,
            sigmas * np.exp(0.5 * eta * (weights @ (ordered ** 2 - 1))))


@pytest.mark.parametrize("fitness", [[3.0, 1.0, 2.0, 5.0, 4.0, 0.0],
                                     [1.0, 2.0, 2.0, 0.0, 2.0, 1.0],  # ties in the top μ
                                     [7.0] * 6])
def test_snes_one_step_equals_the_authors_update(fitness):
    """Under the paper protocol one sNES update equals the authors' code on the same noise and
    fitness, ties included; without authors_tie_order the tied candidates swap weights."""
    config, _ = config_of("hopper", algorithm="snes")
    n, x0 = 7, np.linspace(-0.3, 0.3, 7)
    options = dict(popsize=6, seed=5, sigma=1.0, x0=x0, noise_table_size=4096,
                   **config.algorithm_options)
    snes = algorithms.make("snes", n, **options)
    samples = (build(snes.ask()) - x0) / 1.0
    snes.tell(np.array(fitness))
    centre, sigmas = _authors_snes_step(x0, np.ones(n), samples, fitness)
    np.testing.assert_allclose(snes.centre, centre, rtol=0, atol=1e-6)  # float32 noise
    np.testing.assert_allclose(snes.sigma, sigmas, rtol=1e-6)
    earlier = algorithms.make("snes", n, **{**options, "authors_tie_order": False})
    earlier.ask()
    earlier.tell(np.array(fitness))
    tied_in_top = len(set(fitness)) < len(fitness)
    assert np.allclose(earlier.centre, centre, atol=1e-6) != tied_in_top


def build(batch):
    from es_optimizer.algorithms.candidates import build_candidates

    return build_candidates(batch, list(range(batch.num_candidates))).astype(np.float64)


def test_cma_es_runs_the_authors_update_under_the_paper_protocol():
    assert config_of("hopper", algorithm="cma_es")[0].algorithm_options == {"update": "authors"}
    assert config_of("hopper", algorithm="cma_es", protocol="standard")[0].algorithm_options == {}


@pytest.mark.parametrize("algorithm", ["cma_es", "xnes", "snes"])
def test_lambda_of_the_other_algorithms_is_the_authors_sample_size(algorithm):
    """EME setEvoVars: batchSize = sampleSize (20 in every .ini), not 2 × sampleSize."""
    assert config_of("hopper", algorithm=algorithm)[0].popsize == 20
    assert config_of("hopper", algorithm=algorithm, protocol="standard")[0].popsize == 40
    assert config_of("hopper", algorithm=algorithm, popsize=40)[0].popsize == 40
    assert config_of("hopper")[0].popsize == 40  # OpenAI-ES: 20 mirrored pairs


def test_episode_conditions_follow_the_authors_per_task():
    """sameenvcond: 0 in the MuJoCo and PyBullet runs, 1 on the double pole."""
    hopper, task = config_of("hopper", max_steps=30, popsize=6)
    assert not hopper.shared_episodes and not hopper.evaluate_centre
    assert config_of("double_pole")[0].shared_episodes
    assert config_of("ant")[0].evaluate_centre and not config_of("ant")[0].shared_episodes
    plan = Evolution(hopper, task).plan()
    assert plan.episode_seeds.shape == (6, 1)  # one row per candidate, no centre
    assert len(set(plan.episode_seeds[:, 0].tolist())) == 6
    work = work_of(hopper, plan)
    together = evaluate(task, work, [0, 1, 2, 3, 4, 5])
    for c in (4, 1):
        alone = evaluate(task, work, [c])
        np.testing.assert_array_equal(alone.episode_returns[0], together.episode_returns[c])
    np.testing.assert_array_equal(candidate_conditions(work, [2, 5]).episode_seeds,
                                  seeds.candidate_episode_seeds(hopper.seed, 0, [2, 5], 1))


def test_double_pole_candidates_with_own_episodes_match_their_shared_twins():
    """The fused kernel takes one initial state per (candidate, episode)."""
    task = es_tasks.make("cartpole/LongDoublePole")
    spec = task.settings["policy"]
    rng = np.random.default_rng(4)
    genomes = np.stack([policies.initial_genome(spec, 3, 1, rng) * 3 for _ in range(3)])
    rows = np.array([[5, 6], [7, 8], [9, 10]])
    own = task.evaluate(genomes, spec, EvalConditions(rows, np.arange(3), 200))
    for i in range(3):
        shared = task.evaluate(genomes[i:i + 1], spec, EvalConditions(rows[i], [i], 200))
        np.testing.assert_array_equal(own.episode_returns[i], shared.episode_returns[0])


def test_post_evaluation_count_and_seeds_follow_the_authors():
    """EME nttrials: MuJoCo 0 (Humanoid 10), double pole 500; ER: 3; the same test episodes
    every generation (seed + 1,000,000 / + 100,000, set once)."""
    counts = {stem: config_of(stem)[0].post_eval_episodes for stem in
              ("hopper", "humanoid", "double_pole", "ant", "humanoid_bullet", "foraging")}
    assert counts == {"hopper": 0, "humanoid": 10, "double_pole": 500, "ant": 3,
                      "humanoid_bullet": 3, "foraging": 20}
    assert config_of("hopper", protocol="standard")[0].post_eval_episodes == 3
    paper, _ = config_of("ant")
    a, b = (post_eval_conditions(paper, g, None).episode_seeds for g in (0, 7))
    np.testing.assert_array_equal(a, b)
    standard, _ = config_of("ant", protocol="standard")
    a, b = (post_eval_conditions(standard, g, None).episode_seeds for g in (0, 7))
    assert not np.array_equal(a, b)


def test_final_test_uses_fresh_episodes():
    config, _ = config_of("double_pole")
    assert config.final_test_episodes == 500
    test = set(final_test_conditions(config, None).episode_seeds.tolist())
    post = set(post_eval_conditions(config, 0, None).episode_seeds.tolist())
    training = set(seeds.episode_seeds(config.seed, 0, 50).tolist())
    assert len(test) == 500 and not test & post and not test & training
    assert config_of("hopper")[0].final_test_episodes == 10
    assert config_of("ant")[0].final_test_episodes == 3


def test_without_post_evaluation_the_best_training_candidate_is_the_best_policy():
    """EME's MuJoCo runs (nttrials = 0) keep the best sample (bestS)."""
    config, task = config_of("hopper", max_steps=20, popsize=4, max_generations=2)
    evolution = Evolution(config, task)
    plan = evolution.plan()
    results = evolution.new_results(plan)
    batch = evaluate(task, work_of(config, plan), plan.candidate_ids)
    results.store_batch(plan.candidate_ids, batch)
    champion = evolution.conclude(plan, results)
    used = evolution.steps_used
    assert evolution.keep_best(plan, results, champion, None)
    assert evolution.steps_used == used  # its episodes were counted once, in training
    assert evolution.best.fitness == batch.fitness.max()
    row = evolution.stats_row(plan, results, champion, None, wall_s=1.0, evaluators_alive=1,
                              stamp=0.0)
    best = build(plan.batch)[int(np.argmax(batch.fitness))]
    assert row.best_abs_weight_mean == pytest.approx(np.abs(best).mean())


def test_humanoid_has_the_papers_parameter_count():
    config, task = config_of("humanoid")
    assert (task.obs_dim, policies.num_params(config.policy, task.obs_dim, task.act_dim)) == (
        376, 166_673)


def test_budget_in_episodes_where_the_task_counts_so():
    """The authors' swarm code counts its 1.5e6 budget in evaluation episodes."""
    config, task = config_of("foraging")
    assert config.budget_unit == "episodes" and config.total_steps == 1_500_000
    evolution = Evolution(config, task)
    assert evolution.budget_of(np.full((41, 6), 1000)) == 41 * 6
    hopper, task = config_of("hopper")
    assert Evolution(hopper, task).budget_of(np.full((40, 1), 1000)) == 40_000


def test_swarm_candidates_with_own_episodes_match_their_shared_twins():
    """shared_episodes: false on foraging runs each candidate on its own scenes."""
    task = es_tasks.make("swarm/Foraging")
    spec = task.settings["policy"]
    rng = np.random.default_rng(0)
    genomes = np.stack([policies.initial_genome(spec, task.obs_dim, task.act_dim, rng) * 3
                        for _ in range(3)])
    rows = np.array([[1, 2], [3, 4], [5, 6]])
    own = task.evaluate(genomes, spec, EvalConditions(rows, np.arange(3), 100))
    for i in range(3):
        shared = task.evaluate(genomes[i:i + 1], spec, EvalConditions(rows[i], [i], 100))
        np.testing.assert_array_equal(own.episode_returns[i], shared.episode_returns[0])
        np.testing.assert_array_equal(own.behaviour[i], shared.behaviour[0])


def test_the_centre_evaluated_after_the_update_is_the_new_centre_on_the_candidates_episodes():
    """EME salimans.py:142-155: `center += dCenter`, then the centre is evaluated on the
    generation's episodes and takes the post-evaluation's place if it beats the best sample."""
    config, task = config_of("double_pole", popsize=6, episodes=3, max_steps=60,
                             centre_after_update=True, post_eval_episodes=2)
    evolution = Evolution(config, task)
    plan = evolution.plan()
    assert plan.candidate_ids == list(range(6))  # the centre is not in the batch
    results = evolution.new_results(plan)
    work = work_of(config, plan)
    results.store_batch(plan.candidate_ids, evaluate(task, work, plan.candidate_ids))
    before = evolution.steps_used
    champion = evolution.conclude(plan, results)
    genome, conditions = evolution.centre_evaluation(plan)
    following = evolution.plan()
    np.testing.assert_array_equal(genome, following.batch.centre.astype(np.float32))
    assert not np.array_equal(genome, plan.batch.centre.astype(np.float32))
    np.testing.assert_array_equal(conditions.episode_seeds, plan.episode_seeds)
    np.testing.assert_array_equal(conditions.noise_keys, seeds.noise_keys(config.seed, 0, [6]))
    centre = EpisodeResults.of_batch(task.evaluate(genome[None], config.policy, conditions))
    settled = evolution.settle_centre(plan, champion, genome, centre)
    assert evolution.steps_used == before + results.episode_steps.sum() + centre.steps.sum()
    assert settled.centre_fitness == centre.fitness
    if centre.fitness > champion.fitness:
        assert settled.source == "centre" and np.array_equal(settled.genome, genome)
    else:
        assert settled.source == champion.source
    # a centre that beats every candidate is the champion; one that does not is not
    better = EpisodeResults(np.full(3, champion.fitness + 1), np.full(3, 5), np.zeros((3, 0)))
    worse = EpisodeResults(np.full(3, champion.fitness - 1), np.full(3, 5), np.zeros((3, 0)))
    won = evolution.settle_centre(plan, champion, genome, better)
    assert won.source == "centre" and evolution.training_score(results, won) is better
    assert evolution.settle_centre(plan, champion, genome, worse).genome is champion.genome
    row = evolution.stats_row(plan, results, settled, None, wall_s=1.0, evaluators_alive=1,
                              stamp=0.0)
    assert row.centre_fitness == centre.fitness
    # settled late, after the next generation moved the algorithm on (a pipelined node), the
    # champion is still the centre that was evaluated
    later = evolution.new_results(following)
    later.store_batch(following.candidate_ids, evaluate(task, work_of(config, following),
                                                        following.candidate_ids))
    evolution.conclude(following, later)
    assert not np.array_equal(evolution.centre_evaluation(following)[0], genome)
    assert np.array_equal(evolution.settle_centre(plan, champion, genome, better).genome, genome)
