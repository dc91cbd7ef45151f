"""The HTML report in a real headless browser (Debian's chromium): the page loads, every
figure decodes to the picture es-report wrote, every table is there. Skipped only where no
chromium binary is installed (.ci/run installs one)."""

from __future__ import annotations

import re
import shutil
import struct
import subprocess

import numpy as np
import pytest
from test_report_stats import group

from es_optimizer.study.report import render

BROWSER = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run")
#: Runs after the page's load event and writes what the browser made of every image into the
#: DOM that --dump-dom prints.
PROBE = """<script>window.addEventListener('load', () => {
  document.body.setAttribute('data-figures', [...document.images].map(
    i => i.alt + ':' + (i.complete ? i.naturalWidth + 'x' + i.naturalHeight : 'pending')
  ).join(' '));
});</script>"""


def png_size(path) -> str:
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return f"{width}x{height}"


@pytest.mark.skipif(BROWSER is None, reason="no chromium binary on PATH (apt-get install -y "
                                            "chromium); .ci/run installs it")
def test_every_figure_of_the_html_report_renders_in_chromium(tmp_path):
    rng = np.random.default_rng(7)
    results = [r for reward in ("es", "rl") for algorithm in ("openai_es", "ppo")
               for r in group("hopper_bullet", algorithm, reward, rng.normal(100, 10, 3),
                              reward=reward)]
    out = tmp_path / "report"
    render(results, [], "browser", "memory", out)
    page = (out / "report.html").read_text()
    pngs = {p.stem: png_size(p) for p in out.glob("*.png")}
    assert {"figure_reward_rl", "figure_distance_rl", "figure_reward_es",
            "figure_distance_es", "final_hopper_bullet"} <= set(pngs)
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", PROBE + "</body>"))
    dom = subprocess.run(
        [BROWSER, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}",
         "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
        capture_output=True, text=True, timeout=120).stdout
    found = re.search(r'data-figures="([^"]*)"', dom)
    assert found, f"the page did not finish loading in chromium: {dom[:500]!r}"
    rendered = dict(item.split(":") for item in found[1].split())
    assert rendered == pngs  # every figure, decoded at the size es-report drew it
    assert dom.count("<table>") == page.count("<table>") >= 3
    assert "<b>" in dom and "Figure 2" in dom
