"""Single-camera failure study and head-on veer direction (paper Sec. IV "Robustness to Single-Camera Failure").

    panodp bench occlusion [--quick] [--out DIR] [--methods panodp] [--seeds S] [--drones N] [--horizon T] ...
    panodp bench occlusion [--config FILE.yaml] [--set seeds=3 --set drones=64 ...]   (OcclusionConfig)

Scene (our choice; the paper only says "10 seeds x 1024 drones, T = 165", "obstacles uniformly sampled across the
arena" and "eight start-goal pairs mirror-symmetric about the longitudinal axis"): the **training-world distribution
with full groups** — `train_worlds.sample_train_worlds` on an 8-slot template with train_group_size = (8, 8), i.e.
1024 drones = 128 worlds of 8 drones, swap pattern U{0..7}, side distance D ~ U(10, 20) m, 48 sphere slots at rho ~
U(0.5, 2.5) uniform in the D x D square, scene rotation psi ~ U(-0.75, 0.75) rad, one group speed v ~ U(0.75, 3.25)
m/s per world. Each world is then mirrored (y -> -y) with probability 1/2: all patterns but interleave are
mirror-symmetric already (shuffle in distribution), obstacles are uniform and psi is symmetric, so with the
mirroring the *distribution* of scenes is exactly left-right symmetric and a left/right difference in the results
cannot come from the scenes. Seed s draws the layouts from PRNGKey(s) (mirroring from fold_in(., 1)) and the episode
noise from PRNGKey(10000 + s), identical for every condition.

Modes:
* multi: the 8 drones of a world fly together (inter-drone encounters);
* single: every drone of the same layouts flies alone in its world (same start, goal, obstacles, speed; no other
  drone), so only obstacle avoidance is left.

Conditions: no camera failed, then each camera k of SensorConfig.cam_yaws_deg failed in turn (0, 90, 180, 270 deg =
front, left, back, right): its depth image is replaced by 100 m before stitching (env.Env failed_cams). SR is
collision-free drones / drones over T steps (eval env: margin 0, colliding drones freeze), mean ± 1 std over seeds.

Veer measure (multi mode; `head_on_encounters`): for every pair of drones in a world, the encounter starts at the
first step both are flying, faster than `min_speed` (horizontal) and closer than `detect_m` = 8 m (horizontal).
It is *head-on* if there their headings are within `head_on_deg` of opposite, they are closing, and the straight-line prediction
would bring them within `max_pred_miss_m` laterally. Reference direction u = (v̂_i - v̂_j)/|v̂_i - v̂_j| (i's travel
direction). The pair is *abreast* at the first later step where the along-track offset u·(p_j - p_i) reaches 0 while
both are still flying; the signed lateral offset there, s = (u × (p_j - p_i))_z, is > 0 when j is on i's left,
i.e. both kept right ("right-hand traffic"), < 0 for a left-hand pass. Pairs separated more vertically than
laterally at that moment count as "vertical"; pairs never abreast (collision, stall, episode end) as "unresolved".
We report right / left fractions of the lateral passes with a Wilson 95 % interval and an exact two-sided binomial
p-value against 50 %, the mean veer s - s_pred (s_pred: the straight-line signed miss at the encounter start), and
how many of the lateral passes the straight-line prediction already put on the right / left (n_pred_right / left).
Passes in one world share its layout, so they are not independent trials: the world-level statistics treat the
world as the unit, a cluster-bootstrap 95 % interval of the right fraction (worlds resampled with replacement) and
a sign test over worlds (worlds with more right- than left-hand passes against the reverse, ties left out).

Output in DIR (default eval/results/occlusion[_quick]): runs/<method>__<mode>__<condition>.json (per-seed SR,
arrival, veer counts; skipped when present, so the study resumes), occlusion.json (summary), occlusion.md, and
occlusion.png (SR ± 1 std per condition, multi vs single; one panel per method).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from typing import Callable, Sequence, Tuple

import numpy as np

from panodp_mjx.config import DynamicsConfig, EvalConfig, SceneConfig, _check
from panodp_mjx.studies.stress import (DEFAULT_OUT, check_method_names, check_study_options, checkpoint_kwargs,
                                      out_dir_for)

DEFAULT_METHODS = ("panodp",)
YAW_NAMES = {0: "front", 90: "left", 180: "back", 270: "right"}
MODES = ("multi", "single")


@dataclasses.dataclass(frozen=True)
class OcclusionSize:
    """Size of the study. n_drones per seed = worlds x drones_per_world; horizon T control steps (15 Hz)."""

    n_drones: int = 1024
    drones_per_world: int = 8
    horizon: int = 165
    seeds: int = 10
    first_seed: int = 0
    max_obstacles: int = 48
    world_batch: int = 128  # worlds per jitted call (bounded memory); multi mode: 128 x 8 drones
    scene: SceneConfig = SceneConfig(layout="train", train_group_size=(8, 8))
    dyn: DynamicsConfig = DynamicsConfig()
    ev: EvalConfig = EvalConfig()

    @property
    def n_worlds(self) -> int:
        return max(1, self.n_drones // self.drones_per_world)


QUICK_SIZE = OcclusionSize(n_drones=16, horizon=45, seeds=2, world_batch=2)


@dataclasses.dataclass(frozen=True)
class OcclusionConfig:
    """Options of `panodp bench occlusion` (`--config FILE.yaml`, `--set key=value` and the flags of the same names).

    Attributes:
      quick: the CPU smoke size (QUICK_SIZE) for every count left null.
      out: results folder; the default eval/results gets the subfolder occlusion[_quick] (stress.out_dir_for).
      methods: controller names (null: DEFAULT_METHODS).
      seeds: number of seeds (null: 10; quick 2). drones: drones per seed (null: 1024; quick 16).
      horizon: control steps T (null: 165; quick 45). world_batch: worlds per jitted call (null: 128; quick 2).
      seed: first seed.
      modes: which of MODES to run (null: both; the paper's study is multi-drone only).
      panodp_checkpoint, dpd_checkpoint: policy folder of the learned method (null: the shipped policy).
      tables_only: only rewrite the summary, Markdown and plot from the folder's run files; nothing is computed.
      quiet: no progress bars.
    """

    quick: bool = False
    out: str = DEFAULT_OUT
    methods: Tuple[str, ...] | None = None
    seeds: int | None = None
    drones: int | None = None
    horizon: int | None = None
    world_batch: int | None = None
    seed: int = 0
    modes: Tuple[str, ...] | None = None
    panodp_checkpoint: str | None = None
    dpd_checkpoint: str | None = None
    tables_only: bool = False
    quiet: bool = False

    def __post_init__(self):
        c = "OcclusionConfig"
        check_study_options(self, c, ("seeds", "drones", "horizon", "world_batch"))
        check_method_names(self.methods, c)
        if self.modes is not None:
            _check(isinstance(self.modes, tuple) and len(self.modes) > 0 and len(set(self.modes)) == len(self.modes)
                   and all(m in MODES for m in self.modes), c, "modes",
                   f"must be a non-empty list of distinct modes from {', '.join(MODES)}, got {self.modes!r}")

    @property
    def method_names(self) -> tuple[str, ...]:
        return self.methods if self.methods is not None else DEFAULT_METHODS

    @property
    def out_dir(self) -> str:
        return out_dir_for(self.out, "occlusion", self.quick)

    @property
    def mode_names(self) -> tuple[str, ...]:
        return self.modes if self.modes is not None else MODES

    def size(self) -> OcclusionSize:
        """The study size: QUICK_SIZE or OcclusionSize() with the counts that are set."""
        over = {"seeds": self.seeds, "horizon": self.horizon, "world_batch": self.world_batch,
                "n_drones": self.drones, "first_seed": self.seed}
        return dataclasses.replace(QUICK_SIZE if self.quick else OcclusionSize(),
                                   **{k: v for k, v in over.items() if v is not None})


# ---------------------------------------------------------------------------------------------------------------
# Veer direction in head-on encounters (pure NumPy).


@dataclasses.dataclass(frozen=True)
class VeerConfig:
    detect_m: float = 8.0
    head_on_deg: float = 45.0
    min_speed: float = 0.3
    max_pred_miss_m: float = 1.5


def head_on_encounters(pos: np.ndarray, vel: np.ndarray, valid: np.ndarray, cfg: VeerConfig = VeerConfig()) -> dict:
    """Head-on encounters of one world's drones and the side they pass on (see the module docstring).

    Args:
      pos, vel: (T, N, 3) world-frame positions (m) and velocities (m/s) per control step.
      valid: (T, N) bool, drone is flying (active, not frozen, not arrived) at that step.
      cfg: detection thresholds.

    Returns:
      dict of arrays over the head-on encounters found: i, j (drone indices), t0 (start step), t_pass (abreast
      step, -1 if unresolved), s_pred (m, straight-line signed miss at t0), s (m, signed lateral offset when
      abreast; NaN if unresolved), dz (m, vertical offset when abreast), side ('right' | 'left' | 'vertical' |
      'unresolved').
    """
    pos, vel, valid = np.asarray(pos, float), np.asarray(vel, float), np.asarray(valid, bool)
    T, N = valid.shape
    speed = np.linalg.norm(vel[..., :2], axis=-1)
    cos_lim = -math.cos(math.radians(cfg.head_on_deg))
    out = {k: [] for k in ("i", "j", "t0", "t_pass", "s_pred", "s", "dz", "side")}
    for i in range(N):
        for j in range(i + 1, N):
            both = valid[:, i] & valid[:, j]
            if not both.any():
                continue
            r = pos[:, j] - pos[:, i]
            dist = np.linalg.norm(r[:, :2], axis=-1)
            moving = (speed[:, i] >= cfg.min_speed) & (speed[:, j] >= cfg.min_speed)
            near = np.nonzero(both & moving & (dist <= cfg.detect_m))[0]
            if near.size == 0:
                continue
            t0 = int(near[0])
            vi, vj = vel[t0, i, :2], vel[t0, j, :2]
            si, sj = speed[t0, i], speed[t0, j]
            ui, uj = vi / si, vj / sj
            if float(ui @ uj) > cos_lim:
                continue
            r0 = r[t0, :2]
            w = vj - vi
            if float(r0 @ w) >= 0:  # not closing
                continue
            u = (ui - uj) / np.linalg.norm(ui - uj)
            lat = lambda x: u[0] * x[..., 1] - u[1] * x[..., 0]  # (u x x)_z: > 0 = x on the left of u
            tc = -float(r0 @ w) / max(float(w @ w), 1e-9)
            s_pred = float(lat(r0 + w * tc))
            if abs(s_pred) > cfg.max_pred_miss_m:
                continue
            along = r[:, :2] @ u
            t_pass, s, dz, side = -1, float("nan"), float("nan"), "unresolved"
            if along[t0] > 0:
                for t in range(t0, T):
                    if not both[t]:
                        break
                    if along[t] <= 0:
                        t_pass = t
                        break
            if t_pass >= 0:
                # interpolate to along = 0 between t_pass - 1 and t_pass when possible
                a1, a0 = along[t_pass], along[max(t_pass - 1, t0)]
                f = a0 / (a0 - a1) if a0 > 0 and a0 != a1 else 1.0
                rp = r[max(t_pass - 1, t0)] + f * (r[t_pass] - r[max(t_pass - 1, t0)])
                s, dz = float(lat(rp[:2])), float(rp[2])
                side = "vertical" if abs(dz) > abs(s) else ("right" if s > 0 else "left")
            for k, v in (("i", i), ("j", j), ("t0", t0), ("t_pass", t_pass), ("s_pred", s_pred), ("s", s),
                         ("dz", dz), ("side", side)):
                out[k].append(v)
    return {k: np.asarray(v) for k, v in out.items()}


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return c - h, c + h


def binomial_two_sided_p(k: int, n: int) -> float:
    """Exact two-sided binomial test p-value of k successes in n trials against p = 1/2 (log space: any n)."""
    if n == 0:
        return float("nan")
    logp = [math.lgamma(n + 1) - math.lgamma(x + 1) - math.lgamma(n - x + 1) - n * math.log(2.0)
            for x in range(n + 1)]
    return float(min(1.0, sum(math.exp(lp) for lp in logp if lp <= logp[k] + 1e-9)))


def cluster_bootstrap_interval(right: np.ndarray, lateral: np.ndarray, n_boot: int = 4000,
                               seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of sum(right) / sum(lateral) when whole worlds are resampled with replacement.

    Passes within one world share its layout and policy state, so they are not independent trials; resampling
    worlds (the clusters) keeps that dependence. right, lateral: (W,) counts per world with lateral > 0."""
    W = len(lateral)
    if W == 0:
        return float("nan"), float("nan")
    idx = np.random.default_rng(seed).integers(0, W, size=(n_boot, W))
    frac = right[idx].sum(1) / lateral[idx].sum(1)  # every world has lateral > 0, so every resample does
    return float(np.quantile(frac, 0.025)), float(np.quantile(frac, 0.975))


def veer_summary(encounters: Sequence[dict]) -> dict:
    """Counts and right-hand statistics over a list of `head_on_encounters` results, one per world.

    Besides the pass-level statistics (Wilson interval, binomial test: passes treated as independent) it gives the
    world-level ones, which do not assume that: a cluster-bootstrap interval of the right fraction (worlds
    resampled) and a sign test over worlds (worlds with more right- than left-hand passes against the reverse, ties
    left out)."""
    sides = [np.asarray(e["side"], dtype=object) for e in encounters]
    side = np.concatenate(sides) if encounters else np.zeros(0)
    s = np.concatenate([np.asarray(e["s"], float) for e in encounters]) if encounters else np.zeros(0)
    s_pred = np.concatenate([np.asarray(e["s_pred"], float) for e in encounters]) if encounters else np.zeros(0)
    n = {k: int(np.sum(side == k)) for k in ("right", "left", "vertical", "unresolved")}
    lateral = n["right"] + n["left"]
    lo, hi = wilson_interval(n["right"], lateral)
    lat = np.isin(side, ["right", "left"])
    veer = s[lat] - s_pred[lat]
    r_w = np.array([int(np.sum(w == "right")) for w in sides], int)
    l_w = np.array([int(np.sum(w == "left")) for w in sides], int)
    has = (r_w + l_w) > 0
    w_right, w_left = int(np.sum(r_w > l_w)), int(np.sum(l_w > r_w))
    clo, chi = cluster_bootstrap_interval(r_w[has], (r_w + l_w)[has])
    return {"n_head_on": int(side.size), **{f"n_{k}": v for k, v in n.items()},
            "n_pred_right": int(np.sum(s_pred[lat] > 0)), "n_pred_left": int(np.sum(s_pred[lat] < 0)),
            "right_fraction": n["right"] / lateral if lateral else float("nan"),
            "right_ci95": [lo, hi], "p_value_vs_half": binomial_two_sided_p(n["right"], lateral),
            "n_worlds_lateral": int(np.sum(has)), "n_worlds_more_right": w_right, "n_worlds_more_left": w_left,
            "right_ci95_worlds": [clo, chi], "p_value_worlds": binomial_two_sided_p(w_right, w_right + w_left),
            "mean_lateral_m": float(np.mean(s[lat])) if lateral else float("nan"),
            "mean_veer_m": float(np.mean(veer)) if lateral else float("nan"),
            "veer_right_fraction": float(np.mean(veer > 0)) if lateral else float("nan")}


# ---------------------------------------------------------------------------------------------------------------
# Batched episodes on training-like worlds.


def camera_conditions(sensor) -> list[tuple[str, tuple[int, ...]]]:
    """[('none', ()), ('front', (0,)), ...] from the sensor's camera yaws; [('none', ())] without cameras."""
    conds = [("none", ())]
    if sensor is None:
        return conds
    for k, yaw in enumerate(sensor.cam_yaws_deg):
        conds.append((YAW_NAMES.get(int(round(yaw)) % 360, f"cam{k}_{yaw:g}deg"), (k,)))
    return conds


def mirror_y(tw, flip):
    """Reflects the worlds where `flip` (W,) is True about the world x axis (y -> -y of drones, goals, spheres)."""
    import jax.numpy as jnp
    sign = jnp.where(flip, -1.0, 1.0)
    ref = lambda p: p.at[..., 1].multiply(sign.reshape((-1,) + (1,) * (p.ndim - 2)).astype(p.dtype))
    return tw.replace(body_pos=ref(tw.body_pos), goal_w=ref(tw.goal_w), obstacle_pos=ref(tw.obstacle_pos),
                      yaw=jnp.where(flip, -tw.yaw, tw.yaw))


def sample_layouts(seed: int, cfg: OcclusionSize, template_info):
    """The W layouts of one seed: training worlds, each mirrored about the x axis with probability 1/2.

    The mirroring makes the scene distribution exactly left-right symmetric: the interleave pattern alone is not
    (side B is shifted by +gap/2), which would give 4 head-on pairs passing right-hand against 3 left-hand in
    straight-line prediction.
    """
    import jax
    from panodp_mjx.sim import train_worlds
    key = jax.random.PRNGKey(seed)
    tw = train_worlds.sample_train_worlds(key, template_info, cfg.n_worlds, cfg.scene, cfg.dyn.max_speed_mps)
    return mirror_y(tw, jax.random.bernoulli(jax.random.fold_in(key, 1), 0.5, (cfg.n_worlds,)))


def single_drone_layouts(tw):
    """Every active drone of W multi-drone layouts as its own 1-slot world (same obstacles and group speed)."""
    import jax.numpy as jnp
    from panodp_mjx.sim.train_worlds import TrainWorlds
    W, n = tw.active.shape
    keep = np.nonzero(np.asarray(tw.active).reshape(-1))[0]
    per_world = lambda x: jnp.repeat(x, n, axis=0)[keep]
    return TrainWorlds(body_pos=tw.body_pos.reshape(W * n, 1, 3)[keep], goal_w=tw.goal_w.reshape(W * n, 1, 3)[keep],
                       obstacle_pos=per_world(tw.obstacle_pos), obstacle_radius=per_world(tw.obstacle_radius),
                       obstacle_active=per_world(tw.obstacle_active), active=tw.active.reshape(W * n, 1)[keep],
                       yaw=per_world(tw.yaw), pattern=per_world(tw.pattern), max_speed=per_world(tw.max_speed),
                       side_distance=per_world(tw.side_distance))


def make_batch_runner(controller, template, cfg: OcclusionSize, failed_cams: tuple, record: bool):
    """A jitted f(base_mx, tws (B worlds), keys (B,)) -> per-world results (violated, arrived, active[, traj])."""
    import jax
    from panodp_mjx.sim import env as env_lib, train_worlds
    from panodp_mjx.studies.episode import controller_sensor, controller_views
    pano = getattr(controller, "pano", None)
    kw = {"pano": pano} if pano is not None else {}
    env = env_lib.Env.create(template, dyn=cfg.dyn, sensor=controller_sensor(controller), eval_cfg=cfg.ev,
                             failed_cams=failed_cams, views=controller_views(controller), **kw)
    rollout = env_lib.make_rollout(env, controller, cfg.horizon, record=record)

    def one(mx, tw, key):
        mx_w = train_worlds.apply_train_world(mx, template.info, tw)
        mx_e, state, carry, k_roll = env_lib.start_rollout(env, mx_w, controller, key, v_max=tw.max_speed,
                                                           goal_w=tw.goal_w, active=tw.active)
        state, _, out = rollout(mx_e, state, carry, k_roll)
        # flying = taking part (`active` never changes in an episode), not frozen, not arrived, after each step
        traj = (out.pos_w, out.vel_w, state.active & ~out.frozen & ~out.arrived) if record else None
        return state.acc.ever_violated, state.arrived, tw.active, traj

    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0)))


