"""Per-map paired differences of the stress test's learned rows (protocol paper, scene seeds 0-2): the default pair
since 2026-12-24 (this folder: PanoDP at 1 179 paper-size iterations, DPD-dagger at 5 000) minus the reduced pair on
the same maps (eval/results/stress_paper_cpu/), and PanoDP minus DPD-dagger within each pair, for every
configuration this folder has both methods of (or one, for the first comparison): the numbers of docs/RESULTS.md
("The default pair in the stress test, panel (a)" and "The default pair in panels (b) and (c)"). PanoDP's panel (c)
cells on one NVIDIA H100 (eval/results/stress_paper5k_gpu/) are paired the same way with the CPU rows of the same maps
(those differences mix two devices), and with the CPU PanoDP where both exist. Run from the repository root:
    .venv/bin/python eval/results/stress_paper5k_cpu/paired.py
SR and arrival in percentage points: per map, then mean ± standard error over the maps."""
import glob, json, os, numpy as np
R = "eval/results"
NEW, OLD, GPU = f"{R}/stress_paper5k_cpu/runs", f"{R}/stress_paper_cpu/runs", f"{R}/stress_paper5k_gpu/runs"


def maps(folder, method, config):
    f = f"{folder}/{method}__{config}.json"
    return json.load(open(f))["maps"] if os.path.exists(f) else None


def show(name, hi, lo):
    assert [m["seed"] for m in hi] == [m["seed"] for m in lo], name
    for k in ("sr", "arrival"):
        d = 100 * np.array([a[k] - b[k] for a, b in zip(hi, lo)])
        print(f"  {name:40s} {k:8s} " + " ".join(f"{x:+6.1f}" for x in d)
              + f"   mean {d.mean():+6.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f}")


configs = sorted({os.path.basename(f).split("__")[1][:-5] for f in glob.glob(f"{NEW}/*.json") + glob.glob(f"{GPU}/*.json")})
for c in configs:
    print(c)
    new = {m: maps(NEW, m, c) for m in ("panodp", "dpd")}
    old = {m: maps(OLD, m, c) for m in ("panodp", "dpd")}
    for m in ("panodp", "dpd"):
        if new[m]:
            print(f"  {m} default, SR per map (%): " + " / ".join(f"{100 * x['sr']:.1f}" for x in new[m])
                  + f"; mean {100 * np.mean([x['sr'] for x in new[m]]):.1f}, arrival {100 * np.mean([x['arrival'] for x in new[m]]):.1f}")
        if new[m] and old[m]:
            show(f"{m}: default - reduced", new[m], old[m])
    if new["panodp"] and new["dpd"]:
        show("default: panodp - dpd", new["panodp"], new["dpd"])
    if old["panodp"] and old["dpd"]:
        show("reduced: panodp - dpd", old["panodp"], old["dpd"])
    gpu = maps(GPU, "panodp", c)
    if gpu:
        print("  panodp default (H100), SR per map (%): " + " / ".join(f"{100 * x['sr']:.1f}" for x in gpu)
              + f"; mean {100 * np.mean([x['sr'] for x in gpu]):.1f}, arrival {100 * np.mean([x['arrival'] for x in gpu]):.1f}")
        for name, other in (("panodp (H100) - dpd default (CPU)", new["dpd"]),
                            ("panodp (H100) - panodp reduced (CPU)", old["panodp"]),
                            ("panodp default: H100 - CPU", new["panodp"])):
            if other:
                show(name, gpu, other)
