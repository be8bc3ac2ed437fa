"""`panodp export`: an exported policy as an ONNX graph (conv, LeakyReLU, dense, GRU), checked against JAX.

The graph is written node by node with the `onnx` package from the Flax weights of `policy.PanoPolicy`, for the
layouts `PolicyConfig` describes (every variant). jax2onnx was tried first (0.17.1 with jax 0.10.2 / flax 0.12.8:
it converts this network to 1.5e-6) but pins orbax-checkpoint < 0.11.37 below the version the trainer uses and pulls
huggingface_hub, equinox and netron, so it is not a dependency. Because the graph is a second description of the
network, `export` refuses weights whose layer names it does not know and, where onnxruntime is installed, runs
the graph against the JAX policy over several recurrent steps before writing the file.

Graph interface (batch B dynamic; yaw frame, see panodp_mjx.policy.inference):
  inputs   panorama (B, 1, h, w) float32 preprocessed depth, state (B, 10) float32, carry (B, hidden) float32
  outputs  action (B, 6) = [accel_yaw (3) m/s^2, vel_est_yaw (3) m/s], carry_next (B, hidden)
Metadata (`custom_metadata_map`): `preprocess` (JSON: clamp range, beta, gamma, pool and the raw depth size, so a
depth panorama in metres can be turned into the input without JAX) and `panodp_policy` (variant and PolicyConfig).
"""

from __future__ import annotations

import importlib.util
import json
import os
import tempfile

import numpy as np

from panodp_mjx.config import to_dict
from panodp_mjx.errors import PanoDPError

OPSET = 17
IR_VERSION = 8  # the IR of opset 17: readable by onnxruntime >= 1.11
INPUTS = ("panorama", "state", "carry")
OUTPUTS = ("action", "carry_next")
VERIFY_STEPS = 5
VERIFY_ATOL = 1e-4


def _need_onnx():
    try:
        import onnx
    except ImportError:
        raise PanoDPError("ONNX export needs the onnx package: pip install 'panodp-mjx[export]' "
                          "(onnx, onnxruntime)") from None
    return onnx


def check_writable(out: str) -> str:
    """Absolute path of `out` if a file can be written there (its folder is created); PanoDPError otherwise."""
    path = os.path.abspath(os.fspath(out))
    if os.path.isdir(path) or os.fspath(out).endswith(os.sep):
        raise PanoDPError(f"--out {out}: is a directory; give a file name such as {os.path.join(out, 'policy.onnx')}")
    parent = os.path.dirname(path)
    existing = parent
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise PanoDPError(f"--out {out}: {existing} is a file, not a folder")
    try:
        os.makedirs(parent, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".panodp-export-"):
            pass
    except OSError as e:
        raise PanoDPError(f"--out {out}: cannot write there ({e.strerror or e}: {e.filename or parent})") from None
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise PanoDPError(f"--out {out}: the existing file is not writable")
    return path


class _Graph:
    """Accumulates nodes and initializers with unique names."""

    def __init__(self, onnx):
        self.onnx, self.nodes, self.inits, self._n = onnx, [], [], 0

    def _name(self, base: str) -> str:
        self._n += 1
        return f"{base}_{self._n}"

    def const(self, base: str, value) -> str:
        name = self._name(base)
        arr = np.asarray(value)
        arr = arr.astype(np.float32) if arr.dtype.kind == "f" else arr.astype(np.int64)
        self.inits.append(self.onnx.numpy_helper.from_array(arr, name))
        return name

    def op(self, op_type: str, *inputs: str, out: str | None = None, **attrs) -> str:
        out = out or self._name(op_type.lower())
        self.nodes.append(self.onnx.helper.make_node(op_type, list(inputs), [out], **attrs))
        return out

    def dense(self, x: str, layer: dict, name: str, out: str | None = None) -> str:
        y = self.op("MatMul", x, self.const(f"{name}_kernel", layer["kernel"]), out=None if "bias" in layer else out)
        return self.op("Add", y, self.const(f"{name}_bias", layer["bias"]), out=out) if "bias" in layer else y


