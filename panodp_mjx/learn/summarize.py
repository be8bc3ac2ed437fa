"""Table-I tail means of training runs, as Markdown rows (docs/TRAINING.md).

    python -m panodp_mjx.learn.summarize RUN_DIR [RUN_DIR ...] [--last 20]

Each row: run name, final iteration, wall minutes, then the mean over the last `--last` logged points of the paper's
Table-I columns (Loss, Succ., AR, Col., L_v, L_obj, Jerk, Snap, Acc., G.Aff., Speed) from RUN_DIR/log.jsonl, with the
paper's definitions: Jerk = l_jrk, Snap = snap_dir, Acc. = l_acc, G.Aff. = g_aff_ref
(panodp_mjx/learn/losses.table_metrics). Logs written before 2026-12-16 have no snap_dir / g_aff_ref: those cells read
nan.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from panodp_mjx.learn import trainer

COLUMNS = (("loss", "Loss", 3), ("succ", "Succ.", 3), ("ar", "AR", 3), ("col", "Col.", 3), ("l_v", "L_v", 3),
           ("l_obj", "L_obj", 3), ("l_jrk", "Jerk", 2), ("snap_dir", "Snap", 2), ("l_acc", "Acc.", 2),
           ("g_aff_ref", "G.Aff.", 3), ("speed", "Speed", 2))


def tail_means(rows: list[dict], last: int = 20) -> dict:
    """Mean of each Table-I column over the last `last` log rows (NaN where a column is missing)."""
    tail = rows[-last:]
    return {k: float(np.mean([r[k] for r in tail if k in r])) if any(k in r for r in tail) else float("nan")
            for k, _, _ in COLUMNS}


def markdown(run_dirs: list[str], last: int = 20) -> str:
    head = "| run | iterations | wall (min) | " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    lines = [head, "| --- |" + " ---: |" * (len(COLUMNS) + 2)]
    for d in run_dirs:
        rows = trainer.read_log(d)
        if not rows:
            raise SystemExit(f"{d}: no log rows ({trainer.LOG_FILE} missing or empty)")
        m = tail_means(rows, last)
        cells = [f"{m[k]:.{p}f}" for k, _, p in COLUMNS]
        lines.append(f"| {d.rstrip('/').split('/')[-1]} | {rows[-1]['iter']} | {rows[-1]['wall_s'] / 60:.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--last", type=int, default=20, help="logged points averaged (default 20)")
    a = p.parse_args(argv)
    print(markdown(a.run_dirs, a.last))
    return 0


if __name__ == "__main__":
    sys.exit(main())
