"""Typed, frozen configuration dataclasses for every concern, validated at construction and at load."""

from __future__ import annotations

import dataclasses
import math
import os
import types
import typing
from typing import Any, Mapping, Sequence, Tuple, TypeVar

import yaml

from panodp_mjx.errors import ConfigError

T = TypeVar("T")

# Largest swarm a scene may hold: the circle swap at N = 4096 has a 163 m ring on 4 layers; pairwise checks and
# per-drone sensing grow with N (bounded here, before anything is allocated).
MAX_AGENTS = 4096
# Largest obstacle density rho_obs (spheres per density_area_m2): ~ a sphere per 2 m^2, far past where the
# rejection sampler can still keep starts and goals clear.
MAX_DENSITY = 10.0
# Most maps one evaluation run may ask for (each map is a generated scene and an episode).
MAX_MAPS = 1000
# Longest episode a study may ask for, s (the paper protocol's longest automatic length is 120 s).
MAX_EPISODE_S = 3600.0
# Largest scene / run seed (numpy's seed range).
MAX_SEED = 2**31 - 1
# The words that ask for random per-drone speeds where a speed field is `null` in a config.
RANDOM_SPEED_WORDS = ("rand", "random")


def _check(cond: bool, cls: str, field: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{cls}.{field}: {msg}")


def _is_int(v) -> bool:
    """An int that is not a bool (YAML / --set values arrive typed)."""
    return isinstance(v, int) and not isinstance(v, bool)


def _check_scene_fields(cfg: Any, cls: str, layouts: Sequence[str]) -> None:
    """The scene fields a study config shares (layout, agents, density, seed, dynamic), checked by name."""
    _check(cfg.layout in layouts, cls, "layout", f"{cfg.layout!r} is not one of {', '.join(map(repr, layouts))}")
    _check(_is_int(cfg.agents) and 1 <= cfg.agents <= MAX_AGENTS, cls, "agents",
           f"must be an integer in [1, {MAX_AGENTS}], got {cfg.agents!r}")
    _check(0 <= cfg.density <= MAX_DENSITY, cls, "density", f"must lie in [0, {MAX_DENSITY:g}], got {cfg.density!r}")
    _check(_is_int(cfg.seed) and 0 <= cfg.seed <= MAX_SEED, cls, "seed",
           f"must be an integer in [0, {MAX_SEED}], got {cfg.seed!r}")
    _check(0 <= cfg.dynamic <= 1, cls, "dynamic", f"must lie in [0, 1], got {cfg.dynamic!r}")


def _check_episode_s(cfg: Any, cls: str) -> None:
    """A study's `episode_s`: null (the automatic length) or a length in (0, MAX_EPISODE_S] s."""
    v = cfg.episode_s
    _check(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= MAX_EPISODE_S), cls,
           "episode_s", f"must be in (0, {MAX_EPISODE_S:g}] (s) or null, got {v!r}")


def random_speed_field(default: float | None = None) -> Any:
    """A speed field (m/s) whose `null` means random per-drone speeds; 'rand' / 'random' are read as null."""
    return dataclasses.field(default=default, metadata={"aliases": {w: None for w in RANDOM_SPEED_WORDS}})


def _check_policy_option_fields(cfg: Any, cls: str) -> None:
    """The learned-policy options a study config shares (camera_width, backend, stitch), checked by name.

    Which controller each option applies to is checked by `controllers.base.policy_kwargs`.
    """
    _check(cfg.camera_width is None or (_is_int(cfg.camera_width) and cfg.camera_width >= 1), cls,
           "camera_width", f"must be an integer >= 1 or null, got {cfg.camera_width!r}")
    _check(cfg.backend is None or cfg.backend in SENSOR_BACKENDS, cls, "backend",
           f"{cfg.backend!r} is not one of {', '.join(map(repr, SENSOR_BACKENDS))}")
    _check(cfg.stitch is None or cfg.stitch in STITCH_MODES, cls, "stitch",
           f"{cfg.stitch!r} is not one of {', '.join(map(repr, STITCH_MODES))}")


