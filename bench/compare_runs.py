"""Training curves of several runs on shared axes, and their means over iteration windows, from their log.jsonl.

    python bench/compare_runs.py RUN_DIR [RUN_DIR ...] --out curves.png [--windows 1-30,60-90,100-130]
        [--keys loss,succ,col,l_obj,jerk,grad_norm] [--labels a,b,c]

A run trained in segments (each segment's log in its own folder) is one argument, its folders joined by "+", in
the order of their iterations: `seg1+seg2+seg3`; segments whose iterations overlap are refused.

Prints one Markdown table per window (mean of each key over the logged rows whose iteration lies in the window)
and writes one PNG with a panel per key (x: iteration). Runs compared at equal iterations, not equal wall time.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np


def read_rows(run: str) -> list[dict]:
    """The run's log rows (`trainer.read_log`); `a+b+c` joins the logs of a run's segments, which must follow one
    another in iterations. A folder without rows, or segments that overlap, are refused by name."""
    from panodp_mjx.learn import trainer
    rows: list[dict] = []
    for seg in run.split("+"):
        part = trainer.read_log(seg)
        if not part:
            raise SystemExit(f"{seg}: no {trainer.LOG_FILE} rows")
        if rows and part[0]["iter"] <= rows[-1]["iter"]:
            raise SystemExit(f"{seg}: its first iteration ({part[0]['iter']}) does not follow the segment before it "
                             f"(last iteration {rows[-1]['iter']}); segments are joined in iteration order")
        rows += part
    return rows


def window_mean(rows: list[dict], lo: int, hi: int, key: str) -> float:
    vals = [r[key] for r in rows if lo <= r["iter"] <= hi and key in r]
    return float(np.mean(vals)) if vals else float("nan")


def parse_windows(text: str) -> list[tuple[int, int]]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        try:
            out.append((int(lo), int(hi)))
        except ValueError:
            raise SystemExit(f"--windows {text!r}: expected LO-HI[,LO-HI...] iterations, e.g. 1-30,100-130") from None
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", required=True, help="output .png")
    p.add_argument("--windows", default="1-30,60-90,100-130")
    p.add_argument("--keys", default="loss,succ,col,l_obj,jerk,grad_norm")
    p.add_argument("--labels", default=None, help="comma-separated, one per run (default: folder names)")
    a = p.parse_args(argv)
    keys = a.keys.split(",")
    labels = a.labels.split(",") if a.labels else [os.path.basename(r.rstrip("/")) for r in a.runs]
    if len(labels) != len(a.runs):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(a.runs)} runs")
    logs = {lab: read_rows(r) for lab, r in zip(labels, a.runs)}
    for lo, hi in parse_windows(a.windows):
        print(f"\niterations {lo}-{hi}\n\n| run | " + " | ".join(keys) + " |\n| --- |" + " ---: |" * len(keys))
        for lab, rows in logs.items():
            means = (window_mean(rows, lo, hi, k) for k in keys)  # no logged row in the window: "–"
            print(f"| {lab} | " + " | ".join(f"{v:.3f}" if v == v else "–" for v in means) + " |")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ncol = 3
    nrow = -(-len(keys) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.0 * nrow), squeeze=False)
    for ax, k in zip(axes.flat, keys):
        for lab, rows in logs.items():
            its = [r["iter"] for r in rows if k in r]
            ax.plot(its, [r[k] for r in rows if k in r], label=lab, lw=1.2)
        ax.set_title(k)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"\nwrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