def _expect_keys(tree: dict, keys, where: str) -> None:
    if set(tree) != set(keys):
        raise PanoDPError(f"ONNX export: weights under {where} are {sorted(tree)}, the ONNX writer knows "
                          f"{sorted(keys)}: policy/network.py changed without panodp_mjx/policy/onnx_export.py")


def _encoder(g: _Graph, cfg, params: dict, image: str) -> str:
    """CNN (or concat_mlp hidden layer) features, flattened like policy.PanoPolicy: (B, n_features)."""
    slope = float(cfg.leaky_slope)
    if not cfg.uses_cnn:
        _expect_keys(params, ["mlp_hidden"], "encoder")
        flat = g.op("Reshape", image, g.const("flat", [0, -1]))
        return g.op("LeakyRelu", g.dense(flat, params["mlp_hidden"], "mlp_hidden"), alpha=slope)
    n = len(cfg.conv_channels)
    _expect_keys(params, [f"conv{i}" for i in range(n)], "encoder")
    x, (h, w) = image, cfg.input_hw
    for i, (k, s, ph, pw) in enumerate(zip(cfg.conv_kernels, cfg.conv_strides, cfg.conv_pad_h, cfg.conv_pad_w)):
        if pw and cfg.circular:  # azimuth wraps: [last pw columns | x | first pw columns], as jnp.pad(mode="wrap")
            axis = g.const("axis_w", [3])
            left = g.op("Slice", x, g.const("start", [w - pw]), g.const("end", [w]), axis)
            right = g.op("Slice", x, g.const("start", [0]), g.const("end", [pw]), axis)
            x = g.op("Concat", left, x, right, axis=3)
        zero_w = 0 if cfg.circular else pw
        if ph or zero_w:
            x = g.op("Pad", x, g.const("pads", [0, 0, ph, zero_w, 0, 0, ph, zero_w]), mode="constant")
        kernel = np.transpose(np.asarray(params[f"conv{i}"]["kernel"]), (3, 2, 0, 1))  # HWIO -> OIHW
        x = g.op("Conv", x, g.const(f"conv{i}", kernel), kernel_shape=list(k), strides=list(s))
        x = g.op("LeakyRelu", x, alpha=slope)
        h, w = (h + 2 * ph - k[0]) // s[0] + 1, (w + 2 * pw - k[1]) // s[1] + 1
    x = g.op("Transpose", x, perm=[0, 2, 3, 1])  # NCHW -> NHWC so the flattening order is Flax's (rows, cols, C)
    return g.op("Reshape", x, g.const("flat", [0, -1]))


def build_model(pol):
    """The ONNX ModelProto of an `inference.Policy` (see the module docstring for its interface)."""
    onnx = _need_onnx()
    from onnx import TensorProto, helper
    import jax
    cfg = pol.cfg
    params = jax.tree_util.tree_map(np.asarray, jax.device_get(pol.params))
    memory = "gru" if cfg.recurrent else "dense_mem"
    _expect_keys(params, ["encoder", "proj", "state_embed", memory, "head"], "the policy")
    slope = float(cfg.leaky_slope)
    g = _Graph(onnx)
    feats = _encoder(g, cfg, params["encoder"], "panorama")
    z = g.op("MatMul", feats, g.const("proj_kernel", params["proj"]["kernel"]))
    x = g.op("LeakyRelu", g.op("Add", z, g.dense("state", params["state_embed"], "state_embed")), alpha=slope)
    if cfg.recurrent:  # policy.GRUCell: PyTorch's parameterisation
        gru = params["gru"]
        _expect_keys(gru, ["ir", "iz", "in", "hr", "hz", "hn"], "gru")
        gate = lambda a, b: g.op("Add", g.dense(x, gru[a], a), g.dense("carry", gru[b], b))
        r = g.op("Sigmoid", gate("ir", "hr"))
        zg = g.op("Sigmoid", gate("iz", "hz"))
        n = g.op("Tanh", g.op("Add", g.dense(x, gru["in"], "in"), g.op("Mul", r, g.dense("carry", gru["hn"], "hn"))))
        keep_new = g.op("Mul", g.op("Sub", g.const("one", np.ones((), np.float32)), zg), n)
        h = g.op("Add", keep_new, g.op("Mul", zg, "carry"), out="carry_next")
    else:  # no memory: one dense layer; the carry output is zeros of the carry's shape
        h = g.dense(x, params["dense_mem"], "dense_mem")
        g.op("ConstantOfShape", g.op("Shape", "carry"), out="carry_next",
             value=helper.make_tensor("zero", TensorProto.FLOAT, [1], [0.0]))
    g.op("MatMul", g.op("LeakyRelu", h, alpha=slope), g.const("head_kernel", params["head"]["kernel"]), out="action")

    rows, cols = cfg.input_hw
    f32 = TensorProto.FLOAT
    inputs = [helper.make_tensor_value_info("panorama", f32, ["B", 1, rows, cols]),
              helper.make_tensor_value_info("state", f32, ["B", 10]),
              helper.make_tensor_value_info("carry", f32, ["B", cfg.hidden])]
    outputs = [helper.make_tensor_value_info("action", f32, ["B", 6]),
               helper.make_tensor_value_info("carry_next", f32, ["B", cfg.hidden])]
    graph = helper.make_graph(g.nodes, f"panodp_{cfg.variant}", inputs, outputs, initializer=g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], ir_version=IR_VERSION,
                              producer_name="panodp-mjx")
    pano = pol.pano
    meta = {"preprocess": json.dumps({"d_min_m": pano.d_min_m, "d_max_m": pano.d_max_m, "beta": pano.beta,
                                      "gamma": pano.gamma, "pool": list(pano.pool), "raw_hw": list(pol.raw_hw)}),
            "panodp_policy": json.dumps({"variant": cfg.variant, "policy": to_dict(cfg)})}
    helper.set_model_props(model, meta)
    onnx.checker.check_model(model)
    return model


