"""Picks the iteration of each paper-size policy on development maps, then reports the picks on held-out maps against
the shipped reduced pair (docs/TRAINING.md, "Which iteration, chosen on development maps"). Run from the repository
root:
    .venv/bin/python eval/results/paper5k/pick.py
Protocol: circle-swap N = 64, protocol v1, rho = 1, speeds U[0.75, 3.25] m/s, one map after the other.
Development maps: seeds 100-105 (dev/). Candidates: every export of the run at hand (PanoDP at 1 179, 3 604 and
5 000 iterations; DPD-dagger at 2 064 and 5 000). Pick: the highest mean SR over the development maps (ties: the
later iteration). Held-out maps: seeds 0-11 (files beside this script; these maps were evaluated before this
selection existed, but it reads none of them) and seeds 200-205 (heldout/, run only for the picks and the shipped
pair, after the picks were made). The rule of docs/TRAINING.md on all 18 held-out maps: the picked paper-size pair
replaces the shipped pair if each picked policy's paired mean SR difference to its shipped counterpart is >= 0."""
import glob, json, numpy as np
D = "eval/results/paper5k"
CANDIDATES = {"panodp": (1179, 3604, 5000), "dpd": (2064, 5000)}


def per_map(pattern, seeds, key="sr"):
    maps = {m["seed"]: m for f in glob.glob(pattern) for m in json.load(open(f))["maps"]}
    missing = sorted(set(seeds) - set(maps))
    assert not missing, (pattern, "missing seeds", missing)
    return np.array([maps[s][key] for s in seeds]) * 100


def paired(a, b):
    d = a - b
    return f"{d.mean():+.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f} pp (better / worse on {(d > 0).sum()} / {(d < 0).sum()})"


DEV, HELD_A, HELD_B = range(100, 106), range(12), range(200, 206)


def held(tag, key="sr"):
    """(seeds 0-11, seeds 200-205) of one run."""
    return per_map(f"{D}/{tag}_n64_rho1*.json", HELD_A, key), per_map(f"{D}/heldout/{tag}_n64_rho1_s200-205.json", HELD_B, key)


picks = {}
for method, its in CANDIDATES.items():
    dev = {it: per_map(f"{D}/dev/{method}_it{it}_n64_rho1_s100-105.json", DEV) for it in its}
    for it in its:
        print(f"dev  {method} {it:5d}: SR {dev[it].mean():5.1f} %  per map " + " / ".join(f"{x:.1f}" for x in dev[it]))
    picks[method] = max(its, key=lambda it: (dev[it].mean(), it))
    print(f"pick {method}: iteration {picks[method]}")
print()
ok, both = True, {}
for method, it in picks.items():
    rows = {}
    for name, tag in ((f"{method} it{it}", f"{method}_it{it}"), (f"{method} shipped", f"{method}_shipped")):
        a, b = held(tag)
        rows[name] = (a, b, np.concatenate([a, b]))
        arrival = np.concatenate(held(tag, "arrival")).mean()
        print(f"held {name:16s}: seeds 0-11 {a.mean():5.1f} ± {a.std():4.1f} %, seeds 200-205 {b.mean():5.1f} ± {b.std():4.1f} %"
              f" (per map " + " / ".join(f"{x:.1f}" for x in b) + f"), all 18 {rows[name][2].mean():5.1f} %, arrival (all 18) "
              f"{arrival:.1f} %")
    (pa, pb, pall), (sa, sb, sall) = rows.values()
    print(f"held {method} it{it} - shipped: seeds 0-11 {paired(pa, sa)}; seeds 200-205 {paired(pb, sb)}; all 18 {paired(pall, sall)}")
    ok &= (pall - sall).mean() >= 0
    both[method] = pall
print("picked paper-size pair at least as good as the shipped pair on both policies (18 held-out maps):", bool(ok))
print(f"held panodp it{picks['panodp']} - dpd it{picks['dpd']} (18 maps): {paired(both['panodp'], both['dpd'])}")