def _check_finite(obj: Any, cls: str) -> None:
    """Refuses NaN and +-inf in every float field (and float tuple) of the dataclass `obj`, naming the field."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        values = v if isinstance(v, (tuple, list)) else (v,)
        if any(isinstance(x, float) and not math.isfinite(x) for x in values):
            raise ConfigError(f"{cls}.{f.name}: must be finite, got {v!r}")


@dataclasses.dataclass(frozen=True)
class WindConfig:
    """Stochastic spatio-temporal wind of the bamboo forest (panodp_mjx/sim/wind.py; docs/SCENES.md).

    u(x, t) = mean_mps + turbulence + gusts, world frame, m/s, added to the per-episode constant wind.

    Attributes:
      mean_mps: mean of the turbulence part (world x, y, z).
      std_mps: per-component standard deviation of the turbulence (a Gaussian random field).
      corr_length_m: correlation length l: corr(r) = exp(-|r|^2 / (2 l^2)) at equal times.
      corr_time_s: correlation time tau: corr(s) = exp(-s^2 / (2 tau^2)) at one point.
      n_modes: random Fourier modes K of the turbulence.
      gust_rate_hz: expected gusts per second (0 = no gusts).
      gust_amplitude_mps: (min, max) peak gust speed, uniform.
      gust_duration_s: length T of one "1 - cos" gust.
      gust_radius_m: spatial scale R of a gust (Gaussian blob, advected with mean_mps).
      horizon_s: gusts are drawn on [0, horizon_s].
    """

    mean_mps: Tuple[float, float, float] = (0.5, 0.0, 0.0)
    std_mps: Tuple[float, float, float] = (0.8, 0.8, 0.2)
    corr_length_m: float = 3.0
    corr_time_s: float = 2.0
    n_modes: int = 64
    gust_rate_hz: float = 0.1
    gust_amplitude_mps: Tuple[float, float] = (1.5, 3.0)
    gust_duration_s: float = 2.0
    gust_radius_m: float = 5.0
    horizon_s: float = 300.0

    def __post_init__(self):
        c = "WindConfig"
        _check_finite(self, c)
        _check(len(self.mean_mps) == 3, c, "mean_mps", "must be three numbers")
        _check(len(self.std_mps) == 3 and min(self.std_mps) >= 0, c, "std_mps", "must be three numbers >= 0")
        _check(self.corr_length_m > 0, c, "corr_length_m", "must be > 0")
        _check(self.corr_time_s > 0, c, "corr_time_s", "must be > 0")
        _check(isinstance(self.n_modes, int) and self.n_modes >= 1, c, "n_modes", "must be an integer >= 1")
        _check(self.gust_rate_hz >= 0, c, "gust_rate_hz", "must be >= 0")
        lo, hi = self.gust_amplitude_mps
        _check(0 <= lo <= hi, c, "gust_amplitude_mps", f"must satisfy 0 <= min <= max, got {(lo, hi)}")
        _check(self.gust_duration_s > 0, c, "gust_duration_s", "must be > 0")
        _check(self.gust_radius_m > 0, c, "gust_radius_m", "must be > 0")
        _check(self.horizon_s > 0, c, "horizon_s", "must be > 0")


@dataclasses.dataclass(frozen=True)
class BambooConfig:
    """Bamboo-forest OOD layout (panodp_mjx/sim/bamboo.py; docs/SCENES.md). Lengths in m, angles in degrees.

    Attributes:
      pattern: 'swap' (two groups cross a rectangular forest from opposite sides) or 'circle' (a circle swap
        around and through a disc-shaped forest).
      forest_length_m: forest extent along the crossing direction (world x before the scene yaw), 'swap'.
      forest_width_m: minimum forest extent across (y); widened to fit the drone lines, 'swap'.
      entry_gap_m: distance from the forest edge to the start / goal lines (or ring).
      max_line_width_m: a start line longer than this is split into altitude layers (layer_gap_m apart).
      stalks_per_m2: stalk density at SceneConfig.density = 1 (stalks = stalks_per_m2 * density * area).
      stalk_diameter_m: (min, max) stalk diameter, uniform.
      stalk_height_m: (min, max) stalk height, uniform.
      lean_max_deg: stalks lean by U(0, lean_max_deg) in a random direction.
      segment_length_m: each stalk is a chain of collinear capsules about this long (privileged planners see
        obstacles as bounding spheres, so shorter segments give them tighter spheres); 0 = one capsule.
      leaves_per_stalk: thin box leaves per stalk (0 = none), on its upper part.
      leaf_half_size_m: leaf box half extents (length, width, thickness).
      leaf_min_height_frac: leaves hang between this fraction of the stalk height and its top.
      clear_radius_m: no stalk or leaf comes horizontally closer than this to a start or goal.
      wind: the stochastic wind field used in this layout only.
    """

    pattern: str = "swap"
    forest_length_m: float = 14.0
    forest_width_m: float = 16.0
    entry_gap_m: float = 3.0
    max_line_width_m: float = 24.0
    stalks_per_m2: float = 0.6
    stalk_diameter_m: Tuple[float, float] = (0.03, 0.07)
    stalk_height_m: Tuple[float, float] = (4.0, 9.0)
    lean_max_deg: float = 8.0
    segment_length_m: float = 1.0
    leaves_per_stalk: int = 4
    leaf_half_size_m: Tuple[float, float, float] = (0.12, 0.02, 0.002)
    leaf_min_height_frac: float = 0.6
    clear_radius_m: float = 2.0
    wind: WindConfig = WindConfig()

    def __post_init__(self):
        c = "BambooConfig"
        _check_finite(self, c)
        _check(self.pattern in ("swap", "circle"), c, "pattern", f"{self.pattern!r} is not 'swap' or 'circle'")
        for name in ("forest_length_m", "forest_width_m", "max_line_width_m"):
            _check(getattr(self, name) > 0, c, name, "must be > 0")
        _check(self.entry_gap_m >= 0, c, "entry_gap_m", "must be >= 0")
        _check(self.stalks_per_m2 >= 0, c, "stalks_per_m2", "must be >= 0")
        for name in ("stalk_diameter_m", "stalk_height_m"):
            lo, hi = getattr(self, name)
            _check(0 < lo <= hi, c, name, f"must satisfy 0 < min <= max, got {(lo, hi)}")
        _check(0 <= self.lean_max_deg < 45, c, "lean_max_deg", "must lie in [0, 45)")
        _check(self.segment_length_m >= 0, c, "segment_length_m", "must be >= 0")
        _check(isinstance(self.leaves_per_stalk, int) and self.leaves_per_stalk >= 0, c, "leaves_per_stalk",
               "must be an integer >= 0")
        _check(len(self.leaf_half_size_m) == 3 and min(self.leaf_half_size_m) > 0, c, "leaf_half_size_m",
               "must be three numbers > 0")
        _check(0 <= self.leaf_min_height_frac <= 1, c, "leaf_min_height_frac", "must lie in [0, 1]")
        _check(self.clear_radius_m >= 0, c, "clear_radius_m", "must be >= 0")


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """Circle-swap / training-world geometry. Lengths in metres; see docs/STRESS-BENCHMARK.md.

    Attributes:
      layout: 'circle-swap', 'train' or 'bamboo'.
      n_agents: number of drones N (>= 1).
      density: obstacle density rho_obs, spheres per `density_area_m2` of crossing-disc area (>= 0).
      density_area_m2: the area unit of rho_obs.
      spacing_m: minimum arc spacing between neighbouring start positions on one ring layer.
      min_ring_radius_m: smallest ring radius.
      layer_height_m: altitude of the first layer; layer_gap_m: vertical distance between layers.
      clear_radius_m: obstacle-free disc around every start and goal.
      obstacle_radius_m: (min, max) sphere radius.
      dynamic_fraction: fraction of obstacles that are mocap bodies moving on a pattern.
      yaw_rad: rotation psi of the whole scene about z (applied after layout).
      drone_radius_m: collision-proxy sphere radius of every drone.
      seed: RNG seed of the layout.
      ring_radius_per_sqrt_agent_m: k in the ring radius R(N) = max(min_ring_radius_m, k sqrt(N)).
      train_group_size: (min, max) active drones per training world (inclusive).
      train_side_distance_m: (min, max) distance D between the two sides a training group swaps.
      train_drone_gap_m: (min, max) gap between neighbouring drones on one side of a training world.
      train_altitude_m: (min, max) start / goal altitude in training worlds.
      train_density: (min, max) obstacle density rho_obs of training worlds (unit: see `density`).
      train_clear_radius_m: obstacle-free disc around every training start and goal.
      train_yaw_max_rad: psi_max of the random scene rotation psi ~ U(-psi_max, psi_max) (paper Sec. III-F).
      bamboo: bamboo-forest layout and its wind (layout 'bamboo' only).
    """

    layout: str = "circle-swap"
    n_agents: int = 64
    density: float = 1.0
    density_area_m2: float = 20.0
    spacing_m: float = 2.0
    min_ring_radius_m: float = 15.0
    layer_height_m: float = 2.0
    layer_gap_m: float = 1.5
    clear_radius_m: float = 2.0
    obstacle_radius_m: Tuple[float, float] = (0.4, 1.2)
    dynamic_fraction: float = 0.0
    yaw_rad: float = 0.0
    drone_radius_m: float = 0.15
    seed: int = 0
    ring_radius_per_sqrt_agent_m: float = 2.55
    train_group_size: Tuple[int, int] = (4, 8)
    train_side_distance_m: Tuple[float, float] = (10.0, 20.0)
    train_drone_gap_m: Tuple[float, float] = (1.0, 2.0)
    train_altitude_m: Tuple[float, float] = (1.0, 3.0)
    train_density: Tuple[float, float] = (0.5, 2.5)
    train_clear_radius_m: float = 1.0
    train_yaw_max_rad: float = 0.75
    bamboo: BambooConfig = BambooConfig()

    def __post_init__(self):
        c = "SceneConfig"
        _check_finite(self, c)
        _check(self.layout in ("circle-swap", "train", "bamboo"), c, "layout",
               f"{self.layout!r} is not one of 'circle-swap', 'train', 'bamboo'")
        _check(isinstance(self.n_agents, int) and not isinstance(self.n_agents, bool)
               and 1 <= self.n_agents <= MAX_AGENTS, c, "n_agents",
               f"must be an integer in [1, {MAX_AGENTS}], got {self.n_agents!r}")
        _check(0 <= self.density <= MAX_DENSITY, c, "density", f"must lie in [0, {MAX_DENSITY:g}], got {self.density!r}")
        _check(isinstance(self.seed, int) and self.seed >= 0, c, "seed", f"must be an integer >= 0, got {self.seed!r}")
        _check(self.density_area_m2 > 0, c, "density_area_m2", "must be > 0")
        _check(self.spacing_m > 2 * self.drone_radius_m, c, "spacing_m",
               f"must exceed two drone radii ({2 * self.drone_radius_m} m), got {self.spacing_m}")
        lo, hi = self.obstacle_radius_m
        _check(0 < lo <= hi, c, "obstacle_radius_m", f"must satisfy 0 < min <= max, got {self.obstacle_radius_m}")
        _check(0.0 <= self.dynamic_fraction <= 1.0, c, "dynamic_fraction", "must lie in [0, 1]")
        _check(self.drone_radius_m > 0, c, "drone_radius_m", "must be > 0")
        _check(self.min_ring_radius_m > 0, c, "min_ring_radius_m", f"must be > 0, got {self.min_ring_radius_m}")
        _check(self.ring_radius_per_sqrt_agent_m > 0, c, "ring_radius_per_sqrt_agent_m", "must be > 0")
        _check(self.layer_gap_m > 0, c, "layer_gap_m", f"must be > 0, got {self.layer_gap_m}")
        _check(self.clear_radius_m >= 0, c, "clear_radius_m", f"must be >= 0, got {self.clear_radius_m}")
        g_lo, g_hi = self.train_group_size
        _check(isinstance(g_lo, int) and isinstance(g_hi, int) and 1 <= g_lo <= g_hi, c, "train_group_size",
               f"must be integers with 1 <= min <= max, got {self.train_group_size}")
        for name in ("train_side_distance_m", "train_drone_gap_m", "train_altitude_m"):
            lo, hi = getattr(self, name)
            _check(0 < lo <= hi, c, name, f"must satisfy 0 < min <= max, got {(lo, hi)}")
        lo, hi = self.train_density
        _check(0 <= lo <= hi, c, "train_density", f"must satisfy 0 <= min <= max, got {(lo, hi)}")
        _check(self.train_clear_radius_m >= 0, c, "train_clear_radius_m", "must be >= 0")
        _check(self.train_yaw_max_rad >= 0, c, "train_yaw_max_rad", "must be >= 0")


@dataclasses.dataclass(frozen=True)
class DynamicsConfig:
    """Point-mass quadrotor in MJX. Control period ctrl_dt = 1/ctrl_hz, physics step ctrl_dt/n_substeps.

    The action is a desired acceleration in the world frame (controllers) or yaw frame (policy, converted
    by the env). Thrust acceleration = a_cmd - g goes through a first-order MuJoCo filter actuator
    (time constant 1/lag_rate) per axis; drag is -k_drag*(v - wind) per unit mass (joint damping + applied
    force). Randomised quantities are drawn per drone per episode from the given (min, max) ranges.

    jacobian: MuJoCo's `opt.jacobian`, which picks MJX's mass-matrix layout: "sparse" (the default: the drones'
    mass matrix is diagonal, and the sparse path is faster on the GPU and the CPU alike, docs/SPEED.md), "dense"
    or "auto" (MJX: dense below nv = 60, i.e. worlds of under 20 drones, sparse from there; the default until
    2026-12-17, so the training worlds ran dense). Sparse flies the dense trajectory to 0.1 mm. implicit_damping: Euler's implicit
    drag (MuJoCo's eulerdamp, one factorisation of M + dt D and two solves per sub-step); false integrates the
    drag explicitly (mjDSBL_EULERDAMP). Accuracy of each: docs/SPEED.md, "Sub-steps against accuracy".
    unroll_substeps: the n_substeps `mjx.step` calls of a control step as straight-line code instead of a
    `lax.scan` (the same arithmetic; on a GPU fewer, larger kernels and a longer compile: docs/SPEED.md).
    """

    ctrl_hz: float = 15.0
    n_substeps: int = 4
    mass_kg: float = 1.0
    lag_rate: Tuple[float, float] = (10.8, 13.2)  # k in a <- a_cmd(1-alpha)+a*alpha, alpha=exp(-k dt), 1/s
    drag: Tuple[float, float] = (0.3, 0.45)  # 1/s (linear drag per unit mass)
    wind_std_mps: Tuple[float, float, float] = (1.0, 1.0, 0.2)
    disturbance_std_mps2: float = 0.1
    max_accel_mps2: float = 8.0
    max_speed_mps: Tuple[float, float] = (0.75, 3.25)
    yaw_rate_radps: float = 3.0
    gravity_mps2: float = 9.81
    randomize: bool = True
    jacobian: str = "sparse"
    implicit_damping: bool = True
    unroll_substeps: bool = False

    @property
    def ctrl_dt(self) -> float:
        return 1.0 / self.ctrl_hz

    @property
    def sim_dt(self) -> float:
        return self.ctrl_dt / self.n_substeps

    def __post_init__(self):
        c = "DynamicsConfig"
        _check_finite(self, c)
        _check(self.ctrl_hz > 0, c, "ctrl_hz", "must be > 0")
        _check(isinstance(self.n_substeps, int) and self.n_substeps >= 1, c, "n_substeps", "must be an int >= 1")
        for name in ("lag_rate", "drag", "max_speed_mps"):
            lo, hi = getattr(self, name)
            _check(0 < lo <= hi, c, name, f"must satisfy 0 < min <= max, got {(lo, hi)}")
        _check(self.max_accel_mps2 > 0, c, "max_accel_mps2", "must be > 0")
        _check(len(self.wind_std_mps) == 3 and min(self.wind_std_mps) >= 0, c, "wind_std_mps",
               "must be three non-negative numbers")
        _check(self.jacobian in JACOBIANS, c, "jacobian", f"{self.jacobian!r} is not one of {', '.join(JACOBIANS)}")
        _check(isinstance(self.implicit_damping, bool), c, "implicit_damping", "must be true or false")
        _check(isinstance(self.unroll_substeps, bool), c, "unroll_substeps", "must be true or false")


JACOBIANS = ("auto", "dense", "sparse")
SENSOR_BACKENDS = ("auto", "jax", "kernel")


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Pinhole depth cameras on every drone.

    Attributes:
      cam_yaws_deg: body-frame yaw of each camera (counter-clockwise from body +x, degrees).
      fov_deg: horizontal field of view of each camera.
      width, height: pixels per camera.
      d_max_m: range clamp (no hit -> d_max_m).
      geomgroup: six flags; geoms of a group whose flag is 0 are not seen.
      max_candidates: per drone, culling tile and geom type, only the K geoms of smallest surface distance are
        ray-tested (culling; exact when K >= the number of sensed geoms of each type).
      drone_chunk: drones sensed per chunk (bounds memory); 0 = all at once.
      cull_tile_px: culling bundle: each camera image is cut into tiles of at most this many pixels a side (the
        largest divisor of the image side, or the whole side if that divisor is under half a tile), each tile gets
        its own K candidates per geom type; 0 = one bundle per camera.
      candidate_block: candidates ray-tested per scan step (memory ~ drones x rays x candidate_block).
      backend: "jax" (`raycast`, culled, the CPU path and reference), "kernel" (`depth_kernel`, the fused Pallas
        kernel, exact; Triton on GPUs, interpret mode elsewhere) or "auto" (the kernel on GPUs, jax otherwise).
        ``max_candidates``, ``drone_chunk``, ``cull_tile_px`` and ``candidate_block`` apply to "jax" only.
      kernel_candidates: "kernel" only: per drone and geom type, the nearest this many geoms within ``d_max_m``
        are tested (exact when no drone has more).
    """

    cam_yaws_deg: Tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
    fov_deg: float = 100.0
    width: int = 64
    height: int = 64
    d_max_m: float = 24.0
    geomgroup: Tuple[int, ...] = (1, 1, 0, 0, 0, 0)
    max_candidates: int = 64
    drone_chunk: int = 0
    cull_tile_px: int = 16
    candidate_block: int = 8
    backend: str = "auto"
    kernel_candidates: int = 512

    @property
    def n_cams(self) -> int:
        return len(self.cam_yaws_deg)

    @property
    def focal_px(self) -> float:
        return self.width / (2.0 * math.tan(math.radians(self.fov_deg) / 2.0))

    @property
    def cull_tile_hw(self) -> Tuple[int, int]:
        """(rows, cols) of one culling tile: the largest divisors of (height, width) <= cull_tile_px (0: image)."""
        if self.cull_tile_px <= 0:
            return self.height, self.width
        def side(n: int) -> int:  # largest divisor <= tile; the whole side if that is under half a tile
            t = max(t for t in range(1, min(self.cull_tile_px, n) + 1) if n % t == 0)
            return t if 2 * t >= min(self.cull_tile_px, n) else n
        return side(self.height), side(self.width)

    def __post_init__(self):
        c = "SensorConfig"
        _check(len(self.cam_yaws_deg) >= 1, c, "cam_yaws_deg", "needs at least one camera")
        _check(0 < self.fov_deg < 180, c, "fov_deg", f"must lie in (0, 180), got {self.fov_deg}")
        _check(self.width >= 1 and self.height >= 1, c, "width/height", "must be >= 1")
        _check(self.d_max_m > 0, c, "d_max_m", "must be > 0")
        _check(len(self.geomgroup) == 6, c, "geomgroup", "must have 6 flags")
        _check(self.max_candidates >= 1, c, "max_candidates", "must be >= 1")
        _check(self.cull_tile_px >= 0, c, "cull_tile_px", "must be >= 0")
        _check(self.candidate_block >= 1, c, "candidate_block", "must be >= 1")
        _check(self.kernel_candidates >= 1, c, "kernel_candidates", "must be >= 1")
        _check(self.backend in SENSOR_BACKENDS, c, "backend",
               f"{self.backend!r} is not one of {', '.join(repr(b) for b in SENSOR_BACKENDS)}")


def forward_sensor() -> SensorConfig:
    """The DPD-dagger sensor: one forward camera, ~79 deg horizontal FOV, 64 x 48."""
    return SensorConfig(cam_yaws_deg=(0.0,), fov_deg=79.0, width=64, height=48)


STITCH_MODES = ("bilinear", "min")


@dataclasses.dataclass(frozen=True)
class PanoramaConfig:
    """Equirectangular panorama and preprocessing (paper Sec. III-B).

    Attributes:
      height, width: panorama size before pooling (rows = elevation, cols = azimuth).
      vfov_deg: elevation span alpha_v of the panorama.
      d_min_m, d_max_m: clamp range; beta, gamma: inverse depth psi(d) = beta/d - gamma.
      noise_std: std of additive Gaussian noise on psi (training only).
      pool: (rows, cols) max-pool window applied after psi.
      failed_depth_m: depth written into a failed camera before stitching.
      stitch: how S samples a camera image: "bilinear" (the paper: bilinear interpolation of depth, then the cos^2
        blend across cameras) or "min" (the nearest of the same four corners, then the same blend). Bilinear
        depth mixes a thin obstacle with the background behind it, so a 3 cm stalk reads metres too far; "min"
        keeps it at its range (never farther than bilinear, identical on flat images).
    """

    height: int = 48
    width: int = 256
    vfov_deg: float = 80.0
    d_min_m: float = 0.3
    d_max_m: float = 24.0
    beta: float = 3.0
    gamma: float = 0.6
    noise_std: float = 0.02
    pool: Tuple[int, int] = (4, 4)
    failed_depth_m: float = 100.0
    stitch: str = "bilinear"

    def __post_init__(self):
        c = "PanoramaConfig"
        _check_finite(self, c)
        _check(self.stitch in STITCH_MODES, c, "stitch", f"must be one of {STITCH_MODES}, got {self.stitch!r}")
        _check(self.height % self.pool[0] == 0 and self.width % self.pool[1] == 0, c, "pool",
               f"must divide (height, width) = {(self.height, self.width)}, got {self.pool}")
        _check(0 < self.d_min_m < self.d_max_m, c, "d_min_m/d_max_m", "need 0 < d_min < d_max")
        _check(0 < self.vfov_deg < 180, c, "vfov_deg", "must lie in (0, 180)")


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """Circle-swap evaluation episode.

    Attributes:
      speed_mps: fixed desired speed, or None for v ~ U(max_speed_mps) per drone.
      episode_s: episode length in seconds, or None for `time_factor` * 2R / v_min.
      time_factor: see episode_s.
      max_episode_s: hard cap on the automatic length.
      arrive_radius_m: a drone within this distance of its goal has arrived.
      margin_m: safety margin: a violation is clearance < margin_m.
      freeze_on_collision: a colliding drone stops and stays as an obstacle.
      neighbour_radius_m: r_s, range of privileged neighbour state.
      input_margin_m: the margin the onboard state vector carries (the learned policies' margin input), or None
        for margin_m. Set it to keep that input inside the policies' training range when margin_m is outside it
        (the margin table's 0 m row; panodp_mjx/studies/margins.py).
      episode_speed: the speed v of the automatic length time_factor * 2R / v when the speed is random: 'min'
        (lower end of max_speed_mps; protocol v1) or 'mean' (midpoint of the range; protocol paper). A fixed
        speed_mps is used as is either way.
    """

    speed_mps: float | None = None
    episode_s: float | None = None
    time_factor: float = 1.6
    max_episode_s: float = 250.0
    arrive_radius_m: float = 1.0
    margin_m: float = 0.0
    freeze_on_collision: bool = True
    neighbour_radius_m: float = 24.0
    episode_speed: str = "min"
    input_margin_m: float | None = None

    def __post_init__(self):
        c = "EvalConfig"
        _check_finite(self, c)
        _check(self.episode_speed in ("min", "mean"), c, "episode_speed",
               f"{self.episode_speed!r} is not one of 'min', 'mean'")
        _check(self.margin_m >= 0, c, "margin_m", f"must be >= 0, got {self.margin_m!r}")
        _check(self.input_margin_m is None or self.input_margin_m >= 0, c, "input_margin_m",
               f"must be >= 0 or null, got {self.input_margin_m!r}")
        _check(self.speed_mps is None or self.speed_mps > 0, c, "speed_mps", "must be > 0 or null")
        _check(self.episode_s is None or self.episode_s > 0, c, "episode_s", "must be > 0 or null")
        _check(self.arrive_radius_m > 0, c, "arrive_radius_m", "must be > 0")


# ---------------------------------------------------------------------------------------------------------------
# Loading from dict / YAML with unknown-key and type checking.


def _coerce(cls_name: str, field: dataclasses.Field, value: Any, hints: Mapping[str, Any]) -> Any:
    return _value(f"{cls_name}.{field.name}", hints[field.name], value)


def _value(where: str, tp: Any, value: Any) -> Any:
    """`value` (from YAML / JSON) checked against the declared type `tp`: dataclass, tuple, Optional or scalar.

    Integers are accepted for floats, booleans are not numbers, NaN / inf are refused, tuples get their length and
    element types checked; errors name `where`.
    """
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, where=where)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(tp)):
            return None
        return _value(where, args[0], value) if len(args) == 1 else value
    if origin in (tuple, Tuple) or tp is tuple:
        args = typing.get_args(tp)
        variadic = len(args) == 2 and args[1] is Ellipsis
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list{'' if variadic or not args else f' of {len(args)} values'}"
                              f", got {value!r}")
        if args and not variadic and len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)} ({list(value)!r})")
        elems = [args[0]] * len(value) if variadic else list(args) if args else [Any] * len(value)
        return tuple(_value(f"{where}[{i}]", t, x) for i, (t, x) in enumerate(zip(elems, value)))
    if tp in (int, float) and isinstance(value, bool):
        raise ConfigError(f"{where}: expected {tp.__name__}, got the boolean {value!r}")
    if tp is float and isinstance(value, int):
        return float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    if tp in (int, float, str, bool) and not isinstance(value, tp):
        raise ConfigError(f"{where}: expected {tp.__name__}, got {value!r}")
    return value


