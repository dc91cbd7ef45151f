"""Every command README.md, docs/usage.md and the params files' headers show works as written.

The commands are extracted from the documents themselves — the ``bash`` code blocks of README.md
and docs/usage.md (:data:`DOCUMENTS`), their inline commands and ``name:=value`` overrides, each
params file's "Shorten a run" command and the
overrides its header names — and run through ``bash`` exactly as a user types them (the shell's
quoting of ``task_options:='{reward: rl}'`` included), in a scratch directory that has the
repository's ``.venv`` and ``params`` and a ``runs/`` of its own, on a private DDS domain. Only
the budget is made tiny, by overrides appended to each run (:data:`TINY`). Each must exit 0
without a traceback. A command that cannot run in a test is listed in :data:`NOT_RUN` with the
reason, and still checked: its files exist and its arguments and overrides parse. A command in
the documents that this file does not know fails the test, so a new one cannot go unchecked.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import signal
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

from conftest import REPO, isolated_ros_env
from es_optimizer.evolve_cli import make_parser, parameter_override, parse_overrides, read_params
from es_optimizer.run.config import PARAMETERS

#: The documents whose commands are run, in reading order (README's quick start first).
DOCUMENTS = (REPO / "README.md", REPO / "docs/usage.md")
PARAMS = sorted((REPO / "params").glob("*.yaml"))
#: Appended to every es-evolve run (a name the command sets keeps the command's value, except
#: max_generations, which always caps the run): one generation of a few short episodes.
TINY = {"max_generations": "1", "popsize": "4", "episodes": "1", "max_steps": "20",
        "post_eval_episodes": "1", "final_test_episodes": "1"}
RUN_TIMEOUT = 240

#: Commands shown in the documents that a test cannot run as written, and why; each is checked
#: by :func:`check_not_run` instead.
NOT_RUN = {
    "./setup.sh": "creates the environment this test runs in (CI runs it on a clean clone)",
    ".venv/bin/python -m pytest": "the test suite that holds this test",
    ".venv/bin/es-experiment studies/table1.yaml --scale 0.001":
        "hundreds of runs, hours at a thousandth of the budgets; run with --dry-run instead",
    ".venv/bin/es-report studies/table1": "needs the runs of the command above; es-report runs "
        "on a real study in tests/system/test_experiment.py",
    "export ROS_DOMAIN_ID=42 ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET":
        "several machines on a LAN; a test keeps DDS on localhost",
    ".venv/bin/es-evolve params/humanoid_bullet.yaml --network --evaluators 16":
        "head machine of several (--network, 16 evaluators)",
    ".venv/bin/python -m es_evaluators.pybullet_evaluator": "an evaluator on another machine, "
        "running until stopped (the same module runs in the nodes-by-hand block)",
    "ros2 run es_optimizer optimizer --ros-args --params-file params/ant.yaml":
        "ros2cli is not on PyPI; the launcher it runs is checked",
    "ros2 run es_evaluators pybullet_evaluator": "ros2cli is not on PyPI; launcher checked",
    "ros2 run es_optimizer recorder": "ros2cli is not on PyPI; launcher checked",
    "ros2 run es_evaluators controller": "ros2cli is not on PyPI; launcher checked",
    "ros2 run es_evaluators sim_bridge --ros-args -p task:=pybullet/Hopper":
        "ros2cli is not on PyPI; launcher checked (tests/ros/test_sim_bridge.py runs the node)",
    ".venv/lib/es_optimizer/optimizer": "the optimizer without a params file (it refuses: "
        "'task' is required); checked to exist and to be executable",
    "colcon build --packages-select es_interfaces": "needs colcon; tests/ros/test_colcon_build.py "
        "builds the package",
    ".venv/bin/python benchmarks/bench_system.py": "minutes of timing measurements",
    "es-evolve --storage sqlite3": "a flag named in prose, not a whole command; checked on "
        "params/double_pole.yaml",
    "colcon build": "named in prose; see the colcon build command below",
}


# --- extraction ---------------------------------------------------------------------------


def _logical_lines(block: str) -> list[str]:
    """The commands of a bash block: continuations joined, comments and blanks dropped."""
    text = re.sub(r"\\\n\s*", " ", block)
    lines = []
    for line in text.splitlines():
        lines += re.findall(r"#\s+or: (ros2 run \S+ \S+)", line)  # alternatives in comments
        line = re.sub(r"\s+#\s.*$", "", line).strip()
        if line and not line.startswith("#"):
            lines.append(line)
    return lines


def documents_text() -> str:
    return "\n\n".join(path.read_text() for path in DOCUMENTS)


def readme_blocks() -> list[list[str]]:
    """The documents' ``bash`` code blocks, each as its list of commands."""
    return [_logical_lines(block)
            for block in re.findall(r"```bash\n(.*?)```", documents_text(), re.S)]


