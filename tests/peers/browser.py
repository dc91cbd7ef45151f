"""Headless chromium (Debian's), for the tests that check a page in a real browser."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

BROWSER = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
NO_BROWSER = "no chromium binary on PATH (apt-get install -y chromium); .ci/run installs it"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run")
#: Runs after the page's load event and writes what the browser made of every image into the
#: DOM that --dump-dom prints.
PROBE = """<script>window.addEventListener('load', () => {
  document.body.setAttribute('data-figures', [...document.images].map(
    i => i.alt + ':' + (i.complete ? i.naturalWidth + 'x' + i.naturalHeight : 'pending')
  ).join(' '));
});</script>"""


def rendered_dom(page: str, workdir: Path, virtual_time_ms: int = 10000) -> str:
    """The DOM chromium makes of the HTML ``page`` (a copy with :data:`PROBE`) once loaded,
    after ``virtual_time_ms`` of the page's own time."""
    probe = workdir / f"probe_{time.monotonic_ns()}.html"
    probe.write_text(page.replace("</body>", PROBE + "</body>"))
    return subprocess.run([BROWSER, *FLAGS, f"--user-data-dir={workdir / 'profile'}",
                           f"--virtual-time-budget={virtual_time_ms}", "--dump-dom",
                           probe.as_uri()], capture_output=True, text=True, timeout=120).stdout
