"""What `panodp render` draws over a rendered frame: a red X over collided (frozen) drones, time / live SR / counts
and a state legend (HUD), and a strip of panoramic depth tiles of a few drones.

The drawing is pure NumPy / PIL (testable without OpenGL). The tiles' panoramas are computed at render time from
the recorded states by `PanoramaProbe`, with the simulator's own ray casting and stitching (`sensing.sense_depth` +
`panorama.stitch`), and drawn as log depth, near = bright.
"""

from __future__ import annotations

import math
from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from PIL import Image, ImageDraw, ImageFont

from panodp_mjx.sim import dynamics, panorama, raycast, sensing
from panodp_mjx.config import DynamicsConfig, PanoramaConfig, SensorConfig
from panodp_mjx.studies.render_camera import CameraPose
from panodp_mjx.studies.replay import STATE_RGBA, Trajectory, mocap_positions
from panodp_mjx.sim.world import WorldInfo

MARK_RGB = (235, 20, 20)  # collided-drone X
MARK_MIN_HALF_PX = 4.0  # the X's half size (pixels): at least this, else MARK_HALF_PER_PX x the frame's shorter
MARK_HALF_PER_PX = 0.014  # side + MARK_HALF_PAD_PX
MARK_HALF_PAD_PX = 2.0
HUD_TEXT_PER_FRAME = 32  # HUD text height = frame height / this (pixels), at least HUD_MIN_TEXT_PX
HUD_MIN_TEXT_PX = 10
HUD_BOX_RGBA = (0, 0, 0, 150)  # translucent black behind the HUD text ...
LEGEND_BOX_RGBA = (0, 0, 0, 120)  # ... and behind each legend entry
TEXT_RGBA = (255, 255, 255, 255)
TILE_LABEL_PX = 14  # height of a depth tile's label bar (pixels)
TILE_BG_RGB = (20, 20, 24)
TILE_TEXT_RGB = (230, 230, 230)
MIN_TILE_PX = 4  # a depth tile's panorama is at least this many pixels high
DEPTH_COLORMAP = "magma"  # matplotlib colour map of the log depth (near = bright)
WIDE_FRAME_PX = 960  # frames at least this wide hold 4 depth tiles a row, narrower ones 2
STRIP_BG_GRAY = 12  # background grey level (0-255) of the tile strip


# ---------------------------------------------------------------------------------------------------------------
# Drawing (pure NumPy / PIL).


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
    return max(MARK_MIN_HALF_PX, MARK_HALF_PER_PX * min(width, height) + MARK_HALF_PAD_PX)


def draw_hud(img: Image.Image, lines: Sequence[str], legend: bool = True) -> None:
    """Text box in the top-left corner and a state legend in the bottom-left corner of the image."""
    draw = ImageDraw.Draw(img, "RGBA")
    size = max(HUD_MIN_TEXT_PX, int(img.height / HUD_TEXT_PER_FRAME))
    font = _font(size)
    pad = max(3, size // 3)
    widths = [draw.textlength(s, font=font) for s in lines]
    box_h = len(lines) * (size + 2) + 2 * pad
    draw.rectangle([0, 0, max(widths, default=0) + 2 * pad, box_h], fill=HUD_BOX_RGBA)
    for j, s in enumerate(lines):
        draw.text((pad, pad + j * (size + 2)), s, fill=TEXT_RGBA, font=font)
    if not legend:
        return
    y = img.height - size - 2 * pad
    x = pad
    for label, rgba in zip(("flying", "arrived", "collided"), STATE_RGBA):
        colour = tuple(int(255 * c) for c in rgba[:3]) + (255,)
        draw.rectangle([x - 2, y - 2, x + size * 0.7 + draw.textlength(label, font=font) + size * 0.6, y + size + 2],
                       fill=LEGEND_BOX_RGBA)
        draw.ellipse([x, y + size * 0.2, x + size * 0.6, y + size * 0.8], fill=colour)
        draw.text((x + size * 0.8, y), label, fill=TEXT_RGBA, font=font)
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
    rgb = (colormaps[DEPTH_COLORMAP](x)[..., :3] * 255).astype(np.uint8)
    h = max(MIN_TILE_PX, int(round(width * pano_m.shape[0] / pano_m.shape[1])))
    img = Image.fromarray(rgb).resize((width, h), Image.NEAREST)
    tile = Image.new("RGB", (width, h + TILE_LABEL_PX), TILE_BG_RGB)
    tile.paste(img, (0, TILE_LABEL_PX))
    draw = ImageDraw.Draw(tile)
    font = _font(TILE_LABEL_PX - 3)
    colour = tuple(int(255 * c) for c in STATE_RGBA[state][:3])
    draw.rectangle([2, 2, TILE_LABEL_PX - 3, TILE_LABEL_PX - 3], fill=colour)
    draw.text((TILE_LABEL_PX + 1, 1), f"{label}  front | right | back | left", fill=TILE_TEXT_RGB, font=font)
    if collided:
        draw_collision_marks(tile, np.array([[width / 2, h / 2 + TILE_LABEL_PX]]), np.array([True]), h / 3)
    return np.asarray(tile)


def strip_layout(width: int, n_tiles: int, pano_hw: tuple[int, int]) -> tuple[int, int, int]:
    """(columns, tile width, strip height) of the panorama strip for n_tiles tiles under a frame `width` wide."""
    if n_tiles == 0:
        return 0, 0, 0
    cols = min(n_tiles, 4 if width >= WIDE_FRAME_PX else 2 if n_tiles > 1 else 1)
    tile_w = width // cols
    tile_h = max(MIN_TILE_PX, int(round(tile_w * pano_hw[0] / pano_hw[1]))) + TILE_LABEL_PX
    rows = -(-n_tiles // cols)
    return cols, tile_w, rows * tile_h


def compose(main: np.ndarray, tiles: Sequence[np.ndarray], width: int, height: int, cols: int) -> np.ndarray:
    """Stacks the main view on top of the tile grid into a (height, width, 3) frame."""
    out = np.full((height, width, 3), STRIP_BG_GRAY, np.uint8)
    out[: main.shape[0], : main.shape[1]] = main
    y0 = main.shape[0]
    for j, tile in enumerate(tiles):
        r, c = divmod(j, cols)
        th, tw = tile.shape[:2]
        y, x = y0 + r * th, c * tw
        out[y:y + th, x:x + tw] = tile[: max(0, height - y), : max(0, width - x)]
    return out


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
