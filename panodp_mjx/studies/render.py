"""`panodp render`: offscreen video (MP4 / GIF) or picture (PNG) of one episode, rendered from its recorded trajectory.

Pipeline (rendering never slows the simulation):

1. Build the scene (`layouts.make_scene` for --layout, or load --scene FILE with MuJoCo + `world.scene_info`) and
   run the whole episode first with `panodp_mjx.studies.episode.run_episode(record=True)` (jitted rollout chunks).
2. `Trajectory.from_steps` turns the recorded `env.StepInfo` into NumPy samples k = 0..T at t = k ctrl_dt (k = 0 is
   the initial hover) with the attitude of every drone: the drones only have slide joints in the simulation, so
   the thrust is replayed from the recorded commands through the nominal thrust lag (exactly `control_step`'s
   filter with the mean lag rate) unless the trajectory carries `thrust_w` itself, and
   R_wb = `observation.attitude(thrust, yaw)`.
3. `RenderScene` is a separate render model: the scene with one mocap body per drone carrying the
   `quadrotor.add_visual` geoms (the simulated drone bodies are hidden), goal markers (green discs on the floor
   below the goals), a checker floor and a sky.
   Every frame sets the mocap poses, moving obstacles and state colours, then renders with `mujoco.Renderer`
   (offscreen: MUJOCO_GL=egl or osmesa; chosen automatically when there is no display).
4. Overlays are drawn into the NumPy frame with PIL: short trails (in 3D), a red X over collided (frozen) drones,
   time / live SR / counts in a corner, and a strip of panoramic depth tiles of a few drones computed at render
   time from the recorded states with `sensing.sense_depth` + `panorama.stitch` (log depth, near = bright).

Colours: flying blue, arrived green, collided red. Frames are written with mediapy (MP4), PIL (GIF, PNG).
"""

from __future__ import annotations

import os
import sys

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless: EGL (Mesa llvmpipe on the CPU)

import dataclasses
import math
import subprocess
from typing import Any, Sequence, Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from PIL import Image, ImageDraw, ImageFont
from tqdm.auto import tqdm

from panodp_mjx import dynamics, observation, panorama, quadrotor, raycast, sensing
from panodp_mjx.config import (MAX_AGENTS, MAX_DENSITY, SENSOR_BACKENDS, STITCH_MODES, DynamicsConfig, EvalConfig,
                               PanoramaConfig, SceneConfig, SensorConfig, _check, _check_finite)
from panodp_mjx.errors import PanoDPError, SceneError
from panodp_mjx.world import World, WorldInfo, drone_name, scene_info

STATE_FLYING, STATE_ARRIVED, STATE_COLLIDED = 0, 1, 2
STATE_RGBA = np.array([[0.2, 0.45, 0.9, 1.0], [0.15, 0.75, 0.3, 1.0], [0.85, 0.15, 0.15, 1.0]])
MARK_RGB = (235, 20, 20)  # collided-drone X
GOAL_GROUP = 3  # goal markers (render model only): translucent discs on the floor below every goal
GOAL_MARK_Z_M = 0.02
RENDER_PREFIX = "render_"
MIN_DRONE_PX = 16.0  # auto drone scale: a drone is drawn at least this many pixels wide in the overhead view
MAX_AUTO_SCALE = 6.0
CHASE_DISTANCE_R = 12.0  # chase camera distance in drone radii
CHASE_ELEVATION_DEG = -18.0
CHASE_YAW_SMOOTHING = 0.15  # exponential smoothing of the chase camera's heading per sample
OVERHEAD_MARGIN_M = 3.0  # the overhead view frames the starts and goals plus this margin
TILE_LABEL_PX = 14
FLOOR_RGB = ([0.36, 0.38, 0.4], [0.31, 0.33, 0.35])  # checker floor of the render model
FLOOR_CHECK_M = 2.0  # side of one floor check (m)
QUALITY_SLICES, QUALITY_STACKS = 12, 6  # tessellation of round geoms in large render models (MuJoCo: 28, 16)
COARSE_ABOVE_GEOMS = 1000
SHADOW_SIZE = 2048  # shadow map (MuJoCo default 4096): software GL cost grows fast with it
VIEWS = ("overhead", "chase")
RENDER_LAYOUTS = ("circle-swap", "bamboo")
MIN_FRAME_PX, MAX_FRAME_PX = 16, 8192


class RenderError(PanoDPError):
    """Rendering is impossible (no OpenGL backend, bad arguments)."""


# ---------------------------------------------------------------------------------------------------------------
# Configuration and trajectory.


