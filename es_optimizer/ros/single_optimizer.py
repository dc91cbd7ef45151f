"""One optimizer per run: two would hand out the same run's work and overwrite one checkpoint.

(Runs with other ids may share the domain and its evaluators.) Within one runs directory a
lock held for the process's life is exact; across machines, the other optimizer's services on
this domain and namespace are looked for, as far as discovery has found them by now.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import Any

from rclpy.node import Node

from es_optimizer.ros import names, spinning
from es_optimizer.run.config import ConfigError, RunConfig


def hold_run_lock(runs_dir: Path, run_id: str) -> Any:
    """An exclusive lock on ``runs_dir/.<run_id>.lock`` for as long as the returned file stays
    open (None: another process holds it). The kernel drops it when the process dies."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    handle = open(runs_dir / f".{run_id}.lock", "a")  # noqa: SIM115 - held for the run's life
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def refuse_a_second_optimizer(node: Node, config: RunConfig, discovery_s: float = 0.3) -> Any:
    """The run's lock, held by ``node``'s process; ConfigError, before the run directory is
    touched, if another optimizer already serves this run."""
    run_id = config.run_id
    lock = hold_run_lock(Path(config.runs_dir), run_id)
    service = node.resolve_service_name(names.request_work_service(run_id))
    spinning.spin_until(node, discovery_s, lambda: node.count_services(service) > 0)
    if lock is None or node.count_services(service) > 0:
        where = (f"runs directory {config.runs_dir}" if lock is None else
                 f"ROS domain {os.environ.get('ROS_DOMAIN_ID', '0')}, namespace "
                 f"{node.get_namespace()}")
        raise ConfigError(f"another optimizer already runs {run_id} ({where}); stop it, "
                          f"or give this run another run_id")
    return lock
