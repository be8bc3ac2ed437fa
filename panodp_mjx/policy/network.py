"""PanoDP policy network (circular panoramic encoder + GRU) and its ablation variants, as pure functions.

Paper Sec. III-C / III-D: z = E(P) (CNN, circular azimuth padding, linear projection to d_z = hidden),
e = W_s s, x = LeakyReLU(z + e), h = GRU(h_prev, x), u = W_u LeakyReLU(h) -> (accel_yaw, vel_est_yaw).
Images are (..., rows = elevation, cols = azimuth); inputs and outputs live in the yaw frame
(docs/ARCHITECTURE.md). Convolutions run on NHWC with one channel; every convolution is an explicit pad
(azimuth: circular or zero; elevation: zero) followed by a VALID convolution.

Variants (`PolicyConfig.variant`):
  panodp       12 x 64 panorama, circular CNN, GRU.
  no_circular  as panodp with zero azimuth padding (same shapes and parameter count).
  no_gru       as panodp with the GRU replaced by one dense layer of the same width (no memory).
  concat_mlp   the four camera views, each pooled like the panorama (4 x 16 x 16 for 64 x 64 cameras), stacked
               along rows (64 x 16) and flattened (1024) -> one hidden dense layer -> projection (no convolutions).
  dpd          DPD-dagger: 12 x 16 forward image, the DPD reference CNN (k2 s2 / k3 / k3, no padding).

`PolicyConfig.image_input` names what the image is: "panorama" (stitched, pooled), "views" (the pooled camera
images stacked along rows: camera k is rows [k h, (k + 1) h)) or "forward" (dpd's pooled forward image). The env
builds it (`env.Env.create(views=...)`); exports record it (an export without the field is a panorama policy).
Parameter counts (`param_count(init_params(policy_config(v), key))`) are in docs/TRAINING.md ("Fidelity to the paper").
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import linen as nn

from panodp_mjx.config import PanoramaConfig, SensorConfig, forward_sensor
from panodp_mjx.errors import ConfigError

VARIANTS = ("panodp", "dpd", "no_gru", "no_circular", "concat_mlp")
STATE_DIM = 10  # paper Eq. (state_vec)
ACCEL_DIM = 3
VEL_EST_DIM = 3

Pair = Tuple[int, int]

# Default layouts. Panoramic CNN on 12 x 64: (4,4)/(4,2) -> 3 x 32, (3,3)/(1,2) -> 3 x 16, (3,3)/(1,2) -> 1 x 8;
# 128 x 1 x 8 = 1024 features like DPD's 128 x 2 x 4; total azimuth stride 8 (= 45 deg of the panorama).
_PANO_CNN = dict(conv_kernels=((4, 4), (3, 3), (3, 3)), conv_strides=((4, 2), (1, 2), (1, 2)),
                 conv_pad_h=(0, 1, 0), conv_pad_w=(1, 1, 1))
# DPD reference on 12 x 16: k2 s2 -> 6 x 8, k3 -> 4 x 6, k3 -> 2 x 4 (VALID everywhere).
_DPD_CNN = dict(conv_kernels=((2, 2), (3, 3), (3, 3)), conv_strides=((2, 2), (1, 1), (1, 1)),
                conv_pad_h=(0, 0, 0), conv_pad_w=(0, 0, 0))
# DPD-dagger with PanoDP's strides and padding (zero azimuth fill: the forward image does not wrap); only the first
# kernel differs ((4, 2) instead of (4, 4)): 12 x 16 -> 3 x 9 -> 3 x 5 -> 1 x 3, 384 features, 391 744 parameters
# (PanoDP 514 880). Opt-in (`policy_config("dpd", dpd_layout="pano_strides")`); docs/TRAINING.md ("Fidelity to the paper") says why
# the DPD reference layout stays the default.
_DPD_PANO_STRIDES_CNN = dict(conv_kernels=((4, 2), (3, 3), (3, 3)), conv_strides=_PANO_CNN["conv_strides"],
                             conv_pad_h=_PANO_CNN["conv_pad_h"], conv_pad_w=_PANO_CNN["conv_pad_w"])
DPD_LAYOUTS = {"reference": _DPD_CNN, "pano_strides": _DPD_PANO_STRIDES_CNN}
# concat_mlp: 1024 (4 pooled 16 x 16 views) -> 238 -> 192 brings encoder + projection to panodp's (289 646 vs
# 289 280 parameters, +0.13 %).
_MLP_HIDDEN = 238
IMAGE_INPUTS = ("panorama", "views", "forward")
CONV_DTYPES = ("float32", "bfloat16")  # PolicyConfig.conv_dtype


def _check(cond: bool, field: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"PolicyConfig.{field}: {msg}")


def _conv_out(n: int, k: int, s: int, p: int) -> int:
    return (n + 2 * p - k) // s + 1


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """Policy network hyper-parameters. Fields left None take the variant's default layout (see module doc).

    Attributes:
      variant: one of VARIANTS.
      input_hw: (rows, cols) of the pooled input image (elevation x azimuth for panoramas).
      hidden: d_z = state-embedding width = GRU width.
      leaky_slope: negative slope of every LeakyReLU.
      conv_channels: output channels of the convolutions.
      conv_kernels, conv_strides: per-layer (rows, cols) kernel size and stride.
      conv_pad_h: per-layer zero padding of the elevation axis (each side).
      conv_pad_w: per-layer padding of the azimuth axis (each side): circular for panodp / no_gru, zeros for
        no_circular / dpd. With circular padding every layer must map W columns to W / stride columns.
      mlp_hidden: width of the hidden layer of concat_mlp (unused by the other variants).
      image_input: "panorama", "views" (concat_mlp) or "forward" (dpd); None takes the variant's default (see the
        module doc). concat_mlp also accepts "panorama" (exports made before the views input).
      state_init_scale: scale of the state-embedding kernel init (DPD multiplies it by 0.5).
      out_init_scale: scale of the output-layer kernel init (small: an untrained policy outputs ~0).
      conv_dtype: operand type of the convolutions (CONV_DTYPES): "float32", or "bfloat16" (image and kernels
        rounded to bfloat16, products accumulated and returned in float32; parameters stay float32, so weights
        are interchangeable between the two).
    """

    variant: str = "panodp"
    input_hw: Optional[Pair] = None
    hidden: int = 192
    leaky_slope: float = 0.05
    conv_channels: Tuple[int, ...] = (32, 64, 128)
    conv_kernels: Optional[Tuple[Pair, ...]] = None
    conv_strides: Optional[Tuple[Pair, ...]] = None
    conv_pad_h: Optional[Tuple[int, ...]] = None
    conv_pad_w: Optional[Tuple[int, ...]] = None
    mlp_hidden: int = _MLP_HIDDEN
    image_input: Optional[str] = None
    state_init_scale: float = 0.5
    out_init_scale: float = 0.01
    conv_dtype: str = "float32"

    def network_fields(self) -> dict:
        """The fields that define this variant's network (mlp_hidden only for concat_mlp): two configs with equal
        network_fields() hold interchangeable weights."""
        d = dataclasses.asdict(self)
        d.pop("conv_dtype")  # arithmetic, not weights
        if self.uses_cnn:
            d.pop("mlp_hidden")
        return d

    @property
    def circular(self) -> bool:
        """Azimuth padding is circular (panodp, no_gru)."""
        return self.variant in ("panodp", "no_gru")

    @property
    def recurrent(self) -> bool:
        return self.variant != "no_gru"

    @property
    def uses_cnn(self) -> bool:
        return self.variant != "concat_mlp"

    @property
    def azimuth_stride(self) -> int:
        """Product of the azimuth strides: rolling the input by this many columns rolls the features by one."""
        return int(np.prod([s[1] for s in self.conv_strides]))

    def feature_hw(self) -> Pair:
        """(rows, cols) of the last convolution's output."""
        h, w = self.input_hw
        for k, s, ph, pw in zip(self.conv_kernels, self.conv_strides, self.conv_pad_h, self.conv_pad_w):
            h, w = _conv_out(h, k[0], s[0], ph), _conv_out(w, k[1], s[1], pw)
        return h, w

    @property
    def n_features(self) -> int:
        """Size of the pre-projection feature vector (flattened conv map, or the MLP hidden layer)."""
        if not self.uses_cnn:
            return self.mlp_hidden
        h, w = self.feature_hw()
        return h * w * self.conv_channels[-1]

    def __post_init__(self):
        _check(self.variant in VARIANTS, "variant", f"{self.variant!r} is not one of {VARIANTS}")
        defaults = _DPD_CNN if self.variant == "dpd" else _PANO_CNN
        for name, value in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        if self.image_input is None:
            object.__setattr__(self, "image_input", default_image_input(self.variant))
        allowed = {"dpd": ("forward",), "concat_mlp": ("views", "panorama")}.get(self.variant, ("panorama",))
        _check(self.image_input in allowed, "image_input",
               f"{self.image_input!r} is not an input of variant {self.variant!r} (allowed: {allowed})")
        if self.input_hw is None:
            object.__setattr__(self, "input_hw", _default_hw(self.image_input, PanoramaConfig(), None))
        try:  # lists from JSON / YAML -> tuples (the config must stay hashable: jit static argument)
            object.__setattr__(self, "input_hw", tuple(int(v) for v in self.input_hw))
            object.__setattr__(self, "conv_channels", tuple(int(c) for c in self.conv_channels))
            for name in ("conv_kernels", "conv_strides"):
                object.__setattr__(self, name, tuple(tuple(int(v) for v in k) for k in getattr(self, name)))
            for name in ("conv_pad_h", "conv_pad_w"):
                object.__setattr__(self, name, tuple(int(v) for v in getattr(self, name)))
        except (TypeError, ValueError) as e:
            raise ConfigError(f"PolicyConfig: input_hw / conv_* must be (nested) integer sequences ({e})") from None
        _check(len(self.input_hw) == 2 and min(self.input_hw) >= 1, "input_hw",
               f"must be (rows, cols) >= 1, got {self.input_hw}")
        _check(isinstance(self.hidden, int) and self.hidden >= 1, "hidden",
               f"must be an int >= 1, got {self.hidden!r}")
        _check(0.0 <= self.leaky_slope < 1.0, "leaky_slope", f"must lie in [0, 1), got {self.leaky_slope}")
        _check(isinstance(self.mlp_hidden, int) and self.mlp_hidden >= 1, "mlp_hidden", "must be an int >= 1")
        _check(self.out_init_scale > 0, "out_init_scale", "must be > 0")
        _check(self.state_init_scale > 0, "state_init_scale", "must be > 0")
        _check(self.conv_dtype in CONV_DTYPES, "conv_dtype", f"{self.conv_dtype!r} is not one of {CONV_DTYPES}")
        n = len(self.conv_channels)
        _check(n >= 1 and min(self.conv_channels) >= 1, "conv_channels", "needs at least one layer, channels >= 1")
        for name in ("conv_kernels", "conv_strides", "conv_pad_h", "conv_pad_w"):
            _check(len(getattr(self, name)) == n, name,
                   f"needs one entry per conv layer ({n}), got {getattr(self, name)}")
        _check(all(min(k) >= 1 for k in self.conv_kernels), "conv_kernels", "sizes must be >= 1")
        _check(all(min(s) >= 1 for s in self.conv_strides), "conv_strides", "strides must be >= 1")
        _check(min(self.conv_pad_h) >= 0 and min(self.conv_pad_w) >= 0, "conv_pad_h/conv_pad_w", "must be >= 0")
        if not self.uses_cnn:
            return
        h, w = self.input_hw
        for i, (k, s, ph, pw) in enumerate(zip(self.conv_kernels, self.conv_strides, self.conv_pad_h,
                                               self.conv_pad_w)):
            nh, nw = _conv_out(h, k[0], s[0], ph), _conv_out(w, k[1], s[1], pw)
            _check(nh >= 1 and nw >= 1, "conv_kernels", f"layer {i} maps {(h, w)} to an empty map {(nh, nw)}")
            if self.circular:
                _check(w % s[1] == 0 and nw == w // s[1], "conv_pad_w",
                       f"layer {i}: circular padding needs {w} columns -> {w} / stride {s[1]}, got {nw}")
                _check(pw <= w, "conv_pad_w", f"layer {i}: circular pad {pw} exceeds the width {w}")
            h, w = nh, nw


