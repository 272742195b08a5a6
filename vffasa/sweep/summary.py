"""A sweep's summary: success rates and metric distributions per controller, Markdown, box plots."""

from __future__ import annotations

import io
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vffasa.sim.log import atomic_write
from vffasa.sweep.rows import TIMING_COLUMNS, Row, is_param_column, order_columns
from vffasa.sweep.table import cell

__all__ = ["KEY_METRICS", "summarize", "summary_markdown", "write_boxplots"]

#: Key metrics drawn in ``boxplots.png`` and tabulated in ``summary.md``, when present.
KEY_METRICS: tuple[str, ...] = (
    "standing.rise_time_s",
    "standing.final_pz_mm",
    "push.peak_py_mm",
    "push.recovery_s",
    "push.roll_overshoot_deg",
    "tracking.rmse.roll_deg",
    "tracking.rmse.py_mm",
    "tracking.rmse.pz_mm",
)


def _group(row: Row) -> str:
    return str(row.get("label") or row.get("controller"))


def _numeric(values: Iterable[Any]) -> np.ndarray:
    out = [
        float(v)
        for v in values
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    ]
    return np.asarray(out, dtype=float)


def _distribution(values: Sequence[Any]) -> dict[str, float | int | None]:
    x = _numeric(values)
    if x.size == 0:
        return {"n": 0, "undefined": len(values)}
    return {
        "n": int(x.size),
        "undefined": len(values) - int(x.size),
        "mean": float(np.mean(x)),
        "std": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
        "min": float(np.min(x)),
        "p5": float(np.percentile(x, 5)),
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "max": float(np.max(x)),
    }


_CONTAINER_COLUMNS = {
    "controller_params",
    "allocator_params",
    "push_force",
    "feet",
    "torso_joints",
    "controller.poles",
}
_NOT_SWEPT = {"index", "run_id", "status", "message", "attempts", "seed", "controller", "label"}


def summarize(rows: Sequence[Row]) -> dict[str, Any]:
    """Success rate and metric distributions per controller, success rate per swept parameter.

    A run succeeds when its status is "ok" (it did not fall, diverge or fail). Metric
    distributions (n, mean, std, min, 5th percentile, median, 95th percentile, max) are over the
    successful runs; ``undefined`` counts those where the metric has no value (a time never
    reached). Controllers are grouped by label when a run has one.

    Returns:
        ``{"runs", "status", "success_rate", "controllers": {name: {...}}, "by_parameter":
        {column: {controller: {value: rate}}}}``.
    """
    groups: dict[str, list[Row]] = {}
    for row in rows:
        groups.setdefault(_group(row), []).append(row)
    metric_cols = sorted(
        {
            k
            for r in rows
            for k, v in r.items()
            if not is_param_column(k)
            and k not in TIMING_COLUMNS
            and isinstance(v, (int, float, type(None)))
        }
    )
    controllers: dict[str, Any] = {}
    for name, members in groups.items():
        ok = [r for r in members if r.get("status") == "ok"]
        controllers[name] = {
            "runs": len(members),
            "success_rate": len(ok) / len(members),
            "status": dict(Counter(str(r.get("status")) for r in members)),
            "metrics": {c: _distribution([r.get(c) for r in ok]) for c in metric_cols},
        }
    by_parameter: dict[str, Any] = {}
    param_cols = [c for c in order_columns(k for r in rows for k in r) if is_param_column(c)]
    for col in param_cols:
        if col in _NOT_SWEPT or col in _CONTAINER_COLUMNS:
            continue
        if len({cell(r.get(col)) for r in rows}) < 2:
            continue
        table: dict[str, dict[str, float]] = {}
        for name, members in groups.items():
            cells: dict[str, list[bool]] = {}
            for r in members:
                cells.setdefault(cell(r.get(col)) or "unset", []).append(r.get("status") == "ok")
            table[name] = {k: sum(v) / len(v) for k, v in sorted(cells.items(), key=_sort_key)}
        by_parameter[col] = table
    n_ok = sum(1 for r in rows if r.get("status") == "ok")
    return {
        "runs": len(rows),
        "status": dict(Counter(str(r.get("status")) for r in rows)),
        "success_rate": n_ok / len(rows) if rows else None,
        "controllers": controllers,
        "by_parameter": by_parameter,
    }


