"""The render model of `panodp render`: a copy of the scene with one mocap quadrotor per drone, drawn offscreen.

`RenderScene` decorates a copy of the scene's MjSpec: one mocap body per drone carrying the `quadrotor.add_visual`
geoms (the simulated drone bodies are hidden), goal markers (green discs on the floor below the goals), a checker
floor and a sky. Every frame sets the mocap poses, moving obstacles and state colours, then renders with
`mujoco.Renderer` (offscreen: MUJOCO_GL=egl or osmesa, `gl.py`); `add_trails` draws short 3D trails into the scene.
"""

from __future__ import annotations

import os

from panodp_mjx.studies.gl import GL_HELP  # first: picks MUJOCO_GL before mujoco is imported

import mujoco
import numpy as np

from panodp_mjx.sim import quadrotor
from panodp_mjx.errors import RenderError
from panodp_mjx.studies.render_camera import CameraPose
from panodp_mjx.studies.replay import STATE_RGBA, mocap_positions
from panodp_mjx.sim.world import WorldInfo, drone_name

GOAL_GROUP = 3  # goal markers (render model only): translucent discs on the floor below every goal
GOAL_MARK_Z_M = 0.02
GOAL_MARK_RADIUS_R = 0.5  # goal disc radius in (scaled) drone radii ...
GOAL_MARK_MIN_RADIUS_M = 0.1  # ... and at least this (m)
GOAL_MARK_HALF_HEIGHT_M = 0.01
GOAL_MARK_RGBA = (0.15, 0.75, 0.3, 0.35)  # translucent "arrived" green
VISIBLE_GROUPS = (1, 0, 1, 1, 0, 0)  # geom groups drawn: obstacles 0, visuals 2, goal marks 3 (drone proxies 1 not)
RENDER_PREFIX = "render_"
FLOOR_RGB = ([0.36, 0.38, 0.4], [0.31, 0.33, 0.35])  # checker floor of the render model
FLOOR_CHECK_M = 2.0  # side of one floor check (m)
QUALITY_SLICES, QUALITY_STACKS = 12, 6  # tessellation of round geoms in large render models (MuJoCo: 28, 16)
COARSE_ABOVE_GEOMS = 1000
SHADOW_SIZE = 2048  # shadow map (MuJoCo default 4096): software GL cost grows fast with it
HEADLIGHT_LEVEL = 0.3  # headlight ambient and diffuse intensity (0-1, each RGB channel)
MIN_ZFAR = 200.0  # far clipping plane at least this many model extents away (MuJoCo visual.map.zfar)
SKY_RGB = ([0.55, 0.7, 0.9], [0.95, 0.97, 1.0])  # gradient sky box, top and bottom colour
TEXTURE_PX = 256  # side of the builtin sky-face and floor textures (pixels; the sky box stacks 6 faces)
TRAIL_ALPHA = (0.15, 0.9)  # trail opacity at its oldest and newest segment


def _add_floor_and_sky(spec: mujoco.MjSpec) -> None:
    """Checker texture on the floor plane (if any) and a gradient skybox (render model only)."""
    spec.add_texture(name=f"{RENDER_PREFIX}sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=SKY_RGB[0], rgb2=SKY_RGB[1],
                     width=TEXTURE_PX, height=6 * TEXTURE_PX)
    spec.add_texture(name=f"{RENDER_PREFIX}grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=FLOOR_RGB[0], rgb2=FLOOR_RGB[1],
                     width=TEXTURE_PX, height=TEXTURE_PX)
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
      width, height: largest frame size in pixels (the offscreen buffer is at least this big).
      drone_scale: visual size multiplier of the quadrotors.
      msaa: offscreen multisamples (0 = none). frusta: draw the four camera marks on every drone.
      shadows: lights cast shadows (off for close-ups: large scenes show shadow-map acne there).
    Call `open` before `render`, `close` when done.
    """

    def __init__(self, spec: mujoco.MjSpec, info: WorldInfo, width: int, height: int, drone_scale: float, *,
                 msaa: int, frusta: bool, shadows: bool):
        spec = mujoco.MjSpec.from_string(spec.to_xml())
        spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), width)
        spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), height)
        spec.visual.headlight.ambient = [HEADLIGHT_LEVEL] * 3
        spec.visual.headlight.diffuse = [HEADLIGHT_LEVEL] * 3
        spec.visual.map.zfar = max(float(spec.visual.map.zfar), MIN_ZFAR)
        # Software GL (llvmpipe) cost grows with triangles and samples: large scenes get coarser round geoms.
        if len(spec.geoms) > COARSE_ABOVE_GEOMS:
            spec.visual.quality.numslices = QUALITY_SLICES
            spec.visual.quality.numstacks = QUALITY_STACKS
        spec.visual.quality.offsamples = msaa
        spec.visual.quality.shadowsize = SHADOW_SIZE
        if not shadows:
            for light in spec.lights:
                light.castshadow = False
        _add_floor_and_sky(spec)
        r = info.drone_radius
        for i in range(info.n_drones):
            name = f"{RENDER_PREFIX}{drone_name(i)}"
            body = spec.worldbody.add_body(name=name, pos=list(info.start_w[i]), mocap=True)
            quadrotor.add_visual(body, r, frusta=frusta, scale=drone_scale)
            spec.worldbody.add_geom(name=f"{RENDER_PREFIX}goal_{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                    size=[max(GOAL_MARK_RADIUS_R * r * drone_scale, GOAL_MARK_MIN_RADIUS_M),
                                          GOAL_MARK_HALF_HEIGHT_M, 0.0],
                                    pos=[float(info.goal_w[i, 0]), float(info.goal_w[i, 1]), GOAL_MARK_Z_M],
                                    rgba=list(GOAL_MARK_RGBA), group=GOAL_GROUP, contype=0, conaffinity=0)
        self.model = spec.compile()
        m = self.model
        self.data = mujoco.MjData(m)
        self.info = info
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
        self.option.geomgroup[:] = VISIBLE_GROUPS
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
    fade = np.linspace(*TRAIL_ALPHA, length - 1)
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
