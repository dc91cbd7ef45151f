"""es-experiment's side of its run hosts (es_optimizer.run_host): start one, hand it a run,
read the run's exit code.

A run on a host looks to the study loop like an optimizer process (:class:`HostedRun` has the
``poll``/``send_signal``/``kill``/``wait`` it uses), so the loop, its Ctrl-C and its
bookkeeping serve both. A stop signal to a hosted run stops its host (the run checkpoints and
exits 130, then the host ends); a host that dies mid-run fails that run, and the study starts
a new host for the runs after it.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path

from es_optimizer.evolve_cli import die_with_this_process

#: The environment variable naming the file descriptor a host reports exit codes on.
REPORT_FD_ENV = "ES_RUN_HOST_REPORT_FD"
#: A run whose host ended without reporting it (killed, crashed) exits with this code.
HOST_DIED = 1


class RunHost:
    """One run host process and its report pipe; it runs one run at a time."""

    def __init__(self, env: dict[str, str], log: Path) -> None:
        read_fd, write_fd = os.pipe()
        try:
            with open(log, "a") as out:
                self.process = subprocess.Popen(
                    [sys.executable, "-m", "es_optimizer.run_host"],
                    env={**env, REPORT_FD_ENV: str(write_fd)}, stdin=subprocess.PIPE,
                    stdout=out, stderr=subprocess.STDOUT, pass_fds=(write_fd,), text=True,
                    preexec_fn=die_with_this_process())
        finally:
            os.close(write_fd)  # the host's copy is the only writer: EOF when it ends
        os.set_blocking(read_fd, False)
        self._reports = os.fdopen(read_fd, "rb", buffering=0)
        self._buffer = b""
        self.run: HostedRun | None = None

    @property
    def free(self) -> bool:
        return self.run is None and self.process.poll() is None

    def submit(self, ros_args: list[str], log: Path) -> HostedRun:
        """Start a run (its optimizer's ROS arguments; its log) on this free host."""
        assert self.free, "a host runs one run at a time"
        assert self.process.stdin is not None
        with contextlib.suppress(BrokenPipeError):  # it has just ended: HOST_DIED, below
            self.process.stdin.write(json.dumps({"ros_args": ros_args, "log": str(log)})
                                     + "\n")
            self.process.stdin.flush()
        self.run = HostedRun(self)
        return self.run

    def report(self) -> int | None:
        """The exit code of the run in progress once the host reports it, or ``HOST_DIED``
        once the host ended without reporting it; None while it runs."""
        ended = self.process.poll() is not None  # before the read: its last report is in
        with contextlib.suppress(BlockingIOError):
            self._buffer += self._reports.read() or b""
        if b"\n" in self._buffer:
            line, self._buffer = self._buffer.split(b"\n", 1)
            self.run = None
            return int(line)
        if ended:
            self.run = None
            return HOST_DIED
        return None

    def close(self) -> None:
        """End of input: the host ends once its run (if any) has."""
        if self.process.stdin is not None and not self.process.stdin.closed:
            with contextlib.suppress(BrokenPipeError):  # it has ended already
                self.process.stdin.close()


class HostedRun:
    """A run on a :class:`RunHost`, with the part of ``subprocess.Popen`` the study loop
    uses."""

    def __init__(self, host: RunHost) -> None:
        self.host = host
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None and self.host.run is self:
            self.returncode = self.host.report()
        return self.returncode

    def send_signal(self, signum: int) -> None:
        if self.host.process.poll() is None:
            self.host.process.send_signal(signum)

    def kill(self) -> None:
        self.host.process.kill()

    def wait(self, timeout: float | None = None) -> int:
        self.host.process.wait(timeout)
        return self.poll() or 0


class HostPool:
    """A study's run hosts, one per run at once; a host that ended is replaced when it is
    next needed."""

    def __init__(self, count: int, env: dict[str, str], logs: Path) -> None:
        logs.mkdir(parents=True, exist_ok=True)
        self.env, self.logs = env, logs
        self.hosts = [self._start(i) for i in range(count)]

    def _start(self, index: int) -> RunHost:
        return RunHost(self.env, self.logs / f"run_host_{index}.log")

    def free_host(self) -> RunHost | None:
        """A host with no run, started again if it had ended; None when every host is busy."""
        for index, host in enumerate(self.hosts):
            if host.run is None and host.process.poll() is not None:
                self.hosts[index] = host = self._start(index)
            if host.free:
                return host
        return None

    def processes(self) -> list[subprocess.Popen]:
        return [host.process for host in self.hosts]

    def close(self, grace_s: float) -> None:
        """End every host's input and wait ``grace_s`` for them to end; kill the rest."""
        for host in self.hosts:
            host.close()
        for process in self.processes():
            try:
                process.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
