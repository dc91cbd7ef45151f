"""The live page of a running study, ``<studies_dir>/<name>/status.html``.

es-experiment rewrites it while the study runs (every few seconds, and whenever a run starts
or ends), so a long study can be watched from a browser, also from another machine through
any static file server. One row per run: its state (new, running, done, failed, or
interrupted when es-experiment was stopped), progress (the share of its budget used), the
post-evaluated best so far, the time it has run in this session and an estimate of the time
left; under the table each run's learning curve so far, drawn by the same function as
``es-inspect --png`` (inline, so the page is one file). The page reloads itself while the
study runs and stops reloading once it has ended.

:func:`page` is the page, a pure function of the runs' views; :class:`StatusPage` makes the
views from what es-experiment knows (state, the progress line of each optimizer log) and from
each run's bag, which it reads again only when the bag has changed and spends at most a share
of the time on (a long study's bags are large).
"""

from __future__ import annotations

import base64
import contextlib
import html
import math
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from es_optimizer.bag.curve import learning_curve_png
from es_optimizer.bag.reader import BagError, RunRecord, read_run
from es_optimizer.storage.writes import write_atomic
from es_optimizer.study.report import STYLE

#: The states a run's row can show.
STATES = ("new", "running", "done", "failed", "interrupted")
STATUS_FILE = "status.html"
#: Seconds between the page's own reloads in a browser.
REFRESH_S = 10
#: Share of the wall time spent reading bags and drawing curves, at most (of one core: a
#: study's runs need the others). A running run's bag read with its curve drawn takes ~0.3 s
#: for a few hundred generations, and more as it grows: at 2 % its curve is redrawn about
#: every 15-40 s; its progress comes from the optimizer's log on every rewrite.
READ_SHARE = 0.02
PAGE_STYLE = STYLE + (".new{color:#777}.running{color:#06c;font-weight:bold}.done{color:#080}"
                      ".failed,.interrupted{color:#c00;font-weight:bold}"
                      "figure{display:inline-block;margin:4px}figcaption{font-size:small}")


@dataclass(frozen=True)
class RunView:
    """What the page shows of one run."""

    run_id: str
    state: str
    used: float = 0.0  # budget used, in the run's unit
    budget: float = 0.0  # 0: not known yet
    best: float = math.nan  # post-evaluated best so far; NaN: none yet
    generations: int = 0
    elapsed_s: float = math.nan  # time run in this session; NaN: not started in it
    eta_s: float = math.nan  # NaN: no estimate
    curve_png: bytes | None = None

    @property
    def fraction(self) -> float:
        """Share of the budget used, at most 1 (the last generation may overrun the budget);
        NaN while the budget is not known."""
        return min(1.0, self.used / self.budget) if self.budget > 0 else math.nan


def eta_s(elapsed_s: float, fraction: float, start_fraction: float) -> float:
    """Seconds left if the run goes on at the pace it kept since this session started it
    (at ``start_fraction`` of its budget: a resumed run); NaN before it has made progress."""
    gained = fraction - start_fraction
    if not (math.isfinite(elapsed_s) and math.isfinite(gained)) or gained <= 0:
        return math.nan
    return max(0.0, elapsed_s * (1.0 - fraction) / gained)


def duration(seconds: float) -> str:
    """``1 h 02 min``, ``3 min 05 s``, ``12 s``; '-' when unknown."""
    if not math.isfinite(seconds):
        return "-"
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{s} s"


def _value(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else "-"


def _row(view: RunView) -> str:
    share = 100.0 * view.fraction
    progress = (f'<progress max="100" value="{share:.1f}"></progress> {share:.1f} % '
                f"({view.used:,.0f} of {view.budget:,.0f})" if math.isfinite(share) else "-")
    cells = [
        html.escape(view.run_id),
        f'<span class="{html.escape(view.state)}">{html.escape(view.state)}</span>',
        progress,
        str(view.generations),
        _value(view.best),
        duration(view.elapsed_s),
        duration(view.eta_s) if view.state == "running" else "-",
    ]
    return f'<tr data-run="{html.escape(view.run_id)}" data-state="{html.escape(view.state)}">' \
        + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"


def _figure(view: RunView) -> str:
    assert view.curve_png is not None
    data = base64.b64encode(view.curve_png).decode()
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(view.run_id)}">'
            f"<figcaption>{html.escape(view.run_id)}: {view.generations} generations, "
            f"budget used {view.used:,.0f} of {view.budget:,.0f}</figcaption></figure>")


