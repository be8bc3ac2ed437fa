"""Pools the circle-swap N = 64 maps (seeds 0-11) of the five reduced Table-I policies from the eval JSONs in this
folder and prints the Markdown table of docs/TRAINING.md ("twelve maps"). Run from the repository root:
    .venv/bin/python eval/results/t1r_1050/pool.py
std: over maps (population, as `panodp eval`); paired: PanoDP minus the variant on the same map, mean and standard error."""
import glob, json, numpy as np
V = [("panodp", "PanoDP"), ("dpd", "DPD†"), ("no_gru", "w/o GRU"), ("no_circular", "w/o circular conv"), ("concat_mlp", "Concat MLP")]
per = {}
for v, _ in V:
    maps = {m["seed"]: m for f in glob.glob(f"eval/results/t1r_1050/{v}_n64_rho1*.json") for m in json.load(open(f))["maps"]}
    per[v] = [maps[s] for s in sorted(maps)]
    assert [m["seed"] for m in per[v]] == list(range(12)), (v, sorted(maps))
print("| policy | maps | SR (%) mean ± std | CR (1/s) | arrival (%) | speed (m/s) | PanoDP − it, SR (pp), paired mean ± s.e. | maps PanoDP better / worse |")
print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
p = np.array([m["sr"] for m in per["panodp"]])
for v, name in V:
    sr = np.array([m["sr"] for m in per[v]]); d = (p - sr) * 100
    f = lambda k: np.mean([m[k] for m in per[v]])
    pair = "–" if v == "panodp" else f"{d.mean():+.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f}"
    wl = "–" if v == "panodp" else f"{(d > 0).sum()} / {(d < 0).sum()}"
    print(f"| {name} | {len(sr)} | {100 * sr.mean():.1f} ± {100 * sr.std():.1f} | {f('cr'):.3f} | {100 * f('arrival'):.1f} | {f('speed'):.2f} | {pair} | {wl} |")
