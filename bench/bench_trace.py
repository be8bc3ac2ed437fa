"""Trace time of one `mjx.step` / `mjx.kinematics` of a circle-swap world of N drones, with and without the
qpos-table cache of panodp_mjx/sim/mjx_trace.py (each setting in a fresh process; CPU is enough: tracing is Python).

    python bench/bench_trace.py --agents 128,512,4096 [--without 128,512]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

_CHILD = """
import json, sys, time
import jax
from mujoco import mjx
from mujoco.mjx._src import scan
import panodp_mjx.sim.dynamics  # installs the cache
if sys.argv[2] == "0":  # undo it: the functions MJX ships
    scan._q_jointid, scan._q_bodyid = scan._q_jointid.__wrapped__, scan._q_bodyid.__wrapped__
from panodp_mjx.sim import scene
from panodp_mjx.config import SceneConfig
w = scene.circle_swap(SceneConfig(n_agents=int(sys.argv[1]), density=1.0, seed=0))
mx = mjx.put_model(w.model); d = mjx.make_data(mx)
t = time.perf_counter(); jax.jit(mjx.step).lower(mx, d); step = time.perf_counter() - t
t = time.perf_counter(); jax.jit(mjx.kinematics).lower(mx, d); kin = time.perf_counter() - t
print(json.dumps({"agents": int(sys.argv[1]), "cached": sys.argv[2] == "1", "nbody": int(w.model.nbody),
                  "nu": int(w.model.nu), "step_trace_s": step, "kinematics_trace_s": kin}))
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", default="128,512,4096")
    p.add_argument("--without", default="128,512", help="sizes also traced without the cache")
    p.add_argument("--timeout", type=float, default=900.0)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    jobs = [(int(n), "1") for n in a.agents.split(",") if n] + [(int(n), "0") for n in a.without.split(",") if n]
    rows = []
    for n, cached in jobs:
        t = time.perf_counter()
        try:
            out = subprocess.run([sys.executable, "-c", _CHILD, str(n), cached], capture_output=True, text=True,
                                 timeout=a.timeout)
            row = json.loads(out.stdout.strip().splitlines()[-1])
        except subprocess.TimeoutExpired:
            row = {"agents": n, "cached": cached == "1", "step_trace_s": None, "timeout_s": a.timeout}
        row["wall_s"] = time.perf_counter() - t
        rows.append(row)
        print(json.dumps(row), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"date": time.strftime("%Y-%m-%d"), "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