@dataclasses.dataclass(frozen=True)
class VideoConfig:
    """How to render an episode's frames (RenderConfig.video; `--set video.KEY=VALUE`).

    Attributes:
      width, height: output frame size in pixels (rounded down to even numbers for MP4); the panorama strip is
        part of it.
      fps: video frame rate; speedup: simulated seconds per video second.
      view: 'overhead' (the whole arena) or 'chase' (behind drone `agent`).
      agent: drone followed by the chase view.
      elevation_deg: overhead camera elevation (-90 = straight down).
      trail_s: trail length (simulated seconds).
      pano_agents: drones whose panoramas are shown (None: 4 spread over the swarm, or the chase agent); () = none.
      drone_scale: visual size multiplier (None: 1 in the chase view, auto in the overhead view so a drone is
        >= MIN_DRONE_PX wide).
      frusta: draw the four camera marks on every drone.
      hold_s: the last frame is held this long (video seconds).
      max_frames: stop after this many frames (0 = all).
      msaa: offscreen multisamples (0 = none; each doubling roughly doubles the software-GL cost).
      pano_every: recompute the panorama tiles every this many frames (they cost ~0.1-1 s a frame on the CPU).
    """

    width: int = 640
    height: int = 480
    fps: float = 15.0
    speedup: float = 1.0
    view: str = "overhead"
    agent: int = 0
    elevation_deg: float = -75.0
    trail_s: float = 2.0
    pano_agents: Tuple[int, ...] | None = None
    drone_scale: float | None = None
    frusta: bool = False
    hold_s: float = 1.0
    max_frames: int = 0
    msaa: int = 2
    pano_every: int = 1

    def __post_init__(self):
        c = "VideoConfig"
        _check_finite(self, c)
        _check(self.view in VIEWS, c, "view", f"{self.view!r} is not one of {', '.join(map(repr, VIEWS))}")
        for name in ("width", "height"):
            v = getattr(self, name)
            _check(_is_int(v) and MIN_FRAME_PX <= v <= MAX_FRAME_PX, c, name,
                   f"must be an integer in [{MIN_FRAME_PX}, {MAX_FRAME_PX}] (pixels), got {v!r}")
        _check(self.fps > 0, c, "fps", f"must be > 0, got {self.fps!r}")
        _check(self.speedup > 0, c, "speedup", f"must be > 0, got {self.speedup!r}")
        _check(_is_int(self.agent) and self.agent >= 0, c, "agent", f"must be an integer >= 0, got {self.agent!r}")
        _check(-90.0 <= self.elevation_deg <= 90.0, c, "elevation_deg",
               f"must lie in [-90, 90] (degrees), got {self.elevation_deg!r}")
        _check(self.trail_s >= 0, c, "trail_s", f"must be >= 0 (s), got {self.trail_s!r}")
        _check(self.pano_agents is None or all(_is_int(a) and a >= 0 for a in self.pano_agents), c, "pano_agents",
               f"must be a list of drone indices >= 0 (or null), got {self.pano_agents!r}")
        _check(self.drone_scale is None or self.drone_scale > 0, c, "drone_scale",
               f"must be > 0 or null, got {self.drone_scale!r}")
        _check(isinstance(self.frusta, bool), c, "frusta", f"must be true or false, got {self.frusta!r}")
        _check(self.hold_s >= 0, c, "hold_s", f"must be >= 0 (s), got {self.hold_s!r}")
        _check(_is_int(self.max_frames) and self.max_frames >= 0, c, "max_frames",
               f"must be an integer >= 0 (0 = all), got {self.max_frames!r}")
        _check(_is_int(self.msaa) and self.msaa >= 0, c, "msaa", f"must be an integer >= 0, got {self.msaa!r}")
        _check(_is_int(self.pano_every) and self.pano_every >= 1, c, "pano_every",
               f"must be an integer >= 1, got {self.pano_every!r}")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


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


def frame_samples(traj: Trajectory, cfg: VideoConfig, ctrl_dt: float) -> np.ndarray:
    """Trajectory sample index of every video frame (nearest sample at sim time = video time * speedup), plus
    hold_s of the last sample; cut to max_frames."""
    duration = traj.t[-1]
    n_play = int(math.floor(duration * cfg.fps / cfg.speedup + 1e-9)) + 1
    t_sim = np.arange(n_play) * cfg.speedup / cfg.fps
    idx = np.minimum(np.rint(t_sim / ctrl_dt).astype(int), traj.n_samples - 1)
    idx = np.concatenate([idx, np.full(int(round(cfg.hold_s * cfg.fps)), traj.n_samples - 1, int)])
    return idx[: cfg.max_frames] if cfg.max_frames > 0 else idx


# ---------------------------------------------------------------------------------------------------------------
# Cameras and projection.


