"""Stress-test protocols: the parameters the paper leaves unstated, as one named set (docs/STRESS-BENCHMARK.md).

* `v1`: the benchmark as first built here (the default until 2026-12-16; its tables are kept as history) (2 m clear discs, 0 m margin, 1.6 * 2R / v_min episodes, capped 250 s).
* `paper` (the default): the parameters inferred from the paper's own table (docs/STRESS-BENCHMARK.md "Paper protocol"): the
  episode length min(80 s, 2 * 2R / v) with v = the fixed speed or the mean of U[0.75, 3.25] (CR x SR relation,
  panel (c) DWA / APF-CPP rows), a 0.1 m violation margin (inside the U(0.1, 0.3) training range of the learned
  policies' margin input), and hazards near the starts (smaller clear discs), fitted on development maps
  (seeds >= 100) with APF-CPP and DWA unchanged (docs/protocol/calibrate.py).

    from panodp_mjx.studies.protocol import get_protocol
    p = get_protocol("paper")
    ev = p.eval_config(speed_mps=None)        # EvalConfig with the protocol's margin and episode rule
    scene_kw = p.scene_overrides()            # SceneConfig fields (clear discs, rho_obs unit, ring)
"""

from __future__ import annotations

import dataclasses

from panodp_mjx.config import ConfigError, EvalConfig

PROTOCOL_NAMES = ("v1", "paper")
DEFAULT_PROTOCOL = "paper"  # its calibration misses are stated in docs/STRESS-BENCHMARK.md "Calibration"


@dataclasses.dataclass(frozen=True)
class Protocol:
    """One stress-test protocol.

    Attributes:
      name: 'v1' or 'paper'.
      margin_m: violation margin (EvalConfig.margin_m; also the learned policies' margin input).
      time_factor, max_episode_s, episode_speed: the automatic episode length min(time_factor * 2R / v,
        max_episode_s) (EvalConfig fields of the same names).
      clear_radius_m: obstacle-free horizontal disc around every start and goal (SceneConfig).
      density_area_m2: the unit area of rho_obs (SceneConfig).
      ring_radius_per_sqrt_agent_m, spacing_m: ring geometry R(N) (SceneConfig).
    """

    name: str
    margin_m: float
    time_factor: float
    max_episode_s: float
    episode_speed: str
    clear_radius_m: float
    density_area_m2: float
    ring_radius_per_sqrt_agent_m: float = 2.55
    spacing_m: float = 2.0

    def eval_config(self, **kw) -> EvalConfig:
        """EvalConfig with this protocol's margin and episode rule; kw sets other fields (speed_mps, episode_s)."""
        return EvalConfig(margin_m=self.margin_m, time_factor=self.time_factor, max_episode_s=self.max_episode_s,
                          episode_speed=self.episode_speed, **kw)

    def scene_overrides(self) -> dict:
        """SceneConfig fields of this protocol (for episode.evaluate's scene_overrides)."""
        return {"clear_radius_m": self.clear_radius_m, "density_area_m2": self.density_area_m2,
                "ring_radius_per_sqrt_agent_m": self.ring_radius_per_sqrt_agent_m, "spacing_m": self.spacing_m}

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


PROTOCOLS = {
    "v1": Protocol("v1", margin_m=0.0, time_factor=1.6, max_episode_s=250.0, episode_speed="min",
                   clear_radius_m=2.0, density_area_m2=20.0),
    "paper": Protocol("paper", margin_m=0.1, time_factor=2.0, max_episode_s=80.0, episode_speed="mean",
                      clear_radius_m=0.5, density_area_m2=10.0),
}


def get_protocol(name: str | None) -> Protocol:
    """The protocol called `name` (None: DEFAULT_PROTOCOL); ConfigError naming the allowed values otherwise."""
    name = DEFAULT_PROTOCOL if name is None else name
    if name not in PROTOCOLS:
        raise ConfigError(f"protocol: unknown protocol {name!r}; allowed: {', '.join(PROTOCOL_NAMES)}")
    return PROTOCOLS[name]
