"""The `panodp` console script: scene, depth, eval, train, bench, render, export."""

from __future__ import annotations

import argparse
import json
import os
import sys

from panodp_mjx.config import SENSOR_BACKENDS, STITCH_MODES
from panodp_mjx.errors import PanoDPError


def _bounded(name: str, kind: type, lo: float, what: str):
    """An argparse type: parse with `kind` and require value >= lo, naming the option in the error."""
    def parse(s):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {s!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{name} must be >= {lo:g}, got {v}")
        return v
    return parse


def _positive_int(name):
    return _bounded(name, int, 1, "an integer")


def _nonneg_float(name):
    return _bounded(name, float, 0.0, "a number")


def _speed(s):
    if s in ("rand", "random"):
        return None
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speed must be a number (m/s) or 'rand', got {s!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"--speed must be > 0, got {v}")
    return v


def _add_scene_args(p, agents_default=64):
    p.add_argument("--layout", default="circle-swap", choices=["circle-swap", "bamboo"], help="scene layout")
    p.add_argument("--agents", type=_positive_int("--agents"), default=agents_default, help="number of drones N")
    p.add_argument("--density", type=_nonneg_float("--density"), default=1.0,
                   help="obstacle density rho_obs (spheres per 20 m^2 of crossing disc, docs/BENCHMARK.md)")
    p.add_argument("--seed", type=int, default=0, help="scene seed")
    p.add_argument("--obstacles", default=None, metavar="F.xml", help="merge the obstacle geoms of this MJCF file")
    p.add_argument("--dynamic", type=_nonneg_float("--dynamic"), default=0.0,
                   help="fraction of obstacles that move (mocap)")


def cmd_scene(a) -> int:
    from panodp_mjx import scene
    from panodp_mjx.config import SceneConfig
    cfg = SceneConfig(layout=a.layout, n_agents=a.agents, density=a.density, seed=a.seed, dynamic_fraction=a.dynamic,
                      yaw_rad=a.yaw)
    world = scene.make_scene(cfg, obstacles_xml=a.obstacles)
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
    kwargs, learned = {}, ("panodp", "dpd")
    for flag, attr, applies in (("--checkpoint", "checkpoint", learned), ("--camera-width", "camera_width", learned),
                                 ("--backend", "backend", learned), ("--stitch", "stitch", ("panodp",))):
        value = getattr(a, attr, None)
        if value is not None:
            if a.controller not in applies:
                raise PanoDPError(f"{flag} applies to {', '.join(applies)}, not {a.controller!r}")
            kwargs[attr] = value
    return kwargs


def _add_protocol_arg(s) -> None:
    from eval.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES
    s.add_argument("--protocol", default=None, choices=PROTOCOL_NAMES,
                   help=f"stress-test protocol, docs/BENCHMARK.md (default {DEFAULT_PROTOCOL})")


def cmd_eval(a) -> int:
    from eval import episode
    from eval.protocol import get_protocol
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
    from train import trainer
    return trainer.main(a)


def cmd_bench(a) -> int:
    from eval import stress
    return stress.main(a)


def cmd_render(a) -> int:
    from eval import render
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
    s.add_argument("--yaw", type=float, default=0.0, help="rotate the whole scene about z (rad)")
    s.add_argument("--out", required=True, help="output .xml")
    s.set_defaults(fn=cmd_scene)

    s = sub.add_parser("depth", help="one drone's four depth images and panorama from a scene file")
    s.add_argument("--scene", required=True, help="scene .xml (from `panodp scene` or hand-written)")
    s.add_argument("--agent", type=int, default=0, help="drone index I (body drone_I)")
    s.add_argument("--out", required=True, help="output .npz")
    s.add_argument("--backend", choices=SENSOR_BACKENDS, default="auto", help=BACKEND_HELP)
    s.set_defaults(fn=cmd_depth)

    s = sub.add_parser("eval", help="circle-swap evaluation of a controller")
    s.add_argument("--controller", required=True, choices=list(CONTROLLER_NAMES))
    _add_scene_args(s)
    s.add_argument("--speed", type=_speed, default=None, help="drone speed m/s, or 'rand' = U[0.75, 3.25]")
    s.add_argument("--maps", type=_positive_int("--maps"), default=3)
    s.add_argument("--episode-s", type=float, default=None, help="episode length (s); default 1.6 * 2R / v_min")
    _add_policy_args(s)
    s.add_argument("--json", default=None, help="write results JSON here")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_protocol_arg(s)
    s.set_defaults(fn=cmd_eval)

    s = sub.add_parser("train", help="train a policy by back-propagation through MJX")
    s.add_argument("--config", default=None, help="config name in train/configs or a YAML path "
                   "(required unless --resume, which reads the run directory's config.yaml)")
    s.add_argument("--out", default=None, help="run directory (checkpoints, log, curves)")
    s.add_argument("--iters", type=int, default=None, help="stop after this many iterations in total")
    s.add_argument("--minutes", type=float, default=None, help="stop after this many wall minutes")
    s.add_argument("--seed", type=int, default=None, help="run seed (default: the config's, 0): scenes, "
                   "initial states and, without --init, the policy's initial weights")
    s.add_argument("--resume", default=None, help="resume the run in this directory")
    s.add_argument("--init", default=None, metavar="POLICY_DIR",
                   help="warm-start a new run from an exported policy (same variant and policy config), fresh optimizer")
    s.add_argument("--no-tensorboard", action="store_true",
                   help="do not write TensorBoard event files into the run directory (default: written)")
    s.set_defaults(fn=cmd_train)

    s = sub.add_parser("bench", help="benchmarks: stress | occlusion")
    s.add_argument("which", choices=["stress", "occlusion"])
    s.add_argument("--quick", action="store_true", help="CPU-sized subset")
    s.add_argument("--out", default="eval/results", help="results directory")
    s.add_argument("--methods", default=None, help="comma-separated controller names (default: all)")
    _add_protocol_arg(s)
    s.set_defaults(fn=cmd_bench)

    s = sub.add_parser("render", help="offscreen MP4 of an episode")
    _add_scene_args(s, agents_default=16)
    s.add_argument("--scene", default=None, help="render this scene file instead of generating one")
    s.add_argument("--controller", default="goal", choices=list(CONTROLLER_NAMES))
    _add_policy_args(s)
    s.add_argument("--speed", type=_speed, default=2.0)
    s.add_argument("--view", default="overhead", choices=["overhead", "chase"])
    s.add_argument("--agent", type=int, default=0, help="drone followed by the chase view")
    s.add_argument("--episode-s", type=float, default=None)
    s.add_argument("--width", type=int, default=640)
    s.add_argument("--height", type=int, default=480)
    s.add_argument("--fps", type=int, default=15)
    s.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per video second")
    s.add_argument("--frames", type=int, default=0, help="stop after this many frames (0 = whole episode)")
    s.add_argument("--at", type=float, default=None, help="time (s) of the frame written for a .png --out "
                   "(default: half the episode)")
    s.add_argument("--pano-agents", default=None, metavar="I,J,...",
                   help="drones whose panoramic depth tiles are shown ('none' = no strip; default: 4 spread over "
                        "the swarm, or the chase agent)")
    s.add_argument("--elevation", type=float, default=None, help="overhead camera elevation in degrees "
                   "(default -75; -90 = straight down)")
    s.add_argument("--pano-every", type=int, default=1, help="recompute the depth tiles every K frames (CPU cost)")
    s.add_argument("--drone-scale", type=float, default=None, help="draw drones this many times the proxy size "
                   "(default: auto in the overhead view, 1 in the chase view)")
    s.add_argument("--frusta", action="store_true", help="draw the four camera marks on every drone")
    s.add_argument("--trail-s", type=float, default=2.0, help="trail length in simulated seconds")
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
        return int(args.fn(args) or 0)
    except PanoDPError as e:
        print(f"panodp {args.cmd}: error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"panodp {args.cmd}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
