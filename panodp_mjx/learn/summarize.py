"""Table-I tail means of training runs, as Markdown rows (docs/TRAINING.md).

    python -m panodp_mjx.learn.summarize RUN_DIR [RUN_DIR ...] [--last 20] [--paper] [--plot curves.png]

Each row: run name, final iteration, wall minutes, then the mean over the last `--last` logged points of the paper's
Table-I columns (Loss, Succ., AR, Col., L_v, L_obj, Jerk, Snap, Acc., G.Aff., Speed) from RUN_DIR/log.jsonl, with the
paper's definitions: Jerk = l_jrk, Snap = snap_dir, Acc. = l_acc, G.Aff. = g_aff_ref
(panodp_mjx/learn/losses.table_metrics). Logs written before 2026-12-16 have no snap_dir / g_aff_ref: those cells read
nan. `--paper` appends the paper's Table I rows (`PAPER_TABLE_I`); `--plot` draws every run's curves of those columns
into one figure (one panel per column, one line per run, smoothed over a twentieth of the run).
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from panodp_mjx.learn import trainer

COLUMNS = (("loss", "Loss", 3), ("succ", "Succ.", 3), ("ar", "AR", 3), ("col", "Col.", 3), ("l_v", "L_v", 3),
           ("l_obj", "L_obj", 3), ("l_jrk", "Jerk", 2), ("snap_dir", "Snap", 2), ("l_acc", "Acc.", 2),
           ("g_aff_ref", "G.Aff.", 3), ("speed", "Speed", 2))


# The paper's Table I (`tables/table_i_ablation_50k.tex` in panodp-paper.tex): 50 000 iterations at B = 1024, T = 165
# on an RTX 4090, the columns of COLUMNS in order.
PAPER_TABLE_I = {
    "DPD† (Forward), paper": (0.394, 0.935, 1.479, 0.009, 0.118, 0.093, 15.9110, 3.6412, 2.5618, 0.1256, 1.579),
    "PanoDP, paper": (0.289, 0.966, 1.558, 0.003, 0.091, 0.071, 15.0810, 3.4216, 2.5628, 0.0912, 1.617),
    "w/o GRU, paper": (0.359, 0.938, 1.491, 0.005, 0.120, 0.078, 26.3286, 5.3502, 3.0066, 0.1145, 1.597),
    "w/o Circular Conv, paper": (0.309, 0.959, 1.535, 0.004, 0.099, 0.075, 15.7935, 3.5793, 2.5514, 0.0851, 1.605),
    "Concat MLP, paper": (0.313, 0.961, 1.533, 0.003, 0.102, 0.075, 16.2036, 3.6878, 2.5590, 0.0892, 1.601),
}
PAPER_ITERATIONS = 50_000


def tail_means(rows: list[dict], last: int = 20) -> dict:
    """Mean of each Table-I column over the last `last` log rows (NaN where a column is missing)."""
    tail = rows[-last:]
    return {k: float(np.mean([r[k] for r in tail if k in r])) if any(k in r for r in tail) else float("nan")
            for k, _, _ in COLUMNS}


def _rows(run_dir: str) -> list[dict]:
    rows = trainer.read_log(run_dir)
    if not rows:
        raise SystemExit(f"{run_dir}: no log rows ({trainer.LOG_FILE} missing or empty)")
    return rows


def _name(run_dir: str) -> str:
    return run_dir.rstrip("/").split("/")[-1]


def markdown(run_dirs: list[str], last: int = 20, paper: bool = False) -> str:
    """The Table-I rows of the runs (tail means), then with `paper` the paper's rows (wall: not given)."""
    head = "| run | iterations | wall (min) | " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    lines = [head, "| --- |" + " ---: |" * (len(COLUMNS) + 2)]
    for d in run_dirs:
        rows = _rows(d)
        m = tail_means(rows, last)
        cells = [f"{m[k]:.{p}f}" for k, _, p in COLUMNS]
        lines.append(f"| {_name(d)} | {rows[-1]['iter']} | {rows[-1]['wall_s'] / 60:.1f} | " + " | ".join(cells) + " |")
    if paper:
        for name, vals in PAPER_TABLE_I.items():
            cells = [f"{v:.{p}f}" for v, (_, _, p) in zip(vals, COLUMNS)]
            lines.append(f"| {name} | {PAPER_ITERATIONS} | — | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(run_dirs: list[str], path: str, title: str | None = None) -> str:
    """Every run's Table-I curves in one figure: a panel per column, a line per run (moving mean over a twentieth
    of the run's log rows, the raw points faint). Returns `path`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    runs = [(_name(d), _rows(d)) for d in run_dirs]
    cols = 4
    n_rows = math.ceil(len(COLUMNS) / cols)
    fig, axes = plt.subplots(n_rows, cols, figsize=(4 * cols, 2.7 * n_rows))
    for ax, (k, head, _) in zip(np.ravel(axes), COLUMNS):
        for i, (name, rows) in enumerate(runs):
            pts = [(r["iter"], r[k]) for r in rows if k in r]
            if not pts:
                continue
            it, y = (np.array(v, float) for v in zip(*pts))
            color = f"C{i % 10}"
            ax.plot(it, y, lw=0.5, alpha=0.25, color=color)
            w = max(1, len(y) // 20)
            ax.plot(it[w - 1:], np.convolve(y, np.ones(w) / w, mode="valid"), lw=1.4, color=color, label=name)
        ax.set_title(head)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    for ax in np.ravel(axes)[len(COLUMNS):]:
        ax.axis("off")
    handles, labels = np.ravel(axes)[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize=9, frameon=False)
    fig.suptitle(title or "training curves (Table-I columns)")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--last", type=int, default=20, help="logged points averaged (default 20)")
    p.add_argument("--paper", action="store_true", help="append the paper's Table I rows")
    p.add_argument("--plot", default=None, metavar="PNG", help="also draw the runs' curves into one figure here")
    a = p.parse_args(argv)
    if a.last < 1:
        p.error(f"--last: must be >= 1, got {a.last}")
    for d in a.run_dirs:
        if not os.path.isfile(os.path.join(d, trainer.LOG_FILE)):
            p.error(f"{d}: no {trainer.LOG_FILE} (not a `panodp train` run folder)")
    print(markdown(a.run_dirs, a.last, a.paper))
    if a.plot:
        print(f"wrote {plot(a.run_dirs, a.plot)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