def _sort_key(item: tuple[str, Any]) -> tuple[int, float, str]:
    try:
        return (0, float(item[0]), "")
    except ValueError:
        return (1, 0.0, item[0])


def _fmt(x: float | int | None, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def summary_markdown(summary: Mapping[str, Any], title: str = "Sweep summary") -> str:
    """``summary.md``: the tables of :func:`summarize` as Markdown."""
    lines = [f"# {title}", ""]
    lines.append(
        f"{summary['runs']} runs; status: "
        + ", ".join(f"{k} {v}" for k, v in sorted(summary["status"].items()))
        + ". A run succeeds when its status is ok (no fall, no divergence, no failure); metric "
        "distributions are over the successful runs (lengths in mm, angles in degrees, times in s)."
    )
    lines += ["", "## Success rate per controller", ""]
    lines += [
        "| controller | runs | success | ok | fell | diverged | failed |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, c in summary["controllers"].items():
        st = c["status"]
        lines.append(
            f"| {name} | {c['runs']} | {100 * c['success_rate']:.1f} % | {st.get('ok', 0)} | "
            f"{st.get('fell', 0)} | {st.get('diverged', 0)} | {st.get('failed', 0)} |"
        )
    for col, table in summary["by_parameter"].items():
        values = list(dict.fromkeys(v for t in table.values() for v in t))
        lines += ["", f"## Success rate per controller and {col}", ""]
        lines.append(f"| controller | {' | '.join(f'{col} = {v}' for v in values)} |")
        lines.append("|---" * (len(values) + 1) + "|")
        for name, t in table.items():
            cells = [f"{100 * t[v]:.0f} %" if v in t else "–" for v in values]
            lines.append(f"| {name} | {' | '.join(cells)} |")
    lines += ["", "## Metrics of the successful runs: mean ± std, median [p5, p95]", ""]
    names = list(summary["controllers"])
    metrics = [
        m
        for m in KEY_METRICS
        if any(summary["controllers"][n]["metrics"].get(m, {}).get("n") for n in names)
    ]
    lines.append(f"| metric | {' | '.join(names)} |")
    lines.append("|---" * (len(names) + 1) + "|")
    for m in metrics:
        cells = []
        for n in names:
            d = summary["controllers"][n]["metrics"].get(m, {})
            if not d.get("n"):
                cells.append("–")
                continue
            extra = f" ({d['undefined']} undefined)" if d.get("undefined") else ""
            cells.append(
                f"{_fmt(d['mean'])} ± {_fmt(d['std'], 2)}, {_fmt(d['median'])} "
                f"[{_fmt(d['p5'])}, {_fmt(d['p95'])}]{extra}"
            )
        lines.append(f"| {m} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def write_boxplots(path: str | Path, rows: Sequence[Row]) -> Path | None:
    """Box plots of :data:`KEY_METRICS` per controller over the successful runs (atomic PNG).

    Returns:
        The path, or None when no successful run has any of the metrics.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = [r for r in rows if r.get("status") == "ok"]
    names = list(dict.fromkeys(_group(r) for r in rows))
    metrics = [m for m in KEY_METRICS if any(_numeric([r.get(m)]).size for r in ok)]
    if not metrics:
        return None
    ncol = min(4, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig = Figure(figsize=(3.2 * ncol, 2.8 * nrow), layout="constrained")
    FigureCanvasAgg(fig)
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        data = [_numeric(r.get(metric) for r in ok if _group(r) == n) for n in names]
        shown = [(n, d) for n, d in zip(names, data, strict=True) if d.size]
        ax.boxplot([d for _, d in shown], tick_labels=[n for n, _ in shown], showfliers=True)
        ax.set_title(metric, fontsize=9)
        ax.tick_params(axis="x", labelrotation=30, labelsize=8)
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{len(ok)} successful runs of {len(rows)}", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write(path, buf.getvalue())
    return Path(path)
