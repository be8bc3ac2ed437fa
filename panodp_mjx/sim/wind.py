"""Stochastic spatio-temporal wind field: random Fourier-mode turbulence plus travelling "1 - cos" gusts.

The field is used by the bamboo-forest layout only (`bamboo.make_gust`) and enters the simulation through
``Env.create(gust=field)``: ``field.velocity(t, pos_w)`` (m/s, world frame) is added to the per-episode constant
wind, and the drag turns it into a force ``m k_drag u`` like the constant wind (dynamics.control_step).

Model (world frame, m, s, m/s; config: `config.WindConfig`):

  u(x, t) = mean + turbulence(x, t) + sum_j gust_j(x, t)

* **Turbulence** (a stationary Gaussian random field, Rahimi-Recht random features of a Gaussian kernel):
  ``turb_c(x, t) = std_c sqrt(2/K) sum_k cos(kappa_k . x - omega_k t + phi_kc)`` with K = n_modes shared wave
  vectors ``kappa_k ~ N(0, I / l^2)`` (1/m), angular frequencies ``omega_k ~ N(0, 1 / tau^2)`` (rad/s) and
  independent phases ``phi_kc ~ U(0, 2 pi)`` per component c. Over realisations (seeds) every component has
  mean 0, standard deviation ``std_c``, the three components are uncorrelated, and the correlation is
  ``corr(r, s) = exp(-|r|^2 / (2 l^2) - s^2 / (2 tau^2))`` for a separation r (m) and a delay s (s): the
  correlation length is l = corr_length_m, the correlation time tau = corr_time_s. A single realisation is
  ergodic: its space-time averages converge to the same mean and std.
* **Gusts**: round(gust_rate_hz * horizon_s) events with onset t0_j ~ U(0, horizon_s), centre c_j uniform in the
  layout's box, horizontal direction e_j uniform, peak speed A_j ~ U(gust_amplitude_mps). A gust is the
  aviation "1 - cos" profile in time times a Gaussian blob in space carried by the mean wind:
  ``gust_j(x, t) = A_j e_j * 0.5 (1 - cos(2 pi (t - t0_j) / T)) * exp(-|x - c_j - mean (t - t0_j)|^2 / (2 R^2))``
  for 0 <= t - t0_j <= T (zero otherwise), T = gust_duration_s, R = gust_radius_m. Gusts add bursts on top of
  the turbulence statistics above (at a gust's centre and peak the extra speed is A_j).

All arrays are JAX arrays in a `flax.struct` pytree, so `velocity` traces inside jitted rollouts.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from panodp_mjx.config import WindConfig


@struct.dataclass
class WindField:
    """One realisation of the wind field (see the module docstring for the formulas).

    Attributes:
      mean: (3,) mean wind, m/s.
      amp: (3,) per-component mode amplitude std_c sqrt(2/K), m/s.
      wavevec: (K, 3) wave vectors, 1/m.
      omega: (K,) angular frequencies, rad/s.
      phase: (K, 3) phases, rad.
      gust_t0: (G,) gust onsets, s.
      gust_center: (G, 3) gust centres at onset, m.
      gust_vec: (G, 3) peak gust velocity A_j e_j, m/s.
      gust_duration: T, s. gust_radius: R, m.
    """

    mean: jax.Array
    amp: jax.Array
    wavevec: jax.Array
    omega: jax.Array
    phase: jax.Array
    gust_t0: jax.Array
    gust_center: jax.Array
    gust_vec: jax.Array
    gust_duration: float = struct.field(pytree_node=False, default=2.0)
    gust_radius: float = struct.field(pytree_node=False, default=5.0)

    def turbulence(self, t: jax.Array, pos_w: jax.Array) -> jax.Array:
        """Mean + turbulence at positions pos_w (..., 3) and time t (scalar or broadcastable to pos_w[..., 0]), m/s."""
        pos_w = jnp.asarray(pos_w, jnp.float32)
        t = jnp.asarray(t, jnp.float32)
        arg = pos_w @ self.wavevec.T - self.omega * t[..., None]  # (..., K)
        modes = jnp.cos(arg[..., None] + self.phase)  # (..., K, 3)
        return self.mean + self.amp * jnp.sum(modes, axis=-2)

    def gusts(self, t: jax.Array, pos_w: jax.Array) -> jax.Array:
        """Sum of the gusts at positions pos_w (..., 3) and time t, m/s."""
        pos_w = jnp.asarray(pos_w, jnp.float32)
        if self.gust_t0.shape[0] == 0:
            return jnp.zeros_like(pos_w)
        t = jnp.asarray(t, jnp.float32)
        age = t[..., None] - self.gust_t0  # (..., G)
        on = (age >= 0.0) & (age <= self.gust_duration)
        envelope = jnp.where(on, 0.5 * (1.0 - jnp.cos(2.0 * jnp.pi * age / self.gust_duration)), 0.0)
        centre = self.gust_center + self.mean * age[..., None]  # (..., G, 3)
        dist2 = jnp.sum((pos_w[..., None, :] - centre) ** 2, axis=-1)
        blob = jnp.exp(-dist2 / (2.0 * self.gust_radius ** 2))
        return jnp.einsum("...g,gc->...c", envelope * blob, self.gust_vec)

    def velocity(self, t: jax.Array, pos_w: jax.Array) -> jax.Array:
        """Wind velocity (N, 3) m/s at drone positions pos_w (N, 3) and time t (s): the Env gust interface."""
        return self.turbulence(t, pos_w) + self.gusts(t, pos_w)


def make_field(cfg: WindConfig, seed: int, box_lo_w=(-10.0, -10.0, 0.0), box_hi_w=(10.0, 10.0, 4.0)) -> WindField:
    """Draws one wind realisation (NumPy RNG, deterministic in `seed`).

    Args:
      cfg: wind statistics.
      seed: realisation seed (use the episode seed so every episode has its own wind).
      box_lo_w, box_hi_w: (3,) corners of the box the gust centres are drawn in (world frame, m).
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x57494E44]))  # "WIND"
    k = cfg.n_modes
    wavevec = rng.normal(0.0, 1.0 / cfg.corr_length_m, size=(k, 3))
    omega = rng.normal(0.0, 1.0 / cfg.corr_time_s, size=k)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(k, 3))
    amp = np.asarray(cfg.std_mps, np.float64) * math.sqrt(2.0 / k)
    n_gust = int(round(cfg.gust_rate_hz * cfg.horizon_s))
    lo, hi = np.asarray(box_lo_w, np.float64), np.asarray(box_hi_w, np.float64)
    t0 = np.sort(rng.uniform(0.0, cfg.horizon_s, size=n_gust))
    centre = rng.uniform(lo, hi, size=(n_gust, 3))
    heading = rng.uniform(0.0, 2.0 * np.pi, size=n_gust)
    speed = rng.uniform(*cfg.gust_amplitude_mps, size=n_gust)
    vec = np.stack([speed * np.cos(heading), speed * np.sin(heading), np.zeros(n_gust)], -1)
    f32 = jnp.float32
    return WindField(mean=jnp.asarray(cfg.mean_mps, f32), amp=jnp.asarray(amp, f32), wavevec=jnp.asarray(wavevec, f32),
                     omega=jnp.asarray(omega, f32), phase=jnp.asarray(phase, f32), gust_t0=jnp.asarray(t0, f32),
                     gust_center=jnp.asarray(centre, f32), gust_vec=jnp.asarray(vec, f32),
                     gust_duration=float(cfg.gust_duration_s),
                     gust_radius=float(cfg.gust_radius_m))


def correlation(r_m: np.ndarray | float, s_s: np.ndarray | float, cfg: WindConfig) -> np.ndarray:
    """Theoretical turbulence correlation exp(-r^2 / (2 l^2) - s^2 / (2 tau^2)) at separation r (m), delay s (s)."""
    r, s = np.asarray(r_m, np.float64), np.asarray(s_s, np.float64)
    return np.exp(-r ** 2 / (2.0 * cfg.corr_length_m ** 2) - s ** 2 / (2.0 * cfg.corr_time_s ** 2))


__all__ = ["WindField", "make_field", "correlation"]
