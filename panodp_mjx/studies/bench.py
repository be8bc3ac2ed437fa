"""The study dispatcher: `panodp bench stress|occlusion` (cli.py; `stress --margins` goes to studies/margins.py) and,
with every option of the studies,

    python -m panodp_mjx.studies.bench stress [--quick] [--out DIR] [--methods ...] [--maps M] [--shard K/N] ...
    python -m panodp_mjx.studies.bench occlusion [--quick] [--seeds S] [--drones N] [--horizon T] ...

It imports the studies; none imports it (occlusion and margins reuse stress's folder and method rules, one way).
"""

from __future__ import annotations

import argparse
import sys

from panodp_mjx.studies import margins, occlusion, stress
from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES

DEFAULT_OUT = stress.DEFAULT_OUT


def main(a) -> int:
    """Entry point of `panodp bench stress|occlusion` (a = parsed args with which, quick, out, methods)."""
    if getattr(a, "which", "stress") == "occlusion":
        return occlusion.main(a)
    if getattr(a, "margins", None):  # `stress --margins M,...`: the margin table instead of the panels
        return margins.main(a)
    return stress.main(a)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m panodp_mjx.studies.bench", description=stress.__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("which", choices=["stress", "occlusion"])
    p.add_argument("--quick", action="store_true", help="CPU-sized subset")
    p.add_argument("--out", default=DEFAULT_OUT, help="results directory (default eval/results/<study>[_quick])")
    p.add_argument("--methods", default=None, help="comma-separated controller names")
    p.add_argument("--maps", type=int, default=None, help="stress: maps per configuration (default 3; quick 1)")
    p.add_argument("--seed", type=int, default=None, help="first scene seed (stress, default 0) / first seed "
                   "(occlusion, default 0)")
    p.add_argument("--episode-s", type=float, default=None, help="stress: episode length (default auto; quick 15)")
    p.add_argument("--shard", default=None, help="stress: K/N, run every N-th run starting at K")
    p.add_argument("--configs", default=None, help="stress: only these configuration keys, e.g. "
                   "N64_rho1_vrand,N128_rho1_vrand (default all)")
    p.add_argument("--panels", default=None, help="stress: panels to run / tabulate, from a,b,c,d (default a,b,c: "
                   "the paper's; d = moving obstacles, beyond the paper)")
    p.add_argument("--margins", default=None, metavar="M,M,...",
                   help="stress: instead of the panels, the margin table at these violation margins in metres, e.g. "
                        "0,0.1,0.2 (methods default panodp,dpd,dcbf,dwa; --configs default N256_rho1_vrand)")
    p.add_argument("--seeds", type=int, default=None, help="occlusion: number of seeds (default 10; quick 2)")
    p.add_argument("--drones", type=int, default=None, help="occlusion: drones per seed (default 1024)")
    p.add_argument("--horizon", type=int, default=None, help="occlusion: control steps T (default 165)")
    p.add_argument("--world-batch", type=int, default=None, help="occlusion: worlds per jitted call")
    p.add_argument("--panodp-checkpoint", default=None, help="policy directory for panodp (default: shipped)")
    p.add_argument("--dpd-checkpoint", default=None, help="policy directory for dpd (default: shipped)")
    p.add_argument("--episode-progress", action="store_true", help="stress: per-episode progress bars")
    p.add_argument("--tables-only", action="store_true", help="only (re)write the tables (stress) / the summary, "
                   "Markdown and plot (occlusion) from DIR's run files; nothing is computed")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_protocol_arg(p)
    return p


def add_protocol_arg(p) -> None:
    """--protocol v1|paper (stress; default DEFAULT_PROTOCOL). Unknown names are refused by name, listing both."""
    p.add_argument("--protocol", default=None, choices=PROTOCOL_NAMES,
                   help=f"stress-test protocol (docs/STRESS-BENCHMARK.md): {', '.join(PROTOCOL_NAMES)} "
                        f"(default {DEFAULT_PROTOCOL})")


if __name__ == "__main__":
    sys.exit(main(build_parser().parse_args()))
