"""The episode behind a render: simulated with its trajectory recorded, saved to / loaded from an .npz, and replayed
as NumPy samples with the attitude of every drone (`Trajectory`).

The drones only have slide joints in the simulation, so `Trajectory.from_steps` replays the thrust from the
recorded commands through the nominal thrust lag (exactly `dynamics.control_step`'s filter with the mean lag rate)
unless the trajectory carries `thrust_w` itself, and R_wb = `observation.attitude(thrust, yaw)`.

Frames: world frame (z up), m, s, rad.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import jax.numpy as jnp
import mujoco
import numpy as np

from panodp_mjx.sim import observation
from panodp_mjx.config import DynamicsConfig, EvalConfig
from panodp_mjx.errors import RenderError
from panodp_mjx.sim.world import World, WorldInfo

STATE_FLYING, STATE_ARRIVED, STATE_COLLIDED = 0, 1, 2
# Colour (RGBA, 0-1) every view draws a drone of each state in: flying blue, arrived green, collided red.
STATE_RGBA = np.array([[0.2, 0.45, 0.9, 1.0], [0.15, 0.75, 0.3, 1.0], [0.85, 0.15, 0.15, 1.0]])


# ---------------------------------------------------------------------------------------------------------------
# Trajectory samples.


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Recorded episode as NumPy samples k = 0..T at t[k] = k ctrl_dt (k = 0: the initial hover).

    Attributes:
      t: (T+1,) s. pos_w: (T+1, N, 3) m. yaw: (T+1, N) rad. rot_wb: (T+1, N, 3, 3) body-to-world attitude.
      quat: (T+1, N, 4) the same attitude as (w, x, y, z).
      collided: (T+1, N) has collided (violated the margin) at or before k; frozen drones are collided drones.
      arrived: (T+1, N) has reached its goal.
    """

    t: np.ndarray
    pos_w: np.ndarray
    yaw: np.ndarray
    rot_wb: np.ndarray
    quat: np.ndarray
    collided: np.ndarray
    arrived: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_drones(self) -> int:
        return int(self.pos_w.shape[1])

    def state(self, k: int) -> np.ndarray:
        """(N,) STATE_* of every drone at sample k (collided wins over arrived)."""
        return np.where(self.collided[k], STATE_COLLIDED, np.where(self.arrived[k], STATE_ARRIVED, STATE_FLYING))

    def success_rate(self, k: int) -> float:
        """Live SR at sample k: fraction of drones that have not collided so far."""
        return 1.0 - float(np.mean(self.collided[k]))

    @classmethod
    def from_steps(cls, info: WorldInfo, steps: Any, dyn: DynamicsConfig = DynamicsConfig()) -> "Trajectory":
        """From a recorded `env.StepInfo` (NumPy, leading time axis T): prepends the initial state and computes
        attitudes (thrust from `steps.thrust_w` when recorded, else `replay_thrust` of `steps.accel_cmd_w`)."""
        pos = np.asarray(steps.pos_w, np.float64)
        n_steps, n = pos.shape[:2]
        start = np.asarray(info.start_w, np.float64)[None]
        delta = np.asarray(info.goal_w) - np.asarray(info.start_w)
        yaw0 = np.arctan2(delta[:, 1], delta[:, 0])[None]
        frozen = np.asarray(steps.frozen, bool)
        if getattr(steps, "thrust_w", None) is not None:
            thrust = np.asarray(steps.thrust_w, np.float64)
        else:
            thrust = replay_thrust(np.asarray(steps.accel_cmd_w, np.float64), frozen, dyn)
        hover = np.zeros((1, n, 3))
        hover[..., 2] = dyn.gravity_mps2
        thrust = np.concatenate([hover, thrust])
        yaw = np.concatenate([yaw0, np.asarray(steps.yaw, np.float64)])
        violated = np.logical_or.accumulate(np.asarray(steps.violation, bool), axis=0) | frozen
        zeros = np.zeros((1, n), bool)
        rot = np.asarray(observation.attitude(jnp.asarray(thrust), jnp.asarray(yaw)), np.float64)
        return cls(t=np.arange(n_steps + 1) * dyn.ctrl_dt, pos_w=np.concatenate([start, pos]), yaw=yaw, rot_wb=rot,
                   quat=rotation_to_quat(rot),
                   collided=np.concatenate([zeros, violated]),
                   arrived=np.concatenate([zeros, np.asarray(steps.arrived, bool)]))


