"""Two machines, made of two network namespaces joined by a veth pair: the optimizer and the
recorder on host A, the evaluators on host B, DDS over UDP only (no shared memory, which would
cross the namespaces unseen). With multicast discovery, with a Fast DDS discovery server, and
with the link cut for longer than the lease and heartbeat timeouts, the run equals the run made
on one machine. Skipped, saying why, where namespaces cannot be made (not root, no `ip`)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from system import RECORDED_RUN, assert_runs_equal, params_file, run_short

from conftest import REPO, isolated_ros_env
from es_optimizer.bag.reader import read_run

ADDRESS_A, ADDRESS_B = "10.77.0.1", "10.77.0.2"
LEASE_S, HEARTBEAT_S = RECORDED_RUN["lease_timeout_s"], RECORDED_RUN["heartbeat_timeout_s"]


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def hosts():
    """Namespaces (A, B) with a veth link between them, multicast routed over it."""
    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("network namespaces need root and iproute2's `ip`")
    tag = str(os.getpid())[-5:]
    a, b, va, vb = f"esA{tag}", f"esB{tag}", f"esva{tag}", f"esvb{tag}"
    try:
        _ip("netns", "add", a)
        _ip("netns", "add", b)
        _ip("link", "add", va, "type", "veth", "peer", "name", vb)
        for ns, dev, address in ((a, va, ADDRESS_A), (b, vb, ADDRESS_B)):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{address}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
    except subprocess.CalledProcessError as err:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        pytest.skip(f"cannot make network namespaces here: {err.stderr.strip()}")
    yield {"a": a, "b": b, "va": va}
    for ns in (a, b):
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


LONG = {"max_generations": 40}  # long enough that the link is cut mid-run


@pytest.fixture(scope="module")
def one_machine(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("one_machine")
    return read_run(run_short(tmp, isolated_ros_env(), "ref", evaluators=1))


@pytest.fixture(scope="module")
def one_machine_long(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("one_machine_long")
    return read_run(run_short(tmp, isolated_ros_env(), "ref", evaluators=1, **LONG))


def network_env(**extra: str) -> dict[str, str]:
    env = isolated_ros_env(**extra)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"  # the veth link, not shared memory
    return env


class TwoHosts:
    def __init__(self, hosts: dict[str, str], tmp: Path, env: dict[str, str]) -> None:
        self.hosts, self.tmp, self.env = hosts, tmp, env
        self.procs: list[tuple[subprocess.Popen, Path]] = []

    def start(self, host: str, *command: str, name: str) -> subprocess.Popen:
        log = self.tmp / f"{name}.log"
        with open(log, "w") as out:
            proc = subprocess.Popen(["ip", "netns", "exec", self.hosts[host], *command],
                                    env=self.env, cwd=REPO, stdout=out,
                                    stderr=subprocess.STDOUT)
        self.procs.append((proc, log))
        return proc

    def node(self, host: str, module: str, *ros_args: str, name: str) -> subprocess.Popen:
        return self.start(host, sys.executable, "-m", module, "--ros-args", *ros_args, name=name)

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text()

    def wait_for(self, name: str, text: str, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.log(name):
            assert time.monotonic() < deadline, f"{text!r} not in {name}:\n{self.log(name)}"
            time.sleep(0.1)

    def stop(self) -> None:
        for proc, _ in self.procs:
            if proc.poll() is None:
                proc.terminate()
        for proc, _ in self.procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()


def run_on_two_hosts(hosts, tmp: Path, env: dict[str, str], cut_s: float = 0.0,
                     server: bool = False, **extra):
    runs = tmp / "runs"
    params = params_file(tmp / "p.yaml", **{**RECORDED_RUN, **extra}, run_id="split",
                         runs_dir=str(runs))
    system = TwoHosts(hosts, tmp, env)
    try:
        if server:
            lib = REPO / ".venv/lib"
            system.env = {**env, "LD_LIBRARY_PATH": f"{lib}:{lib}/python3.11/site-packages/"
                                                     "ros_fastrtps.libs"}
            system.start("a", str(Path(sys.executable).parent / "fast-discovery-server"),
                         "-i", "0", "-l", ADDRESS_A, "-p", "11811", name="server")
            system.env = env
        system.node("a", "es_optimizer.recorder_node", "-p", f"runs_dir:={runs}",
                    "-p", "run_id:=split", name="recorder")
        # heartbeats every 0.2 s: the run lasts about two seconds once the evaluator is found,
        # and the bag must hold one naming the run (its hostname is what the tests check)
        system.node("b", "es_evaluators.cartpole_evaluator", "-p", "heartbeat_period_s:=0.2",
                    name="evaluator")
        opt = system.node("a", "es_optimizer.optimizer_node", "--params-file", str(params),
                          name="optimizer")
        if cut_s:
            system.wait_for("optimizer", "gen     3")
            _ip("-n", hosts["a"], "link", "set", hosts["va"], "down")
            time.sleep(cut_s)
            _ip("-n", hosts["a"], "link", "set", hosts["va"], "up")
            _ip("-n", hosts["a"], "route", "replace", "224.0.0.0/4", "dev", hosts["va"])
        assert opt.wait(timeout=180) == 0, system.log("optimizer")
    finally:
        system.stop()
    return read_run(runs / "split/bag"), system


def test_multicast_discovery_across_the_link(hosts, one_machine, tmp_path):
    run, _ = run_on_two_hosts(hosts, tmp_path, network_env())
    assert_runs_equal(run, one_machine)
    assert [e.hostname for e in run.evaluators], "the evaluator on host B served the run"


def test_discovery_server_across_the_link(hosts, one_machine, tmp_path):
    env = network_env(ROS_DISCOVERY_SERVER=f"{ADDRESS_A}:11811")
    run, _ = run_on_two_hosts(hosts, tmp_path, env, server=True)
    assert_runs_equal(run, one_machine)


def test_a_link_cut_longer_than_the_lease_changes_nothing(hosts, one_machine_long, tmp_path):
    run, system = run_on_two_hosts(hosts, tmp_path, network_env(),
                                   cut_s=LEASE_S + HEARTBEAT_S + 2.0, **LONG)
    assert_runs_equal(run, one_machine_long)
    assert "waiting for evaluators" in system.log("optimizer"), "the cut was noticed"
