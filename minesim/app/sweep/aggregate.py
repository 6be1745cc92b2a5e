"""The aggregate of a sweep: summary.csv (one row per run x method) and report.md with the
distribution per method, box plots and the factors that move the error most.

Deterministic whatever the executor and finish order: the rows are sorted by run id then
method, every figure comes from the run folders, and floats are written as Python's repr.
Only ``wall_s``, ``cpu_s`` and ``peak_rss_mb`` differ from one execution to the next.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from minesim.app.sweep.jobs import STATUS_OK, RunJob, read_outcome

SUMMARY_CSV = "summary.csv"
REPORT_MD = "report.md"
# columns that measure the execution, not the result (they differ between executions)
EXECUTION_COLUMNS = ("wall_s", "cpu_s", "peak_rss_mb")
GATE_METRIC = "max_ae_m"



def _save_png(fig: Any, path: Path) -> None:
    """A figure to ``path`` through a temporary name (no half-written PNG)."""
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    tmp.replace(path)

def _metric_names() -> list[str]:
    from localizer.evaluation.metrics import TrajectoryMetrics

    return [f.name for f in fields(TrajectoryMetrics)]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return json.dumps(value, sort_keys=True)


def summary_rows(jobs: Sequence[RunJob]) -> tuple[list[str], list[dict[str, str]]]:
    """(columns, rows) of summary.csv for the runs of ``jobs`` that finished: one row per
    run x method (a failed run: one row, method empty, its error), sorted by run id then
    method. Columns: run_id, scenario, seed, each override path, status, error, method,
    label, ablation, every metric of metrics.json, fixes_offered, fixes_used,
    final_status, wall_s, cpu_s, peak_rss_mb."""
    paths = list(dict.fromkeys(p for job in jobs for p, _ in job.overrides))
    metric_names = _metric_names()
    columns = ["run_id", "scenario", "seed", *paths, "status", "error", "method", "label",
               "ablation", *metric_names, "fixes_offered", "fixes_used", "final_status",
               *EXECUTION_COLUMNS]
    rows = []
    for job in sorted(jobs, key=lambda j: j.run_id):
        outcome = read_outcome(job.run_dir)
        if outcome is None:
            continue
        base = {"run_id": job.run_id, "scenario": job.scenario_name, "seed": _cell(job.seed)}
        base |= {p: _cell(v) for p, v in job.overrides}
        base |= {"status": outcome.status, "error": outcome.error}
        base |= {c: _cell(getattr(outcome, c)) for c in EXECUTION_COLUMNS}
        if outcome.status != STATUS_OK:
            rows.append({c: base.get(c, "") for c in columns})
            continue
        metrics = json.loads((Path(job.run_dir) / "metrics.json").read_text(encoding="utf-8"))
        for method in sorted(metrics["methods"]):
            m = metrics["methods"][method]
            row = dict(base, method=method, label=m["label"], ablation=_cell(m["ablation"]))
            row |= {k: _cell(m.get(k)) for k in metric_names}
            row |= {k: _cell(m.get(k)) for k in ("fixes_offered", "fixes_used", "final_status")}
            rows.append({c: row.get(c, "") for c in columns})
    return columns, rows


def csv_text(columns: Sequence[str], rows: Sequence[Mapping[str, str]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def read_summary(out_dir: str | Path) -> list[dict[str, str]]:
    """summary.csv of a sweep folder as dicts (FileNotFoundError naming it if absent)."""
    path = Path(out_dir) / SUMMARY_CSV
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (not a finished sweep folder)")
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


@dataclass(frozen=True)
class Distribution:
    n: int
    median: float
    p95: float
    worst: float
    worst_run: str


def distribution(rows: Sequence[Mapping[str, str]], metric: str) -> dict[str, Distribution]:
    """Per method (first-seen order), the ok runs' ``metric``: median, p95 (linear
    interpolation), worst and the worst run's id. Non-finite values are left out."""
    values: dict[str, list[tuple[float, str]]] = {}
    for row in rows:
        if row["status"] != STATUS_OK:
            continue
        v = _float(row.get(metric, ""))
        values.setdefault(row["method"], [])
        if math.isfinite(v):
            values[row["method"]].append((v, row["run_id"]))
    out = {}
    for method, vs in values.items():
        if not vs:
            out[method] = Distribution(0, math.nan, math.nan, math.nan, "")
            continue
        arr = np.array([v for v, _ in vs])
        worst_v, worst_run = max(vs, key=lambda t: (t[0], t[1]))
        out[method] = Distribution(
            len(vs), float(np.median(arr)), float(np.percentile(arr, 95)), worst_v, worst_run
        )
    return out


