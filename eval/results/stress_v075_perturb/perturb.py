"""Writes the default PanoDP with its weights moved by a TF32-sized perturbation.

A GPU multiplies float32 matrices in TF32 (a 10-bit mantissa) by default; the CPU does not. The exports this writes
are the same policy moved by a change of that size, so CPU runs of them beside a CPU run of the default show how far
one map's SR moves under such a change:
  * default: every weight rounded to TF32 (round to nearest);
  * --noise SEED: every weight moved by a random amount, uniform within half a TF32 step of its own binade (the
    distribution of the rounding error, with random signs), drawn with numpy's generator of SEED;
  * --noise SEED --ulp: every weight moved one float32 step (unit in the last place) up or down at random, a
    control of the smallest change float32 can make.
Only the weights are moved; the GPU also rounds activations every step, so this is a perturbation of the same size,
not an emulation of the GPU.

  .venv/bin/python eval/results/stress_v075_perturb/perturb.py [--noise SEED [--ulp]] [--src DIR] DST
"""
import argparse
import os

import numpy as np
from flax import serialization

from panodp_mjx.policy import checkpoint


def round_tf32(x: np.ndarray) -> np.ndarray:
    """float32 -> float32 with the low 13 mantissa bits rounded away (TF32's 10-bit mantissa)."""
    u = np.ascontiguousarray(x, dtype=np.float32).view(np.uint32)
    return ((u + np.uint32(0x1000)) & np.uint32(0xFFFFE000)).view(np.float32)


def ulp_flip(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Every element one float32 step up or down (random signs)."""
    x = np.asarray(x, dtype=np.float32)
    return np.nextafter(x, np.where(rng.random(x.shape) < 0.5, -np.inf, np.inf).astype(np.float32))


def tf32_noise(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """x + uniform(-1/2, 1/2) TF32 steps of x's binade (2^(floor(log2|x|) - 10)); zeros stay zero."""
    x = np.asarray(x, dtype=np.float32)
    _, e = np.frexp(x)  # |x| = m 2^e with m in [0.5, 1): the binade's step in TF32 is 2^(e - 1 - 10)
    step = np.ldexp(np.ones_like(x), e - 11)
    return (x + rng.uniform(-0.5, 0.5, x.shape).astype(np.float32) * step * (x != 0)).astype(np.float32)


def perturb_tree(tree, move):
    """(perturbed tree, relative changes of its float32 leaves)."""
    rel = []

    def walk(t):
        if isinstance(t, dict):
            return {k: walk(v) for k, v in t.items()}
        a = np.asarray(t)
        if a.dtype != np.float32:
            return t
        r = move(a)
        rel.append(np.abs(r - a).ravel() / np.maximum(np.abs(a).ravel(), 1e-30))
        return r

    return walk(tree), np.concatenate(rel)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dst", help="folder to write params.msgpack and meta.json to")
    ap.add_argument("--src", default="assets/policies/paper5k_it1179/panodp", help="policy export to perturb")
    ap.add_argument("--noise", type=int, default=None, metavar="SEED",
                    help="random noise of this seed instead of rounding")
    ap.add_argument("--ulp", action="store_true", help="with --noise: one float32 step up or down, not TF32 noise")
    a = ap.parse_args()
    with open(os.path.join(a.src, checkpoint.POLICY_FILE), "rb") as f:
        tree = serialization.msgpack_restore(f.read())
    if a.noise is None:
        move, what = round_tf32, "rounded to TF32"
    else:
        rng = np.random.default_rng(a.noise)
        fn, size = (ulp_flip, "one float32 step") if a.ulp else (tf32_noise, "TF32-sized noise")
        move, what = (lambda x: fn(x, rng)), f"moved by {size} (seed {a.noise})"
    out, rel = perturb_tree(tree, move)
    meta = dict(checkpoint.read_meta(a.src),
                perturbation=f"weights of {a.src} {what} (eval/results/stress_v075_perturb/perturb.py)")
    checkpoint.export_policy(a.dst, out, meta)
    print(f"{a.dst}: {rel.size} weights {what}; relative change max {rel.max():.2e}, mean {rel.mean():.2e}")


if __name__ == "__main__":
    main()