def _prose(text: str) -> str:
    return re.sub(r"```.*?```", "", text, flags=re.S)


def readme_inline_commands() -> list[str]:
    """Inline code spans of the documents' prose that are commands (an executable first)."""
    spans = re.findall(r"`([^`\n]+)`", _prose(documents_text()).replace("\n", " "))
    starts = ("es-evolve ", "es-test ", ".venv/", "ros2 run ", "colcon ", "python ")
    return [span for span in spans if span.startswith(starts)]


OVERRIDE = re.compile(r"`([a-z_]+:=(?:'[^']*'|[^`\s]+))`")


def readme_overrides() -> list[str]:
    """The ``name:=value`` overrides the documents' prose shows on their own."""
    return OVERRIDE.findall(_prose(documents_text()).replace("\n", " "))


def header(path: Path) -> str:
    """The leading comment block of a params file."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    return "\n".join(lines)


def header_commands(path: Path) -> list[str]:
    """The es-evolve commands a header shows (indented comment lines)."""
    return [c.strip() for c in re.findall(r"^#\s+(es-evolve \S+.*)$", header(path), re.M)]


def header_overrides(path: Path) -> list[str]:
    """Overrides a header names in its prose (``task_options:='{reward: rl}'``, ...)."""
    text = " ".join(line.lstrip("#") for line in header(path).splitlines())
    return sorted(set(re.findall(r"(?<![\w`])([a-z_]+:=(?:'[^']*'|\S+?))(?=[\s,;.)]|$)", text)))


# --- running ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory) -> Path:
    """A working directory like the repository's root, with runs/ of its own."""
    root = tmp_path_factory.mktemp("documented")
    for name in (".venv", "params", "benchmarks", "setup.sh"):
        (root / name).symlink_to(REPO / name)
    (root / "studies").mkdir()
    (root / "studies/table1.yaml").write_text((REPO / "studies/table1.yaml").read_text())
    return root


def _env() -> dict[str, str]:
    env = isolated_ros_env()
    env["PATH"] = f"{REPO / '.venv/bin'}{os.pathsep}{env.get('PATH', '')}"
    return env


def tiny(command: str) -> str:
    """``command`` (an es-evolve command line) with :data:`TINY` appended as needed."""
    words = shlex.split(command)
    given = parse_overrides([w for w in words if ":=" in w and not w.startswith("-")])
    extra = [f"{k}:={v}" for k, v in TINY.items() if k not in given or k == "max_generations"]
    if "--evaluators" not in words and "--in-process" not in words:
        extra.append("--evaluators 1")
    return f"{command} {' '.join(extra)}"


def run(command: str, cwd: Path, timeout: float = RUN_TIMEOUT) -> str:
    """Run ``command`` with bash in ``cwd``; its output, after asserting exit 0, no traceback."""
    result = subprocess.run(["bash", "-c", command], cwd=cwd, env=_env(), capture_output=True,
                            text=True, timeout=timeout)
    out = result.stdout + result.stderr
    assert result.returncode == 0 and "Traceback" not in out, f"$ {command}\n{out}"
    return out


def check_es_evolve_syntax(command: str) -> None:
    """An es-evolve command line parses: flags, the params file, every override's name and
    its value as rcl will receive it (valid YAML for the parameter's type)."""
    words = shlex.split(command)
    args = make_parser().parse_intermixed_args(words[1:])
    assert (REPO / args.params).is_file(), args.params
    read_params(REPO / args.params)
    known = {spec.name: spec for spec in PARAMETERS}
    for name, value in parse_overrides(args.overrides).items():
        assert name in known, f"{command}: unknown parameter {name!r}"
        (_, text) = parameter_override(name, value)
        parsed = yaml.safe_load(text.split(":=", 1)[1])
        if known[name].type is str:
            assert isinstance(parsed, str), (name, text)
        else:
            known[name].coerce(parsed)


