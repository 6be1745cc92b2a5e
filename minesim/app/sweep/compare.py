"""The regression gate: a sweep's distribution per method against a baseline sweep's.

For one metric (default max_ae_m), each method's median and p95 over the ok runs, new
against baseline. A statistic is worse when it exceeds the baseline by more than the
allowance ``max(relative * baseline, absolute_m)``. The gate fails (exit 1) when any
statistic is worse, when a method of the baseline is missing from the new sweep, or when
the new sweep has fewer ok runs of a method than the baseline (failed runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from minesim.app.sweep.aggregate import GATE_METRIC, distribution, read_summary

STATISTICS = ("median", "p95")


@dataclass(frozen=True)
class GateRow:
    method: str
    statistic: str  # median, p95, or "runs"
    baseline: float
    new: float
    allowed: float  # the largest increase that passes
    worse: bool
    note: str = ""


def compare_sweeps(
    baseline_dir: str | Path,
    new_dir: str | Path,
    *,
    metric: str = GATE_METRIC,
    tolerance: float = 0.10,
    tolerance_m: float = 0.0,
) -> list[GateRow]:
    """Gate rows for every method of the baseline (and any new one), in baseline order.
    FileNotFoundError for a folder without summary.csv, ValueError for a metric the
    summaries do not have or a negative tolerance."""
    if tolerance < 0 or tolerance_m < 0:
        raise ValueError("tolerances must be >= 0")
    base_rows, new_rows = read_summary(baseline_dir), read_summary(new_dir)
    for rows, where in ((base_rows, baseline_dir), (new_rows, new_dir)):
        if rows and metric not in rows[0]:
            raise ValueError(f"{where}/summary.csv has no column {metric!r}")
    base, new = distribution(base_rows, metric), distribution(new_rows, metric)
    out = []
    for method, b in base.items():
        n = new.get(method)
        if n is None:
            out.append(GateRow(method, "runs", b.n, 0, 0.0, True, "missing from the new sweep"))
            continue
        if n.n < b.n:
            out.append(GateRow(method, "runs", b.n, n.n, 0.0, True, "fewer ok runs"))
        for stat in STATISTICS:
            bv, nv = getattr(b, stat), getattr(n, stat)
            allowed = max(tolerance * abs(bv), tolerance_m) if math.isfinite(bv) else math.inf
            worse = (not math.isfinite(nv) and math.isfinite(bv)) or nv - bv > allowed
            out.append(GateRow(method, stat, bv, nv, allowed, bool(worse)))
    for method in new:
        if method not in base:
            out.append(GateRow(method, "runs", 0, new[method].n, 0.0, False, "new method"))
    return out


def gate_table(rows: Sequence[GateRow], metric: str) -> str:
    """The side-by-side table that ``minesim compare`` prints."""
    lines = [
        f"{'method':<28s} {'stat':<6s} {'baseline':>10s} {'new':>10s} {'change':>9s}"
        f" {'allowed':>9s}  verdict",
    ]
    for r in rows:
        change = r.new - r.baseline
        verdict = "WORSE" if r.worse else "ok"
        if r.note:
            verdict += f" ({r.note})"
        fmt = (lambda v: f"{v:10d}") if r.statistic == "runs" else (lambda v: f"{v:10.3f}")
        base = fmt(int(r.baseline)) if r.statistic == "runs" else fmt(r.baseline)
        new = fmt(int(r.new)) if r.statistic == "runs" else fmt(r.new)
        lines.append(
            f"{r.method:<28s} {r.statistic:<6s} {base} {new} {change:+9.3f}"
            f" {r.allowed:9.3f}  {verdict}"
        )
    failed = [r for r in rows if r.worse]
    lines.append(
        f"gate on {metric}: "
        + ("PASS" if not failed else f"FAIL ({len(failed)} row{'s' * (len(failed) > 1)} worse)")
    )
    return "\n".join(lines)