def factors(
    rows: Sequence[Mapping[str, str]], paths: Sequence[str], metric: str
) -> list[tuple[str, str, dict[str, float], float]]:
    """For each factor (an override path; ``scenario`` when there are several) and method:
    the median ``metric`` per value and their spread (max - min), largest spread first."""
    out = []
    ok = [r for r in rows if r["status"] == STATUS_OK]
    methods = list(dict.fromkeys(r["method"] for r in ok))
    scenario_factor = ["scenario"] if len({r["scenario"] for r in ok}) > 1 else []
    for path in [*paths, *scenario_factor]:
        values = list(dict.fromkeys(r[path] for r in ok))
        if len(values) < 2:
            continue
        for method in methods:
            medians = {}
            for value in values:
                vs = [_float(r[metric]) for r in ok if r["method"] == method and r[path] == value]
                vs = [v for v in vs if math.isfinite(v)]
                medians[value] = float(np.median(vs)) if vs else math.nan
            finite = [v for v in medians.values() if math.isfinite(v)]
            spread = max(finite) - min(finite) if len(finite) >= 2 else math.nan
            out.append((path, method, medians, spread))
    return sorted(out, key=lambda t: (-(t[3] if math.isfinite(t[3]) else -1.0), t[0], t[1]))


def _fmt(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.3f}"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text)