def _pooled_hw(sensor: SensorConfig, pano: PanoramaConfig) -> Pair:
    return sensor.height // pano.pool[0], sensor.width // pano.pool[1]


def default_image_input(variant: str) -> str:
    """The image a variant takes by default: "forward" (dpd), "views" (concat_mlp) or "panorama"."""
    return {"dpd": "forward", "concat_mlp": "views"}.get(variant, "panorama")


def _default_hw(image_input: str, pano: PanoramaConfig, sensor: Optional[SensorConfig]) -> Pair:
    if image_input == "forward":
        return _pooled_hw(sensor or forward_sensor(), pano)
    if image_input == "views":
        s = sensor or SensorConfig()
        h, w = _pooled_hw(s, pano)
        return s.n_cams * h, w
    return pano.height // pano.pool[0], pano.width // pano.pool[1]


def policy_config(variant: str, pano: Optional[PanoramaConfig] = None,
                  sensor: Optional[SensorConfig] = None, dpd_layout: str = "reference", **overrides) -> PolicyConfig:
    """The default PolicyConfig of `variant`.

    Args:
      variant: one of VARIANTS.
      pano: panorama config; its pooled size is the input of the panoramic variants (default 12 x 64), and its
        pool window pools the forward image of dpd.
      sensor: forward camera of dpd (default `forward_sensor()`, 64 x 48 -> 12 x 16), or the cameras whose pooled
        views concat_mlp takes (default `SensorConfig()`, 4 x 64 x 64 -> 64 x 16); unused by the other variants.
      dpd_layout: CNN layout of dpd, a key of DPD_LAYOUTS: "reference" (the DPD reference CNN, default) or
        "pano_strides" (PanoDP's strides and padding, zero fill, first kernel (4, 2)); ignored by other variants.
      **overrides: any other PolicyConfig field.
    """
    pano = pano or PanoramaConfig()
    if variant == "dpd":
        if dpd_layout not in DPD_LAYOUTS:
            raise ConfigError(f"dpd_layout: {dpd_layout!r} is not one of {sorted(DPD_LAYOUTS)}")
        for name, value in DPD_LAYOUTS[dpd_layout].items():
            overrides.setdefault(name, value)
    image_input = overrides.get("image_input") or default_image_input(variant)
    overrides.setdefault("input_hw", _default_hw(image_input, pano, sensor))
    return PolicyConfig(variant=variant, **overrides)


