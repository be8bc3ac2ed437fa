"""Per-seed paired differences of the camera-failure study at the paper's size (10 seeds x 1 024 drones, T = 165,
multi-drone): each failed camera minus no failure for the default PanoDP (this folder), the right-camera cost minus
the left-camera cost, and the default PanoDP minus the reduced one on the same scenes (eval/results/
occlusion_cpu_s10_n1024/, same seeds and scene signature): the numbers of docs/RESULTS.md ("The default PanoDP
(1 179 iterations) at the paper's size"). Run from the repository root:
    .venv/bin/python eval/results/occlusion_paper5k_it1179_s10_n1024/paired.py
SR differences in percentage points: mean ± standard error over the ten seeds, then seeds worse / better."""
import json, numpy as np
R = "eval/results"
HERE, REDUCED = "occlusion_paper5k_it1179_s10_n1024", "occlusion_cpu_s10_n1024"
CONDS = ("none", "front", "left", "back", "right")
per_seed = {(f, c): json.load(open(f"{R}/{f}/runs/panodp__multi__{c}.json"))["per_seed"] for f in (HERE, REDUCED) for c in CONDS}
sr = lambda folder, cond: [s["sr"] for s in per_seed[folder, cond]]
seeds = lambda folder, cond: [s["seed"] for s in per_seed[folder, cond]]


def show(name, hi, lo):
    d = 100 * (np.array(hi) - np.array(lo))
    print(f"{name:34s} {d.mean():+6.2f} ± {d.std(ddof=1) / np.sqrt(len(d)):.2f} pp   worse {int((d < 0).sum())} / better {int((d > 0).sum())}")


base = sr(HERE, "none")
for cond in ("front", "left", "back", "right"):
    assert seeds(HERE, cond) == seeds(HERE, "none")
    show(f"{cond} failed - none", sr(HERE, cond), base)
show("(right - none) - (left - none)", sr(HERE, "right"), sr(HERE, "left"))
for cond in CONDS:
    assert seeds(REDUCED, cond) == seeds(HERE, cond)
    show(f"default - reduced, {cond}", sr(HERE, cond), sr(REDUCED, cond))
