"""Stress cell N256_rho1_v0.75 (protocol paper), the default PanoDP: how far one map's SR moves when the policy's
weights move by a TF32-sized amount or by one float32 step (perturb.py), or when the CPU runs it on two threads
instead of one, beside the unperturbed one-core CPU run and the H100 run of the same maps (docs/RESULTS.md, "How far
one map moves"). Run from the repository root:
    .venv/bin/python eval/results/stress_v075_perturb/table.py
Prints a Markdown table (SR % / drones with a violation / MFCT s, per scene seed) and the spread of each map over the
CPU runs."""
import glob, json, os, numpy as np
R = "eval/results"
CELL = "panodp__N256_rho1_v0.75.json"
RUNS = [("default, CPU, one core", f"{R}/stress_paper5k_cpu/runs/{CELL}"),
        ("default, CPU, two threads", f"{R}/stress_v075_perturb/runs/default_2threads.json"),
        ("default, one NVIDIA H100", f"{R}/stress_paper5k_gpu/runs/{CELL}")]
LABEL = {"tf32_weights": "weights rounded to TF32, CPU", "tf32_noise": "TF32-sized noise, seed {}, CPU",
         "ulp_noise": "one float32 step, seed {}, CPU"}
for f in sorted(glob.glob(f"{R}/stress_v075_perturb/runs/*.json")):
    name = os.path.basename(f)[:-5]
    stem = name.rstrip("0123456789")
    if stem in LABEL:
        RUNS.append((LABEL[stem].format(name[len(stem):]), f))

runs = [(label, {m["seed"]: m for m in json.load(open(f))["maps"]}) for label, f in RUNS if os.path.exists(f)]
seeds = sorted({s for _, ms in runs for s in ms})
print("| weights, device | " + " | ".join(f"map {s}: SR % / violated / MFCT s" for s in seeds) + " |")
print("| --- |" + " ---: |" * len(seeds))
for label, ms in runs:
    cells = [f"{100 * ms[s]['sr']:.1f} / {ms[s]['n_collided']:.0f} / {ms[s]['mfct']:.1f}" if s in ms else "–"
             for s in seeds]
    print(f"| {label} | " + " | ".join(cells) + " |")
for s in seeds:
    # the two-thread run repeats the one-core run (a check that the CPU repeats itself), so it is not counted again
    cpu = [100 * ms[s]["sr"] for label, ms in runs if "CPU" in label and "two threads" not in label and s in ms]
    gpu = [100 * ms[s]["sr"] for label, ms in runs if "H100" in label and s in ms]
    if len(cpu) >= 3:
        print(f"\nmap {s}: {len(cpu)} CPU runs SR {min(cpu):.1f}-{max(cpu):.1f} %, mean {np.mean(cpu):.1f}, "
              f"sample std {np.std(cpu, ddof=1):.1f}; H100 {', '.join(f'{g:.1f}' for g in gpu)} "
              f"({(np.array(cpu) <= gpu[0]).sum()} of the CPU runs at or below it)")