# ---------------------------------------------------------------------------------------------------------------
# Modules.


def _pad(x: jax.Array, pad_h: int, pad_w: int, circular: bool) -> jax.Array:
    """Pads (..., H, W, C): azimuth (W) circularly or with zeros, elevation (H) with zeros."""
    lead = [(0, 0)] * (x.ndim - 3)
    if pad_w:
        x = jnp.pad(x, lead + [(0, 0), (pad_w, pad_w), (0, 0)], mode="wrap" if circular else "constant")
    if pad_h:
        x = jnp.pad(x, lead + [(pad_h, pad_h), (0, 0), (0, 0)])
    return x


def _scaled_lecun(scale: float):
    return nn.initializers.variance_scaling(scale ** 2, "fan_in", "truncated_normal")


class GRUCell(nn.Module):
    """GRU cell with PyTorch's parameterisation (biases on input and hidden paths: 6 H + 6 H^2 parameters).

    r = sig(W_ir x + b_ir + W_hr h + b_hr), z = sig(W_iz x + b_iz + W_hz h + b_hz),
    n = tanh(W_in x + b_in + r * (W_hn h + b_hn)), h' = (1 - z) n + z h.
    """

    features: int

    @nn.compact
    def __call__(self, h: jax.Array, x: jax.Array) -> jax.Array:
        dense_i = lambda name: nn.Dense(self.features, name=name, kernel_init=nn.initializers.lecun_normal())
        dense_h = lambda name: nn.Dense(self.features, name=name, kernel_init=nn.initializers.orthogonal())
        r = nn.sigmoid(dense_i("ir")(x) + dense_h("hr")(h))
        z = nn.sigmoid(dense_i("iz")(x) + dense_h("hz")(h))
        n = jnp.tanh(dense_i("in")(x) + r * dense_h("hn")(h))
        return (1.0 - z) * n + z * h


