"""One training iteration at a given batch / horizon: time, compile time and peak device memory.

    python bench/bench_train.py --batch 1024 --horizon 165 --iters 3
"""

from __future__ import annotations

import argparse
import json
import time

import jax

from panodp_mjx import training
from train import trainer


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", default="panodp")
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--horizon", type=int, default=165)
    p.add_argument("--iters", type=int, default=3)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    tc = trainer.load_config(a.config, {"batch_drones": a.batch, "horizon": a.horizon})
    tr = training.make_trainer(tc)
    ts = tr.init_state()
    t0 = time.perf_counter()
    ts, log = tr.step(ts)
    jax.block_until_ready(log)
    first = time.perf_counter() - t0
    times = []
    for _ in range(a.iters):
        t0 = time.perf_counter()
        ts, log = tr.step(ts)
        jax.block_until_ready(log)
        times.append(time.perf_counter() - t0)
    times.sort()
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use", float("nan")) / 2**30
    dev = jax.devices()[0].device_kind
    res = {"device": dev, "config": a.config, "batch": a.batch, "horizon": a.horizon, "first_iter_s": first,
           "iter_s_median": times[len(times) // 2], "iter_s_all": times, "peak_gib": peak,
           "loss": float(log["loss"]), "date": time.strftime("%Y-%m-%d")}
    print(f"device={dev} config={a.config} B={a.batch} T={a.horizon}: first (compile+run) {first:.1f} s, "
          f"iteration {res['iter_s_median']:.3f} s (median of {a.iters}), peak memory {peak:.2f} GiB, "
          f"loss {res['loss']:.3f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
