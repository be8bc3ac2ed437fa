"""Per-map paired differences at circle-swap N = 512 (protocol paper, seeds 0-2): the paper-size PanoDP at 3 604
iterations (stress_n512/) and at 5 000 (stress_n512_it5000/) minus the shipped reduced PanoDP
(eval/results/stress_paper_cpu/), and 5 000 minus 3 604; then the paper-size DPD† at 5 000 iterations
(stress_n512_dpd5000/) minus the shipped reduced DPD†, and the paper-size PanoDP minus the paper-size DPD† (both at
5 000); and the default PanoDP since 2026-12-24 (1 179 iterations: map 0 in stress_n512_it1179/, maps 1-2 in
stress_n512_it1179_s12/) against the others: the numbers of docs/RESULTS.md ("The paper-size policy at N = 512"). Run from the repository root:
    .venv/bin/python eval/results/paper5k/paired.py
Differences in percentage points (speed in m/s); mean ± standard error over the three maps; then the first
violations by what they hit, summed over the maps."""
import json, numpy as np
R = "eval/results"
load = lambda folder, method: json.load(open(f"{R}/{folder}/runs/{method}__N512_rho1_vrand.json"))["maps"]
runs = {"shipped": load("stress_paper_cpu", "panodp"), "it3604": load("paper5k/stress_n512", "panodp"),
        "it5000": load("paper5k/stress_n512_it5000", "panodp"), "dpd_shipped": load("stress_paper_cpu", "dpd"),
        "dpd_it5000": load("paper5k/stress_n512_dpd5000", "dpd"),
        # the default PanoDP since 2026-12-24: map 0 (--maps 1) and maps 1-2 (--seed 1 --maps 2), run separately
        "it1179": load("paper5k/stress_n512_it1179", "panodp") + load("paper5k/stress_n512_it1179_s12", "panodp")}
for hi, lo in (("it3604", "shipped"), ("it5000", "shipped"), ("it5000", "it3604"),
               ("dpd_it5000", "dpd_shipped"), ("it5000", "dpd_it5000"), ("it1179", "shipped"), ("it1179", "it5000"),
               ("it1179", "dpd_it5000")):
    print(f"{hi} - {lo}")
    assert all(x["seed"] == y["seed"] for x, y in zip(runs[lo], runs[hi])), (hi, lo)
    for k in ("sr", "arrival", "speed"):  # on the maps both ran (zip stops at the shorter list; seeds in order)
        d = np.array([y[k] - x[k] for x, y in zip(runs[lo], runs[hi])]) * (100 if k != "speed" else 1)
        se = f" ± {d.std(ddof=1) / np.sqrt(len(d)):.2f} (s.e.)" if len(d) > 1 else " (one map)"
        print(" ", k, np.round(d, 2), f"mean {d.mean():+.2f}{se}")
for n, m in runs.items():
    print(n, "first violations drone / obstacle / floor", [sum(r[f"n_first_{w}"] for r in m) for w in ("drone", "obstacle", "floor")])