class Encoder(nn.Module):
    """Pre-projection encoder: CNN map (..., rows, cols, C), or for concat_mlp the hidden layer (..., mlp_hidden)."""

    cfg: PolicyConfig

    @nn.compact
    def __call__(self, image: jax.Array) -> jax.Array:
        cfg = self.cfg
        _check_trailing(image, cfg.input_hw, "image")
        x = image.astype(jnp.float32)
        if not cfg.uses_cnn:
            x = x.reshape(*x.shape[:-2], -1)
            return nn.leaky_relu(nn.Dense(cfg.mlp_hidden, name="mlp_hidden")(x), cfg.leaky_slope)
        x = x[..., None]
        low = cfg.conv_dtype == "bfloat16"  # bfloat16 operands, float32 accumulation and output
        conv_fn = functools.partial(jax.lax.conv_general_dilated, preferred_element_type=jnp.float32) if low else None
        for i, (c, k, s, ph, pw) in enumerate(zip(cfg.conv_channels, cfg.conv_kernels, cfg.conv_strides,
                                                  cfg.conv_pad_h, cfg.conv_pad_w)):
            x = _pad(x, ph, pw, cfg.circular)
            x = nn.Conv(c, tuple(k), strides=tuple(s), padding="VALID", use_bias=False, name=f"conv{i}",
                        dtype=jnp.bfloat16 if low else None, conv_general_dilated=conv_fn)(x)
            x = nn.leaky_relu(x, cfg.leaky_slope)
        return x


