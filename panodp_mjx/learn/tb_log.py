"""TensorBoard event files of a training run, beside log.jsonl: every log row as scalars, a depth panorama now and then.

Scalars (tag: source): `loss/total` (loss), `loss/<term>` (the unweighted loss terms l_*), `table/<key>` (the
Table-I diagnostics: succ, ar, col, l_jrk, snap_dir, l_acc, g_aff_ref, speed, and any other numeric key a row gains),
`train/learning_rate` (the cosine schedule at the latest applied update), `train/grad_norm`, `train/skipped`,
`train/finite`, `time/iter_s`, `time/wall_s`. Images (every IMAGE_EVERY iterations and at the first logged one):
`panorama/depth`, the stitched depth panoramas (log depth, near = bright) of the active drones of a freshly
sampled training world at its start, and `panorama/policy_input`, the same drones' pooled policy images. Written
with tensorboardX (pure Python; no TensorFlow); `read_events` reads them back without TensorBoard.
"""

from __future__ import annotations

import glob
import os
import struct
import weakref

import jax
import numpy as np

from panodp_mjx.learn import training
from panodp_mjx.sim import env as env_lib, panorama, train_worlds
from panodp_mjx.errors import ConfigError

IMAGE_EVERY = 250
IMAGE_DRONES = 4
EVENT_GLOB = "events.out.tfevents.*"
_TIME_KEYS = ("iter_s", "wall_s")
_TRAIN_KEYS = ("grad_norm", "skipped", "finite")
_SKIP_KEYS = ("iter",)
_SAMPLERS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()  # Trainer -> compiled sampler (one compile)


def require_writer():
    """The tensorboardX SummaryWriter class, or ConfigError saying how to install it or turn logging off."""
    try:
        from tensorboardX import SummaryWriter
    except ImportError:
        raise ConfigError("TensorBoard logging needs tensorboardX (pip install tensorboardX, a dependency of "
                          "panodp-mjx); or pass --no-tensorboard") from None
    return SummaryWriter


def tag(key: str) -> str | None:
    """The TensorBoard tag of a log-row key (None: not logged as a scalar)."""
    if key in _SKIP_KEYS:
        return None
    if key == "loss":
        return "loss/total"
    if key.startswith("l_"):  # l_v and l_obj are Table-I columns too: logged once, under loss/
        return f"loss/{key[2:]}"
    if key in _TIME_KEYS:
        return f"time/{key}"
    if key in _TRAIN_KEYS:
        return f"train/{key}"
    return f"table/{key}"


def _panorama_sampler(tr: training.Trainer):
    """A jitted key -> (stitched depth (n, H, W) m, policy image (n, h, w), active (n,)) of a new training world."""
    if tr not in _SAMPLERS:
        _SAMPLERS[tr] = _make_sampler(tr)
    return _SAMPLERS[tr]


def _make_sampler(tr: training.Trainer):
    from mujoco import mjx
    tc, env, template = tr.tc, tr.env, tr.template
    base_mx = mjx.put_model(template.model)

    @jax.jit
    def sample(key):
        k_world, k_par, k_reset = jax.random.split(key, 3)
        tw = train_worlds.sample_train_worlds(k_world, template.info, 1, tc.scene, tc.dyn.max_speed_mps)
        tw = jax.tree_util.tree_map(lambda x: x[0], tw)
        mx = train_worlds.apply_train_world(base_mx, template.info, tw)
        mx, state = env_lib.start_episode(env, mx, k_par, k_reset, v_max=tw.max_speed, goal_w=tw.goal_w,
                                          active=tw.active)
        depth, image = env_lib.sense(env, mx, state)
        pano = panorama.stitch(env.stitcher, depth) if env.stitcher is not None else depth[:, 0]
        return pano, image, tw.active

    return sample


def _brightness(depth_m: np.ndarray, cfg) -> np.ndarray:
    """Depth in metres -> [0, 1], log scale, d_min -> 1 (near = bright), d_max -> 0."""
    d = np.clip(np.asarray(depth_m, np.float64), cfg.d_min_m, cfg.d_max_m)
    return (1.0 - np.log(d / cfg.d_min_m) / np.log(cfg.d_max_m / cfg.d_min_m)).astype(np.float32)


