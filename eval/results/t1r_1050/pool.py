"""Pools the circle-swap N = 64 maps (seeds 0-11) of the five reduced Table-I policies from the eval JSONs in this
folder and prints the Markdown table of docs/TRAINING.md ("twelve maps"). Run from the repository root:
    .venv/bin/python eval/results/t1r_1050/pool.py
std: over maps (population, as `panodp eval`); paired: PanoDP minus the variant on the same map, mean and standard error.
Then, when seed1/ holds its twelve maps, the second PanoDP training seed (docs/TRAINING.md, "A second training seed")."""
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

# A second training seed of PanoDP (`--seed 1`, the same config and budget; seed1/*.json): the spread over training
# runs beside the spread over maps. Printed when the twelve maps of it are there.
s1 = {m["seed"]: m for f in glob.glob("eval/results/t1r_1050/seed1/panodp_n64_rho1*.json") for m in json.load(open(f))["maps"]}
if sorted(s1) == list(range(12)):
    q = np.array([s1[s]["sr"] for s in range(12)])
    g = np.array([m["sr"] for m in per["no_gru"]]); two = (p + q) / 2
    print("\n| PanoDP training run | maps | SR (%) mean ± std | CR (1/s) | arrival (%) | speed (m/s) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for name, ms, sr in [("seed 0 (`table1_1050/panodp`)", per["panodp"], p), ("seed 1 (`table1_1050_seed1/panodp`)", [s1[s] for s in range(12)], q)]:
        f = lambda k: np.mean([m[k] for m in ms])
        print(f"| {name} | 12 | {100 * sr.mean():.1f} ± {100 * sr.std():.1f} | {f('cr'):.3f} | {100 * f('arrival'):.1f} | {f('speed'):.2f} |")
    se = lambda d: f"{d.mean():+.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f} pp ({(d > 0).sum()} / {(d < 0).sum()} maps)"
    print(f"\nseed 1 − seed 0, SR, paired: {se((q - p) * 100)}")
    print(f"w/o GRU − seed 1, SR, paired: {se((g - q) * 100)}")
    print(f"w/o GRU − mean of the two PanoDP seeds, SR, paired: {se((g - two) * 100)}")
    print("seed 1 SR per map (%): " + " / ".join(f"{100 * x:.1f}" for x in q))