class PanoPolicy(nn.Module):
    """The policy network of one config; inputs (..., h, w) images and (..., 10) states (see module doc)."""

    cfg: PolicyConfig

    def setup(self):
        cfg = self.cfg
        self.encoder = Encoder(cfg)
        self.proj = nn.Dense(cfg.hidden, use_bias=False)
        self.state_embed = nn.Dense(cfg.hidden, kernel_init=_scaled_lecun(cfg.state_init_scale))
        if cfg.recurrent:
            self.gru = GRUCell(cfg.hidden)
        else:
            self.dense_mem = nn.Dense(cfg.hidden)
        self.head = nn.Dense(ACCEL_DIM + VEL_EST_DIM, use_bias=False, kernel_init=_scaled_lecun(cfg.out_init_scale))

    def features(self, image: jax.Array) -> jax.Array:
        return self.encoder(image)

    def embed(self, image: jax.Array, state: jax.Array) -> jax.Array:
        """x = LeakyReLU(W_z E(P) + W_s s) (..., hidden): the input of the memory layer (also PPO's value encoder)."""
        cfg = self.cfg
        _check_trailing(state, (STATE_DIM,), "state")
        f = self.encoder(image)
        f = f.reshape(*f.shape[:-3], -1) if cfg.uses_cnn else f
        return nn.leaky_relu(self.proj(f) + self.state_embed(state.astype(jnp.float32)), cfg.leaky_slope)

    def __call__(self, carry: jax.Array, image: jax.Array, state: jax.Array):
        cfg = self.cfg
        _check_trailing(state, (STATE_DIM,), "state")
        _check_trailing(carry, (cfg.hidden,), "carry")
        x = self.embed(image, state)
        if cfg.recurrent:
            h = self.gru(carry.astype(jnp.float32), x)
            new_carry = h
        else:
            h = self.dense_mem(x)
            new_carry = jnp.zeros(carry.shape, jnp.float32)
        u = self.head(nn.leaky_relu(h, cfg.leaky_slope))
        return new_carry, u[..., :ACCEL_DIM], u[..., ACCEL_DIM:]


