"""The paper's names, budgets and reported numbers, to print beside a replication's
(docs/reference.md §1; the choices where the paper's text disagrees with itself are in
docs/replication/README.md).

Table 1: post-evaluated reward of the best agents, mean ± sd (20 runs; Humanoid 10, double pole
50, foraging 30), the double pole normalised to [0, 1]. Table 2: mean absolute weight of the
best individuals and the paper's ± (most likely a spread over the weights, not an sd over runs:
see :data:`TABLE2`). Table 3: OpenAI-ES on PyBullet, mean ± sd over 10 runs, per setting.
"""

from __future__ import annotations

import re

ALGORITHMS = ("cma_es", "xnes", "snes", "openai_es")

#: The paper's name of each algorithm, in the order of its tables' columns (PPO: section 5).
ALGORITHM_NAMES = {"cma_es": "CMA-ES", "xnes": "xNES", "snes": "sNES", "openai_es": "OpenAI-ES",
                   "ppo": "PPO"}

#: The paper's name of each task (Table 1 and Table 3 spell them so).
TASK_NAMES = {
    "mujoco/Swimmer": "Swimmer",
    "mujoco/Hopper": "Hopper",
    "mujoco/HalfCheetah": "Halfcheetah",
    "mujoco/Walker2d": "Walker2D",
    "mujoco/Humanoid": "Humanoid",
    "cartpole/LongDoublePole": "Long double-pole",
    "swarm/Foraging": "Swarm foraging",
    "pybullet/Hopper": "HopperBullet",
    "pybullet/HalfCheetah": "HalfcheetahBullet",
    "pybullet/Ant": "AntBullet",
    "pybullet/Walker2d": "WalkerBullet",
    "pybullet/Humanoid": "HumanoidBullet",
}

#: The paper's order of the problems (Table 1's rows, then Table 3's columns).
TASK_ORDER = tuple(TASK_NAMES)

#: Names of the settings of Table 3 and of the reward functions of section 5.
VARIANT_NAMES = {"standard": "Standard", "no_weight_decay": "No-weight-decay",
                 "no_normalisation": "No-input-norm.", "es": "ES reward", "rl": "RL reward"}

POPSIZE_RE = re.compile(r"popsize_(\d+)")

#: task -> (budget, popsize, {algorithm: (mean, sd)})
TABLE1: dict[str, tuple[float, int, dict[str, tuple[float, float]]]] = {
    "mujoco/Swimmer": (5e7, 40, dict(zip(ALGORITHMS, [(334.41, 72.50), (364.73, 19.96),
                                                     (357.72, 45.41), (347.84, 46.97)],
                                         strict=True))),
    "mujoco/Hopper": (5e7, 40, dict(zip(ALGORITHMS, [(3085.78, 661.80), (3194.59, 667.53),
                                                    (3171.33, 578.23), (3284.11, 764.20)],
                                        strict=True))),
    "mujoco/HalfCheetah": (5e7, 40, dict(zip(ALGORITHMS, [(3006.40, 1165.19), (2602.42, 918.74),
                                                         (2890.44, 929.49), (6556.97, 942.38)],
                                             strict=True))),
    "mujoco/Walker2d": (5e7, 40, dict(zip(ALGORITHMS, [(3215.97, 601.19), (3255.69, 650.88),
                                                      (2986.65, 819.66), (5086.67, 790.68)],
                                          strict=True))),
    "mujoco/Humanoid": (2.5e8, 500, {"snes": (3993.92, 992.97), "openai_es": (5661.30, 1398.72)}),
    "cartpole/LongDoublePole": (1e10, 40, dict(zip(ALGORITHMS, [(0.48, 0.084), (0.622, 0.037),
                                                               (0.389, 0.087), (0.752, 0.026)],
                                                   strict=True))),
    "swarm/Foraging": (1.5e6, 40, dict(zip(ALGORITHMS, [(185.72, 22.80), (204.51, 18.28),
                                                       (212.64, 27.95), (282.97, 22.7)],
                                           strict=True))),
}

#: The bold cells of the paper's Table 1 (its Swimmer and Hopper rows are bold throughout).
TABLE1_BOLD: dict[str, tuple[str, ...]] = {
    "mujoco/Swimmer": ALGORITHMS, "mujoco/Hopper": ALGORITHMS,
    **{task: ("openai_es",) for task in ("mujoco/HalfCheetah", "mujoco/Walker2d",
                                         "mujoco/Humanoid", "cartpole/LongDoublePole",
                                         "swarm/Foraging")},
}

#: task -> {algorithm: (mean |w|, the paper's ±)}. The ± cannot be an sd over runs of the
#: runs' mean |w| everywhere: Humanoid OpenAI-ES 0.11 ± 1.524 over 10 non-negative means would
#: need a mean of at least 1.524 / sqrt(10) ≈ 0.48. It is most likely the spread over the
#: weights of the best individuals.
TABLE2: dict[str, dict[str, tuple[float, float]]] = {
    "mujoco/Swimmer": dict(zip(ALGORITHMS, [(5.09, 3.885), (13.906, 10.682), (13.187, 10.11),
                                            (0.17, 0.148)], strict=True)),
    "mujoco/Hopper": dict(zip(ALGORITHMS, [(6.443, 4.96), (17.356, 13.209), (16.234, 12.459),
                                           (0.169, 0.149)], strict=True)),
    "mujoco/HalfCheetah": dict(zip(ALGORITHMS, [(4.333, 3.408), (13.549, 10.59),
                                                (11.068, 8.703), (0.185, 0.367)], strict=True)),
    "mujoco/Walker2d": dict(zip(ALGORITHMS, [(5.632, 4.417), (17.899, 14.081), (14.513, 11.473),
                                             (0.184, 0.237)], strict=True)),
    "mujoco/Humanoid": {"snes": (6.531, 5.154), "openai_es": (0.11, 1.524)},
    "cartpole/LongDoublePole": dict(zip(ALGORITHMS, [(3.283, 2.727), (51.698, 40.267),
                                                     (20.188, 16.788), (0.645, 0.619)],
                                        strict=True)),
    "swarm/Foraging": dict(zip(ALGORITHMS, [(3.987, 3.081), (35.249, 28.307),
                                            (105.099, 521.42), (0.557, 0.454)], strict=True)),
}

