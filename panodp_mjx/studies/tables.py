"""Three-panel result tables (paper Tab. stress-test) as Markdown and LaTeX, from plain result dicts.

Pure functions, no I/O. A *result set* maps a method name to its per-configuration results:

    results = {"panodp": {"N64_rho1_vrand": {"mean": {"sr": 0.844, "cr": 0.27, "mfct": 16.8},
                                             "std": {"sr": 0.01, "cr": 0.02, "mfct": 1.1},
                                             "maps": [...]}, ...}, ...}

(the per-run JSON of panodp_mjx/studies/stress.py has exactly these keys). A *panel* is a title and an ordered list of columns,
each a configuration key with its header label. Every column shows SR (%), CR (events/s) and MFCT (s) as
``mean ± std`` over maps (std is omitted when a cell has a single map or `show_std=False`).

Ranking (per panel column and metric, over the *ranked* methods only; reference rows such as `goal` or `orca` are
printed below a rule and never ranked):

* values are compared **as displayed** (rounded to the printed decimals after scaling), so equal-looking numbers
  are ties;
* SR and MFCT: higher is better; CR: lower is better;
* **bold** = every method with the best value; underline = every method with the next distinct value (dense
  ranking: a tie for best still leaves an underlined second);
* missing values (method not run, NaN) print as "–" and are not ranked; a column with one ranked value gets only
  a bold cell.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Iterable, Mapping, Sequence

from panodp_mjx.sim.metrics import first_violation_counts


@dataclasses.dataclass(frozen=True)
class Metric:
    """One table metric: result key, header labels, direction, display scale and decimals."""

    key: str
    md: str
    tex: str
    higher_better: bool
    scale: float = 1.0
    decimals: int = 1


METRICS = (
    Metric("sr", "SR (%) ↑", r"SR($\%$)$\uparrow$", True, 100.0, 1),
    Metric("cr", "CR ↓", r"CR$\downarrow$", False, 1.0, 2),
    Metric("mfct", "MFCT (s) ↑", r"MFCT(s)$\uparrow$", True, 1.0, 1),
)
# Success with arrival (`arrival_safe`: reached the goal and never violated the margin), beyond the paper's three.
ARRIVAL_SAFE = Metric("arrival_safe", "SR+arr (%) ↑", r"SR+arr($\%$)$\uparrow$", True, 100.0, 1)


@dataclasses.dataclass(frozen=True)
class Column:
    """One configuration column group: the result key and its header label (Markdown, LaTeX)."""

    key: str
    md: str
    tex: str


@dataclasses.dataclass(frozen=True)
class Panel:
    """One panel: titles (Markdown, LaTeX) and its configuration columns, in order."""

    title_md: str
    title_tex: str
    columns: tuple[Column, ...]


# Display names (paper's spelling); methods without an entry print their registry name.
METHOD_LABELS_MD = {
    "panodp": "PanoDP (Ours)", "dcbf": "D-CBF", "ramft": "RAMFT", "cbfaf": "CBF-AF", "hilcbf": "HIL-CBF",
    "dwa": "DWA", "apf": "APF-CPP", "dpd": "DPD†", "orca": "ORCA (ref.)", "goal": "Goal, no avoidance (ref.)",
}
METHOD_LABELS_TEX = {
    "panodp": "PanoDP (Ours)", "dcbf": "D-CBF", "ramft": "RAMFT", "cbfaf": "CBF-AF", "hilcbf": "HIL-CBF",
    "dwa": "DWA", "apf": "APF-CPP", "dpd": r"DPD$^\dagger$", "orca": "ORCA (ref.)",
    "goal": "Goal, no avoidance (ref.)",
}

# `<planner>_tuned` (panodp_mjx.baselines.TUNED): the planner's label + " tuned (ref.)".
for _labels in (METHOD_LABELS_MD, METHOD_LABELS_TEX):
    for _m in ("dcbf", "ramft", "cbfaf", "hilcbf", "dwa", "apf", "orca"):
        _labels[_m + "_tuned"] = _labels[_m].removesuffix(" (ref.)") + " tuned (ref.)"

BEST, SECOND = "best", "second"


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def rank_marks(values: Mapping[str, float | None], higher_better: bool, decimals: int) -> dict[str, str | None]:
    """Marks of one column: {method: 'best' | 'second' | None}.

    Values are rounded to `decimals` first (ties as displayed); None / NaN are unranked. Dense ranking: every
    method at the best rounded value is 'best', every method at the next distinct value is 'second'.
    """
    rounded = {m: round(float(v), decimals) for m, v in values.items() if _finite(v)}
    distinct = sorted(set(rounded.values()), reverse=higher_better)
    marks: dict[str, str | None] = {m: None for m in values}
    for m, v in rounded.items():
        if v == distinct[0]:
            marks[m] = BEST
        elif len(distinct) > 1 and v == distinct[1]:
            marks[m] = SECOND
    return marks


def cell(result: Mapping | None, metric: Metric) -> tuple[float | None, float | None, int]:
    """(mean, std, n_maps) of one metric of one run result, scaled for display; (None, None, 0) if missing."""
    if not result or "mean" not in result:
        return None, None, 0
    mean = result["mean"].get(metric.key)
    if not _finite(mean):
        return None, None, 0
    std = (result.get("std") or {}).get(metric.key)
    n = len(result.get("maps") or []) or 1
    return metric.scale * float(mean), (metric.scale * float(std) if _finite(std) else None), n


def _fmt(x: float, decimals: int) -> str:
    s = f"{x:.{decimals}f}"
    return "0." + "0" * decimals if s.startswith("-") and float(s) == 0 else s  # no "-0.0"


def _ordered(results: Mapping, methods: Sequence[str] | None, reference: Iterable[str]) -> tuple[list, list]:
    ref = set(reference)
    names = list(methods) if methods is not None else list(results)
    return [m for m in names if m not in ref], [m for m in names if m in ref]


def panel_marks(results: Mapping, panel: Panel, ranked: Sequence[str],
                metrics: Sequence[Metric] = METRICS) -> dict:
    """{(column key, metric key): {method: mark}} over the ranked methods."""
    out = {}
    for col in panel.columns:
        for met in metrics:
            vals = {m: cell(results.get(m, {}).get(col.key), met)[0] for m in ranked}
            out[(col.key, met.key)] = rank_marks(vals, met.higher_better, met.decimals)
    return out


def _cells(results, panel, method, marks, show_std, fmt_cell, metrics=METRICS):
    row = []
    for col in panel.columns:
        for met in metrics:
            mean, std, n = cell(results.get(method, {}).get(col.key), met)
            mark = marks.get((col.key, met.key), {}).get(method) if marks else None
            row.append(fmt_cell(mean, std if (show_std and n > 1) else None, met.decimals, mark))
    return row


def _md_cell(mean, std, decimals, mark) -> str:
    if mean is None:
        return "–"
    s = _fmt(mean, decimals)
    s = f"**{s}**" if mark == BEST else f"<ins>{s}</ins>" if mark == SECOND else s
    return s if std is None else f"{s} ± {_fmt(std, decimals)}"


def _tex_cell(mean, std, decimals, mark) -> str:
    if mean is None:
        return "--"
    s = _fmt(mean, decimals)
    s = rf"\textbf{{{s}}}" if mark == BEST else rf"\underline{{{s}}}" if mark == SECOND else s
    return s if std is None else rf"{s}{{\tiny$\pm${_fmt(std, decimals)}}}"


def render_markdown(results: Mapping, panels: Sequence[Panel], methods: Sequence[str] | None = None,
                    reference: Iterable[str] = ("goal", "orca"), show_std: bool = True,
                    labels: Mapping[str, str] | None = None, metrics: Sequence[Metric] = METRICS) -> str:
    """One Markdown table per panel (rows = methods, one column per configuration and metric; `metrics` default
    the paper's SR, CR, MFCT).

    Args:
      results: {method: {config key: run result}}. panels: the panels to print.
      methods: row order (default: the order of `results`); methods absent from `results` print "–" rows.
      reference: methods printed after the ranked rows (separated by a row of "·"), not ranked.
      show_std: append "± std" over maps where a cell has more than one map.
      labels: display names (default METHOD_LABELS_MD).
    """
    labels = {**METHOD_LABELS_MD, **(labels or {})}
    ranked, refs = _ordered(results, methods, reference)
    blocks = []
    for p in panels:
        marks = panel_marks(results, p, ranked, metrics)
        head = ["Method"] + [f"{c.md} {m.md}" for c in p.columns for m in metrics]
        lines = [f"**{p.title_md}**", "", "| " + " | ".join(head) + " |",
                 "| --- |" + " ---: |" * (len(head) - 1)]
        for m in ranked:
            lines.append("| " + " | ".join([labels.get(m, m)] + _cells(results, p, m, marks, show_std, _md_cell,
                                                                        metrics)) + " |")
        if refs:
            if ranked:
                lines.append("| " + " | ".join(["·"] * len(head)) + " |")
            for m in refs:
                lines.append("| " + " | ".join([labels.get(m, m)] + _cells(results, p, m, None, show_std, _md_cell,
                                                                            metrics)) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"


def render_latex(results: Mapping, panels: Sequence[Panel], methods: Sequence[str] | None = None,
                 reference: Iterable[str] = ("goal", "orca"), show_std: bool = True,
                 labels: Mapping[str, str] | None = None, metrics: Sequence[Metric] = METRICS) -> str:
    """The paper's three-panel `tabular` (as in tables/table_threepanel_round2_12cfg.tex).

    Same arguments as `render_markdown`. Panels may have different column counts; the tabular is as wide as the
    widest panel. Std values print as {\\tiny$\\pm$x}. Reference rows follow a \\hline and are never ranked.
    """
    labels = {**METHOD_LABELS_TEX, **(labels or {})}
    ranked, refs = _ordered(results, methods, reference)
    k_met = len(metrics)
    n_cols = max(len(p.columns) for p in panels) if panels else 0
    width = 1 + k_met * n_cols
    out = [r"\begin{tabular}{l|" + "|".join(["c" * k_met] * n_cols) + "}", r"\hline\hline"]
    for k, p in enumerate(panels):
        if k:
            out.append(r"\hline")
        pad = [""] * (k_met * (n_cols - len(p.columns)))
        out.append(rf"\multicolumn{{{width}}}{{c}}{{\textbf{{{p.title_tex}}}}} \\")
        out.append(r"\hline")
        head = [rf"\multicolumn{{{k_met}}}{{c}}{{{c.tex}}}" if k_met > 1 else c.tex for c in p.columns]
        out.append(" & ".join(["Method"] + head + pad) + r" \\")
        out.append(" & ".join([""] + [m.tex for _ in p.columns for m in metrics] + pad) + r" \\")
        out.append(r"\hline")
        marks = panel_marks(results, p, ranked, metrics)
        for m in ranked:
            out.append(" & ".join([labels.get(m, m)] + _cells(results, p, m, marks, show_std, _tex_cell, metrics)
                                  + pad) + r" \\")
        if refs:
            out.append(r"\hline")
            for m in refs:
                out.append(" & ".join([labels.get(m, m)] + _cells(results, p, m, None, show_std, _tex_cell, metrics)
                                      + pad) + r" \\")
    out += [r"\hline\hline", r"\end{tabular}"]
    return "\n".join(out) + "\n"


def render_value_markdown(results: Mapping, columns: Sequence[Column], value: Callable[[Mapping], str | None],
                          methods: Sequence[str] | None = None, labels: Mapping[str, str] | None = None) -> str:
    """A Markdown table of one value per method and column: value(run result) -> cell text (None or a missing
    run: "–")."""
    labels = {**METHOD_LABELS_MD, **(labels or {})}
    names = list(methods) if methods is not None else list(results)
    lines = ["| Method | " + " | ".join(c.md for c in columns) + " |", "| --- |" + " ---: |" * len(columns)]
    for m in names:
        cells = []
        for c in columns:
            r = results.get(m, {}).get(c.key)
            v = value(r) if r else None
            cells.append(v if v is not None else "–")
        lines.append(f"| {labels.get(m, m)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def render_timing_markdown(results: Mapping, columns: Sequence[Column], methods: Sequence[str] | None = None,
                           key: str = "episode_wall_s", labels: Mapping[str, str] | None = None) -> str:
    """A Markdown table of mean wall seconds per episode (`key` of each run result) per method and column."""
    def wall(r):
        v = r.get(key)
        return f"{v:.1f}" if _finite(v) else None
    return render_value_markdown(results, columns, wall, methods, labels)


def render_sr_arrival_markdown(results: Mapping, columns: Sequence[Column], methods: Sequence[str] | None = None,
                               labels: Mapping[str, str] | None = None) -> str:
    """A Markdown table of "SR / arrival / success-with-arrival" (%, means over maps) per method and column.

    Success-with-arrival (`arrival_safe`: reached the goal and never violated the margin) prints as "–" for run
    files written before it was recorded."""
    def sr_arr(r):
        m = r.get("mean", {})
        sr, arr, safe = m.get("sr"), m.get("arrival"), m.get("arrival_safe")
        if not (_finite(sr) and _finite(arr)):
            return None
        return f"{100 * sr:.1f} / {100 * arr:.1f} / " + (f"{100 * safe:.1f}" if _finite(safe) else "–")
    return render_value_markdown(results, columns, sr_arr, methods, labels)


def render_cause_markdown(results: Mapping, columns: Sequence[Column], methods: Sequence[str] | None = None,
                          labels: Mapping[str, str] | None = None) -> str:
    """A Markdown table of "drone / obstacle / floor": what the first violations hit, in % of every map's first
    violations together (`n_first_*` of the map rows), per method and column. "–" where no drone violated or the
    run file is older than the record (written before 2026-12-17)."""
    def causes(r):
        n = first_violation_counts(r.get("maps", []))
        if not n or sum(n) == 0:
            return None
        return " / ".join(f"{100 * k / sum(n):.0f}" for k in n)
    return render_value_markdown(results, columns, causes, methods, labels)
