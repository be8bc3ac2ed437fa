"""One training iteration at a given batch / horizon: time, compile time and peak device memory.

    python bench/bench_train.py --batch 1024 --horizon 165 --iters 3 [--backend auto|jax|kernel] [--substeps S]
        [--set KEY=VALUE ...] [--trace DIR [--hlo-dump DUMP]]

--trace saves a profiler trace of one more iteration and sums its device time by named scope (training.py); with
the optimized HLO that XLA wrote to DUMP (run with XLA_FLAGS="--xla_dump_to=DUMP --xla_dump_hlo_as_text
--xla_dump_hlo_module_re=train_step") every kernel is attributed through its HLO op_name (bench/profile_scopes.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax

from panodp_mjx import jsonio
from panodp_mjx.learn import training
from panodp_mjx.sim import sensing
from panodp_mjx.config import SENSOR_BACKENDS, merge_overrides, parse_overrides
from panodp_mjx.learn import trainer


# named scopes of training.py / env.py (innermost wins: observe holds sensing and stitch)
PARTS = ("sensing", "stitch", "observe", "policy", "physics", "clearance", "losses", "optimizer")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", default="panodp")
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--horizon", type=int, default=165)
    p.add_argument("--iters", type=int, default=3)
    p.add_argument("--backend", choices=SENSOR_BACKENDS, default=None, help="sensor backend (default: the config's)")
    p.add_argument("--substeps", type=int, default=None, help="physics sub-steps per control step (default: config)")
    p.add_argument("--trace", default=None, help="save a jax.profiler trace of one timed iteration under DIR")
    p.add_argument("--hlo-dump", default=None, help="XLA's optimized-HLO dump folder, to attribute the trace")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    over = merge_overrides(parse_overrides(a.set), {"batch_drones": a.batch, "horizon": a.horizon})
    tc = trainer.load_config(a.config, over)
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
        import profile_scopes  # same folder (python bench/...)
        with jax.profiler.trace(a.trace, create_perfetto_trace=True):
            ts, log = tr.step(ts)
            jax.block_until_ready(log)
        parts = profile_scopes.scope_times(a.trace, a.hlo_dump, PARTS)
        print(profile_scopes.format_table(parts))
        print(f"events {parts['events']}, unmapped {parts['unmapped_events']}, lines {parts['trace_lines']}")
        print("largest unattributed ops (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in parts["other_top_ms"].items()))
    times.sort()
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use", float("nan")) / 2**30
    dev = jax.devices()[0].device_kind
    res = {"device": dev, "config": a.config, "batch": a.batch, "horizon": a.horizon, "first_iter_s": first,
           "backend": sensing.resolve_backend(tc.sensor), "n_substeps": tc.dyn.n_substeps, "remat": tc.remat,
           "overrides": a.set, "xla_flags": os.environ.get("XLA_FLAGS", ""),
           "iter_s_median": times[len(times) // 2], "iter_s_all": times, "peak_gib": peak,
           "loss": float(log["loss"]), "date": time.strftime("%Y-%m-%d"), "trace": parts}
    print(f"device={dev} config={a.config} backend={res['backend']} substeps={tc.dyn.n_substeps} remat={tc.remat} "
          f"B={a.batch} T={a.horizon}: first (compile+run) {first:.1f} s, "
          f"iteration {res['iter_s_median']:.3f} s (median of {a.iters}), peak memory {peak:.2f} GiB, "
          f"loss {res['loss']:.3f}")
    if a.json:
        jsonio.write_json(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
