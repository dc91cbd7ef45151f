"""``es-test runs/<id> [--episodes N]``: the final test of a run's best policy, on demand.

A run re-tests its best policy on fresh held-out episodes when it finishes (the FinalTest
message in its bag, and ``final_test.yaml``); this command does the same in this process for a
run directory, e.g. one that was stopped early, or with more episodes. It reads the run's
``config.yaml`` and ``best_policy.yaml``/``.npz`` and writes ``final_test.yaml`` beside them
(``--no-write`` only prints). The episodes are those the run's own final test uses: the same
seeds give the same numbers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from es_optimizer.ros.foreign import use_own_ros
from es_optimizer.run.config import RunConfig
from es_optimizer.run.post_eval import final_test_here
from es_optimizer.storage.policy_file import YAML_NAME, load_best_policy, save_final_test
from es_tasks import task_for


def load_config(run_dir: Path) -> RunConfig:
    """The resolved configuration a run wrote into ``config.yaml``."""
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise SystemExit(f"es-test: {run_dir} has no config.yaml; is it a run directory?")
    values = yaml.safe_load(path.read_text())
    try:
        return RunConfig(**values)
    except TypeError as exc:
        raise SystemExit(f"es-test: {path} is from another version of es_ros2: {exc}") from exc


def main(argv: list[str] | None = None) -> int:
    use_own_ros("es-test")
    parser = argparse.ArgumentParser(prog="es-test", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path, help="a run directory, e.g. runs/ant-s1-...")
    parser.add_argument("--episodes", type=int, default=None,
                        help="test episodes (default: the run's final_test_episodes)")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    config = load_config(args.run_dir)
    if not (args.run_dir / YAML_NAME).is_file():
        raise SystemExit(f"es-test: {args.run_dir} has no {YAML_NAME} yet (no best policy)")
    best = load_best_policy(args.run_dir)
    episodes = args.episodes or config.final_test_episodes or 1
    test = final_test_here(config, task_for(config.task, config.task_options), best, episodes)
    print(f"{config.run_id}: best policy of generation {test.generation} (selected at "
          f"{test.selection_fitness:.6g}): {test.fitness:.6g} ± {test.fitness_std:.3g} over "
          f"{test.episodes} fresh episodes; mean |w| {test.abs_weight_mean:.4g}")
    if not args.no_write:
        print(f"wrote {save_final_test(args.run_dir, test)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