def _alias(field: dataclasses.Field, value: Any) -> Any:
    """The value a field's `aliases` metadata maps a string to (e.g. 'rand' -> None), else the value."""
    aliases = field.metadata.get("aliases", {})
    return aliases[value] if isinstance(value, str) and value in aliases else value


def from_dict(cls: type[T], data: Mapping[str, Any] | None, where: str | None = None) -> T:
    """Builds dataclass `cls` from a mapping, refusing unknown keys by name.

    Args:
      cls: a dataclass type (nested dataclass fields are built recursively).
      data: the mapping (None means all defaults).
      where: prefix for error messages (file name or parent field).
    """
    where = where or cls.__name__
    data = dict(data or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(fields)}")
    kwargs = {k: _coerce(where, fields[k], _alias(fields[k], v), hints) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError as e:
        if str(e).startswith(f"{where}."):  # already named by the class's own check (`_check`)
            raise
        raise ConfigError(f"{where}: {e}") from None


def read_yaml_mapping(path: str | os.PathLike) -> dict:
    """A YAML file's top-level mapping ({} for an empty file); errors name the file."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML ({e})") from None
    if data is not None and not isinstance(data, Mapping):
        raise ConfigError(f"{path}: top level must be a mapping")
    return dict(data or {})


def load_yaml(cls: type[T], path: str | os.PathLike) -> T:
    """Loads a YAML file onto dataclass `cls`; errors name the file and the field."""
    return from_dict(cls, read_yaml_mapping(path), where=str(path))


def build(cls: type[T], path: str | os.PathLike | None = None, overrides: Mapping[str, Any] | None = None) -> T:
    """Dataclass `cls` from an optional YAML file with `overrides` (e.g. `parse_overrides` of `--set`) merged in
    depth over it; fields in neither keep their defaults. Unknown keys and bad values are refused by name.

    Args:
      cls: a config dataclass.
      path: a YAML file of `cls` fields (None: none).
      overrides: a nested mapping applied over the file's values.
    """
    data = read_yaml_mapping(path) if path is not None else {}
    where = cls.__name__ if path is None else f"{path} with --set" if overrides else f"{path}"
    return from_dict(cls, merge_overrides(data, overrides or {}), where=where)


def to_dict(obj: Any) -> dict:
    """Dataclass -> plain dict (tuples as lists), for logs and YAML."""
    def conv(v):
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (tuple, list)):
            return [conv(x) for x in v]
        return v
    return conv(obj)


def parse_overrides(items: Sequence[str] | None, where: str = "--set") -> dict:
    """`key.sub=value` strings -> a nested dict; values are read as YAML scalars/lists (`0.5`, `false`, `[1, 2]`).

    Raises:
      ConfigError: an item without `=`, an empty key segment, or a value that is not valid YAML.
    """
    out: dict = {}
    for item in items or ():
        key, eq, raw = str(item).partition("=")
        parts = key.strip().split(".")
        if not eq or not all(p.strip() for p in parts):
            raise ConfigError(f"{where} {item!r}: expected KEY=VALUE with KEY like `lr` or `sensor.width`")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError as e:
            raise ConfigError(f"{where} {item!r}: the value is not valid YAML ({e})") from None
        if isinstance(value, str):  # YAML 1.1 reads `5e-4` (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p.strip(), {})
            if not isinstance(node, dict):
                raise ConfigError(f"{where} {item!r}: {p} was already set to a value, not a mapping")
        node[parts[-1].strip()] = value
    return out


def merge_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict:
    """`data` with `overrides` merged in depth (mappings merge key by key, anything else replaces)."""
    out = dict(data)
    for k, v in overrides.items():
        out[k] = merge_overrides(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def replace(obj: T, **changes: Any) -> T:
    """dataclasses.replace with validation (re-runs __post_init__)."""
    return dataclasses.replace(obj, **changes)


__all__ = [
    "WindConfig", "BambooConfig", "SceneConfig", "DynamicsConfig", "SensorConfig", "PanoramaConfig", "EvalConfig", "forward_sensor",
    "from_dict", "load_yaml", "read_yaml_mapping", "build", "to_dict", "parse_overrides", "merge_overrides", "replace",
    "Sequence",
]
