"""`panodp render`: offscreen video (MP4 / GIF) or picture (PNG) of one episode, rendered from its recorded trajectory.

This module holds the command's options (`RenderConfig`, its `VideoConfig`), the frame loop and `run(cfg)`; the
pieces live in modules of one job each. Pipeline (rendering never slows the simulation):

1. Build the scene (`layouts.make_scene` for --layout, or `mjcf_io.load_scene_world` for --scene FILE) and run the
   whole episode first with `replay.simulate` (`studies.episode.run_episode(record=True)`, jitted rollout chunks),
   or load it with `replay.load_trajectory`.
2. `replay.Trajectory.from_steps` turns the recorded `env.StepInfo` into NumPy samples k = 0..T at t = k ctrl_dt
   (k = 0 is the initial hover) with the attitude of every drone.
3. `render_model.RenderScene` is a separate render model (the scene with one mocap quadrotor per drone, goal
   markers, a checker floor and a sky), drawn by `mujoco.Renderer` offscreen (`gl.py`: MUJOCO_GL=egl or osmesa,
   chosen automatically when there is no display) from the overhead or chase camera (`render_camera.py`).
4. `overlays.py` draws into the NumPy frame with PIL: a red X over collided (frozen) drones, time / live SR / counts
   in a corner, and a strip of panoramic depth tiles of a few drones computed at render time from the recorded
   states (log depth, near = bright); short trails are drawn in 3D by the render model.

Colours: flying blue, arrived green, collided red. Frames are written with mediapy (MP4), PIL (GIF, PNG).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Sequence, Tuple

from panodp_mjx.studies import gl  # noqa: F401  first: picks MUJOCO_GL before mujoco is imported

import numpy as np
from PIL import Image
from tqdm.auto import tqdm

from panodp_mjx.config import (DynamicsConfig, EvalConfig, PanoramaConfig, SceneConfig, SensorConfig, _check,
                               _check_episode_s, _check_finite, _check_policy_option_fields, _check_scene_fields,
                               _is_int, random_speed_field)
from panodp_mjx.errors import RenderError
from panodp_mjx.studies import replay
from panodp_mjx.studies.overlays import PanoramaProbe, compose, depth_tile, overlay_frame, strip_layout
from panodp_mjx.studies.render_camera import auto_drone_scale, chase_camera, chase_yaws, overhead_camera
from panodp_mjx.studies.render_model import RenderScene
from panodp_mjx.studies.replay import Trajectory
from panodp_mjx.sim.world import World

VIEWS = ("overhead", "chase")
RENDER_LAYOUTS = ("circle-swap", "bamboo")
MIN_FRAME_PX, MAX_FRAME_PX = 16, 8192
MIN_MAIN_VIEW_PX = 16  # the main view above the depth tiles is at least this many pixels high
DEFAULT_PANO_TILES = 4  # depth tiles shown by default in the overhead view (spread over the swarm)
TRAIL_POINTS = 20  # a trail is drawn through about this many recorded samples
EXTRA_GEOM_SLACK = 64  # spare scene geoms beyond the model's and the trails' (overlays drawn in 3D)
GIF_COLOURS = 128  # palette size of a GIF (median cut)
VIDEO_EXTENSIONS = (".mp4", ".mov", ".mkv", ".webm")


# ---------------------------------------------------------------------------------------------------------------
# Options.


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
    speed: float | None = random_speed_field(2.0)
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
        _check_scene_fields(self, c, RENDER_LAYOUTS)
        _check(self.controller in CONTROLLER_NAMES, c, "controller",
               f"unknown controller {self.controller!r}; allowed: {', '.join(CONTROLLER_NAMES)}")
        _check_policy_option_fields(self, c)
        policy_kwargs(self.controller, self._policy_options(), name=lambda key: f"{c}.{key}:")
        _check(self.speed is None or self.speed > 0, c, "speed", f"must be > 0 (m/s) or null, got {self.speed!r}")
        _check_episode_s(self, c)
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


# ---------------------------------------------------------------------------------------------------------------
# Frames.


def frame_samples(traj: Trajectory, cfg: VideoConfig, ctrl_dt: float) -> np.ndarray:
    """Trajectory sample index of every video frame (nearest sample at sim time = video time * speedup), plus
    hold_s of the last sample; cut to max_frames."""
    duration = traj.t[-1]
    n_play = int(math.floor(duration * cfg.fps / cfg.speedup + 1e-9)) + 1
    t_sim = np.arange(n_play) * cfg.speedup / cfg.fps
    idx = np.minimum(np.rint(t_sim / ctrl_dt).astype(int), traj.n_samples - 1)
    idx = np.concatenate([idx, np.full(int(round(cfg.hold_s * cfg.fps)), traj.n_samples - 1, int)])
    return idx[: cfg.max_frames] if cfg.max_frames > 0 else idx


def default_pano_agents(n: int, cfg: VideoConfig) -> tuple[int, ...]:
    """Drones shown in the strip: the chase agent, or 4 spread over the swarm (fewer for small swarms)."""
    if cfg.pano_agents is not None:
        return tuple(int(a) for a in cfg.pano_agents)
    if cfg.view == "chase":
        return (cfg.agent,)
    k = min(DEFAULT_PANO_TILES, n)
    return tuple(sorted({int(i * n / k) for i in range(k)}))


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
    if height_main < MIN_MAIN_VIEW_PX:
        raise RenderError(f"--height {cfg.height} leaves no room for the main view above {len(agents)} panorama tiles")
    fovy = float(world.model.vis.global_.fovy)
    cam = overhead_camera(info, width, height_main, cfg.elevation_deg, fovy)
    scale = cfg.drone_scale or (auto_drone_scale(info, cam, fovy, height_main) if cfg.view == "overhead" else 1.0)
    rs = RenderScene(world.spec, info, width, height, scale, msaa=cfg.msaa, frusta=cfg.frusta,
                     shadows=cfg.view != "chase")
    trail_n = max(0, int(round(cfg.trail_s / dyn.ctrl_dt)))
    trail_stride = max(1, trail_n // TRAIL_POINTS)
    rs.open(height_main, width, n * (trail_n // trail_stride + 2) + EXTRA_GEOM_SLACK)
    if cfg.view == "overhead":
        rs.camera = cam
    else:
        rs.camera = chase_camera(info.drone_radius)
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
        imgs = [Image.fromarray(f).quantize(colors=GIF_COLOURS, method=Image.Quantize.MEDIANCUT) for f in frames]
        imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(round(1000 / fps)), loop=0,
                     optimize=True)
    elif ext in VIDEO_EXTENSIONS:
        import imageio_ffmpeg
        import mediapy
        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
        mediapy.write_video(path, np.stack(frames), fps=fps)
    else:
        raise RenderError(f"--out {path}: unknown extension {ext!r}; use .mp4, .gif or .png")
    return path


# ---------------------------------------------------------------------------------------------------------------
# `panodp render`.


def run(cfg: RenderConfig) -> int:
    """`panodp render`: simulates (or loads) the episode of `cfg`, then writes its video / picture / trajectory."""
    import time
    from panodp_mjx.studies.episode import controller_sensor
    from panodp_mjx import mjcf_input
    from panodp_mjx.sim import layouts, mjcf_io
    from panodp_mjx.controllers import make

    video = cfg.video
    dyn, gust, layout = DynamicsConfig(), None, cfg.layout
    if cfg.scene:
        world = mjcf_io.load_scene_world(mjcf_input.allow_outside(cfg.scene, cfg.allow_outside_includes))
        layout = os.path.basename(cfg.scene)
    else:
        scfg = SceneConfig(layout=cfg.layout, n_agents=cfg.agents, density=cfg.density, seed=cfg.seed,
                           dynamic_fraction=cfg.dynamic)
        world = layouts.make_scene(scfg, dyn, obstacles_xml=mjcf_input.allow_outside(cfg.obstacles,
                                                                                    cfg.allow_outside_includes))
        if cfg.layout == "bamboo":
            from panodp_mjx.sim import bamboo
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
        res = replay.load_trajectory(cfg.trajectory, world, meta)
    else:
        res = replay.simulate(world, controller, cfg.seed, dyn, ev, gust)
    t_sim = time.perf_counter() - t0
    if cfg.save_trajectory:
        replay.save_trajectory(cfg.save_trajectory, res, meta)
        print(f"wrote {cfg.save_trajectory}: {res.steps} steps, simulate {t_sim:.1f} s "
              f"(SR {100 * res.metrics['sr']:.1f} %)")
        if not cfg.out:
            return 0
    if not cfg.out:
        raise RenderError("--out is required unless --save-trajectory is given")
    traj = replay.Trajectory.from_steps(world.info, res.trajectory, dyn)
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


__all__ = ["RenderConfig", "VideoConfig", "run", "render_frames", "write_frames", "frame_samples",
           "default_pano_agents"]