def check_not_run(command: str, sandbox: Path) -> None:
    """What can be checked of a command that cannot run here."""
    words = shlex.split(command)
    if words[0] == "./setup.sh":
        assert os.access(REPO / "setup.sh", os.X_OK)
    elif words[:3] == [".venv/bin/python", "-m", "pytest"]:
        assert importlib.util.find_spec("pytest") is not None
    elif words[0].endswith("es-experiment"):
        out = run(f"{command} --dry-run --studies-dir {sandbox / 'dry'}", sandbox)
        assert "humanoid" in out, out
    elif words[0].endswith("es-report"):
        assert (REPO / f"{words[1]}.yaml").is_file()
        run(f"{words[0]} --help", sandbox)
    elif words[0] == "export":
        assert all(re.fullmatch(r"[A-Z_]+=\S+", word) for word in words[1:]), words
    elif words[0].endswith("es-evolve"):
        check_es_evolve_syntax(command if len(words) > 1 and words[1].endswith(".yaml")
                               else f"{words[0]} params/double_pole.yaml {shlex.join(words[1:])}")
    elif words[:2] == [".venv/bin/python", "-m"]:
        assert importlib.util.find_spec(words[2]) is not None, words[2]
    elif words[:2] == ["ros2", "run"]:
        launcher = REPO / ".venv/lib" / words[2] / words[3]
        assert os.access(launcher, os.X_OK), launcher
        if "--params-file" in words:
            assert (REPO / words[words.index("--params-file") + 1]).is_file()
    elif words[0].startswith(".venv/lib/"):
        assert os.access(REPO / words[0], os.X_OK), words[0]
    elif words[0] == "colcon":
        assert (REPO / "es_interfaces/package.xml").is_file()
    elif words[0] == ".venv/bin/python":
        assert (REPO / words[1]).is_file()
    else:
        raise AssertionError(f"no check for {command!r}")


def _commands() -> list[str]:
    """Every command of the documents' blocks (``a && b`` as two) and their inline commands."""
    parts = [part for block in readme_blocks() for c in block for part in c.split(" && ")]
    return parts + readme_inline_commands()


def _kind(command: str) -> str:
    """How a documented command is exercised: not_run, evolve, by_hand, or the tool's name."""
    if command in NOT_RUN:
        return "not_run"
    words = shlex.split(command)
    if words[0] in (".venv/bin/es-evolve", "es-evolve"):
        return "evolve"
    if command == "source .venv/bin/activate" or (
            words[0] == "python" and words[1] == "-m"):
        return "by_hand"
    if words[0] in (".venv/bin/es-inspect", "es-test"):
        return "inspect"
    if words[0] == ".venv/bin/es-replay":
        return "replay"
    if words[:3] == [".venv/bin/python", "-m", "es_evaluators.controller_node"]:
        return "controller"
    if "fast-discovery-server" in command:
        return "discovery_server"
    if "ES_ROS2_SECRET" in command or "secrets.token_hex" in command:
        return "secret"
    return "unknown"


def test_the_documents_show_only_commands_this_test_knows():
    """A command added to the documents or a header must be handled here (run, or NOT_RUN)."""
    unknown = [c for c in _commands() if _kind(c) == "unknown"]
    assert not unknown, f"documented commands this test does not run or check: {unknown}"
    assert set(readme_overrides()) >= {"task_options:='{reward: rl}'", "algorithm:=cma_es",
                                       "algorithm_options:='{weight_decay: 0.0}'",
                                       "protocol:=standard", "popsize:=80", "seed:=3"}
    assert len(PARAMS) == 12
    for path in PARAMS:
        commands = header_commands(path)
        assert commands and all(c.startswith(f"es-evolve params/{path.name}") for c in commands)


def test_every_command_that_cannot_run_is_still_checked(sandbox):
    documented = set(_commands())
    for command, reason in NOT_RUN.items():
        assert reason and command in documented, f"NOT_RUN lists {command!r}, not documented"
        check_not_run(command, sandbox)


def test_every_params_header_command_runs_with_its_documented_overrides(sandbox):
    """Each params file's commands, with every override its header names (the RL reward, the
    evorobotpy double pole, Gymnasium's v5 Humanoid, popsize:=40, protocol:=standard), the
    budget cut to one tiny generation."""
    commands = []
    for path in PARAMS:
        overrides = header_overrides(path)
        assert "protocol:=standard" in overrides and "popsize:=40" in overrides, overrides
        for command in header_commands(path):
            check_es_evolve_syntax(command)
            given = set(parse_overrides([w for w in shlex.split(command) if ":=" in w]))
            extra = [o for o in overrides if o.split(":=")[0] not in given]
            for override in extra:
                check_es_evolve_syntax(f"{command} {override}")
            commands.append(tiny(f"{command} {' '.join(extra)}"))
    with ThreadPoolExecutor(2) as pool:
        outputs = list(pool.map(lambda c: run(c, sandbox), commands))
    for command, out in zip(commands, outputs, strict=True):
        assert "es-evolve: done" in out, f"$ {command}\n{out}"
    # the YAML-text overrides reached the runs as mappings (rcl got them quoted)
    configs = [yaml.safe_load(p.read_text()) for p in (sandbox / "runs").glob("*/config.yaml")]
    options = [c["task_options"] for c in configs]
    assert {"reward": "rl"} in options and {"variant": "evorobotpy"} in options, options


