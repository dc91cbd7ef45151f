"""The HTML report in a real headless browser (Debian's chromium): the page loads, every
figure decodes to the picture es-report wrote, every table is there. Skipped only where no
chromium binary is installed (.ci/run installs one)."""

from __future__ import annotations

import re
import struct

import numpy as np
import pytest
from browser import BROWSER, NO_BROWSER, rendered_dom
from test_report_stats import group

from es_optimizer.study.report import render


def png_size(path) -> str:
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return f"{width}x{height}"


@pytest.mark.skipif(BROWSER is None, reason=NO_BROWSER)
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
    dom = rendered_dom(page, tmp_path)
    found = re.search(r'data-figures="([^"]*)"', dom)
    assert found, f"the page did not finish loading in chromium: {dom[:500]!r}"
    rendered = dict(item.split(":") for item in found[1].split())
    assert rendered == pngs  # every figure, decoded at the size es-report drew it
    assert dom.count("<table>") == page.count("<table>") >= 3
    assert "<b>" in dom and "Figure 2" in dom