_TABLE3_TASKS = ("pybullet/Hopper", "pybullet/HalfCheetah", "pybullet/Ant", "pybullet/Walker2d",
                 "pybullet/Humanoid")
_TABLE3_ROWS: dict[str, list[tuple[float, float]]] = {
    "standard": [(2293.4, 315.5), (2570.7, 460.4), (1421.7, 493.2), (1232.2, 376.6),
                 (1866.9, 307.8)],
    "no_weight_decay": [(2338.0, 276.3), (2396.0, 575.1), (46.3, 21.5), (1234.9, 577.8),
                        (182.2, 19.2)],
    "no_normalisation": [(1968.8, 252.5), (2224.5, 316.4), (1433.7, 328.7), (644.1, 311.8),
                         (223.1, 17.4)],
    "popsize_40": [(2293.4, 315.5), (2570.7, 460.4), (1421.7, 493.2), (1232.2, 376.6),
                   (176.2, 285.7)],
    "popsize_100": [(1953.7, 706.1), (2474.5, 464.1), (1401.6, 636.3), (996.4, 535.5),
                    (135.5, 6.1)],
    "popsize_200": [(2044.9, 405.8), (2674.0, 265.2), (1572.6, 452.4), (975.5, 439.4),
                    (180.7, 26.4)],
    "popsize_500": [(1773.4, 371.3), (2122.8, 1001.5), (918.0, 360.5), (636.5, 424.0),
                    (1866.9, 307.8)],
}
#: task -> {setting: (mean, sd)}; settings: standard, no_weight_decay, no_normalisation,
#: popsize_40 … popsize_500 (the standard is popsize 40, HumanoidBullet's 500).
TABLE3: dict[str, dict[str, tuple[float, float]]] = {
    task: {row: values[i] for row, values in _TABLE3_ROWS.items()}
    for i, task in enumerate(_TABLE3_TASKS)}

#: The settings that Table 3's text finds significantly lower than the standard.
TABLE3_LOWER: dict[str, tuple[str, ...]] = {
    "pybullet/Ant": ("no_weight_decay", "popsize_500"),
    "pybullet/Walker2d": ("no_normalisation", "popsize_500"),
    "pybullet/Humanoid": ("no_weight_decay", "no_normalisation", "popsize_40", "popsize_100",
                          "popsize_200"),
}

#: Table 3's budgets (its caption): 5e7 evaluation steps, HumanoidBullet 1e8.
TABLE3_BUDGET = {task: 1e8 if task == "pybullet/Humanoid" else 5e7 for task in _TABLE3_TASKS}
#: Section 5's budget (its text: "the evolutionary or learning process is continued for 5e7
#: steps", for all five robots, OpenAI-ES and PPO alike).
SECTION5_BUDGET = {task: 5e7 for task in _TABLE3_TASKS}


def task_name(task: str) -> str:
    """The paper's name of ``task`` (the task's own name where the paper has none)."""
    return TASK_NAMES.get(task, task)


def algorithm_name(algorithm: str) -> str:
    return ALGORITHM_NAMES.get(algorithm, algorithm)


def popsize_of(variant: str) -> int | None:
    """N of a ``popsize_<N>`` variant (Table 3's population-size rows), else None."""
    m = POPSIZE_RE.fullmatch(variant)
    return int(m[1]) if m else None


def variant_name(variant: str) -> str:
    n = popsize_of(variant)
    return f"Popsize = {n}" if n is not None else VARIANT_NAMES.get(variant, variant)


def algorithm_order(algorithm: str) -> tuple[int, str]:
    """Sort key: the paper's column order, then any other algorithm by name."""
    names = list(ALGORITHM_NAMES)
    return (names.index(algorithm) if algorithm in names else len(names), algorithm)


def task_order(task: str) -> tuple[int, str]:
    return (TASK_ORDER.index(task) if task in TASK_ORDER else len(TASK_ORDER), task)


def budget(task: str, section5: bool = False) -> float | None:
    """The paper's budget of ``task`` (Table 1's, Table 3's, or section 5's where
    ``section5``), in the task's own unit; None where the paper ran no such task."""
    if task in TABLE1:
        return TABLE1[task][0]
    return (SECTION5_BUDGET if section5 else TABLE3_BUDGET).get(task)


def pm(value: tuple[float, float] | None) -> str:
    """'mean ± sd' as the paper prints it, or '' where it reports none."""
    return "" if value is None else f"{value[0]:g} ± {value[1]:g}"


def table1_value(task: str, algorithm: str) -> tuple[float, float] | None:
    entry = TABLE1.get(task)
    return None if entry is None else entry[2].get(algorithm)


def table2_value(task: str, algorithm: str) -> tuple[float, float] | None:
    return TABLE2.get(task, {}).get(algorithm)


def table3_value(task: str, variant: str) -> tuple[float, float] | None:
    return TABLE3.get(task, {}).get(variant)