def test_the_readme_commands_run_as_written(sandbox):
    """The documents' blocks: every es-evolve command, the inline overrides (rcl must parse
    task_options:='{reward: rl}' and algorithm_options:='{weight_decay: 0.0}'), resume,
    es-test, es-inspect, the nodes by hand, es-replay, the controller and the discovery
    server."""
    commands = _commands()
    evolve = [c for c in commands if _kind(c) == "evolve"]
    first = tiny(evolve[0])
    out = run(first, sandbox)
    run_id = re.search(r"es-evolve: run (\S+) ", out).group(1)
    assert (sandbox / "runs" / run_id / "best_policy.yaml").exists(), out

    # the other es-evolve commands, and the prose's overrides on a problem whose options rcl
    # must parse: the algorithm choices one by one, the rest together
    overrides = [o for o in readme_overrides() if o != "name:=value"]
    algorithms = [o for o in overrides if o.startswith("algorithm:=")]
    rest = [o for o in overrides if not o.startswith("algorithm:=")]
    later = [tiny(c.replace("<id>", run_id)) for c in evolve[1:]]
    later += [tiny(f"es-evolve params/halfcheetah_bullet.yaml {' '.join(rest)}")]
    later += [tiny(f"es-evolve params/halfcheetah_bullet.yaml {a}") for a in algorithms]
    for command in later:
        check_es_evolve_syntax(command)
    with ThreadPoolExecutor(2) as pool:
        outputs = list(pool.map(lambda c: run(c, sandbox), later))
    assert any(f"resumed {run_id}" in out for out in outputs)

    for command in [c for c in commands if _kind(c) == "inspect"]:
        command = command.replace("<run_id>", run_id).replace("[--episodes N]", "--episodes 3")
        run(command, sandbox)
    assert "generation" in (sandbox / "gens.csv").read_text().splitlines()[0]
    assert (sandbox / "curve.png").read_bytes()[:4] == b"\x89PNG"

    for command in [c for c in commands if _kind(c) == "replay"]:
        run(command.replace("<run_id>", run_id), sandbox)
    assert (sandbox / "runs" / run_id / "replay.mp4").stat().st_size > 1000
    assert (sandbox / "best.gif").read_bytes()[:3] == b"GIF"

    by_hand = [c for c in commands if _kind(c) == "by_hand"]
    assert by_hand[0] == "source .venv/bin/activate" and "--params-file" in by_hand[-1]
    script = ["set -e", "trap 'kill -INT $(jobs -p) 2>/dev/null; wait' EXIT", *by_hand[:-1],
              by_hand[-1] + " " + " ".join(f"-p {k}:={v}" for k, v in TINY.items())]
    out = run("\n".join(script), sandbox)
    assert re.search(r"finished ant-\S+: 1 generations", out), out

    (controller,) = [c for c in commands if _kind(c) == "controller"]
    proc = subprocess.Popen(["bash", "-c", "exec " + controller.replace("<run_id>", run_id)],
                            cwd=sandbox, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    line = proc.stdout.readline()
    assert "running the best policy of " + run_id in line, line
    proc.send_signal(signal.SIGINT)
    rest_out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "Traceback" not in rest_out, line + rest_out

    # the shared secret: make the key as written (under a HOME of the sandbox's own), export
    # it, and a run whose every node signs and checks finishes
    secret = [c for c in commands if _kind(c) == "secret"]
    assert len(secret) == 2, secret
    signed = run("\n".join([f"export HOME={sandbox}", *secret,
                             tiny("es-evolve params/double_pole.yaml")]), sandbox)
    assert re.search(r"finished \S+: 1 generations", signed), signed
    assert len((sandbox / ".es_ros2.key").read_text().strip()) == 64

    (server,) = [c for c in commands if _kind(c) == "discovery_server"]
    timed = server.replace(".venv/bin/fast-discovery-server",
                           "timeout 3 .venv/bin/fast-discovery-server")
    result = subprocess.run(["bash", "-c", timed], cwd=sandbox, env=_env(),
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 124, result.stdout + result.stderr  # still serving after 3 s
    assert "Server Addresses" in result.stdout, result.stdout + result.stderr