def verify(model, pol, steps: int = VERIFY_STEPS, batch: int = 3, seed: int = 0) -> float:
    """Largest |ONNX - JAX| over `steps` recurrent steps on random inputs (each side feeds back its own carry)."""
    import onnxruntime as ort
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(seed)
    h, w = pol.input_hw
    c_onnx = np.zeros((batch, pol.hidden), np.float32)
    c_jax = pol.init_carry(batch)
    err = 0.0
    for _ in range(steps):
        image = rng.uniform(-0.6, 9.4, (batch, 1, h, w)).astype(np.float32)  # psi's range for d in [0.3, 24] m
        state = rng.normal(size=(batch, 10)).astype(np.float32)
        a_onnx, c_onnx = sess.run(list(OUTPUTS), {"panorama": image, "state": state, "carry": c_onnx})
        a_jax, c_jax = pol(image, state, c_jax)
        err = max(err, float(np.max(np.abs(a_onnx - np.asarray(a_jax)))),
                  float(np.max(np.abs(c_onnx - np.asarray(c_jax)))))
    return err


def export(checkpoint_dir: str, out: str, check: bool = True) -> tuple[str, float | None]:
    """Writes the ONNX graph of the exported policy in `checkpoint_dir` to `out`.

    Args:
      checkpoint_dir: an exported policy directory (params.msgpack + meta.json), e.g. RUN/policy.
      out: the .onnx file to write (its folder is created).
      check: run the graph in onnxruntime against the JAX policy first (skipped if onnxruntime is missing).
    Returns:
      (absolute path written, largest |ONNX - JAX| of the check or None when not checked).
    Raises:
      PanoDPError: onnx missing, `out` not writable, not a policy checkpoint (ConfigError), or a graph that
        disagrees with JAX by more than VERIFY_ATOL (nothing is written then).
    """
    onnx = _need_onnx()
    path = check_writable(out)
    from panodp_mjx.policy.inference import load_policy
    pol = load_policy(checkpoint_dir)
    model = build_model(pol)
    err = None
    if check and importlib.util.find_spec("onnxruntime") is not None:
        err = verify(model, pol)
        if not err <= VERIFY_ATOL:
            raise PanoDPError(f"ONNX export of {checkpoint_dir}: the graph differs from the JAX policy by {err:.3g} "
                              f"(> {VERIFY_ATOL}); not written")
    tmp = path + ".tmp"
    onnx.save_model(model, tmp)
    os.replace(tmp, path)
    return path, err


__all__ = ["export", "build_model", "verify", "check_writable", "INPUTS", "OUTPUTS"]