def run_condition(controller, mode: str, failed_cams: tuple, cfg: OcclusionSize, veer: VeerConfig = VeerConfig(),
                  progress: Callable[[], None] | None = None) -> dict:
    """SR / arrival per seed (and the veer summary in multi mode) of one mode x camera condition."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx
    from panodp_mjx.sim import train_worlds
    multi_t = train_worlds.train_template(n_drones=cfg.drones_per_world, max_obstacles=cfg.max_obstacles,
                                          dyn=cfg.dyn, drone_radius=cfg.scene.drone_radius_m)
    template = multi_t if mode == "multi" else train_worlds.train_template(
        n_drones=1, max_obstacles=cfg.max_obstacles, dyn=cfg.dyn, drone_radius=cfg.scene.drone_radius_m)
    record = mode == "multi"
    runner = make_batch_runner(controller, template, cfg, tuple(failed_cams), record)
    base_mx = mjx.put_model(template.model)
    per_seed, encounters, t0 = [], [], time.perf_counter()
    for s in range(cfg.first_seed, cfg.first_seed + cfg.seeds):
        t_seed = time.perf_counter()
        tw = sample_layouts(s, cfg, multi_t.info)
        if mode == "single":
            tw = single_drone_layouts(tw)
        W = tw.active.shape[0]
        keys = jax.random.split(jax.random.PRNGKey(10000 + s), W)
        B = min(cfg.world_batch, W)
        viol, arr, act = [], [], []
        for b0 in range(0, W, B):
            idx = np.arange(b0, b0 + B) % W  # the last batch wraps around (padding), dropped below
            take = min(B, W - b0)
            chunk = jax.tree_util.tree_map(lambda x: x[idx], tw)
            v, a, ac, traj = runner(base_mx, chunk, keys[idx])
            viol.append(np.asarray(v)[:take]); arr.append(np.asarray(a)[:take]); act.append(np.asarray(ac)[:take])
            if record:
                pos, vel, valid = (np.asarray(x)[:take] for x in traj)
                for w in range(take):
                    encounters.append(head_on_encounters(pos[w], vel[w], valid[w], veer))
            if progress:
                progress()
        viol, arr, act = np.concatenate(viol), np.concatenate(arr), np.concatenate(act)
        n_act = int(act.sum())
        per_seed.append({"seed": s, "n_drones": n_act, "sr": float(((~viol) & act).sum() / max(n_act, 1)),
                         "arrival": float((arr & act).sum() / max(n_act, 1)),
                         "wall_s": time.perf_counter() - t_seed})  # the first seed includes the JIT compile
    sr = [r["sr"] for r in per_seed]
    res = {"per_seed": per_seed, "sr_mean": float(np.mean(sr)), "sr_std": float(np.std(sr)),
           "arrival_mean": float(np.mean([r["arrival"] for r in per_seed])), "wall_s": time.perf_counter() - t0}
    if record:
        res["veer"] = veer_summary(encounters)
    return res


# ---------------------------------------------------------------------------------------------------------------
# Study driver, tables, plot.


def _signature(cfg: OcclusionSize, veer: VeerConfig, policy: str | None = None) -> dict:
    """What must match for a run file to count (`policy`: `jsonio.policy_digest` of a learned method's weights)."""
    sig = {"n_drones": cfg.n_drones, "drones_per_world": cfg.drones_per_world, "horizon": cfg.horizon,
           "seeds": cfg.seeds, "first_seed": cfg.first_seed, "max_obstacles": cfg.max_obstacles,
           "group_size": list(cfg.scene.train_group_size), "mirror": True, "veer": dataclasses.asdict(veer)}
    return {"policy": policy, **sig} if policy is not None else sig


def run_study(methods: Sequence[str], out_dir: str, cfg: OcclusionSize = OcclusionSize(),
              veer: VeerConfig = VeerConfig(), controllers: dict | None = None, controller_kwargs: dict | None = None,
              progress: bool = True, log: Callable[[str], None] = print, tables_only: bool = False,
              modes: Sequence[str] = MODES) -> dict:
    """Runs every method x mode x camera condition not yet on disk; writes the summary, Markdown and PNG.

    With tables_only=True nothing is computed: the summary, Markdown and PNG are rewritten from the run files
    present (conditions without one are left out), e.g. after parallel per-method processes.

    Args:
      methods: controller names (`panodp` for the paper's study; any controller works, one without cameras runs
        only the 'none' condition). Unavailable ones are skipped with the reason.
      controllers: optional {name: Controller object} used instead of `controllers.make(name)` (tests).
      controller_kwargs: {name: kwargs for controllers.make}.
      modes: which of MODES to run (with tables_only: which to tabulate).
    """
    from tqdm.auto import tqdm
    from panodp_mjx.studies.episode import controller_sensor
    from panodp_mjx.jsonio import policy_digest, read_json_or_none as _read_json, write_json as _write_json
    from panodp_mjx.provenance import device_kind, now, today, versions
    from panodp_mjx.controllers import make
    os.makedirs(os.path.join(out_dir, "runs"), exist_ok=True)
    sig = _signature(cfg, veer)
    ctrls, skipped = {}, {}
    for m in methods:
        try:
            ctrls[m] = (controllers or {}).get(m) or make(m, **((controller_kwargs or {}).get(m, {})))
        except Exception as e:
            skipped[m] = f"{type(e).__name__}: {e}"
            log(f"skipping {m}: {skipped[m]}")
    todo = []
    for m, c in ctrls.items():
        for mode in modes:
            for cond, cams in camera_conditions(controller_sensor(c)):
                todo.append((m, mode, cond, cams))
    B = lambda mode: math.ceil((cfg.n_worlds * (cfg.drones_per_world if mode == "single" else 1))
                               / min(cfg.world_batch, cfg.n_worlds * (cfg.drones_per_world if mode == "single" else 1)))
    total = sum(cfg.seeds * B(mode) for _, mode, _, _ in todo)
    bar = tqdm(total=total, desc="occlusion batches", unit="batch", disable=not progress)
    results = {}
    sigs = {m: _signature(cfg, veer, policy_digest(m, (controller_kwargs or {}).get(m))) for m in ctrls}
    for m, mode, cond, cams in todo:
        path = os.path.join(out_dir, "runs", f"{m}__{mode}__{cond}.json")
        old = _read_json(path)
        sig_m = sigs[m]
        if old is not None and old.get("signature") == sig_m:
            bar.update(cfg.seeds * B(mode))
        elif tables_only:
            continue
        else:
            bar.set_postfix_str(f"{m} {mode} {cond}")
            r = run_condition(ctrls[m], mode, cams, cfg, veer, progress=lambda: bar.update(1))
            old = {"method": m, "mode": mode, "condition": cond, "failed_cams": list(cams), "signature": sig_m, **r,
                   "device": device_kind(), "date": today(), "written": now(), "versions": versions()}
            _write_json(old, path)
            msg = f"{m} {mode:6s} {cond:6s}: SR {100 * r['sr_mean']:.1f} ± {100 * r['sr_std']:.1f} %"
            if "veer" in r:
                v = r["veer"]
                msg += f", head-on {v['n_head_on']} (right {v['n_right']}, left {v['n_left']})"
            bar.write(msg + f" ({r['wall_s']:.0f} s)")
        results.setdefault(m, {}).setdefault(mode, {})[cond] = old
    bar.close()
    summary = {"config": sig, "skipped": skipped, "results": results, "device": device_kind(), "date": today(),
               "versions": versions()}
    _write_json(summary, os.path.join(out_dir, "occlusion.json"))
    md = render_markdown(summary)
    with open(os.path.join(out_dir, "occlusion.md"), "w") as f:
        f.write(md)
    if results:
        plot(summary, os.path.join(out_dir, "occlusion.png"))
    log(f"wrote {out_dir}/occlusion.json, occlusion.md" + (", occlusion.png" if results else ""))
    return summary


def render_markdown(summary: dict) -> str:
    c = summary["config"]
    lines = [f"# Single-camera failure (device {summary['device']}, date {summary['date']})", "",
             f"{c['seeds']} seeds x {c['n_drones']} drones ({c['drones_per_world']} per world), T = {c['horizon']} "
             "steps (15 Hz), training-like swap worlds (panodp_mjx/studies/occlusion.py). SR = collision-free drones, "
             "mean ± 1 std over seeds; Δ = change from no failure (pp).", ""]
    for m, why in summary.get("skipped", {}).items():
        lines += [f"* `{m}` not run: {why}"]
    for m, modes in summary["results"].items():
        lines += ["", f"## {m}", "", "| mode | condition | SR (%) | Δ (pp) | arrival (%) | head-on | right | left | "
                  "vertical | unresolved | right fraction [95% CI] | p vs 50% | worlds R / L | 95% CI, worlds | p, worlds | "
                  "mean veer (m) | straight-line R / L |",
                  "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | --- | ---: | "
                  "---: | ---: |"]
        for mode, conds in modes.items():
            base = conds.get("none", {}).get("sr_mean")
            for cond, r in conds.items():
                d = f"{100 * (r['sr_mean'] - base):+.1f}" if base is not None and cond != "none" else ""
                row = [mode, cond, f"{100 * r['sr_mean']:.1f} ± {100 * r['sr_std']:.1f}", d,
                       f"{100 * r['arrival_mean']:.1f}"]
                v = r.get("veer")
                if v:
                    ci, lat = v["right_ci95"], v["n_right"] + v["n_left"]
                    fr = f"{v['right_fraction']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if lat else "–"
                    cw = v.get("right_ci95_worlds")  # absent in run files written before the world-level test
                    wr = v.get("n_worlds_more_right")
                    row += [str(v["n_head_on"]), str(v["n_right"]), str(v["n_left"]), str(v["n_vertical"]),
                            str(v["n_unresolved"]), fr,
                            f"{v['p_value_vs_half']:.3g}" if lat else "–",
                            f"{wr} / {v['n_worlds_more_left']}" if wr is not None else "–",
                            f"[{cw[0]:.2f}, {cw[1]:.2f}]" if cw is not None and lat else "–",
                            f"{v['p_value_worlds']:.3g}" if wr is not None and wr + v["n_worlds_more_left"] else "–",
                            f"{v['mean_veer_m']:+.2f}" if lat else "–",
                            f"{v.get('n_pred_right', '–')} / {v.get('n_pred_left', '–')}"]
                else:
                    row += ["–"] * 12
                lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def plot(summary: dict, path: str) -> str:
    """Top: SR ± 1 std per camera condition, multi vs single drone. Bottom (if any head-on pass was seen): fraction
    of lateral head-on passes that were right-hand, with the world-level (cluster-bootstrap) 95 % interval, or the
    Wilson interval for run files that lack it. One column per method."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = summary["results"]
    has_veer = any(r.get("veer", {}).get("n_right", 0) + r.get("veer", {}).get("n_left", 0)
                   for modes in res.values() for conds in modes.values() for r in conds.values())
    rows = 2 if has_veer else 1
    fig, axes = plt.subplots(rows, len(res), figsize=(5.5 * len(res), 3.6 * rows), squeeze=False)
    for col, (m, modes) in enumerate(res.items()):
        ax = axes[0, col]
        conds = list(next(iter(modes.values())).keys())
        x = np.arange(len(conds))
        width = 0.38
        for k, mode in enumerate(MODES):
            if mode not in modes:
                continue
            mean = [100 * modes[mode][c]["sr_mean"] if c in modes[mode] else np.nan for c in conds]
            std = [100 * modes[mode][c]["sr_std"] if c in modes[mode] else 0 for c in conds]
            ax.bar(x + (k - 0.5) * width, mean, width, yerr=std, capsize=3, label=f"{mode}-drone")
        labels = [f"{c} failed" if c != "none" else "none failed" for c in conds]
        ax.set_xticks(x, labels, rotation=20)
        ax.set_ylabel("SR (%)")
        ax.set_ylim(0, 105)
        ax.set_title(f"{m}: single-camera failure ({summary['config']['seeds']} seeds)")
        ax.legend(loc="lower left", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        if rows == 2:
            ax = axes[1, col]
            multi = modes.get("multi", {})
            fr, lo, hi, ns = [], [], [], []
            for c in conds:
                v = multi.get(c, {}).get("veer") or {}
                n = v.get("n_right", 0) + v.get("n_left", 0)
                ns.append(n)
                f = v.get("right_fraction", np.nan) if n else np.nan
                ci = v.get("right_ci95_worlds", v.get("right_ci95", [np.nan, np.nan])) if n else [np.nan, np.nan]
                fr.append(f); lo.append(f - ci[0] if n else 0); hi.append(ci[1] - f if n else 0)
            ax.bar(x, fr, 0.5, yerr=[lo, hi], capsize=3, color="tab:green")
            for xi, n, f in zip(x, ns, fr):
                ax.text(xi, (0 if np.isnan(f) else f) + 0.02, f"n={n}", ha="center", fontsize=8)
            ax.axhline(0.5, color="k", lw=0.8, ls="--")
            ax.set_xticks(x, labels, rotation=20)
            ax.set_ylim(0, 1.05)
            ax.set_ylabel("right-hand passes / lateral passes")
            ax.set_title(f"{m}: head-on pass side (multi-drone, 95% CI over worlds)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(cfg: OcclusionConfig) -> int:
    """`panodp bench occlusion`: the study of `cfg` (or, with cfg.tables_only, its summary from the run files)."""
    methods, size, out = list(cfg.method_names), cfg.size(), cfg.out_dir
    print(f"occlusion study: methods {', '.join(methods)}, modes {', '.join(cfg.mode_names)}, {size.seeds} seeds x "
          f"{size.n_worlds * size.drones_per_world} drones, T = {size.horizon}, out {out}")
    summary = run_study(methods, out, size, controller_kwargs=checkpoint_kwargs(cfg), progress=not cfg.quiet,
                        tables_only=cfg.tables_only, modes=cfg.mode_names)
    if not summary["results"]:
        print("occlusion study: nothing ran (no available method; see the messages above). A trained policy is "
              "expected at resources.shipped_policy_dir(variant) or via --panodp-checkpoint.")
    return 0