def _boxplots(out_dir: Path, rows: Sequence[Mapping[str, str]], paths: Sequence[str],
              metric: str) -> list[str]:
    """box_methods.png (every method) and box_<path>.png (each method per override value);
    returns the file names written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == STATUS_OK and math.isfinite(_float(r[metric]))]
    methods = list(dict.fromkeys(r["method"] for r in ok))
    if not methods:
        return []
    written = []
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(methods)), 4.5))
    data = [[_float(r[metric]) for r in ok if r["method"] == m] for m in methods]
    ax.boxplot(data, tick_labels=methods, whis=(5, 95))
    ax.set_yscale("log")
    ax.set_ylabel(f"{metric} per run")
    ax.set_title(f"{metric} over {len({r['run_id'] for r in ok})} runs (whiskers p5-p95)")
    ax.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    _save_png(fig, out_dir / "box_methods.png")
    plt.close(fig)
    written.append("box_methods.png")
    for path in paths:
        values = list(dict.fromkeys(r[path] for r in ok))
        fig, ax = plt.subplots(figsize=(max(6.0, 0.5 * len(methods) * len(values) + 2), 4.5))
        width = 0.8 / max(len(values), 1)
        for k, value in enumerate(values):
            data = [[_float(r[metric]) for r in ok if r["method"] == m and r[path] == value]
                    or [math.nan] for m in methods]
            pos = [i + (k - (len(values) - 1) / 2) * width for i in range(len(methods))]
            bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                            whis=(5, 95), manage_ticks=False)
            colour = plt.get_cmap("tab10")(k % 10)
            for patch in bp["boxes"]:
                patch.set_facecolor(colour)
            bp["boxes"][0].set_label(f"{path} = {value}")
        ax.set_xticks(range(len(methods)), methods, rotation=30)
        ax.set_yscale("log")
        ax.set_ylabel(f"{metric} per run")
        ax.legend(fontsize=8)
        ax.set_title(f"{metric} by {path}")
        fig.tight_layout()
        name = f"box_{_slug(path)}.png"
        _save_png(fig, out_dir / name)
        plt.close(fig)
        written.append(name)
    return written


def report_md(
    name: str,
    jobs: Sequence[RunJob],
    rows: Sequence[Mapping[str, str]],
    plots: Sequence[str],
    metric: str = GATE_METRIC,
) -> str:
    paths = list(dict.fromkeys(p for job in jobs for p, _ in job.overrides))
    run_status = {r["run_id"]: (r["status"], r["error"]) for r in rows}
    failed = {rid: err for rid, (st, err) in run_status.items() if st != STATUS_OK}
    labels = {r["method"]: r["label"] for r in rows if r["method"]}
    lines = [
        f"# Sweep report: {name}",
        "",
        f"- runs planned: {len(jobs)}; finished: {len(run_status)}; ok:"
        f" {len(run_status) - len(failed)}; failed: {len(failed)}",
        f"- scenarios: {', '.join(dict.fromkeys(j.scenario_name for j in jobs))}",
        f"- seeds: {len({j.seed for j in jobs})}; overrides: "
        + (", ".join(paths) if paths else "none"),
        "",
        "Errors in metres, no trajectory alignment (each run's report.md has the details).",
        "",
    ]
    for m_name in dict.fromkeys((metric, "mean_ae_m")):
        lines += [
            f"## {m_name} over runs, per method",
            "",
            "| method | runs | median | p95 | worst | worst run |",
            "|---|---|---|---|---|---|",
        ]
        for method, d in distribution(rows, m_name).items():
            lines.append(
                f"| {method} ({labels.get(method, '')}) | {d.n} | {_fmt(d.median)} |"
                f" {_fmt(d.p95)} | {_fmt(d.worst)} | {d.worst_run} |"
            )
        lines.append("")
    table = factors(rows, paths, metric)
    lines += ["## Factors that move the error most", ""]
    if table:
        lines += [
            f"Median {metric} per value of each factor, and the spread of those medians"
            " (largest first).",
            "",
            "| factor | method | median per value | spread |",
            "|---|---|---|---|",
        ]
        for path, method, medians, spread in table:
            per = "; ".join(f"{v}: {_fmt(x)}" for v, x in medians.items())
            lines.append(f"| {path} | {method} | {per} | {_fmt(spread)} |")
    else:
        lines.append("No factor with two or more values (only seeds vary).")
    lines.append("")
    if plots:
        lines += ["## Box plots", ""] + [f"![{p}]({p})\n" for p in plots]
    if failed:
        lines += ["## Failed runs", "", "| run | error |", "|---|---|"]
        lines += [f"| {rid} | {err.replace('|', '/')} |" for rid, err in failed.items()]
        lines.append("")
    ok_rows = {r["run_id"]: r for r in rows if r["status"] == STATUS_OK}
    if ok_rows:
        walls = [_float(r["wall_s"]) for r in ok_rows.values()]
        cpus = [_float(r["cpu_s"]) for r in ok_rows.values()]
        rss = [_float(r["peak_rss_mb"]) for r in ok_rows.values()]
        lines += [
            "## Cost per run (this execution)",
            "",
            "| | median | max |",
            "|---|---|---|",
            f"| wall time [s] | {np.median(walls):.1f} | {max(walls):.1f} |",
            f"| CPU time [s] | {np.median(cpus):.1f} | {max(cpus):.1f} |",
            f"| peak RSS of the worker [MB] | {np.median(rss):.0f} | {max(rss):.0f} |",
            "",
        ]
    return "\n".join(lines)


def write_aggregate(out_dir: Path, name: str, jobs: Sequence[RunJob]) -> list[dict[str, str]]:
    """summary.csv, report.md and the box plots into ``out_dir`` (each file written to a
    temporary name and renamed). Returns the rows."""
    columns, rows = summary_rows(jobs)
    _write(out_dir / SUMMARY_CSV, csv_text(columns, rows))
    paths = list(dict.fromkeys(p for job in jobs for p, _ in job.overrides))
    plots = _boxplots(out_dir, rows, paths, GATE_METRIC)
    _write(out_dir / REPORT_MD, report_md(name, jobs, rows, plots))
    return rows


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
