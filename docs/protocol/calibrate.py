"""Calibrates the `paper` protocol on development maps (scene seeds >= 100 only; never 0, 1, 2).

    JAX_PLATFORMS=cpu nice -n 10 .venv/bin/python docs/protocol/calibrate.py --seeds 100,101 \
        --clear 0.5 --margin 0.2 [--area 20] [--methods apf,dwa] [--agents 64] [--json OUT]

Runs the fixed-speed planners (APF-CPP, DWA: laws unchanged) under the `paper` protocol with the given overrides
and prints SR / CR / MFCT / success-with-arrival beside the paper's panel (a) cells.
The calibration of 2026-12-16 ran the settings now called `apf_tuned` / `dwa_tuned` (before the baselines were
frozen); `--methods apf_tuned,dwa_tuned` repeats it, the default `apf,dwa` runs the frozen planners.
"""
import argparse
import dataclasses
import json
import sys
import time



def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", default="100,101")
    p.add_argument("--clear", type=float, default=None)
    p.add_argument("--margin", type=float, default=None)
    p.add_argument("--area", type=float, default=None)
    p.add_argument("--methods", default="apf,dwa")
    p.add_argument("--agents", type=int, default=64)
    p.add_argument("--protocol", default="paper")
    p.add_argument("--allow-reported", action="store_true", help="allow seeds 0-2 (the final report only)")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    from panodp_mjx.studies import episode
    from panodp_mjx.studies.paper_table import PAPER_STRESS
    from panodp_mjx.studies.protocol import get_protocol
    seeds = [int(s) for s in a.seeds.split(",")]
    if not a.allow_reported and any(s < 100 for s in seeds):
        sys.exit("calibrate: development seeds are >= 100 (0, 1, 2 are the reported maps)")
    proto = get_protocol(a.protocol)
    over = {k: v for k, v in (("clear_radius_m", a.clear), ("margin_m", a.margin), ("density_area_m2", a.area))
            if v is not None}
    proto = dataclasses.replace(proto, **over)
    out = {"protocol": proto.as_dict(), "seeds": seeds, "agents": a.agents, "rows": {}}
    cache = episode.RolloutCache()
    for m in a.methods.split(","):
        t0 = time.perf_counter()
        rows = []
        for s in seeds:
            r = episode.evaluate(m, n_agents=a.agents, maps=1, seed=s, ev=proto.eval_config(),
                                 scene_overrides=proto.scene_overrides(), progress=False, cache=cache)
            rows.append(r["maps"][0])
        mean = {k: sum(r[k] for r in rows) / len(rows) for k in ("sr", "cr", "mfct", "arrival", "arrival_safe")}
        ref = PAPER_STRESS.get(f"N{a.agents}_rho1_vrand", {}).get(m.removesuffix("_tuned"))
        refs = f"  paper SR {ref[0]:.1f} CR {ref[1]:.2f} MFCT {ref[2]:.1f}" if ref else ""
        print(f"{m:5} N={a.agents} {over}: SR {100 * mean['sr']:5.1f} CR {mean['cr']:.2f} MFCT {mean['mfct']:5.1f} "
              f"arr+safe {100 * mean['arrival_safe']:5.1f} ep {rows[0]['episode_s']:.1f}s "
              f"({time.perf_counter() - t0:.0f} s wall){refs}", flush=True)
        out["rows"][m] = {"maps": rows, "mean": mean}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