@dataclasses.dataclass(frozen=True)
class CameraPose:
    """A perspective OpenGL camera (MuJoCo's mjvGLCamera) for projecting world points into the frame.

    pos, forward, up: (3,) world frame. near, top, bottom, center: frustum at the near plane (m); the horizontal
    half width is (top - bottom) / 2 * width / height (MuJoCo derives it from the aspect ratio).
    """

    pos: np.ndarray
    forward: np.ndarray
    up: np.ndarray
    near: float
    top: float
    bottom: float
    center: float
    width: int
    height: int

    @classmethod
    def from_scene(cls, scn: mujoco.MjvScene, width: int, height: int) -> "CameraPose":
        cams = [scn.camera[0], scn.camera[1]]
        mean = lambda name: np.mean([np.array(getattr(c, name), np.float64) for c in cams], axis=0)  # noqa: E731
        c0 = cams[0]
        return cls(pos=mean("pos"), forward=mean("forward"), up=mean("up"), near=float(c0.frustum_near),
                   top=float(c0.frustum_top), bottom=float(c0.frustum_bottom), center=float(c0.frustum_center),
                   width=int(width), height=int(height))

    @classmethod
    def top_down(cls, center_w: Sequence[float], altitude_m: float, fovy_deg: float, width: int,
                 height: int) -> "CameraPose":
        """A camera at center_w + altitude z looking straight down, image right = world +x, up = world +y."""
        near = 0.1
        top = near * math.tan(math.radians(fovy_deg) / 2)
        return cls(pos=np.asarray(center_w, np.float64) + np.array([0.0, 0.0, altitude_m]),
                   forward=np.array([0.0, 0.0, -1.0]), up=np.array([0.0, 1.0, 0.0]), near=near, top=top,
                   bottom=-top, center=0.0, width=int(width), height=int(height))

    def project(self, points_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (P, 2) (x right, y down, pixel centres at +0.5) of world points (P, 3), and (P,)
        whether each lies in front of the camera and inside the frame."""
        p = np.asarray(points_w, np.float64).reshape(-1, 3) - self.pos
        right = np.cross(self.forward, self.up)
        z = p @ self.forward
        zs = np.where(z > 1e-9, z, 1e-9)
        xn = (p @ right) * self.near / zs
        yn = (p @ self.up) * self.near / zs
        half_w = 0.5 * (self.top - self.bottom) * self.width / self.height
        u = (xn - (self.center - half_w)) / (2 * half_w) * self.width
        v = (self.top - yn) / (self.top - self.bottom) * self.height
        px = np.stack([u, v], -1)
        inside = (z > self.near) & (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)
        return px, inside


# ---------------------------------------------------------------------------------------------------------------
# Overlays (pure NumPy / PIL: testable without OpenGL).


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def draw_collision_marks(img: Image.Image, px: np.ndarray, mask: np.ndarray, half_px: float) -> None:
    """Draws a red X of half size half_px (pixels) centred on every px[i] (N, 2) with mask[i]."""
    draw = ImageDraw.Draw(img)
    w = max(2, int(round(half_px / 3)))
    for (u, v) in np.asarray(px)[np.asarray(mask, bool)]:
        draw.line([(u - half_px, v - half_px), (u + half_px, v + half_px)], fill=MARK_RGB, width=w)
        draw.line([(u - half_px, v + half_px), (u + half_px, v - half_px)], fill=MARK_RGB, width=w)


def mark_half_size(width: int, height: int) -> float:
    """Half size of the collided-drone X in pixels for a frame of this size."""
    return max(4.0, 0.014 * min(width, height) + 2.0)


def draw_hud(img: Image.Image, lines: Sequence[str], legend: bool = True) -> None:
    """Text box in the top-left corner and a state legend in the bottom-left corner of the image."""
    draw = ImageDraw.Draw(img, "RGBA")
    size = max(10, int(img.height / 32))
    font = _font(size)
    pad = max(3, size // 3)
    widths = [draw.textlength(s, font=font) for s in lines]
    box_h = len(lines) * (size + 2) + 2 * pad
    draw.rectangle([0, 0, max(widths, default=0) + 2 * pad, box_h], fill=(0, 0, 0, 150))
    for j, s in enumerate(lines):
        draw.text((pad, pad + j * (size + 2)), s, fill=(255, 255, 255, 255), font=font)
    if not legend:
        return
    y = img.height - size - 2 * pad
    x = pad
    for label, rgba in zip(("flying", "arrived", "collided"), STATE_RGBA):
        colour = tuple(int(255 * c) for c in rgba[:3]) + (255,)
        draw.rectangle([x - 2, y - 2, x + size * 0.7 + draw.textlength(label, font=font) + size * 0.6, y + size + 2],
                       fill=(0, 0, 0, 120))
        draw.ellipse([x, y + size * 0.2, x + size * 0.6, y + size * 0.8], fill=colour)
        draw.text((x + size * 0.8, y), label, fill=(255, 255, 255, 255), font=font)
        x += int(size * 1.4 + draw.textlength(label, font=font))


def overlay_frame(frame: np.ndarray, cam: CameraPose, traj: Trajectory, k: int, title: str = "",
                  hud: bool = True) -> np.ndarray:
    """Main-view overlays for sample k: red X on every collided drone, HUD with time and live SR.

    Args:
      frame: (H, W, 3) uint8 rendered view whose camera is `cam`.
      cam: the camera (`CameraPose.from_scene` after the frame's update_scene).
      traj: the trajectory; k: its sample index.
      title: first HUD line (e.g. controller and N).
    Returns:
      A new (H, W, 3) uint8 frame.
    """
    img = Image.fromarray(np.ascontiguousarray(frame))
    px, inside = cam.project(traj.pos_w[k])
    draw_collision_marks(img, px, traj.collided[k] & inside, mark_half_size(cam.width, cam.height))
    if hud:
        n = traj.n_drones
        lines = ([title] if title else []) + [
            f"t = {traj.t[k]:5.1f} s   SR {100 * traj.success_rate(k):5.1f} %",
            f"arrived {int(traj.arrived[k].sum())}/{n}   collided {int(traj.collided[k].sum())}/{n}"]
        draw_hud(img, lines)
    return np.asarray(img)


def depth_tile(pano_m: np.ndarray, width: int, label: str, state: int, collided: bool,
               pano_cfg: PanoramaConfig = PanoramaConfig()) -> np.ndarray:
    """One panoramic depth tile (rows: label bar, then the panorama resized to `width`) as uint8 RGB.

    Colour: log depth between the panorama's clamp range, near = bright (magma colour map); d_max (no hit) = black.
    """
    from matplotlib import colormaps
    d = np.clip(np.asarray(pano_m, np.float64), pano_cfg.d_min_m, pano_cfg.d_max_m)
    x = np.log(pano_cfg.d_max_m / d) / math.log(pano_cfg.d_max_m / pano_cfg.d_min_m)
    rgb = (colormaps["magma"](x)[..., :3] * 255).astype(np.uint8)
    h = max(4, int(round(width * pano_m.shape[0] / pano_m.shape[1])))
    img = Image.fromarray(rgb).resize((width, h), Image.NEAREST)
    tile = Image.new("RGB", (width, h + TILE_LABEL_PX), (20, 20, 24))
    tile.paste(img, (0, TILE_LABEL_PX))
    draw = ImageDraw.Draw(tile)
    font = _font(TILE_LABEL_PX - 3)
    colour = tuple(int(255 * c) for c in STATE_RGBA[state][:3])
    draw.rectangle([2, 2, TILE_LABEL_PX - 3, TILE_LABEL_PX - 3], fill=colour)
    draw.text((TILE_LABEL_PX + 1, 1), f"{label}  front | right | back | left", fill=(230, 230, 230), font=font)
    if collided:
        draw_collision_marks(tile, np.array([[width / 2, h / 2 + TILE_LABEL_PX]]), np.array([True]), h / 3)
    return np.asarray(tile)


def strip_layout(width: int, n_tiles: int, pano_hw: tuple[int, int]) -> tuple[int, int, int]:
    """(columns, tile width, strip height) of the panorama strip for n_tiles tiles under a frame `width` wide."""
    if n_tiles == 0:
        return 0, 0, 0
    cols = min(n_tiles, 4 if width >= 960 else 2 if n_tiles > 1 else 1)
    tile_w = width // cols
    tile_h = max(4, int(round(tile_w * pano_hw[0] / pano_hw[1]))) + TILE_LABEL_PX
    rows = -(-n_tiles // cols)
    return cols, tile_w, rows * tile_h


def compose(main: np.ndarray, tiles: Sequence[np.ndarray], width: int, height: int, cols: int) -> np.ndarray:
    """Stacks the main view on top of the tile grid into a (height, width, 3) frame."""
    out = np.full((height, width, 3), 12, np.uint8)
    out[: main.shape[0], : main.shape[1]] = main
    y0 = main.shape[0]
    for j, tile in enumerate(tiles):
        r, c = divmod(j, cols)
        th, tw = tile.shape[:2]
        y, x = y0 + r * th, c * tw
        out[y:y + th, x:x + tw] = tile[: max(0, height - y), : max(0, width - x)]
    return out


# ---------------------------------------------------------------------------------------------------------------
# Render model.


def mocap_positions(info: WorldInfo, t: float) -> np.ndarray:
    """(Nm, 3) positions of the moving obstacles at time t (s): centre + amp sin(2 pi f t + phase) (env.py)."""
    mo = info.mocap_motion
    return info.mocap_center + mo[:, :3] * np.sin(2 * np.pi * mo[:, 3] * t + mo[:, 4])[:, None]


def _add_floor_and_sky(spec: mujoco.MjSpec) -> None:
    """Checker texture on the floor plane (if any) and a gradient skybox (render model only)."""
    spec.add_texture(name=f"{RENDER_PREFIX}sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0],
                     width=256, height=1536)
    spec.add_texture(name=f"{RENDER_PREFIX}grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=FLOOR_RGB[0], rgb2=FLOOR_RGB[1],
                     width=256, height=256)
    mat = spec.add_material(name=f"{RENDER_PREFIX}floor", texrepeat=[0.5 / FLOOR_CHECK_M] * 2, texuniform=True,
                            reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{RENDER_PREFIX}grid"
    for g in spec.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_PLANE:
            g.material = f"{RENDER_PREFIX}floor"


class RenderScene:
    """The render model of a scene: one mocap quadrotor per drone (module docstring) and a `mujoco.Renderer`.

    Args:
      spec: the scene's MjSpec (not modified: a copy is decorated).
      info: the scene's WorldInfo.
      cfg: render config (frame size, frusta).
      drone_scale: visual size multiplier of the quadrotors.
    Call `open` before `render`, `close` when done.
    """

    def __init__(self, spec: mujoco.MjSpec, info: WorldInfo, cfg: VideoConfig, drone_scale: float):
        spec = mujoco.MjSpec.from_string(spec.to_xml())
        spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), cfg.width)
        spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), cfg.height)
        spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
        spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
        spec.visual.map.zfar = max(float(spec.visual.map.zfar), 200.0)
        # Software GL (llvmpipe) cost grows with triangles and samples: large scenes get coarser round geoms.
        if len(spec.geoms) > COARSE_ABOVE_GEOMS:
            spec.visual.quality.numslices = QUALITY_SLICES
            spec.visual.quality.numstacks = QUALITY_STACKS
        spec.visual.quality.offsamples = cfg.msaa
        spec.visual.quality.shadowsize = SHADOW_SIZE
        if cfg.view == "chase":  # close-ups of large scenes show shadow-map acne: no shadows
            for light in spec.lights:
                light.castshadow = False
        _add_floor_and_sky(spec)
        r = info.drone_radius
        for i in range(info.n_drones):
            name = f"{RENDER_PREFIX}{drone_name(i)}"
            body = spec.worldbody.add_body(name=name, pos=list(info.start_w[i]), mocap=True)
            quadrotor.add_visual(body, r, frusta=cfg.frusta, scale=drone_scale)
            spec.worldbody.add_geom(name=f"{RENDER_PREFIX}goal_{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                    size=[max(0.5 * r * drone_scale, 0.1), 0.01, 0.0],
                                    pos=[float(info.goal_w[i, 0]), float(info.goal_w[i, 1]), GOAL_MARK_Z_M],
                                    rgba=[0.15, 0.75, 0.3, 0.35], group=GOAL_GROUP, contype=0, conaffinity=0)
        self.model = spec.compile()
        m = self.model
        self.data = mujoco.MjData(m)
        self.info = info
        self.cfg = cfg
        self.drone_scale = drone_scale
        bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{RENDER_PREFIX}{drone_name(i)}")
                  for i in range(info.n_drones)]
        self.drone_mocap = np.array([m.body_mocapid[b] for b in bodies], int)
        self.shell_geom = np.array([[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
                                     for g in quadrotor.shell_names(f"{RENDER_PREFIX}{drone_name(i)}")]
                                    for i in range(info.n_drones)], int).reshape(info.n_drones, -1)
        sim_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, drone_name(i)) for i in range(info.n_drones)}
        hidden = np.array([g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in sim_bodies], int)
        m.geom_rgba[hidden, 3] = 0.0  # the simulated drones (proxies and any visuals) are not drawn
        m.geom_matid[hidden] = -1
        ours = set(bodies)
        self.obstacle_mocap = np.array(sorted(m.body_mocapid[b] for b in range(m.nbody)
                                              if m.body_mocapid[b] >= 0 and b not in ours), int)
        self.renderer = None
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 0, 1, 1, 0, 0]
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE

    def open(self, height: int, width: int, max_extra_geoms: int) -> None:
        """Creates the offscreen renderer for frames of height x width."""
        try:
            self.renderer = mujoco.Renderer(self.model, height, width, max_geom=int(self.model.ngeom + max_extra_geoms))
        except Exception as e:  # noqa: BLE001 - any GL failure becomes a named, actionable error
            raise RenderError(f"cannot create an offscreen OpenGL context (MUJOCO_GL="
                              f"{os.environ.get('MUJOCO_GL', '')!r}): {e}. {GL_HELP}") from None

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def set_state(self, pos_w: np.ndarray, quat: np.ndarray, state: np.ndarray, t: float) -> None:
        """Poses (N, 3) / (N, 4), colours by state (N,) and moving obstacles at time t (s); then kinematics."""
        d, m = self.data, self.model
        d.mocap_pos[self.drone_mocap] = pos_w
        d.mocap_quat[self.drone_mocap] = quat
        if len(self.obstacle_mocap) and self.info.mocap_motion.shape[0]:
            pos = mocap_positions(self.info, t)
            d.mocap_pos[self.obstacle_mocap[: len(pos)]] = pos
        m.geom_rgba[self.shell_geom] = STATE_RGBA[state][:, None, :]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)

    def render(self, trails: np.ndarray | None = None,
               trail_state: np.ndarray | None = None) -> tuple[np.ndarray, CameraPose]:
        """Renders the current state with `self.camera`; trails (N, L, 3) are drawn as fading lines."""
        rd = self.renderer
        rd.update_scene(self.data, camera=self.camera, scene_option=self.option)
        if trails is not None:
            add_trails(rd.scene, trails, STATE_RGBA[trail_state])
        return rd.render(), CameraPose.from_scene(rd.scene, rd.width, rd.height)


def add_trails(scn: mujoco.MjvScene, trails: np.ndarray, rgba: np.ndarray, width_px: float = 2.0) -> None:
    """Appends line segments of trails (N, L, 3) (oldest first) to the scene, alpha fading toward the old end."""
    n, length = trails.shape[:2]
    if length < 2:
        return
    fade = np.linspace(0.15, 0.9, length - 1)
    eye = np.eye(3).ravel()
    for i in range(n):
        for j in range(length - 1):
            if scn.ngeom >= scn.maxgeom:
                return
            a, b = trails[i, j], trails[i, j + 1]
            if not np.any(a != b):
                continue
            g = scn.geoms[scn.ngeom]
            colour = np.array([*rgba[i, :3], fade[j]], np.float32)
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), eye, colour)
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width_px, a, b)
            scn.ngeom += 1


GL_HELP = ("Offscreen rendering needs an OpenGL backend: MUJOCO_GL=egl (Debian packages libegl1 libegl-mesa0 "
           "libgl1 libgl1-mesa-dri) or MUJOCO_GL=osmesa (libosmesa6).")


def gl_backend_available(backend: str | None = None, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Whether a tiny offscreen render works with MUJOCO_GL=backend (probed in a subprocess), and why not."""
    env = dict(os.environ)
    if backend:
        env["MUJOCO_GL"] = backend
    code = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody>"
            "</mujoco>'); r = mujoco.Renderer(m, 16, 16); r.update_scene(mujoco.MjData(m)); r.render(); r.close()")
    try:
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return False, f"MUJOCO_GL={backend}: probe timed out"
    if res.returncode == 0:
        return True, ""
    tail = (res.stderr.strip().splitlines() or ["?"])[-1]
    return False, f"MUJOCO_GL={backend or env.get('MUJOCO_GL', '')!r}: {tail}"


# ---------------------------------------------------------------------------------------------------------------
# Panoramas at render time.


class PanoramaProbe:
    """Stitched panoramas (K, H, W) in metres of drones `agents` at recorded states (jitted, one call per frame).

    Uses the same ray casting and stitching as the simulation (`sensing.sense_depth` with the drone's own geoms
    excluded, then `panorama.stitch`), on the scene's own model.
    """

    def __init__(self, model: mujoco.MjModel, info: WorldInfo, agents: Sequence[int],
                 sensor: SensorConfig = SensorConfig(), pano: PanoramaConfig = PanoramaConfig()):
        self.agents = np.asarray(agents, np.int32)
        self.info = info
        self.pano = pano
        if sensor.n_cams < 2:
            sensor = SensorConfig()
        mx = mjx.put_model(model)
        d0 = dynamics.init_data(mx, info, DynamicsConfig())
        geoms = raycast.SensedGeoms.from_model(model, info, sensor)
        stitcher = panorama.Stitcher.create(sensor, pano)
        start = jnp.asarray(model.body_pos[info.drone_body], jnp.float32)
        qadr = info.qpos_adr
        sel = jnp.asarray(self.agents)

        @jax.jit
        def run(pos_w, rot_sel, mocap_pos):
            d = d0.replace(qpos=d0.qpos.at[qadr].set(pos_w - start))
            if model.nmocap:
                d = d.replace(mocap_pos=mocap_pos)
            d = mjx.kinematics(mx, d)
            depth = sensing.sense_depth(geoms, mx, d, pos_w[sel], rot_sel, sensor, self_index=sel)
            return panorama.stitch(stitcher, depth)

        self._run = run
        self._nmocap = model.nmocap
        self._mocap0 = np.asarray(d0.mocap_pos, np.float32)

    def __call__(self, traj: Trajectory, k: int) -> np.ndarray:
        rot = traj.rot_wb[k, self.agents].astype(np.float32)
        mocap = self._mocap0.copy()
        if self._nmocap and self.info.mocap_motion.shape[0]:
            mocap[: self.info.mocap_motion.shape[0]] = mocap_positions(self.info, float(traj.t[k]))
        return np.asarray(self._run(jnp.asarray(traj.pos_w[k], jnp.float32), jnp.asarray(rot), jnp.asarray(mocap)))


# ---------------------------------------------------------------------------------------------------------------
# Cameras of the two views.


def overhead_camera(info: WorldInfo, cfg: VideoConfig, fovy_deg: float, height_main: int) -> mujoco.MjvCamera:
    """Free camera framing every start and goal (+ OVERHEAD_MARGIN_M) from cfg.elevation_deg."""
    pts = np.concatenate([info.start_w, info.goal_w])
    lo, hi = pts.min(0) - OVERHEAD_MARGIN_M, pts.max(0) + OVERHEAD_MARGIN_M
    centre = 0.5 * (lo + hi)
    half_y, half_x = 0.5 * (hi[1] - lo[1]), 0.5 * (hi[0] - lo[0])
    aspect = cfg.width / max(1, height_main)
    tan_half = math.tan(math.radians(fovy_deg) / 2)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [centre[0], centre[1], 0.0]
    cam.distance = max(half_y, half_x / aspect) / tan_half + float(hi[2])
    cam.azimuth = 90.0  # image up = world +y, image right = world +x (top-down)
    cam.elevation = cfg.elevation_deg
    return cam


def auto_drone_scale(info: WorldInfo, cam: mujoco.MjvCamera, fovy_deg: float, height_main: int) -> float:
    """Visual scale so a drone spans >= MIN_DRONE_PX pixels in the overhead view (between 1 and MAX_AUTO_SCALE)."""
    metres_per_px = 2.0 * cam.distance * math.tan(math.radians(fovy_deg) / 2) / max(1, height_main)
    return float(np.clip(MIN_DRONE_PX * metres_per_px / (2.0 * info.drone_radius), 1.0, MAX_AUTO_SCALE))


def chase_yaws(traj: Trajectory, agent: int) -> np.ndarray:
    """Smoothed heading (T+1,) of the chase camera (rad)."""
    out = np.empty(traj.n_samples)
    yaw = float(traj.yaw[0, agent])
    for k in range(traj.n_samples):
        err = math.atan2(math.sin(traj.yaw[k, agent] - yaw), math.cos(traj.yaw[k, agent] - yaw))
        yaw += CHASE_YAW_SMOOTHING * err
        out[k] = yaw
    return out


# ---------------------------------------------------------------------------------------------------------------
# Whole episodes.


def default_pano_agents(n: int, cfg: VideoConfig) -> tuple[int, ...]:
    """Drones shown in the strip: the chase agent, or 4 spread over the swarm (fewer for small swarms)."""
    if cfg.pano_agents is not None:
        return tuple(int(a) for a in cfg.pano_agents)
    if cfg.view == "chase":
        return (cfg.agent,)
    return tuple(sorted({int(i * n / min(4, n)) for i in range(min(4, n))}))


def render_frames(world: World, traj: Trajectory, cfg: VideoConfig, title: str = "",
                  sensor: SensorConfig = SensorConfig(), pano: PanoramaConfig = PanoramaConfig(),
                  dyn: DynamicsConfig = DynamicsConfig(), progress: bool = True,
                  samples: Sequence[int] | None = None) -> list[np.ndarray]:
    """Renders the recorded trajectory into (height, width, 3) uint8 frames (module docstring).

    Args:
      world: the simulated scene (spec for the render model, model for the panoramas).
      traj: the recorded trajectory.
      cfg: render config. title: first HUD line.
      sensor, pano: cameras and panorama of the depth tiles.
      dyn: for ctrl_dt (sample times).
      samples: trajectory sample of every frame (default `frame_samples`).
    """
    info = world.info
    n = info.n_drones
    if cfg.view == "chase" and not 0 <= cfg.agent < n:
        raise RenderError(f"--agent {cfg.agent} out of range; the scene has drones 0..{n - 1}")
    agents = default_pano_agents(n, cfg)
    bad = [a for a in agents if not 0 <= a < n]
    if bad:
        raise RenderError(f"panorama agents {bad} out of range 0..{n - 1}")
    width, height = cfg.width - cfg.width % 2, cfg.height - cfg.height % 2
    cols, tile_w, strip_h = strip_layout(width, len(agents), (pano.height, pano.width))
    height_main = height - strip_h
    if height_main < 16:
        raise RenderError(f"--height {cfg.height} leaves no room for the main view above {len(agents)} panorama tiles")
    fovy = float(world.model.vis.global_.fovy)
    cam = overhead_camera(info, dataclasses.replace(cfg, width=width), fovy, height_main)
    scale = cfg.drone_scale or (auto_drone_scale(info, cam, fovy, height_main) if cfg.view == "overhead" else 1.0)
    rs = RenderScene(world.spec, info, dataclasses.replace(cfg, width=width, height=height), scale)
    trail_n = max(0, int(round(cfg.trail_s / dyn.ctrl_dt)))
    trail_stride = max(1, trail_n // 20)
    rs.open(height_main, width, n * (trail_n // trail_stride + 2) + 64)
    if cfg.view == "overhead":
        rs.camera = cam
    else:
        rs.camera.distance = CHASE_DISTANCE_R * info.drone_radius
        rs.camera.elevation = CHASE_ELEVATION_DEG
        yaws = chase_yaws(traj, cfg.agent)
    probe = PanoramaProbe(world.model, info, agents, sensor, pano) if agents else None
    samples = frame_samples(traj, cfg, dyn.ctrl_dt) if samples is None else np.asarray(samples, int)
    frames, cache, panos = [], {}, None
    try:
        for f, k in enumerate(tqdm(samples, desc="render", unit="frame", disable=not progress, leave=False)):
            k = int(k)
            if k in cache:
                frames.append(cache[k])
                continue
            state = traj.state(k)
            rs.set_state(traj.pos_w[k], traj.quat[k], state, float(traj.t[k]))
            if cfg.view == "chase":
                rs.camera.lookat[:] = traj.pos_w[k, cfg.agent]
                rs.camera.azimuth = math.degrees(yaws[k])
            lo = max(0, k - trail_n)
            trails = traj.pos_w[lo:k + 1:trail_stride].transpose(1, 0, 2) if trail_n and k > 0 else None
            if trails is not None and (k - lo) % trail_stride:
                trails = np.concatenate([trails, traj.pos_w[k][:, None]], axis=1)
            main, cam_pose = rs.render(trails, state)
            main = overlay_frame(main, cam_pose, traj, k, title)
            tiles = []
            if probe is not None:
                if panos is None or f % cfg.pano_every == 0:
                    panos = probe(traj, k)
                tiles = [depth_tile(panos[j], tile_w, f"drone {a}", int(state[a]), bool(traj.collided[k, a]), pano)
                         for j, a in enumerate(agents)]
            frame = compose(main, tiles, width, height, max(1, cols))
            cache = {k: frame}
            frames.append(frame)
    finally:
        rs.close()
    return frames


def write_frames(frames: Sequence[np.ndarray], path: str, fps: float) -> str:
    """Writes frames as MP4 (mediapy + the imageio-ffmpeg binary), GIF (PIL) or, for .png, the first frame."""
    os.makedirs(os.path.dirname(os.path.abspath(path)) or ".", exist_ok=True)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".png":
        Image.fromarray(frames[0]).save(path, optimize=True)
    elif ext == ".gif":
        imgs = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT) for f in frames]
        imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(round(1000 / fps)), loop=0,
                     optimize=True)
    elif ext in (".mp4", ".mov", ".mkv", ".webm"):
        import imageio_ffmpeg
        import mediapy
        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
        mediapy.write_video(path, np.stack(frames), fps=fps)
    else:
        raise RenderError(f"--out {path}: unknown extension {ext!r}; use .mp4, .gif or .png")
    return path


# ---------------------------------------------------------------------------------------------------------------
# `panodp render`.


def load_scene_world(path: str) -> World:
    """A scene file (from `panodp scene` or hand-written, docs/SCENES.md) as a World (mjcf_input.check_file first)."""
    from panodp_mjx import mjcf_input
    mjcf_input.check_file(path, "scene")
    try:
        spec = mujoco.MjSpec.from_file(path)
        model = spec.compile()
    except ValueError as e:
        raise SceneError(f"{path}: not a valid MJCF scene ({str(e).strip()})") from None
    return World(spec=spec, model=model, info=scene_info(model, path))


def simulate(world: World, controller, seed: int, dyn: DynamicsConfig, ev: EvalConfig, gust=None,
             progress: bool = True):
    """Runs the episode with panodp_mjx.studies.episode.run_episode(record=True), with the gust field if any."""
    from panodp_mjx.studies import episode
    return episode.run_episode(world, controller, seed=seed, dyn=dyn, ev=ev, record=True, progress=progress,
                               desc=f"simulate {controller.name}", gust=gust)


def save_trajectory(path: str, res, meta: dict) -> str:
    """Writes an episode's recorded StepInfo arrays, metrics and `meta` (the scene arguments) to an .npz."""
    import json
    from panodp_mjx import env as env_lib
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
    from panodp_mjx import env as env_lib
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
    from panodp_mjx import env as env_lib
    saved = json.loads(str(z["meta"]))
    differs = {k: (saved.get(k), v) for k, v in meta.items() if saved.get(k) != v}
    if differs:
        raise RenderError(f"--trajectory {path}: recorded with other scene arguments (saved, given): {differs}")
    steps = env_lib.StepInfo(**{n: z[f"step_{n}"] for n in names})
    if steps.pos_w.shape[1] != world.info.n_drones:
        raise RenderError(f"--trajectory {path}: {steps.pos_w.shape[1]} drones, the scene has {world.info.n_drones}")
    return EpisodeResult(metrics=json.loads(str(z["metrics"])), wall_s=float(z["wall_s"]), steps=int(z["steps"]),
                         trajectory=steps)


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    """Options of `panodp render` (`--config FILE.yaml`, `--set key=value` and the flags of the same names).

    Attributes:
      layout, agents, density, seed, dynamic, obstacles: the generated scene (SceneConfig layout, n_agents, density,
        seed, dynamic_fraction; obstacles: an MJCF file whose obstacle geoms are merged), unless `scene` is given.
      scene: render this scene file instead of generating one.
      allow_outside_includes: let the obstacles / scene file read include / file= paths outside their folder.
      controller: controller name; checkpoint, camera_width, backend, stitch: its policy options
        (controllers.base.POLICY_OPTIONS: learned controllers only, stitch panodp only; null: the policy's).
      speed: drone speed, m/s (null: v ~ U(max_speed_mps)). episode_s: episode length, s (null: automatic).
      video: how the frames are rendered (VideoConfig).
      at: time (s) of the frame written for a .png `out` (null: half the episode).
      out: output .mp4 / .gif / .png; required unless `save_trajectory` is given.
      save_trajectory: also write the simulated episode (.npz) here. trajectory: render this saved episode instead
        of simulating (same scene fields as when it was saved).
    """

    layout: str = "circle-swap"
    agents: int = 16
    density: float = 1.0
    seed: int = 0
    dynamic: float = 0.0
    obstacles: str | None = None
    scene: str | None = None
    allow_outside_includes: bool = False
    controller: str = "goal"
    checkpoint: str | None = None
    camera_width: int | None = None
    backend: str | None = None
    stitch: str | None = None
    speed: float | None = 2.0
    episode_s: float | None = None
    video: VideoConfig = VideoConfig()
    at: float | None = None
    out: str | None = None
    save_trajectory: str | None = None
    trajectory: str | None = None

    def __post_init__(self):
        from panodp_mjx.controllers.base import CONTROLLER_NAMES, policy_kwargs
        c = "RenderConfig"
        _check_finite(self, c)
        _check(self.layout in RENDER_LAYOUTS, c, "layout",
               f"{self.layout!r} is not one of {', '.join(map(repr, RENDER_LAYOUTS))}")
        _check(_is_int(self.agents) and 1 <= self.agents <= MAX_AGENTS, c, "agents",
               f"must be an integer in [1, {MAX_AGENTS}], got {self.agents!r}")
        _check(0 <= self.density <= MAX_DENSITY, c, "density",
               f"must lie in [0, {MAX_DENSITY:g}], got {self.density!r}")
        _check(_is_int(self.seed) and self.seed >= 0, c, "seed", f"must be an integer >= 0, got {self.seed!r}")
        _check(0 <= self.dynamic <= 1, c, "dynamic", f"must lie in [0, 1], got {self.dynamic!r}")
        _check(self.controller in CONTROLLER_NAMES, c, "controller",
               f"unknown controller {self.controller!r}; allowed: {', '.join(CONTROLLER_NAMES)}")
        _check(self.camera_width is None or (_is_int(self.camera_width) and self.camera_width >= 1), c,
               "camera_width", f"must be an integer >= 1 or null, got {self.camera_width!r}")
        _check(self.backend is None or self.backend in SENSOR_BACKENDS, c, "backend",
               f"{self.backend!r} is not one of {', '.join(map(repr, SENSOR_BACKENDS))}")
        _check(self.stitch is None or self.stitch in STITCH_MODES, c, "stitch",
               f"{self.stitch!r} is not one of {', '.join(map(repr, STITCH_MODES))}")
        policy_kwargs(self.controller, self._policy_options(), name=lambda key: f"{c}.{key}:")
        _check(self.speed is None or self.speed > 0, c, "speed", f"must be > 0 (m/s) or null, got {self.speed!r}")
        _check(self.episode_s is None or self.episode_s > 0, c, "episode_s",
               f"must be > 0 (s) or null, got {self.episode_s!r}")
        _check(self.at is None or self.at >= 0, c, "at", f"must be >= 0 (s) or null, got {self.at!r}")
        for name in ("obstacles", "scene", "out", "save_trajectory", "trajectory", "checkpoint"):
            v = getattr(self, name)
            _check(v is None or (isinstance(v, str) and v != ""), c, name, f"must be a path or null, got {v!r}")
        _check(isinstance(self.allow_outside_includes, bool), c, "allow_outside_includes",
               f"must be true or false, got {self.allow_outside_includes!r}")

    def _policy_options(self) -> dict:
        return {"checkpoint": self.checkpoint, "camera_width": self.camera_width, "backend": self.backend,
                "stitch": self.stitch}

    def controller_kwargs(self) -> dict:
        """`controllers.make` keywords of the policy options that are set."""
        from panodp_mjx.controllers.base import policy_kwargs
        return policy_kwargs(self.controller, self._policy_options())


def run(cfg: RenderConfig) -> int:
    """`panodp render`: simulates (or loads) the episode of `cfg`, then writes its video / picture / trajectory."""
    import time
    from panodp_mjx.studies.episode import controller_sensor
    from panodp_mjx import layouts, mjcf_input
    from panodp_mjx.controllers import make

    video = cfg.video
    dyn, gust, layout = DynamicsConfig(), None, cfg.layout
    if cfg.scene:
        world = load_scene_world(mjcf_input.allow_outside(cfg.scene, cfg.allow_outside_includes))
        layout = os.path.basename(cfg.scene)
    else:
        scfg = SceneConfig(layout=cfg.layout, n_agents=cfg.agents, density=cfg.density, seed=cfg.seed,
                           dynamic_fraction=cfg.dynamic)
        world = layouts.make_scene(scfg, dyn, obstacles_xml=mjcf_input.allow_outside(cfg.obstacles,
                                                                                    cfg.allow_outside_includes))
        if cfg.layout == "bamboo":
            from panodp_mjx import bamboo
            gust = bamboo.make_gust(scfg, cfg.seed)
    kwargs = cfg.controller_kwargs()
    controller = make(cfg.controller, **kwargs)
    ev = EvalConfig(speed_mps=cfg.speed, episode_s=cfg.episode_s)
    meta = {"scene": cfg.scene, "layout": cfg.layout, "agents": world.info.n_drones, "density": cfg.density,
            "seed": cfg.seed, "dynamic": cfg.dynamic, "obstacles": cfg.obstacles, "controller": cfg.controller,
            "checkpoint": cfg.checkpoint, "speed": cfg.speed, "episode_s": cfg.episode_s,
            "camera_width": kwargs.get("camera_width"), "stitch": kwargs.get("stitch")}
    t0 = time.perf_counter()
    if cfg.trajectory:
        res = load_trajectory(cfg.trajectory, world, meta)
    else:
        res = simulate(world, controller, cfg.seed, dyn, ev, gust)
    t_sim = time.perf_counter() - t0
    if cfg.save_trajectory:
        save_trajectory(cfg.save_trajectory, res, meta)
        print(f"wrote {cfg.save_trajectory}: {res.steps} steps, simulate {t_sim:.1f} s "
              f"(SR {100 * res.metrics['sr']:.1f} %)")
        if not cfg.out:
            return 0
    if not cfg.out:
        raise RenderError("--out is required unless --save-trajectory is given")
    traj = Trajectory.from_steps(world.info, res.trajectory, dyn)
    sensor = controller_sensor(controller) or SensorConfig()
    pano = getattr(controller, "pano", None) or PanoramaConfig()
    title = f"{cfg.controller}  N={world.info.n_drones}  {layout}"
    samples = None
    if cfg.out.lower().endswith(".png"):
        t_at = 0.5 * traj.t[-1] if cfg.at is None else float(cfg.at)
        samples = [int(np.clip(round(t_at / dyn.ctrl_dt), 0, traj.n_samples - 1))]
    t1 = time.perf_counter()
    frames = render_frames(world, traj, video, title, sensor if sensor.n_cams > 1 else SensorConfig(), pano, dyn,
                           samples=samples)
    write_frames(frames, cfg.out, video.fps)
    t_render = time.perf_counter() - t1
    m = res.metrics
    print(f"wrote {cfg.out}: {len(frames)} frame(s) {frames[0].shape[1]}x{frames[0].shape[0]}; episode "
          f"{traj.t[-1]:.1f} s, SR {100 * m['sr']:.1f} %, arrival {100 * m['arrival']:.1f} %; "
          + (f"trajectory from {cfg.trajectory} (simulated in {res.wall_s:.1f} s there)"
             if cfg.trajectory else f"simulate {t_sim:.1f} s") + f", render {t_render:.1f} s")
    return 0


__all__ = ["RenderConfig", "VideoConfig", "Trajectory", "CameraPose", "RenderScene", "PanoramaProbe", "render_frames",
           "write_frames", "overlay_frame", "draw_collision_marks", "replay_thrust", "frame_samples", "run",
           "gl_backend_available", "RenderError"]
