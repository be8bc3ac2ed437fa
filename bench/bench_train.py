"""One training iteration at a given batch / horizon: time, compile time and peak device memory.

    python bench/bench_train.py --batch 1024 --horizon 165 --iters 3 [--backend auto|jax|kernel] [--substeps S]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jax

from panodp_mjx import jsonio, sensing, training
from panodp_mjx.config import SENSOR_BACKENDS
from panodp_mjx.learn import trainer


PARTS = ("sensing", "stitch", "policy", "physics", "clearance", "losses", "optimizer")  # named scopes (training.py)


def trace_parts(trace_dir: str) -> dict:
    """Device time (ms) per named scope of the profiler trace under trace_dir; backward passes count with their
    forward scope (their op names carry it, e.g. transpose(jvp(physics))); the rest is "other"."""
    import collections
    from bench_sensing_parts import trace_events  # same folder (python bench/...)
    total, other = collections.Counter(), collections.Counter()
    for e in trace_events(trace_dir):
        text = f"{e.get('name', '')} {json.dumps(e.get('args', {}))}"
        part = next((p for p in PARTS if p in text), None)
        if part is None and "panodp_depth" in text:
            part = "sensing"
        total[part or "other"] += e["dur"] / 1e3
        if part is None:
            other[str(e.get("name", "?"))[:80]] += e["dur"] / 1e3
    return {"parts_ms": dict(total), "other_top_ms": dict(other.most_common(12))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", default="panodp")
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--horizon", type=int, default=165)
    p.add_argument("--iters", type=int, default=3)
    p.add_argument("--backend", choices=SENSOR_BACKENDS, default=None, help="sensor backend (default: the config's)")
    p.add_argument("--substeps", type=int, default=None, help="physics sub-steps per control step (default: config)")
    p.add_argument("--trace", default=None, help="save a jax.profiler trace of one timed iteration under DIR")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    tc = trainer.load_config(a.config, {"batch_drones": a.batch, "horizon": a.horizon})
    if a.backend:
        tc = dataclasses.replace(tc, sensor=dataclasses.replace(tc.sensor, backend=a.backend))
    if a.substeps:
        tc = dataclasses.replace(tc, dyn=dataclasses.replace(tc.dyn, n_substeps=a.substeps))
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
    parts = None
    if a.trace:
        with jax.profiler.trace(a.trace):
            ts, log = tr.step(ts)
            jax.block_until_ready(log)
        parts = trace_parts(a.trace)
        print("trace parts (ms, device time, all streams): "
              + ", ".join(f"{k} {v:.1f}" for k, v in sorted(parts["parts_ms"].items(), key=lambda kv: -kv[1])))
        print("largest unscoped ops (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in parts["other_top_ms"].items()))
    times.sort()
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use", float("nan")) / 2**30
    dev = jax.devices()[0].device_kind
    res = {"device": dev, "config": a.config, "batch": a.batch, "horizon": a.horizon, "first_iter_s": first,
           "backend": sensing.resolve_backend(tc.sensor), "n_substeps": tc.dyn.n_substeps,
           "iter_s_median": times[len(times) // 2], "iter_s_all": times, "peak_gib": peak,
           "loss": float(log["loss"]), "date": time.strftime("%Y-%m-%d"), "trace": parts}
    print(f"device={dev} config={a.config} backend={res['backend']} substeps={tc.dyn.n_substeps} "
          f"B={a.batch} T={a.horizon}: first (compile+run) {first:.1f} s, "
          f"iteration {res['iter_s_median']:.3f} s (median of {a.iters}), peak memory {peak:.2f} GiB, "
          f"loss {res['loss']:.3f}")
    if a.json:
        jsonio.write_json(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
