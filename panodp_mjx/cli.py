"""The `panodp` console script: scene, depth, eval, train, bench, render, export."""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys

from panodp_mjx.config import MAX_AGENTS, MAX_DENSITY, SENSOR_BACKENDS, STITCH_MODES
from panodp_mjx.errors import PanoDPError

MAX_SEED = 2**31 - 1
MAX_MAPS = 1000
MAX_EPISODE_S = 3600.0  # s
MAX_IMAGE_PX = 8192
MIN_FREE_BYTES = 2**20  # an output folder's disk must have this much free space before the work starts


def _number(name: str, kind: type = float, lo: float | None = None, hi: float | None = None, lo_open: bool = False):
    """An argparse type: a finite `kind` in [lo, hi] ((lo, hi] if lo_open), naming the option in every error."""
    what = "an integer" if kind is int else "a number"

    def parse(s):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {s!r}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(f"{name} must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"{name} must be <= {hi:g}, got {v:g}")
        return v
    return parse


def _positive_int(name, hi: int | None = None):
    return _number(name, int, 1, hi)


def _nonneg_float(name, hi: float | None = None):
    return _number(name, float, 0.0, hi)


def _seed(s):
    return _number("--seed", int, 0, MAX_SEED)(s)


def _speed(s):
    if s in ("rand", "random"):
        return None
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speed must be a number (m/s) or 'rand', got {s!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"--speed must be a finite number > 0 (m/s) or 'rand', got {s!r}")
    return v


def _add_scene_args(p, agents_default=64):
    p.add_argument("--layout", default="circle-swap", choices=["circle-swap", "bamboo"], help="scene layout")
    p.add_argument("--agents", type=_positive_int("--agents", MAX_AGENTS), default=agents_default,
                   help=f"number of drones N (1 to {MAX_AGENTS})")
    p.add_argument("--density", type=_nonneg_float("--density", MAX_DENSITY), default=1.0,
                   help="obstacle density rho_obs (spheres per 20 m^2 of crossing disc, docs/STRESS-BENCHMARK.md)")
    p.add_argument("--seed", type=_seed, default=0, help="scene seed (>= 0)")
    p.add_argument("--obstacles", default=None, metavar="F.xml", help="merge the obstacle geoms of this MJCF file")
    p.add_argument("--dynamic", type=_nonneg_float("--dynamic", 1.0), default=0.0,
                   help="fraction of obstacles that move (mocap)")
    _add_outside_arg(p)


def _add_outside_arg(p) -> None:
    p.add_argument("--allow-outside-includes", action="store_true",
                   help="let --obstacles / --scene files read include / file= paths outside their own folder")


def _mjcf_inputs(a) -> None:
    """Checks --obstacles / --scene up front (MJCF, paths inside their folder) and marks them if outside paths are
    allowed, so the library loaders accept them (mjcf_input)."""
    from panodp_mjx import mjcf_input
    allowed = getattr(a, "allow_outside_includes", False)
    for attr, what in (("obstacles", "obstacle"), ("scene", "scene")):
        if getattr(a, attr, None) is not None:
            setattr(a, attr, mjcf_input.allow_outside(getattr(a, attr), allowed))
            mjcf_input.check_file(getattr(a, attr), what)


VIDEO_EXTS = (".mp4", ".mov", ".mkv", ".webm", ".gif", ".png")
# Per command: (option, attribute, allowed extensions); checked before any work (check_output).
OUTPUTS = {
    "scene": [("--out", "out", (".xml",))],
    "depth": [("--out", "out", (".npz",))],
    "eval": [("--json", "json", (".json",))],
    "render": [("--out", "out", VIDEO_EXTS), ("--save-trajectory", "save_trajectory", (".npz",))],
}


def check_output(flag: str, path: str, exts: tuple[str, ...]) -> None:
    """Refuses an output path that cannot be written, before the work that produces it.

    Raises:
      PanoDPError: another extension than `exts`, an existing folder, a parent that is a file, or a folder that
        cannot be written (naming the option and the path).
    """
    if os.path.splitext(path)[1].lower() not in exts:
        raise PanoDPError(f"{flag} {path}: the file name must end in {' / '.join(exts)}")
    if os.path.isdir(path):
        raise PanoDPError(f"{flag} {path}: is a folder; give a file name")
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.exists(parent):  # created later: the nearest existing ancestor must be a writable folder
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise PanoDPError(f"{flag} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise PanoDPError(f"{flag} {path}: no permission to write there")
    free = shutil.disk_usage(parent).free
    if free < MIN_FREE_BYTES:
        raise PanoDPError(f"{flag} {path}: only {free} bytes free on the disk of {parent} (need >= "
                          f"{MIN_FREE_BYTES // 2**20} MiB)")


def check_outputs(a) -> None:
    """check_output for every output option of the command `a.cmd` (OUTPUTS), plus render's --out rule."""
    for flag, attr, exts in OUTPUTS.get(a.cmd, []):
        if getattr(a, attr, None):
            check_output(flag, getattr(a, attr), exts)
    if a.cmd == "render" and not a.out and not a.save_trajectory:
        raise PanoDPError("--out is required unless --save-trajectory is given")
    if a.cmd in ("bench", "train") and getattr(a, "out", None) and os.path.exists(a.out) and not os.path.isdir(a.out):
        raise PanoDPError(f"--out {a.out}: is a file; give a folder")


def cmd_scene(a) -> int:
    from panodp_mjx import layouts, scene
    from panodp_mjx.config import SceneConfig
    cfg = SceneConfig(layout=a.layout, n_agents=a.agents, density=a.density, seed=a.seed, dynamic_fraction=a.dynamic,
                      yaw_rad=a.yaw)
    world = layouts.make_scene(cfg, obstacles_xml=a.obstacles)
    scene.write_scene(world, a.out)
    info = world.info
    print(f"wrote {a.out}: {info.n_drones} drones, {len(info.obstacle_geom)} obstacles")
    return 0


def cmd_depth(a) -> int:
    from panodp_mjx import depth_export
    from panodp_mjx.config import SensorConfig
    path = depth_export.export_depth(a.scene, a.agent, a.out, sensor=SensorConfig(backend=a.backend))
    print(f"wrote {path}")
    return 0


def controller_kwargs(a) -> dict:
    """`controllers.make` keyword arguments from the policy options of `eval` and `render` (_add_policy_args).

    Raises:
      PanoDPError: an option given for a controller it does not apply to (naming the option and the controllers).
    """
    from panodp_mjx.resources import LEARNED_CONTROLLERS as learned
    kwargs = {}
    for flag, attr, applies in (("--checkpoint", "checkpoint", learned), ("--camera-width", "camera_width", learned),
                                 ("--backend", "backend", learned), ("--stitch", "stitch", ("panodp",))):
        value = getattr(a, attr, None)
        if value is not None:
            if a.controller not in applies:
                raise PanoDPError(f"{flag} applies to {', '.join(applies)}, not {a.controller!r}")
            kwargs[attr] = value
    return kwargs


def _add_protocol_arg(s) -> None:
    from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES
    s.add_argument("--protocol", default=None, choices=PROTOCOL_NAMES,
                   help=f"stress-test protocol, docs/STRESS-BENCHMARK.md (default {DEFAULT_PROTOCOL})")


def cmd_eval(a) -> int:
    from panodp_mjx.studies import episode
    from panodp_mjx.studies.protocol import get_protocol
    kwargs = controller_kwargs(a)
    protocol = get_protocol(getattr(a, "protocol", None))
    ev = protocol.eval_config(episode_s=a.episode_s)
    result = episode.evaluate(a.controller, n_agents=a.agents, density=a.density, speed=a.speed, maps=a.maps,
                              seed=a.seed, layout=a.layout, obstacles_xml=a.obstacles, controller_kwargs=kwargs,
                              ev=ev, dynamic_fraction=a.dynamic, progress=not a.quiet,
                              scene_overrides=protocol.scene_overrides() if a.layout == "circle-swap" else None)
    result["protocol"] = protocol.as_dict()
    result["config"]["protocol"] = protocol.name
    print(f"protocol={protocol.name} controller={a.controller} layout={a.layout} N={a.agents} rho={a.density} "
          f"speed={'U[0.75,3.25]' if a.speed is None else a.speed} maps={a.maps} seed={a.seed} "
          f"device={result['config']['device']}")
    print(episode.format_table(result))
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        episode.write_json(result, a.json)
        print(f"wrote {a.json}")
    return 0


def cmd_train(a) -> int:
    if a.algo == "ppo":
        from panodp_mjx.learn import ppo
        return ppo.main(a)
    from panodp_mjx.learn import trainer
    return trainer.main(a)


def cmd_bench(a) -> int:
    from panodp_mjx.studies import bench  # dispatches to studies.stress or studies.occlusion
    return bench.main(a)


def cmd_render(a) -> int:
    from panodp_mjx.studies import render
    return render.main(a, controller_kwargs(a))


def cmd_export(a) -> int:
    from panodp_mjx import onnx_export
    path, err = onnx_export.export(a.checkpoint, a.out)
    check = "not checked (onnxruntime missing)" if err is None else f"matches the JAX policy to {err:.1e}"
    print(f"wrote {path}: inputs {', '.join(onnx_export.INPUTS)}, outputs {', '.join(onnx_export.OUTPUTS)}; {check}")
    return 0


BACKEND_HELP = ("depth caster: 'kernel' (fused Pallas kernel, exact), 'jax' (culled XLA caster) or 'auto' (the "
                "kernel on GPUs, jax elsewhere; default)")


def _add_policy_args(s) -> None:
    """Options of the learned controllers, shared by `eval` and `render` (see controller_kwargs)."""
    s.add_argument("--checkpoint", default=None, help="policy checkpoint (panodp/dpd); default: shipped")
    s.add_argument("--camera-width", type=_positive_int("--camera-width"), default=None,
                   help="learned controllers: camera width in pixels (default: the policy's, 64); smaller is faster")
    s.add_argument("--backend", choices=SENSOR_BACKENDS, default=None, help=BACKEND_HELP)
    s.add_argument("--stitch", choices=STITCH_MODES, default=None,
                   help="panodp: panorama sampling (default: the policy's; 'min' keeps thin obstacles at their "
                        "range, docs/SCENES.md)")


def build_parser() -> argparse.ArgumentParser:
    from panodp_mjx.controllers.base import CONTROLLER_NAMES
    p = argparse.ArgumentParser(prog="panodp", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)

    s = sub.add_parser("scene", help="write a generated scene as self-contained MJCF")
    _add_scene_args(s)
    s.add_argument("--yaw", type=_number("--yaw"), default=0.0, help="rotate the whole scene about z (rad)")
    s.add_argument("--out", required=True, help="output .xml")
    s.set_defaults(fn=cmd_scene)

    s = sub.add_parser("depth", help="one drone's four depth images and panorama from a scene file")
    s.add_argument("--scene", required=True, help="scene .xml (from `panodp scene` or hand-written)")
    _add_outside_arg(s)
    s.add_argument("--agent", type=_number("--agent", int, 0), default=0, help="drone index I (body drone_I)")
    s.add_argument("--out", required=True, help="output .npz")
    s.add_argument("--backend", choices=SENSOR_BACKENDS, default="auto", help=BACKEND_HELP)
    s.set_defaults(fn=cmd_depth)

    s = sub.add_parser("eval", help="circle-swap evaluation of a controller")
    s.add_argument("--controller", required=True, choices=list(CONTROLLER_NAMES))
    _add_scene_args(s)
    s.add_argument("--speed", type=_speed, default=None, help="drone speed m/s, or 'rand' = U[0.75, 3.25]")
    s.add_argument("--maps", type=_positive_int("--maps", MAX_MAPS), default=3)
    s.add_argument("--episode-s", type=_number("--episode-s", float, 0.0, MAX_EPISODE_S, lo_open=True), default=None,
                   help="episode length (s); default 1.6 * 2R / v_min")
    _add_policy_args(s)
    s.add_argument("--json", default=None, help="write results JSON here")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_protocol_arg(s)
    s.set_defaults(fn=cmd_eval)

    s = sub.add_parser("train", help="train a policy by back-propagation through MJX (or Brax PPO: --algo ppo)")
    s.add_argument("--algo", choices=["bptt", "ppo"], default="bptt",
                   help="bptt: differentiable-physics training (default); ppo: Brax PPO on the env "
                        "(needs panodp-mjx[rl]; configs train/configs/ppo*.yaml)")
    s.add_argument("--config", default=None, help="config name in train/configs or a YAML path "
                   "(required unless --resume, which reads the run directory's config.yaml)")
    s.add_argument("--out", default=None, help="run directory (checkpoints, log, curves)")
    s.add_argument("--iters", type=_number("--iters", int, 0), default=None,
                   help="stop after this many iterations in total")
    s.add_argument("--minutes", type=_number("--minutes", float, 0.0, lo_open=True), default=None,
                   help="stop after this many wall minutes")
    s.add_argument("--seed", type=_seed, default=None, help="run seed (default: the config's, 0): scenes, "
                   "initial states and, without --init, the policy's initial weights")
    s.add_argument("--resume", default=None, help="resume the run in this directory (from its newest checkpoint)")
    s.add_argument("--overwrite", action="store_true", help="start a new run in --out even if it holds an old run; "
                   "the old run is moved aside to OUT.old-<date-time>, never deleted")
    s.add_argument("--set", action="append", default=None, metavar="KEY=VALUE",
                   help="override one config field of a new run, e.g. --set grad_decay_per_second=false "
                        "--set dyn.n_substeps=2 (repeatable; unknown keys are refused by name)")
    s.add_argument("--init", default=None, metavar="POLICY_DIR",
                   help="warm-start a new run from an exported policy (same variant and policy config), fresh optimizer")
    s.add_argument("--continue-schedule", action="store_true",
                   help="with --init: start at the policy's total iterations on the config's schedule (for a run "
                        "whose checkpoint is gone; Adam's moments restart from zero)")
    s.add_argument("--no-tensorboard", action="store_true",
                   help="do not write TensorBoard event files into the run directory (default: written)")
    s.set_defaults(fn=cmd_train)

    s = sub.add_parser("bench", help="benchmarks: stress | occlusion")
    s.add_argument("which", choices=["stress", "occlusion"])
    s.add_argument("--quick", action="store_true", help="CPU-sized subset")
    s.add_argument("--out", default="eval/results", help="results directory")
    s.add_argument("--methods", default=None, help="comma-separated controller names (default: all)")
    s.add_argument("--panels", default=None, help="stress: panels from a,b,c,d (default a,b,c; d = moving obstacles)")
    s.add_argument("--margins", default=None, metavar="M,M,...",
                   help="stress: the margin table at these violation margins (m), e.g. 0,0.1,0.2 (not the panels)")
    _add_protocol_arg(s)
    s.set_defaults(fn=cmd_bench)

    s = sub.add_parser("render", help="offscreen MP4 of an episode")
    _add_scene_args(s, agents_default=16)
    s.add_argument("--scene", default=None, help="render this scene file instead of generating one")
    s.add_argument("--controller", default="goal", choices=list(CONTROLLER_NAMES))
    _add_policy_args(s)
    s.add_argument("--speed", type=_speed, default=2.0)
    s.add_argument("--view", default="overhead", choices=["overhead", "chase"])
    s.add_argument("--agent", type=_number("--agent", int, 0), default=0, help="drone followed by the chase view")
    s.add_argument("--episode-s", type=_number("--episode-s", float, 0.0, MAX_EPISODE_S, lo_open=True), default=None)
    s.add_argument("--width", type=_positive_int("--width", MAX_IMAGE_PX), default=640)
    s.add_argument("--height", type=_positive_int("--height", MAX_IMAGE_PX), default=480)
    s.add_argument("--fps", type=_positive_int("--fps", 240), default=15)
    s.add_argument("--speedup", type=_number("--speedup", float, 0.0, lo_open=True), default=1.0,
                   help="simulated seconds per video second")
    s.add_argument("--frames", type=_number("--frames", int, 0), default=0,
                   help="stop after this many frames (0 = whole episode)")
    s.add_argument("--at", type=_nonneg_float("--at"), default=None, help="time (s) of the frame written for a .png --out "
                   "(default: half the episode)")
    s.add_argument("--pano-agents", default=None, metavar="I,J,...",
                   help="drones whose panoramic depth tiles are shown ('none' = no strip; default: 4 spread over "
                        "the swarm, or the chase agent)")
    s.add_argument("--elevation", type=_number("--elevation", float, -90.0, 90.0), default=None, help="overhead camera elevation in degrees "
                   "(default -75; -90 = straight down)")
    s.add_argument("--pano-every", type=_positive_int("--pano-every"), default=1, help="recompute the depth tiles every K frames (CPU cost)")
    s.add_argument("--drone-scale", type=_number("--drone-scale", float, 0.0, lo_open=True), default=None, help="draw drones this many times the proxy size "
                   "(default: auto in the overhead view, 1 in the chase view)")
    s.add_argument("--frusta", action="store_true", help="draw the four camera marks on every drone")
    s.add_argument("--trail-s", type=_nonneg_float("--trail-s"), default=2.0, help="trail length in simulated seconds")
    s.add_argument("--out", default=None, help="output .mp4, .gif or .png (one frame, see --at); required unless "
                   "--save-trajectory is given")
    s.add_argument("--save-trajectory", default=None, metavar="T.npz",
                   help="also write the simulated episode here (e.g. simulate on a GPU machine, render elsewhere)")
    s.add_argument("--trajectory", default=None, metavar="T.npz",
                   help="render this saved episode instead of simulating (same scene arguments as when saved)")
    s.set_defaults(fn=cmd_render)

    s = sub.add_parser("export", help="write an exported policy as an ONNX graph (needs panodp-mjx[export])")
    s.add_argument("--checkpoint", required=True, help="exported policy directory, e.g. RUN/policy or "
                   "assets/policies/panodp")
    s.add_argument("--out", required=True, help="output .onnx file")
    s.set_defaults(fn=cmd_export)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_outputs(args)
        _mjcf_inputs(args)
        return int(args.fn(args) or 0)
    except PanoDPError as e:
        print(f"panodp {args.cmd}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a file or folder the user named: one line naming it, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"panodp {args.cmd}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