def replay_thrust(accel_cmd_w: np.ndarray, frozen: np.ndarray, dyn: DynamicsConfig = DynamicsConfig()) -> np.ndarray:
    """Thrust acceleration (T, N, 3) after every control step, replayed from the commands (T, N, 3).

    act <- ctrl + (act - ctrl) exp(-k ctrl_dt), ctrl = clip_norm(a_cmd, max_accel) + g z (dynamics.control_step),
    with the nominal lag rate k = mean(dyn.lag_rate); frozen drones hold hover thrust (env.apply_action).
    """
    k_nom = 0.5 * (dyn.lag_rate[0] + dyn.lag_rate[1])
    decay = math.exp(-k_nom * dyn.ctrl_dt)
    g = np.array([0.0, 0.0, dyn.gravity_mps2])
    norm = np.linalg.norm(accel_cmd_w, axis=-1, keepdims=True)
    ctrl = accel_cmd_w * np.minimum(1.0, dyn.max_accel_mps2 / np.maximum(norm, 1e-9)) + g
    act = np.broadcast_to(g, accel_cmd_w.shape[1:]).copy()
    out = np.empty_like(accel_cmd_w)
    for s in range(accel_cmd_w.shape[0]):
        act = ctrl[s] + (act - ctrl[s]) * decay
        act = np.where(frozen[s][:, None], g, act)
        out[s] = act
    return out


def rotation_to_quat(rot: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) (w, x, y, z)."""
    flat = np.asarray(rot, np.float64).reshape(-1, 9)
    out = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        mujoco.mju_mat2Quat(out[i], m)
    return out.reshape(rot.shape[:-2] + (4,))


def mocap_positions(info: WorldInfo, t: float) -> np.ndarray:
    """(Nm, 3) positions of the moving obstacles at time t (s): centre + amp sin(2 pi f t + phase) (env.py)."""
    mo = info.mocap_motion
    return info.mocap_center + mo[:, :3] * np.sin(2 * np.pi * mo[:, 3] * t + mo[:, 4])[:, None]


# ---------------------------------------------------------------------------------------------------------------
# Simulate, save, load.


def simulate(world: World, controller, seed: int, dyn: DynamicsConfig, ev: EvalConfig, gust=None,
             progress: bool = True):
    """Runs the episode with panodp_mjx.studies.episode.run_episode(record=True), with the gust field if any."""
    from panodp_mjx.studies import episode
    return episode.run_episode(world, controller, seed=seed, dyn=dyn, ev=ev, record=True, progress=progress,
                               desc=f"simulate {controller.name}", gust=gust)


def save_trajectory(path: str, res, meta: dict) -> str:
    """Writes an episode's recorded StepInfo arrays, metrics and `meta` (the scene arguments) to an .npz."""
    import json
    from panodp_mjx.sim import env as env_lib
    arrays = {f"step_{f.name}": np.asarray(getattr(res.trajectory, f.name))
              for f in dataclasses.fields(env_lib.StepInfo)}
    os.makedirs(os.path.dirname(os.path.abspath(path)) or ".", exist_ok=True)
    np.savez_compressed(path, **arrays, metrics=json.dumps(res.metrics), meta=json.dumps(meta),
                        wall_s=res.wall_s, steps=res.steps)
    return path


def load_trajectory(path: str, world: World, meta: dict):
    """An EpisodeResult from `save_trajectory`'s file, checked against the scene it is rendered in.

    Raises:
      RenderError: missing, truncated or foreign file, or one recorded with other scene arguments.
    """
    from panodp_mjx.sim import env as env_lib
    if not os.path.isfile(path):
        raise RenderError(f"--trajectory {path}: no such file")
    try:
        z = np.load(path)
        files = z.files
    except Exception as e:  # zipfile, pickle and format errors of a truncated or foreign file
        raise RenderError(f"--trajectory {path}: not a readable .npz file ({type(e).__name__}: {e})") from None
    names = [f.name for f in dataclasses.fields(env_lib.StepInfo)]
    missing = [n for n in names + ["meta", "metrics"] if (f"step_{n}" if n in names else n) not in files]
    if missing:
        raise RenderError(f"--trajectory {path}: not a `panodp render --save-trajectory` file (missing {missing})")
    try:
        return _trajectory_result(path, z, names, world, meta)
    except RenderError:
        raise
    except Exception as e:  # a truncated member (zlib, zipfile, EOF), bad JSON metadata
        raise RenderError(f"--trajectory {path}: corrupt ({type(e).__name__}: {e})") from None


def _trajectory_result(path, z, names, world: World, meta: dict):
    import json
    from panodp_mjx.studies.episode import EpisodeResult
    from panodp_mjx.sim import env as env_lib
    saved = json.loads(str(z["meta"]))
    differs = {k: (saved.get(k), v) for k, v in meta.items() if saved.get(k) != v}
    if differs:
        raise RenderError(f"--trajectory {path}: recorded with other scene arguments (saved, given): {differs}")
    steps = env_lib.StepInfo(**{n: z[f"step_{n}"] for n in names})
    if steps.pos_w.shape[1] != world.info.n_drones:
        raise RenderError(f"--trajectory {path}: {steps.pos_w.shape[1]} drones, the scene has {world.info.n_drones}")
    return EpisodeResult(metrics=json.loads(str(z["metrics"])), wall_s=float(z["wall_s"]), steps=int(z["steps"]),
                         trajectory=steps)
