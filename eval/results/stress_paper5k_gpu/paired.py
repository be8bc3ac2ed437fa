"""Panel (c) of the stress test (protocol paper, scene seeds 0-2) with the default PanoDP on one NVIDIA H100 (this
folder), beside the CPU rows of the same maps: the default DPD-dagger (eval/results/stress_paper5k_cpu/), the reduced
PanoDP (eval/results/stress_paper_cpu/) and, where it exists, the default PanoDP on the CPU. The differences mix two
devices except the last; docs/RESULTS.md ("The default pair in panels (b) and (c)") says how far the devices agree.
Run from the repository root:
    .venv/bin/python eval/results/stress_paper5k_gpu/paired.py
SR and arrival in percentage points: per map, then mean ± standard error over the maps."""
import json, os, numpy as np
R = "eval/results"
GPU, CPU, OLD = f"{R}/stress_paper5k_gpu/runs", f"{R}/stress_paper5k_cpu/runs", f"{R}/stress_paper_cpu/runs"
CONFIGS = ("N256_rho1_v0.75", "N256_rho1_v1.5", "N256_rho1_v2.25", "N256_rho1_v3")


def maps(folder, method, config):
    f = f"{folder}/{method}__{config}.json"
    return json.load(open(f))["maps"] if os.path.exists(f) else None


def show(name, hi, lo):
    assert [m["seed"] for m in hi] == [m["seed"] for m in lo], name
    for k in ("sr", "arrival"):
        d = 100 * np.array([a[k] - b[k] for a, b in zip(hi, lo)])
        print(f"  {name:40s} {k:8s} " + " ".join(f"{x:+6.1f}" for x in d)
              + f"   mean {d.mean():+6.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f}")


for c in CONFIGS:
    gpu = maps(GPU, "panodp", c)
    print(c + "\n  panodp default (H100), SR per map (%): " + " / ".join(f"{100 * x['sr']:.1f}" for x in gpu)
          + f"; mean {100 * np.mean([x['sr'] for x in gpu]):.1f}, arrival {100 * np.mean([x['arrival'] for x in gpu]):.1f}")
    for name, other in (("panodp default (H100) - dpd default (CPU)", maps(CPU, "dpd", c)),
                        ("panodp default (H100) - panodp reduced (CPU)", maps(OLD, "panodp", c)),
                        ("panodp default: H100 - CPU", maps(CPU, "panodp", c))):
        if other:
            show(name, gpu, other)
