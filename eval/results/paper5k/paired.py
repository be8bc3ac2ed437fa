"""Per-map paired differences at circle-swap N = 512 (protocol paper, seeds 0-2): the paper-size PanoDP at 3 604
iterations (stress_n512/) and at 5 000 (stress_n512_it5000/) minus the shipped reduced PanoDP
(eval/results/stress_paper_cpu/), and 5 000 minus 3 604; then the paper-size DPD† at 5 000 iterations
(stress_n512_dpd5000/) minus the shipped reduced DPD†, and the paper-size PanoDP minus the paper-size DPD† (both at
5 000); and the default PanoDP since 2026-12-24 (1 179 iterations: map 0 in stress_n512_it1179/, maps 1-2 in
stress_n512_it1179_s12/) against the others: the numbers of docs/RESULTS.md ("The paper-size policy at N = 512").
The default pair (PanoDP 1 179, DPD† 5 000) also ran maps 3 and 4 (stress_n512_it1179_s3/, _s4/,
stress_n512_dpd5000_s3/, _s4/; 2026-12-25) and then maps 5-9 (_s5/ ... _s9/, each one map; those present are
read); a pairing uses the maps both of its runs have (matched by seed). Run from the repository root:
    .venv/bin/python eval/results/paper5k/paired.py
Differences in percentage points (speed in m/s); mean ± standard error over the maps; then the first violations by
what they hit, summed over the maps; then the default pair over all its maps."""
import json, os, numpy as np
R = "eval/results"
load = lambda folder, method: json.load(open(f"{R}/{folder}/runs/{method}__N512_rho1_vrand.json"))["maps"]
# the one-map runs of the default pair from scene seed 3 on, in seed order, as far as they are present
more = lambda prefix, method: [m for s in range(3, 10) if os.path.isdir(f"{R}/{prefix}_s{s}")
                               for m in load(f"{prefix}_s{s}", method)]
runs = {"shipped": load("stress_paper_cpu", "panodp"), "it3604": load("paper5k/stress_n512", "panodp"),
        "it5000": load("paper5k/stress_n512_it5000", "panodp"), "dpd_shipped": load("stress_paper_cpu", "dpd"),
        # the default pair since 2026-12-24; maps 3, 4, ... (--maps 1 --seed S) added on 2026-12-25
        "dpd_it5000": load("paper5k/stress_n512_dpd5000", "dpd") + more("paper5k/stress_n512_dpd5000", "dpd"),
        # PanoDP: map 0 (--maps 1), maps 1-2 (--seed 1 --maps 2), then one map per run
        "it1179": load("paper5k/stress_n512_it1179", "panodp") + load("paper5k/stress_n512_it1179_s12", "panodp")
        + more("paper5k/stress_n512_it1179", "panodp")}
for hi, lo in (("it3604", "shipped"), ("it5000", "shipped"), ("it5000", "it3604"),
               ("dpd_it5000", "dpd_shipped"), ("it5000", "dpd_it5000"), ("it1179", "shipped"), ("it1179", "it5000"),
               ("it1179", "dpd_it5000")):
    print(f"{hi} - {lo}")
    by_seed = {x["seed"]: x for x in runs[lo]}
    both = [(by_seed[y["seed"]], y) for y in runs[hi] if y["seed"] in by_seed]  # the maps both ran, paired by seed
    print("  seeds", [y["seed"] for _, y in both])
    for k in ("sr", "arrival", "speed"):
        d = np.array([y[k] - x[k] for x, y in both]) * (100 if k != "speed" else 1)
        se = f" ± {d.std(ddof=1) / np.sqrt(len(d)):.2f} (s.e.)" if len(d) > 1 else " (one map)"
        print(" ", k, np.round(d, 2), f"mean {d.mean():+.2f}{se}")
fv = lambda maps: [sum(r[f"n_first_{w}"] for r in maps) for w in ("drone", "obstacle", "floor")]
for n, m in runs.items():  # seeds 0-2, the maps every run has; then all of its maps where it has more
    print(n, "first violations drone / obstacle / floor, seeds 0-2", fv(m[:3]),
          *([f"seeds {[r['seed'] for r in m]}", fv(m)] if len(m) > 3 else []))
# the default pair over every map it ran (seeds 0, 1, ...): mean ± population std over maps (SR, arrival in %), map means
for n in ("it1179", "dpd_it5000"):
    m = runs[n]
    sr = np.array([r["sr"] for r in m]) * 100
    print(f"{n}, seeds {[r['seed'] for r in m]}: SR {sr.mean():.1f} ± {sr.std():.1f} % (standard error of the mean "
          f"{sr.std(ddof=1) / np.sqrt(len(sr)):.1f}; per map " + " / ".join(f"{x:.1f}" for x in sr)
          + f"); on seeds 0-2 {sr[:3].mean():.1f} ± {sr[:3].std():.1f}; CR {np.mean([r['cr'] for r in m]):.2f} /s, MFCT "
          f"{np.mean([r['mfct'] for r in m]):.1f} s, arrival {100 * np.mean([r['arrival'] for r in m]):.1f} %, speed "
          f"{np.mean([r['speed'] for r in m]):.2f} m/s")
