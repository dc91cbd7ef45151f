"""es-experiment's live page, in a real headless browser (Debian's chromium) while a real study
runs: a tiny study of two runs, one at a time, on one evaluator. Loaded while a run goes on,
the page shows both runs (the one running with its progress and curve so far; the other new,
or done if the first has finished) and reloads itself; once the study has ended it shows both
done with their bags' best values and curves, and no longer reloads. Skipped only where no
chromium binary is installed."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest
from browser import BROWSER, NO_BROWSER, rendered_dom
from system import double_pole_study

from conftest import REPO, isolated_ros_env
from es_optimizer.bag.reader import read_run

STUDY = double_pole_study("live", seeds=1, total_steps=20000, final_test_episodes=2)
RUNS = ["double_pole-openai_es-base-s1", "double_pole-snes-base-s1"]
pytestmark = pytest.mark.skipif(BROWSER is None, reason=NO_BROWSER)


def render(page, tmp_path) -> str:
    """The DOM chromium makes of ``page``, after its load: a virtual time short of the page's
    own reload, so the DOM is that of this load."""
    return rendered_dom(page, tmp_path, virtual_time_ms=3000)


def rows(dom: str) -> dict[str, str]:
    return dict(re.findall(r'<tr data-run="([^"]+)" data-state="([^"]+)"', dom))


def figures(dom: str) -> dict[str, str]:
    found = re.search(r'data-figures="([^"]*)"', dom)
    assert found, f"the page did not finish loading in chromium: {dom[:500]!r}"
    return dict(item.split(":") for item in found[1].split())


def test_the_status_page_renders_the_runs_while_the_study_runs(tmp_path):
    spec = tmp_path / "live.yaml"
    spec.write_text(STUDY)
    page = tmp_path / "studies/live/status.html"
    proc = subprocess.Popen([sys.executable, "-m", "es_optimizer.experiment_cli", str(spec),
                             "--studies-dir", str(tmp_path / "studies"), "--evaluators", "1",
                             "--parallel", "1", "--status-interval", "1"], cwd=REPO,
                            env=isolated_ros_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        # the first run is under way and has a curve on the page
        deadline = time.monotonic() + 180
        while True:
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, "no running run with a curve on the page"
            text = page.read_text() if page.exists() else ""
            running = re.search(r'data-run="([^"]+)" data-state="running"', text)
            if running and f'alt="{running[1]}"' in text:
                break
            time.sleep(0.2)
        dom = render(text, tmp_path)
        live = page.read_text()
        assert proc.poll() is None, "the study ended before the page was checked"
        states = rows(dom)
        # one at a time, in order: those before done, after new; the next run may already be
        # running beside the one about to end (es-experiment's early start)
        assert list(states) == RUNS and 1 <= list(states.values()).count("running") <= 2, states
        running = next(run for run, state in states.items() if state == "running")
        order = [states[r] for r in RUNS]
        assert order == sorted(order, key=["done", "running", "new"].index), states
        assert re.search(r'<meta http-equiv="refresh" content="\d+">', live)
        shown = figures(dom)
        assert running in shown and set(shown) <= {r for r in RUNS if states[r] != "new"}, shown
        assert all(int(size.split("x")[0]) > 100 for size in shown.values()), shown  # decoded
        share = re.search(rf'data-run="{running}".*?<progress max="100" value="([0-9.]+)"',
                          dom)
        assert share and 0 < float(share[1]) <= 100, dom  # the final test comes after 100 %
        assert re.search(r"2 runs: .*[12] running", dom), dom

        out, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out
    assert f"live status in {page}" in out
    final = page.read_text()
    dom = render(final, tmp_path)
    assert rows(dom) == {run: "done" for run in RUNS}
    assert "http-equiv" not in final  # the study has ended: no more reloads
    assert sorted(figures(dom)) == sorted(RUNS)
    for run_id in RUNS:
        record = read_run(tmp_path / "studies/live/runs" / run_id / "bag", arrays=False)
        best = f"{record.rows[-1].post_eval_best:.6g}"
        row = re.search(rf'<tr data-run="{run_id}".*?</tr>', dom)[0]
        assert f"<td>{best}</td>" in row and f"<td>{len(record.rows)}</td>" in row, row
