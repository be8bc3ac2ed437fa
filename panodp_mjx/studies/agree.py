"""Do two stress sweeps agree? Cell-by-cell comparison of two `panodp bench stress` result directories.

Typical use: the same sweep run on two devices (CPU and GPU reduce float32 sums in different orders, and a swarm of
hundreds of drones amplifies that into different trajectories), or before / after a code change that should not
move the numbers:

    python -m panodp_mjx.studies.agree eval/results/stress eval/results/stress_h200 --protocol v1 [--metric sr] [--out FILE.md] [--json]

Only cells (method x configuration) of one protocol (`--protocol`, default the stress sweep's default) present in
both directories are compared; the learned methods' run files count
only when made with the current policy (as in the tables, `panodp_mjx.studies.stress.load_results`). For each cell: the two means
over maps, their difference (B - A), and whether |difference| is within the larger of the two map-to-map spreads
(population std over maps), i.e. whether the device / change moves a cell less than choosing another map does.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

import numpy as np

from panodp_mjx.studies import stress
from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES

METRICS = {"sr": ("SR", 100.0, "pp"), "arrival": ("arrival", 100.0, "pp"), "cr": ("CR", 1.0, "/s"),
           "mfct": ("MFCT", 1.0, "s"), "speed": ("speed", 1.0, "m/s")}


@dataclasses.dataclass(frozen=True)
class Cell:
    method: str
    config: str
    a: float  # mean over maps, in display units (SR in %)
    b: float
    spread: float  # max(std_a, std_b), display units

    @property
    def diff(self) -> float:
        return self.b - self.a

    @property
    def within_spread(self) -> bool:
        return abs(self.diff) <= self.spread + 1e-9


def compare(dir_a: str, dir_b: str, metric: str = "sr", methods=None, panels=None,
            protocol: str = DEFAULT_PROTOCOL) -> tuple[list[Cell], dict]:
    """(cells present in both, {"only_a": [...], "only_b": [...], "other_params": [...]}: run names present in one
    directory only, and cells whose two files were made with other weights or planner parameters (their
    signatures' `policy` / `planner` digests differ), which are not compared)."""
    if metric not in METRICS:
        raise ValueError(f"--metric: unknown metric {metric!r}; choose from {', '.join(METRICS)}")
    for d in (dir_a, dir_b):
        if not os.path.isdir(os.path.join(d, "runs")):
            raise ValueError(f"{d}: no runs/ folder (not a `panodp bench stress` result directory)")
    methods = list(methods or stress.ALL_METHODS)
    cfgs = stress.unique_configs(panels or stress.paper_panels())
    ra, _ = stress.load_results(dir_a, methods, cfgs, protocol=protocol, current_only=False)
    rb, _ = stress.load_results(dir_b, methods, cfgs, protocol=protocol, current_only=False)
    scale = METRICS[metric][1]
    cells, only_a, only_b, other = [], [], [], []
    params = lambda r: tuple((r.get("signature") or {}).get(k) for k in ("policy", "planner"))
    for m in methods:
        for c in cfgs:
            a, b = ra.get(m, {}).get(c.key), rb.get(m, {}).get(c.key)
            if a is not None and b is not None and params(a) != params(b):
                other.append(stress.run_name(m, c))
            elif a is not None and b is not None:
                cells.append(Cell(m, c.key, scale * a["mean"][metric], scale * b["mean"][metric],
                                  scale * max(a["std"][metric], b["std"][metric])))
            elif a is not None:
                only_a.append(stress.run_name(m, c))
            elif b is not None:
                only_b.append(stress.run_name(m, c))
    return cells, {"only_a": only_a, "only_b": only_b, "other_params": other}


def summarize(cells: list[Cell]) -> dict:
    """Overall and per-method: cells, mean |diff|, mean diff (bias), max |diff| (and its cell), within-spread count."""
    def one(cs):
        if not cs:
            return None
        d = np.array([c.diff for c in cs])
        worst = max(cs, key=lambda c: abs(c.diff))
        return {"cells": len(cs), "mean_abs_diff": float(np.mean(np.abs(d))), "mean_diff": float(np.mean(d)),
                "max_abs_diff": float(abs(worst.diff)), "max_at": worst.config,
                "within_spread": int(sum(c.within_spread for c in cs))}
    methods = list(dict.fromkeys(c.method for c in cells))
    return {"all": one(cells), "per_method": {m: one([c for c in cells if c.method == m]) for m in methods}}


def render_markdown(cells: list[Cell], missing: dict, dir_a: str, dir_b: str, metric: str = "sr") -> str:
    name, _, unit = METRICS[metric]
    s = summarize(cells)
    lines = [f"{name}: `{dir_b}` minus `{dir_a}` ({unit}), cells present in both; within spread = |difference| "
             "≤ the larger map-to-map std of the two.", "",
             f"| method | cells | mean \\|Δ\\| | mean Δ | max \\|Δ\\| (at) | within spread |",
             "| --- | ---: | ---: | ---: | --- | ---: |"]
    rows = list(s["per_method"].items()) + ([("**all**", s["all"])] if s["all"] else [])
    for m, r in rows:
        lines.append(f"| {m} | {r['cells']} | {r['mean_abs_diff']:.2f} | {r['mean_diff']:+.2f} | "
                     f"{r['max_abs_diff']:.2f} ({r['max_at']}) | {r['within_spread']} / {r['cells']} |")
    for k, d in (("only_a", dir_a), ("only_b", dir_b)):
        if missing.get(k):
            lines += ["", f"Only in `{d}` (not compared): {', '.join(missing[k])}"]
    if missing.get("other_params"):
        lines += ["", "In both, but made with other weights or planner parameters (not compared): "
                  + ", ".join(missing["other_params"])]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m panodp_mjx.studies.agree", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir_a")
    p.add_argument("dir_b")
    p.add_argument("--metric", default="sr", help=f"one of {', '.join(METRICS)} (default sr)")
    p.add_argument("--protocol", default=DEFAULT_PROTOCOL, choices=PROTOCOL_NAMES,
                   help=f"compare the run files of this protocol (default {DEFAULT_PROTOCOL})")
    p.add_argument("--out", default=None, help="also write the Markdown table here")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of Markdown")
    a = p.parse_args(argv)
    try:
        cells, missing = compare(a.dir_a, a.dir_b, a.metric, protocol=a.protocol)
    except ValueError as e:
        print(f"python -m panodp_mjx.studies.agree: error: {e}", file=sys.stderr)
        return 2
    if not cells:
        print(f"python -m panodp_mjx.studies.agree: no cell of protocol {a.protocol} is present in both {a.dir_a} "
              f"and {a.dir_b}", file=sys.stderr)
        return 1
    md = render_markdown(cells, missing, a.dir_a, a.dir_b, a.metric)
    if a.out:
        with open(a.out, "w") as f:
            f.write(md)
    if a.json:
        print(json.dumps({**summarize(cells), **missing}, indent=2))
    else:
        print(md, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
