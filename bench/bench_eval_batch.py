"""Evaluation throughput: the maps of one configuration one by one vs as one vmapped batch (panodp_mjx.studies.episode).

    python bench/bench_eval_batch.py --controller panodp --agents 64 --maps 3 --episode-s 8.5 --repeats 2

Runs `evaluate` alternately with batch_maps=False / True on the same maps, sharing one RolloutCache (so repeats after
the first are compile-free), and prints map-steps per second of each run. The metrics of both are identical
(tests/test_episode_cache.py); only the speed differs.
"""

from __future__ import annotations

import argparse
import json
import time

import jax

from panodp_mjx.studies import episode
from panodp_mjx.config import EvalConfig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controller", default="panodp")
    p.add_argument("--agents", type=int, default=64)
    p.add_argument("--maps", type=int, default=3)
    p.add_argument("--episode-s", type=float, default=8.5)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    ev, cache, rows = EvalConfig(episode_s=a.episode_s), episode.RolloutCache(), []
    for rep in range(a.repeats):
        for batched in (False, True):
            t0 = time.perf_counter()
            r = episode.evaluate(a.controller, n_agents=a.agents, density=1.0, maps=a.maps, ev=ev, progress=False,
                                 batch_maps=batched, cache=cache)
            dt = time.perf_counter() - t0
            steps = sum(m["steps"] for m in r["maps"])
            rows.append({"repeat": rep, "batched": batched, "wall_s": dt, "map_steps": steps,
                         "map_steps_per_s": steps / dt, "includes_compile": rep == 0})
            print(f"repeat {rep} batched={batched}: {dt:.1f} s, {steps} map-steps, {steps / dt:.1f} map-steps/s"
                  + (" (incl. compile)" if rep == 0 else ""), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": jax.devices()[0].device_kind, "args": vars(a), "rows": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
