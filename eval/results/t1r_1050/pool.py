"""Pools the circle-swap N = 64 maps (seeds 0-11) of the five reduced Table-I policies from the eval JSONs in this
folder and prints the Markdown table of docs/TRAINING.md ("twelve maps"). Run from the repository root:
    .venv/bin/python eval/results/t1r_1050/pool.py
std: over maps (population, as `panodp eval`); paired: PanoDP minus the variant on the same map, mean and standard error.
Then, for each variant whose seed1/ holds its twelve maps, its second training seed (docs/TRAINING.md, "A second training seed")."""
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

# Second training seeds (`--seed 1`, the same config and budget; seed1/<variant>_n64_rho1*.json): the spread over
# training runs beside the spread over maps. Printed for each variant whose twelve maps are there.
s1 = {}
for v, _ in V:
    ms = {m["seed"]: m for f in glob.glob(f"eval/results/t1r_1050/seed1/{v}_n64_rho1*.json") for m in json.load(open(f))["maps"]}
    if sorted(ms) == list(range(12)):
        s1[v] = [ms[s] for s in range(12)]
sr_of = lambda ms: np.array([m["sr"] for m in ms])
se = lambda d: f"{d.mean():+.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f} pp ({(d > 0).sum()} / {(d < 0).sum()} maps)"
if s1:
    print("\n| training run | maps | SR (%) mean ± std | CR (1/s) | arrival (%) | speed (m/s) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for v, name in V:
        if v not in s1:
            continue
        for tag, ms in [(f"seed 0 (`table1_1050/{v}`)", per[v]), (f"seed 1 (`table1_1050_seed1/{v}`)", s1[v])]:
            f = lambda k: np.mean([m[k] for m in ms])
            print(f"| {name}, {tag} | 12 | {100 * sr_of(ms).mean():.1f} ± {100 * sr_of(ms).std():.1f} | {f('cr'):.3f} | {100 * f('arrival'):.1f} | {f('speed'):.2f} |")
    for v, name in V:
        if v in s1:
            print(f"\n{name}: seed 1 − seed 0, SR, paired: {se((sr_of(s1[v]) - sr_of(per[v])) * 100)}")
            print(f"{name} seed 1 SR per map (%): " + " / ".join(f"{100 * x:.1f}" for x in sr_of(s1[v])))
if "panodp" in s1:
    p1, g = sr_of(s1["panodp"]), sr_of(per["no_gru"])
    print(f"w/o GRU − PanoDP seed 1, SR, paired: {se((g - p1) * 100)}")
    print(f"w/o GRU − mean of the two PanoDP seeds, SR, paired: {se((g - (p + p1) / 2) * 100)}")
    # the mean of a variant's two seeds per map (SR, or another per-map key)
    two = lambda v, k="sr": (np.array([m[k] for m in per[v]]) + np.array([m[k] for m in s1[v]])) / 2
    if "no_gru" in s1:
        g1 = sr_of(s1["no_gru"])
        print(f"w/o GRU seed 1 − PanoDP seed 0, SR, paired: {se((g1 - p) * 100)}")
        print(f"w/o GRU seed 1 − PanoDP seed 1, SR, paired: {se((g1 - p1) * 100)}")
        print(f"mean of the two w/o GRU seeds − mean of the two PanoDP seeds, SR, paired: {se((two('no_gru') - two('panodp')) * 100)}")
    if "concat_mlp" in s1:
        print(f"mean of the two PanoDP seeds − mean of the two concat MLP seeds, SR, paired: {se((two('panodp') - two('concat_mlp')) * 100)}")
    if "no_circular" in s1:
        print(f"w/o circular conv seed 1 − PanoDP seed 1, SR, paired: {se((sr_of(s1['no_circular']) - p1) * 100)}")
        print(f"mean of the two w/o circular conv seeds − mean of the two PanoDP seeds, SR, paired: {se((two('no_circular') - two('panodp')) * 100)}")
    if "dpd" in s1:
        print(f"PanoDP seed 1 − DPD† seed 1, SR, paired: {se((p1 - sr_of(s1['dpd'])) * 100)}")
        print(f"mean of the two PanoDP seeds − mean of the two DPD† seeds, SR, paired: {se((two('panodp') - two('dpd')) * 100)}")
        print(f"mean of the two PanoDP seeds − mean of the two DPD† seeds, arrival, paired: "
              f"{se((two('panodp', 'arrival') - two('dpd', 'arrival')) * 100)}")
