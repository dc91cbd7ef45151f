"""The study's status page as a function of its runs' views (the page in a browser during a
real study: tests/system/test_study_status.py), and the status page maker on real bags written
by the recorder's code: it reads a bag again only once it has changed."""

from __future__ import annotations

import math
import re
import sys

from conftest import REPO
from es_optimizer.study.status import RunInput, RunView, StatusPage, duration, eta_s, page

# the bag writer of the TensorBoard test, whose directory pytest puts on the path only for
# its own tests
sys.path.insert(0, str(REPO / "tests/unit/bag"))
from test_tensorboard import record_run


def test_eta_goes_by_the_pace_since_this_session_started_the_run():
    assert eta_s(60.0, 0.25, 0.0) == 180.0
    assert eta_s(60.0, 0.75, 0.5) == 60.0  # resumed at half its budget
    assert math.isnan(eta_s(60.0, 0.5, 0.5)) and math.isnan(eta_s(math.nan, 0.5, 0.0))
    assert math.isnan(eta_s(60.0, math.nan, 0.0))  # the budget is not known yet
    assert [duration(s) for s in (12.4, 185, 3725, math.nan)] == [
        "12 s", "3 min 05 s", "1 h 02 min", "-"]


def test_the_page_has_a_row_per_run_and_reloads_only_while_the_study_runs():
    views = [RunView("a-s1", "done", 1050, 1000, 12.5, 9),
             RunView("b<s1>", "running", 250, 1000, 3.25, 2, elapsed_s=60.0, eta_s=180.0),
             RunView("c-s1", "new"), RunView("d-s1", "failed", 100, 1000)]
    live = page("demo", views, "[study] 1/4 runs done", "now")
    assert '<meta http-equiv="refresh" content="10">' in live
    assert "4 runs: 1 new, 1 running, 1 done, 1 failed" in live
    found = dict(re.findall(r'<tr data-run="([^"]+)" data-state="(\w+)"', live))
    assert found == {"a-s1": "done", "b&lt;s1&gt;": "running", "c-s1": "new", "d-s1": "failed"}
    running = re.search(r'<tr data-run="b&lt;s1&gt;".*?</tr>', live)[0]
    assert ('<progress max="100" value="25.0"></progress> 25.0 % (250 of 1,000)' in running
            and "<td>3.25</td>" in running and "<td>1 min 00 s</td>" in running
            and "<td>3 min 00 s</td>" in running)
    done = re.search(r'<tr data-run="a-s1".*?</tr>', live)[0]
    # the last generation overran the budget: 100 %, and no ETA once done
    assert "100.0 % (1,050 of 1,000)" in done and done.endswith("<td>-</td></tr>")
    new = re.search(r'<tr data-run="c-s1".*?</tr>', live)[0]
    assert "<progress" not in new  # no budget known: no progress shown
    assert "<img" not in live  # no curve given, none drawn
    ended = page("demo", views, "done", "later", refresh_s=None)
    assert "http-equiv" not in ended and "the study has ended" in ended


def test_the_page_shows_each_bags_best_and_curve_and_reads_a_bag_again_once_it_changed(
        tmp_path):
    run_id = "hopper_bullet-openai_es-base-s1"
    record = record_run(tmp_path / "runs", run_id)
    status = StatusPage(tmp_path, "demo")
    inputs = [RunInput(run_id, "done"), RunInput("hopper_bullet-snes-base-s1", "new")]
    text = status.write(inputs, "headline").read_text()
    row = re.search(rf'<tr data-run="{run_id}".*?</tr>', text)[0]
    assert f"<td>{record.rows[-1].post_eval_best:.6g}</td>" in row
    assert f"<td>{len(record.rows)}</td>" in row
    assert text.count("data:image/png;base64,") == 1
    assert status.reads == 1  # the new run has no bag
    status.write(inputs, "headline")
    assert status.reads == 1  # unchanged bag: not read again
    (tmp_path / "runs" / run_id / "bag" / "metadata.yaml").touch()
    status.write(inputs, "headline")
    # changed, but reading it again now would put the time spent on bags over READ_SHARE of
    # the page's life: it waits (its curve stays on the page)
    assert status.reads == 1
    status._since -= 1000 * status._busy_s  # time passes
    assert status.write(inputs, "headline").read_text().count("data:image/png") == 1
    assert status.reads == 2
    assert not list(tmp_path.glob("*.tmp"))  # written atomically, nothing left aside
