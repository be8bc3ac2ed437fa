"""Protocol inference from the paper's stress table (docs/STRESS-BENCHMARK.md "Paper protocol: inference").

    python docs/protocol/infer.py [path/to/panodp-paper.tex]

Parses table_threepanel_round2_12cfg from the paper source and prints, per cell, the episode length T implied by
CR under freeze-on-collision readings: (A) T = (1 - SR) N / CR (one event per violating drone, CR summed over
drones); (B) CR per drone: T = (1 - SR) / CR. Pure arithmetic on the paper's numbers.
"""
import re
import sys

import numpy as np

PAPER = sys.argv[1] if len(sys.argv) > 1 else "/work/shared/seed/panodp-paper.tex"
COLS = {"a": [(64, 1.0, None), (128, 1.0, None), (256, 1.0, None), (512, 1.0, None)],
        "b": [(256, 0.5, None), (256, 1.0, None), (256, 1.5, None), (256, 2.0, None)],
        "c": [(256, 1.0, 0.75), (256, 1.0, 1.5), (256, 1.0, 2.25), (256, 1.0, 3.0)]}


def parse(path=PAPER):
    src = open(path).read()
    body = src[src.index("%% file: tables/table_threepanel_round2_12cfg.tex"):]
    out, panel = {}, None
    for line in body.splitlines():
        m = re.search(r"\\textbf\{\(([abc])\)", line)
        if m:
            panel = m.group(1)
            continue
        if panel and "&" in line and "SR(" not in line and not line.startswith("Method"):
            cells = [c.strip() for c in line.rstrip("\\ ").split("&")]
            name = re.sub(r"~\\cite\{[^}]*\}|\$\^\\dagger\$| \(Ours\)", "", cells[0]).strip()
            nums = [float(re.sub(r"[^0-9.]", "", re.sub(r"\\(textbf|underline)", "", c))) for c in cells[1:13]]
            out[(panel, name)] = np.array(nums).reshape(4, 3)
    return out


if __name__ == "__main__":
    tab = parse()
    print(f"{'panel':5} {'method':8} " + " ".join(f"{'N%d/rho%g/v%s' % (n, r, v or 'r'):>22}" for n, r, v in COLS['a']))
    for panel in "abc":
        print(f"--- panel ({panel}): cells 'T_A = (1-SR) N / CR  [MFCT]' in s; columns "
              + ", ".join(f"N={n} rho={r:g} v={v or 'rand'}" for n, r, v in COLS[panel]))
        for (p, name), a in tab.items():
            if p != panel:
                continue
            cells = []
            for (n, rho, v), (sr, cr, mfct) in zip(COLS[panel], a):
                ta = (1 - sr / 100) * n / cr
                cells.append(f"{ta:7.1f} [{mfct:5.1f}]")
            print(f"  {name:8} " + "  ".join(cells))
    # Consistency summary: spread of T_A within a column (same N, same map set: same episode length if fixed).
    print("\nper column: median / min / max of T_A over the 8 methods, and reading B = (1-SR)/CR")
    for panel in "abc":
        for j, (n, rho, v) in enumerate(COLS[panel]):
            ta = np.array([(1 - a[j, 0] / 100) * n / a[j, 1] for (p, _), a in tab.items() if p == panel])
            tb = ta / n
            mf = np.array([a[j, 2] for (p, _), a in tab.items() if p == panel])
            print(f"  ({panel}) N={n:3d} rho={rho:g} v={v or 'rand':>4}: T_A median {np.median(ta):6.1f} "
                  f"[{ta.min():6.1f}, {ta.max():6.1f}]   T_B median {np.median(tb):5.2f}   max MFCT {mf.max():5.1f}")
    # The fixed-speed planners' MFCT against the ring radius R(N) = 2.55 sqrt(N) (this repo's; the paper's is
    # unstated): the speed at which a drone would reach the centre at MFCT, and the fraction of R flown by MFCT at
    # this repo's internal 1.5 m/s.
    print("\nfixed-speed planners, panel (a): R(N) / MFCT (m/s) and 1.5 m/s * MFCT / R")
    for name in ("APF-CPP", "DWA"):
        a = tab[("a", name)]
        cells = []
        for j, (n, _, _) in enumerate(COLS["a"]):
            r = 2.55 * np.sqrt(n)
            cells.append(f"N={n}: {r / a[j, 2]:4.1f} m/s, {1.5 * a[j, 2] / r:4.2f} R")
        print(f"  {name:8} " + "; ".join(cells))
    # Panel (c): DWA and APF-CPP fly the same whatever v (SR, MFCT unchanged), so the change of CR with v is the
    # change of the nominal episode length T(v) = (1 - SR) N / CR (reading A).
    print("\npanel (c), speed-invariant rows: T_A(v) and v * T_A(v) (m)")
    for name in ("DWA", "APF-CPP", "RAMFT"):
        a = tab[("c", name)]
        print(f"  {name:8} " + "; ".join(f"v={v}: T_A {(1 - a[j, 0] / 100) * 256 / a[j, 1]:5.1f} s, "
                                         f"v*T_A {v * (1 - a[j, 0] / 100) * 256 / a[j, 1]:6.1f} m"
                                         for j, (_, _, v) in enumerate(COLS["c"])))
