"""Physics sub-steps against accuracy: the same commanded accelerations flown with 1 / 2 / 4 `mjx.step` sub-steps
per control step, each compared with a fine reference (16 sub-steps).

Every run starts from hover with the same per-drone lag, drag, wind and noise; commands are a smooth random
acceleration sequence (an AR(1) process, std ACC_STD_MPS2, clipped by the dynamics) as a policy would give. The
error after T control steps (position, velocity) is what a training rollout of that length accumulates.

    python bench/bench_substeps.py [--drones 64 --horizon 165 --substeps 1,2,4 --ref 16] [--json out.json]

A --substeps entry may carry physics options after a colon, '+'-joined: `explicit` (DynamicsConfig
implicit_damping false: no eulerdamp factorisation), `sparse` / `dense` (DynamicsConfig jacobian), e.g.
`--substeps 4,4:explicit,2:explicit,4:sparse`. The reference is always dense (auto), implicit damping.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from panodp_mjx.sim import dynamics, train_worlds
from panodp_mjx.config import DynamicsConfig
from panodp_mjx.provenance import device_kind, today

ACC_STD_MPS2 = 3.0  # std of the commanded acceleration (m/s^2)
ACC_CORR = 0.9  # AR(1) coefficient of the command sequence per control step
WIND_STD_MPS = 1.0
NOISE_STD_MPS2 = 0.2


def commands(rng, t: int, n: int) -> np.ndarray:
    a = np.zeros((t, n, 3), np.float32)
    e = rng.normal(0, ACC_STD_MPS2 * np.sqrt(1 - ACC_CORR ** 2), (t, n, 3))
    for k in range(1, t):
        a[k] = ACC_CORR * a[k - 1] + e[k]
    return a


def fly(dyn: DynamicsConfig, n: int, acc, wind, noise, lag, drag) -> tuple[np.ndarray, np.ndarray]:
    """(T, n, 3) positions and velocities after each control step."""
    world = train_worlds.train_template(n_drones=n, max_obstacles=0, dyn=dyn)
    info = world.info
    p = dynamics.DroneParams(lag_rate=jnp.asarray(lag), drag=jnp.asarray(drag), v_max=jnp.ones((n,)))
    mx = dynamics.apply_params(mjx.put_model(world.model), info, p)
    d0 = dynamics.init_data(mx, info, dyn)

    @jax.jit
    def run(d, acc, noise):
        def body(d, xs):
            a, nz = xs
            d = dynamics.control_step(mx, d, info, dyn, a, wind, nz, p.drag)
            return d, dynamics.pos_vel(mx, d, info)
        return jax.lax.scan(body, d, (acc, noise))[1]

    pos, vel = run(d0, jnp.asarray(acc), jnp.asarray(noise))
    start = np.asarray(dynamics.pos_vel(mx, d0, info)[0])
    return np.asarray(pos) - start, np.asarray(vel)


OPTIONS = {"explicit": {"implicit_damping": False}, "sparse": {"jacobian": "sparse"}, "dense": {"jacobian": "dense"}}


def variant(text: str) -> tuple[int, dict, str]:
    """'4' or '4:explicit+sparse' -> (sub-steps, DynamicsConfig overrides, label)."""
    steps, _, opts = text.partition(":")
    over = {}
    for o in filter(None, opts.split("+")):
        if o not in OPTIONS:
            raise argparse.ArgumentTypeError(f"--substeps: unknown option {o!r} in {text!r}; options: "
                                             + ", ".join(OPTIONS))
        over.update(OPTIONS[o])
    return int(steps), over, text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--drones", type=int, default=64)
    p.add_argument("--horizon", type=int, default=165)
    p.add_argument("--substeps", type=lambda s: [variant(v) for v in s.split(",") if v], default="1,2,4")
    p.add_argument("--ref", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    base = DynamicsConfig()
    rng = np.random.default_rng(a.seed)
    n = a.drones
    acc = commands(rng, a.horizon, n)
    wind = rng.normal(0, WIND_STD_MPS, (n, 3)).astype(np.float32)
    noise = rng.normal(0, NOISE_STD_MPS2, (a.horizon, n, 3)).astype(np.float32)
    lag = rng.uniform(*base.lag_rate, n).astype(np.float32)
    drag = rng.uniform(*base.drag, n).astype(np.float32)
    ref_p, ref_v = fly(dataclasses.replace(base, n_substeps=a.ref), n, acc, wind, noise, lag, drag)
    rows = []
    print(f"{a.drones} drones, T = {a.horizon} control steps ({a.horizon * base.ctrl_dt:.1f} s), reference "
          f"{a.ref} sub-steps; path length mean {np.linalg.norm(np.diff(ref_p, axis=0), axis=-1).sum(0).mean():.1f} m")
    for s, over, label in a.substeps:
        pos, vel = fly(dataclasses.replace(base, n_substeps=s, **over), n, acc, wind, noise, lag, drag)
        ep = np.linalg.norm(pos - ref_p, axis=-1)
        ev = np.linalg.norm(vel - ref_v, axis=-1)
        row = dict(substeps=s, variant=label, sim_dt_s=base.ctrl_dt / s, pos_err_final_mean_m=float(ep[-1].mean()),
                   pos_err_max_m=float(ep.max()), vel_err_mean_mps=float(ev.mean()), vel_err_max_mps=float(ev.max()),
                   **over)
        rows.append(row)
        print(f"  {label} (dt {1e3 * row['sim_dt_s']:.1f} ms): position error at T mean "
              f"{row['pos_err_final_mean_m']:.4f} m, max over the run {row['pos_err_max_m']:.4f} m; velocity "
              f"error mean {row['vel_err_mean_mps']:.4f} m/s, max {row['vel_err_max_mps']:.4f} m/s")
    # for scale: the same commands with the thrust lag rate 10 % higher (its randomisation has std 10 %), 4 sub-steps
    four = dataclasses.replace(base, n_substeps=4)
    pos_lag, _ = fly(four, n, acc, wind, noise, 1.1 * lag, drag)
    pos_4, _ = fly(four, n, acc, wind, noise, lag, drag)
    e_lag = np.linalg.norm(pos_lag - pos_4, axis=-1)
    spread = dict(pos_err_final_mean_m=float(e_lag[-1].mean()), pos_err_max_m=float(e_lag.max()))
    print(f"  for scale, lag rate +10 % (4 sub-steps): position difference at T mean "
          f"{spread['pos_err_final_mean_m']:.3f} m, max {spread['pos_err_max_m']:.3f} m")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(dict(rows=rows, lag_plus_10pct=spread, drones=n, horizon=a.horizon, ref_substeps=a.ref, device=device_kind(),
                           date=today()), f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