def _tile(images: np.ndarray, gap: int = 2) -> np.ndarray:
    """(k, H, W) in [0, 1] -> (1, k H + (k - 1) gap, W), mid-grey rows between the images (CHW for add_image)."""
    k, h, w = images.shape
    out = np.full((k * h + (k - 1) * gap, w), 0.5, np.float32)
    for i, img in enumerate(images):
        out[i * (h + gap):i * (h + gap) + h] = img
    return out[None]


class TensorBoardLog:
    """Writes a run's scalars and panorama images into `run_dir` (one events file per process, as TensorBoard expects).

    Args:
      run_dir: the run folder (log.jsonl's).
      tr: the run's Trainer (config for the learning rate, env and template for the panorama images).
      start_iter: the iteration the run starts from; a resumed run (> 0) purges events logged after it.
      image_every: iterations between panorama images (0 = none).
    """

    def __init__(self, run_dir: str, tr: training.Trainer, start_iter: int = 0, image_every: int = IMAGE_EVERY):
        writer_cls = require_writer()
        self.writer = writer_cls(run_dir, purge_step=start_iter + 1 if start_iter > 0 else None, flush_secs=30)
        self.lr = training.lr_schedule(tr.tc)
        self.pano_cfg = tr.tc.pano
        self.image_every = image_every
        self._sample = _panorama_sampler(tr) if image_every else None
        self._seed = tr.tc.seed
        self._images_at = None

    def scalars(self, row: dict) -> None:
        """One log row (trainer._log_row) at its iteration."""
        it = int(row["iter"])
        for key, value in row.items():
            name = tag(key)
            if name is not None and isinstance(value, (int, float, np.floating, np.integer)):
                self.writer.add_scalar(name, float(value), it)
        applied = it - int(row.get("skipped", 0))
        self.writer.add_scalar("train/learning_rate", float(self.lr(max(applied - 1, 0))), it)

    def maybe_images(self, it: int) -> bool:
        """Panorama images at the first call and every image_every iterations; True if written."""
        if not self.image_every or (self._images_at is not None and it - self._images_at < self.image_every):
            return False
        pano, image, active = jax.device_get(self._sample(jax.random.PRNGKey(self._seed * 1_000_003 + it)))
        idx = np.flatnonzero(active)[:IMAGE_DRONES]
        cfg = self.pano_cfg
        depth_in = cfg.beta / (np.asarray(image[idx], np.float64) + cfg.gamma)  # psi^-1: the pooled nearest depth
        self.writer.add_image("panorama/depth", _tile(_brightness(pano[idx], cfg)), it)
        self.writer.add_image("panorama/policy_input", _tile(_brightness(depth_in, cfg)), it)
        self._images_at = it
        return True

    def close(self) -> None:
        self.writer.close()


def _records(path: str):
    """The payloads of a TFRecord file (length, masked CRC of length, data, masked CRC of data)."""
    with open(path, "rb") as f:
        while True:
            head = f.read(12)
            if len(head) < 12:
                return
            (n,) = struct.unpack("<Q", head[:8])
            data = f.read(n)
            f.read(4)
            if len(data) < n:
                return
            yield data


def read_events(run_dir: str) -> tuple[dict[str, list[tuple[int, float]]], dict[str, list[int]]]:
    """(scalars {tag: [(step, value), ...]}, images {tag: [step, ...]}) of every events file in run_dir."""
    from tensorboardX.proto import event_pb2
    scalars, images = {}, {}
    for path in sorted(glob.glob(os.path.join(run_dir, EVENT_GLOB))):
        for data in _records(path):
            ev = event_pb2.Event.FromString(data)
            for v in ev.summary.value:
                if v.HasField("image"):
                    images.setdefault(v.tag, []).append(int(ev.step))
                elif v.HasField("simple_value"):
                    scalars.setdefault(v.tag, []).append((int(ev.step), float(v.simple_value)))
    return scalars, images


__all__ = ["TensorBoardLog", "read_events", "require_writer", "tag", "IMAGE_EVERY"]
