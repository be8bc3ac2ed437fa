"""Pools circle-swap N = 64 (protocol v1, rho = 1, random speeds, seeds 0-11) for the paper-size pair (PanoDP and
DPD-dagger at 5 000 iterations) and the shipped reduced pair (1 050 iterations), and prints the table and the
default-policy check of docs/TRAINING.md ("Which pair is the default, on twelve maps"). Run from the repository root:
    .venv/bin/python eval/results/paper5k/pool_n64.py
std: over maps (population, as `panodp eval`); paired: paper size minus reduced on the same map, mean and standard
error, and the maps where the first policy is better / worse; then the other pairings in OTHER (PanoDP minus
DPD-dagger within each pair, and each export outside the rule against its neighbours in budget and variant).
The rule (docs/TRAINING.md): the paper-size pair becomes the default if each of its policies is at least as good as
its reduced counterpart, i.e. a paired mean SR difference >= 0."""
import glob, json, numpy as np
D = "eval/results/paper5k"
RUNS = [("panodp_it5000", "PanoDP, paper size, 5 000 iterations"), ("panodp_shipped", "PanoDP, reduced (shipped)"),
        ("dpd_it5000", "DPD†, paper size, 5 000 iterations"), ("dpd_shipped", "DPD†, reduced (shipped)"),
        ("no_gru_it1040", "w/o GRU, paper size, 1 040 iterations (not part of the rule)"),
        ("panodp_it1179", "PanoDP, paper size, 1 179 iterations (not part of the rule)"),
        ("no_gru_it1901", "w/o GRU, paper size, 1 901 iterations (not part of the rule)"),
        ("panodp_it3604", "PanoDP, paper size, 3 604 iterations (not part of the rule)"),
        ("no_gru_it4709", "w/o GRU, paper size, 4 709 iterations (not part of the rule)"),
        ("no_gru_it5000", "w/o GRU, paper size, 5 000 iterations (not part of the rule)"),
        ("concat_mlp_it4122", "concat MLP, paper size, 4 122 iterations (not part of the rule)"),
        ("concat_mlp_it5000", "concat MLP, paper size, 5 000 iterations (not part of the rule)"),
        ("no_circular_it2385", "w/o circular conv, paper size, 2 385 iterations (not part of the rule)"),
        ("no_circular_it5000", "w/o circular conv, paper size, 5 000 iterations (not part of the rule)")]
per = {}
for r, _ in RUNS:
    maps = {m["seed"]: m for f in glob.glob(f"{D}/{r}_n64_rho1*.json") for m in json.load(open(f))["maps"]}
    assert sorted(maps) == list(range(12)), (r, sorted(maps))
    per[r] = [maps[s] for s in range(12)]
sr = lambda r: np.array([m["sr"] for m in per[r]]) * 100
print("| policy | maps | SR (%) mean ± std | CR (1/s) | arrival (%) | speed (m/s) | first violations drone / obstacle / floor |")
print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
for r, name in RUNS:
    f = lambda k: np.mean([m[k] for m in per[r]])
    # first violations by what they hit ("–": a run file from before they were recorded)
    fv = " / ".join(str(int(sum(m[f"n_first_{w}"] for m in per[r]))) if all(f"n_first_{w}" in m for m in per[r])
                    else "–" for w in ("drone", "obstacle", "floor"))
    print(f"| {name} | 12 | {sr(r).mean():.1f} ± {sr(r).std():.1f} | {f('cr'):.3f} | {100 * f('arrival'):.1f} | {f('speed'):.2f} | {fv} |")
print()
RULE = (("panodp_it5000", "panodp_shipped"), ("dpd_it5000", "dpd_shipped"))  # each paper-size policy vs its reduced one
OTHER = (("panodp_it5000", "dpd_it5000"), ("panodp_shipped", "dpd_shipped"), ("no_gru_it1040", "panodp_it5000"),
         ("no_gru_it1040", "panodp_shipped"), ("no_gru_it1040", "panodp_it1179"), ("panodp_it1179", "panodp_it5000"),
         ("panodp_it1179", "panodp_shipped"), ("no_gru_it1901", "no_gru_it1040"), ("no_gru_it1901", "panodp_it5000"),
         ("panodp_it3604", "panodp_it1179"), ("panodp_it5000", "panodp_it3604"), ("no_gru_it4709", "no_gru_it1901"),
         ("no_gru_it4709", "panodp_it5000"), ("no_gru_it5000", "no_gru_it4709"), ("no_gru_it5000", "panodp_it5000"),
         ("no_gru_it5000", "panodp_it1179"), ("concat_mlp_it4122", "panodp_it3604"),
         ("concat_mlp_it4122", "panodp_it5000"), ("concat_mlp_it4122", "no_gru_it5000"),
         ("concat_mlp_it4122", "panodp_it1179"), ("concat_mlp_it5000", "concat_mlp_it4122"),
         ("concat_mlp_it5000", "panodp_it5000"), ("concat_mlp_it5000", "no_gru_it5000"),
         ("concat_mlp_it5000", "panodp_it1179"), ("no_circular_it2385", "panodp_it1179"),
         ("no_circular_it2385", "panodp_it3604"), ("no_circular_it2385", "panodp_it5000"),
         ("no_circular_it5000", "no_circular_it2385"), ("no_circular_it5000", "panodp_it5000"),
         ("no_circular_it5000", "no_gru_it5000"), ("no_circular_it5000", "concat_mlp_it5000"),
         ("no_circular_it5000", "panodp_it1179"))
for hi, lo in RULE + OTHER:
    d = sr(hi) - sr(lo)
    print(f"{hi} - {lo}, SR: {d.mean():+.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f} pp (s.e.), better / worse on "
          f"{(d > 0).sum()} / {(d < 0).sum()} maps; per map " + " ".join(f"{x:+.1f}" for x in d))
for r, _ in RUNS:
    print(f"{r} SR per map (%): " + " / ".join(f"{x:.1f}" for x in sr(r)))
print("paper-size pair at least as good as the reduced pair on both policies:",
      all((sr(hi) - sr(lo)).mean() >= 0 for hi, lo in RULE))