def page(study: str, views: list[RunView], headline: str, updated: str,
         refresh_s: int | None = REFRESH_S) -> str:
    """The status page of ``study``: ``headline`` (the study's progress in one line), when
    it was ``updated``, a row per run and the curves drawn so far. ``refresh_s`` None: the
    study has ended, the page no longer reloads itself."""
    title = f"Study {html.escape(study)}: status"
    counts = ", ".join(f"{sum(v.state == s for v in views)} {s}" for s in STATES
                       if any(v.state == s for v in views))
    reload = (f'<meta http-equiv="refresh" content="{refresh_s}">' if refresh_s else "")
    when = (f"updated {html.escape(updated)}; this page reloads every {refresh_s} s"
            if refresh_s else f"updated {html.escape(updated)}; the study has ended here")
    headings = ("run", "state", "budget used", "generations", "best so far", "run for",
                "ETA")
    table = ("<table><tr>" + "".join(f"<th>{h}</th>" for h in headings) + "</tr>"
             + "".join(_row(v) for v in views) + "</table>")
    figures = "".join(_figure(v) for v in views if v.curve_png)
    return (f"<!doctype html><html><head><meta charset='utf-8'>{reload}<title>{title}</title>"
            f"<style>{PAGE_STYLE}</style></head><body><h1>{title}</h1>"
            f"<p>{html.escape(headline)}</p><p>{len(views)} runs: {counts}</p>"
            f"<p><small>{when}</small></p>{table}"
            + (f"<h2>Learning curves so far</h2>{figures}" if figures else "")
            + "</body></html>")


@dataclass(frozen=True)
class RunInput:
    """What es-experiment knows of a run: its state and, while it runs, its optimizer log's
    progress (budget used and budget) and when this session started it (monotonic s)."""

    run_id: str
    state: str
    used: float = 0.0
    budget: float = 0.0
    started: float | None = None


@dataclass
class _Seen:
    """What was read of one run's bag: the changed-or-not key, the values, the curve."""

    key: int
    generations: int = 0
    used: float = 0.0
    budget: float = 0.0
    best: float = math.nan
    curve_png: bytes | None = None


class StatusPage:
    """Writes ``<study_dir>/status.html`` from the runs' inputs and their bags."""

    def __init__(self, study_dir: Path, study: str, refresh_s: int = REFRESH_S) -> None:
        self.study_dir, self.study, self.refresh_s = Path(study_dir), study, refresh_s
        self.reads = 0  # bags read so far
        self._seen: dict[str, _Seen] = {}
        self._start_fraction: dict[str, float] = {}  # each run's share when it started
        self._busy_s = 0.0  # time spent reading and drawing
        self._since = time.monotonic()

    @property
    def path(self) -> Path:
        return self.study_dir / STATUS_FILE

    def write(self, runs: list[RunInput], headline: str, final: bool = False) -> Path:
        """Rewrite the page (atomically: a browser never loads half of it). ``final``: the
        study has ended here; every changed bag is read and the page stops reloading."""
        self._read_changed(sorted(runs, key=lambda r: r.state != "running"), final)
        now = time.monotonic()
        views = [self._view(run, now) for run in runs]
        updated = time.strftime("%Y-%m-%d %H:%M:%S %Z")
        text = page(self.study, views, headline, updated, None if final else self.refresh_s)
        write_atomic(self.path, text.encode())
        return self.path

    def _read_changed(self, runs: list[RunInput], everything: bool) -> None:
        """Read again the bags that changed since they were last read, in the order given,
        while the time spent on bags stays within :data:`READ_SHARE` of the time since the
        page was made; a bag never read (or without a generation yet) is read at once, and all
        of them with ``everything``.
        A running run's bag grows, and so does the time to read it (~0.6 s for a few hundred
        generations, with its curve drawn): reading one on every rewrite took 30 % of a core
        beside a study of short runs, CPU its runs lacked."""
        for run in runs:
            bag = self.study_dir / "runs" / run.run_id / "bag"
            try:
                key = (bag / "metadata.yaml").stat().st_mtime_ns
            except OSError:
                continue  # no bag yet
            seen = self._seen.get(run.run_id)
            if seen is not None and seen.key == key:
                continue
            if seen is not None and seen.curve_png is not None and not everything and \
                    self._busy_s > READ_SHARE * (time.monotonic() - self._since):
                continue
            t0 = time.monotonic()
            with contextlib.suppress(BagError):  # a bag being made: read again next time
                self._seen[run.run_id] = _Seen(key, **_summary(read_run(bag, arrays=False)))
            self._busy_s += time.monotonic() - t0
            self.reads += 1

    def _view(self, run: RunInput, now: float) -> RunView:
        seen = self._seen.get(run.run_id) or _Seen(0)
        used, budget = (run.used, run.budget) if run.budget else (seen.used, seen.budget)
        view = RunView(run.run_id, run.state, used, budget, seen.best, seen.generations,
                       curve_png=seen.curve_png)
        if run.started is None:
            return view
        # where the run stood when this session started it: what its bag held then (a resumed
        # run), else nothing
        start = self._start_fraction.setdefault(
            run.run_id, min(1.0, seen.used / seen.budget) if seen.budget > 0 else 0.0)
        elapsed = now - run.started
        return replace(view, elapsed_s=elapsed, eta_s=eta_s(elapsed, view.fraction, start))


def _summary(record: RunRecord) -> dict:
    """The page's values of a run read from its bag, and its curve (None before the first
    generation completes)."""
    if not record.rows:
        return {}
    last = record.rows[-1]
    best = next((r.post_eval_best for r in reversed(record.rows)
                 if math.isfinite(r.post_eval_best)), math.nan)
    with tempfile.TemporaryDirectory() as tmp:
        curve = learning_curve_png(record, Path(tmp) / "curve.png", dpi=50).read_bytes()
    return {"generations": len(record.rows), "used": float(last.steps_used),
            "budget": float(last.step_budget), "best": best, "curve_png": curve}