def _check_trailing(x: jax.Array, shape: Tuple[int, ...], name: str) -> None:
    if tuple(x.shape[x.ndim - len(shape):]) != tuple(shape) or x.ndim < len(shape):
        raise ValueError(f"policy {name}: expected trailing shape {tuple(shape)}, got {tuple(x.shape)}")


# ---------------------------------------------------------------------------------------------------------------
# Pure functional API.


def init_params(cfg: PolicyConfig, rng: jax.Array):
    """Parameters of the network of `cfg` (a pytree of float32 arrays)."""
    h, w = cfg.input_hw
    dummy = (initial_carry(cfg, 1), jnp.zeros((1, h, w), jnp.float32), jnp.zeros((1, STATE_DIM), jnp.float32))
    return PanoPolicy(cfg).init(rng, *dummy)["params"]


def initial_carry(cfg: PolicyConfig, batch: int | Tuple[int, ...]) -> jax.Array:
    """Zero recurrent state, shape (batch, hidden) (or (*batch, hidden) for a tuple)."""
    batch = (batch,) if isinstance(batch, int) else tuple(batch)
    return jnp.zeros(batch + (cfg.hidden,), jnp.float32)


def apply(params, cfg: PolicyConfig, carry: jax.Array, image: jax.Array, state: jax.Array):
    """One policy step. Pure; jit with `cfg` static (it is hashable) or closed over.

    Args:
      params: from `init_params(cfg, rng)`.
      cfg: the network's config.
      carry: (B, hidden) GRU state from `initial_carry` or the previous step (ignored by no_gru).
      image: (B, rows, cols) pooled preprocessed depth (`cfg.input_hw`).
      state: (B, 10) state vector (yaw frame, paper Eq. state_vec).
    Returns:
      (carry (B, hidden), accel_yaw (B, 3), vel_est_yaw (B, 3)), float32. Any leading batch shape works.
    """
    return PanoPolicy(cfg).apply({"params": params}, carry, image, state)


def features(params, cfg: PolicyConfig, image: jax.Array) -> jax.Array:
    """Pre-projection features of `image` (..., rows, cols): (..., fr, fc, C) for CNN variants."""
    return PanoPolicy(cfg).apply({"params": params}, image, method=PanoPolicy.features)


def reset_carry(carry: jax.Array, done: jax.Array) -> jax.Array:
    """Zeros the carry of the entries where `done` (B,) is True."""
    return jnp.where(done[..., None], jnp.zeros_like(carry), carry)


def param_count(params) -> int:
    """Number of scalar parameters in a pytree."""
    return int(sum(np.prod(p.shape) for p in jax.tree_util.tree_leaves(params)))


__all__ = [
    "VARIANTS", "IMAGE_INPUTS", "DPD_LAYOUTS", "CONV_DTYPES", "STATE_DIM", "PolicyConfig", "policy_config", "default_image_input",
    "PanoPolicy", "Encoder", "GRUCell", "init_params", "initial_carry", "apply", "features", "reset_carry",
    "param_count",
]
