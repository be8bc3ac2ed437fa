"""The `panodp` console script: scene, depth, eval, train, bench, render, export."""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys

from panodp_mjx.config import (MAX_AGENTS, MAX_DENSITY, MAX_EPISODE_S, MAX_MAPS, MAX_SEED, RANDOM_SPEED_WORDS,
                               SENSOR_BACKENDS, STITCH_MODES)
from panodp_mjx.errors import PanoDPError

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
    if s in RANDOM_SPEED_WORDS:
        return None
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speed must be a number (m/s) or 'rand', got {s!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"--speed must be a finite number > 0 (m/s) or 'rand', got {s!r}")
    return v


def _add_scene_args(p, agents_default=64, suppress: bool = False):
    """The generated-scene options; with `suppress` (config-driven commands) a flag left out is absent from the
    namespace (config_from_args), its default then being the config's."""
    default = (lambda value: argparse.SUPPRESS) if suppress else (lambda value: value)
    p.add_argument("--layout", default=default("circle-swap"), choices=["circle-swap", "bamboo"],
                   help="scene layout (default circle-swap)")
    p.add_argument("--agents", type=_positive_int("--agents", MAX_AGENTS), default=default(agents_default),
                   help=f"number of drones N (1 to {MAX_AGENTS}; default {agents_default})")
    p.add_argument("--density", type=_nonneg_float("--density", MAX_DENSITY), default=default(1.0),
                   help="obstacle density rho_obs (spheres per 20 m^2 of crossing disc, docs/STRESS-BENCHMARK.md; "
                        "default 1)")
    p.add_argument("--seed", type=_seed, default=default(0), help="scene seed (>= 0; default 0)")
    p.add_argument("--obstacles", default=default(None), metavar="F.xml",
                   help="merge the obstacle geoms of this MJCF file")
    p.add_argument("--dynamic", type=_nonneg_float("--dynamic", 1.0), default=default(0.0),
                   help="fraction of obstacles that move (mocap; default 0)")
    _add_outside_arg(p, default)


def _add_outside_arg(p, default=lambda value: value) -> None:
    p.add_argument("--allow-outside-includes", action="store_true", default=default(False),
                   help="let --obstacles / --scene files read include / file= paths outside their own folder")


def _names(flag: str):
    """An argparse type: a comma-separated list of names -> tuple (the config validates the names)."""
    def parse(s):
        names = tuple(x.strip() for x in s.split(",") if x.strip())
        if not names:
            raise argparse.ArgumentTypeError(f"{flag} needs at least one name, got {s!r}")
        return names
    return parse


def _floats(flag: str):
    """An argparse type: a comma-separated list of numbers -> tuple of floats (the config validates the values)."""
    def parse(s):
        out = []
        for x in (x.strip() for x in s.split(",")):
            try:
                out.append(float(x))
            except ValueError:
                raise argparse.ArgumentTypeError(f"{flag}: {x!r} is not a number (e.g. 0,0.1,0.2)") from None
        return tuple(out)
    return parse


def _shard(s):
    """--shard K/N -> (K, N)."""
    k, slash, n = s.partition("/")
    try:
        if not slash:
            raise ValueError
        k, n = int(k), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard must be K/N (two integers), got {s!r}") from None
    if not 0 <= k < n:
        raise argparse.ArgumentTypeError(f"--shard: need K/N with 0 <= K < N, got {s!r}")
    return k, n


def _pano_agents(s):
    """--pano-agents I,J,... or 'none' -> tuple of drone indices (() = no strip)."""
    text = s.strip()
    if text in ("", "none"):
        return ()
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--pano-agents must be I,J,... (drone indices) or 'none', got {s!r}") \
            from None


def _add_config_args(s, cls: str, example: str) -> None:
    """--config FILE.yaml and repeatable --set KEY=VALUE of a config-driven command (fields of `cls`)."""
    s.add_argument("--config", default=None, metavar="FILE.yaml",
                   help=f"read the options from this YAML file (the fields of {cls}; unknown keys are refused)")
    s.add_argument("--set", action="append", default=None, metavar="KEY=VALUE",
                   help=f"override one {cls} field, e.g. {example} (repeatable; values "
                        "are YAML, lists as [a, b]; unknown keys are refused by name). Applied over --config; the "
                        "flags below are shorthands for fields and win over both")


def _add_study_args(s, study: str, cls: str, example: str, default_methods: str, counts: list[tuple[str, str]]) -> None:
    """The options of `panodp bench <study>`: config file, --set and the shorthand flags (all of them SUPPRESS)."""
    S = argparse.SUPPRESS
    _add_config_args(s, cls, example)
    s.add_argument("--quick", action="store_true", default=S, help="CPU-sized subset")
    s.add_argument("--out", default=S, help=f"results directory (default eval/results/{study}[_quick])")
    s.add_argument("--methods", type=_names("--methods"), default=S,
                   help=f"comma-separated controller names (default {default_methods})")
    for flag, what in counts:
        s.add_argument(flag, type=_positive_int(flag), default=S, help=what)
    s.add_argument("--seed", type=_seed, default=S, help="first scene / episode seed (default 0)")
    s.add_argument("--panodp-checkpoint", default=S, help="policy directory for panodp (default: shipped)")
    s.add_argument("--dpd-checkpoint", default=S, help="policy directory for dpd (default: shipped)")
    s.add_argument("--tables-only", action="store_true", default=S,
                   help="only (re)write the tables / summary from the folder's run files; nothing is computed")
    s.add_argument("--quiet", action="store_true", default=S, help="no progress bars")


def _mjcf_inputs(a) -> None:
    """Checks --obstacles / --scene up front (MJCF, paths inside their folder) and marks them if outside paths are
    allowed, so the library loaders accept them (mjcf_input)."""
    from panodp_mjx import mjcf_input
    if a.cmd in ("render", "eval"):  # cmd_render / cmd_eval check the files of their config (flags, --set, --config)
        return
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
}
RENDER_OUTPUTS = [("--out", "out", VIDEO_EXTS), ("--save-trajectory", "save_trajectory", (".npz",))]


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
    """check_output for every output option of the command `a.cmd` (OUTPUTS); train's --out folder rule."""
    for flag, attr, exts in OUTPUTS.get(a.cmd, []):
        if getattr(a, attr, None):
            check_output(flag, getattr(a, attr), exts)
    if a.cmd == "train" and a.out:
        check_output_folder(a.out)


def check_output_folder(path: str) -> None:
    """Refuses an output folder that exists as a file, before any work."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise PanoDPError(f"--out {path}: is a file; give a folder")


def config_from_args(cls, a, flags: dict):
    """The config `cls` of a parsed command: its --config FILE.yaml, then every --set KEY=VALUE, then the shorthand
    flags that were given (`flags`: {config key, dotted for a nested field: value}; None is a value, e.g. --speed
    rand). Unknown keys and bad values are refused naming the field (ConfigError), before any work."""
    from panodp_mjx.config import build, merge_overrides, parse_overrides
    given = {}
    for key, value in flags.items():
        given = merge_overrides(given, _nested(key, value))
    return build(cls, a.config, merge_overrides(parse_overrides(a.set), given))


def _nested(key: str, value) -> dict:
    """{"a": {"b": value}} for key "a.b"."""
    head, _, rest = key.partition(".")
    return {head: _nested(rest, value) if rest else value}


def cmd_scene(a) -> int:
    from panodp_mjx.sim import layouts, mjcf_io
    from panodp_mjx.config import SceneConfig
    cfg = SceneConfig(layout=a.layout, n_agents=a.agents, density=a.density, seed=a.seed, dynamic_fraction=a.dynamic,
                      yaw_rad=a.yaw)
    world = layouts.make_scene(cfg, obstacles_xml=a.obstacles)
    mjcf_io.write_scene(world, a.out)
    info = world.info
    print(f"wrote {a.out}: {info.n_drones} drones, {len(info.obstacle_geom)} obstacles")
    return 0


def cmd_depth(a) -> int:
    from panodp_mjx.sim import depth_export
    from panodp_mjx.config import SensorConfig
    path = depth_export.export_depth(a.scene, a.agent, a.out, sensor=SensorConfig(backend=a.backend))
    print(f"wrote {path}")
    return 0


def _add_protocol_arg(s, default=None) -> None:
    from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES
    s.add_argument("--protocol", default=default, choices=PROTOCOL_NAMES,
                   help=f"stress-test protocol, docs/STRESS-BENCHMARK.md (default {DEFAULT_PROTOCOL})")


def cmd_eval(a) -> int:
    from panodp_mjx import mjcf_input
    cfg = eval_config(a)
    if cfg.json:
        check_output("--json", cfg.json, (".json",))
    if cfg.obstacles is not None:
        mjcf_input.check_file(mjcf_input.allow_outside(cfg.obstacles, cfg.allow_outside_includes), "obstacle")
    from panodp_mjx.studies import episode
    return episode.run(cfg)


def cmd_train(a) -> int:
    if a.algo == "ppo":
        from panodp_mjx.learn import ppo
        return ppo.main(a)
    from panodp_mjx.learn import trainer
    return trainer.main(a)


# Shorthand flags of the config-driven commands: (argparse attribute, config key; dotted = nested field). A flag
# left out is absent from the parsed namespace (default SUPPRESS), so the --config file, --set or the default holds.
STUDY_FLAGS = ("quick", "out", "methods", "seed", "panodp_checkpoint", "dpd_checkpoint", "tables_only", "quiet")
STRESS_FLAGS = STUDY_FLAGS + ("maps", "episode_s", "shard", "configs", "protocol", "episode_progress", "panels",
                              "margins")
OCCLUSION_FLAGS = STUDY_FLAGS + ("seeds", "drones", "horizon", "world_batch", "modes")
EVAL_FLAGS = tuple((k, k) for k in (
    "controller", "layout", "agents", "density", "seed", "dynamic", "obstacles", "allow_outside_includes", "speed",
    "maps", "episode_s", "checkpoint", "camera_width", "backend", "stitch", "json", "quiet", "protocol"))
RENDER_FLAGS = tuple((k, k) for k in (
    "layout", "agents", "density", "seed", "dynamic", "obstacles", "scene", "allow_outside_includes", "controller",
    "checkpoint", "camera_width", "backend", "stitch", "speed", "episode_s", "at", "out", "save_trajectory",
    "trajectory")) + tuple((k, f"video.{k}") for k in (
    "width", "height", "fps", "speedup", "view", "agent", "trail_s", "pano_agents", "drone_scale", "frusta",
    "pano_every")) + (("elevation", "video.elevation_deg"), ("frames", "video.max_frames"))


def _given(a, pairs) -> dict:
    """{config key: value} of the shorthand flags present in the parsed namespace `a`."""
    ns = vars(a)
    return {key: ns[attr] for attr, key in pairs if attr in ns}


def stress_config(a):
    """The StressConfig of a parsed `panodp bench stress`."""
    from panodp_mjx.studies.stress import StressConfig
    return config_from_args(StressConfig, a, _given(a, [(k, k) for k in STRESS_FLAGS]))


def occlusion_config(a):
    """The OcclusionConfig of a parsed `panodp bench occlusion`."""
    from panodp_mjx.studies.occlusion import OcclusionConfig
    return config_from_args(OcclusionConfig, a, _given(a, [(k, k) for k in OCCLUSION_FLAGS]))


def eval_config(a):
    """The EvalRun of a parsed `panodp eval`."""
    from panodp_mjx.studies.episode import EvalRun
    return config_from_args(EvalRun, a, _given(a, EVAL_FLAGS))


def render_config(a):
    """The RenderConfig of a parsed `panodp render`."""
    from panodp_mjx.studies.render import RenderConfig
    return config_from_args(RenderConfig, a, _given(a, RENDER_FLAGS))


def cmd_bench(a) -> int:
    if a.which == "occlusion":
        from panodp_mjx.studies import occlusion
        cfg = occlusion_config(a)
        check_output_folder(cfg.out)
        return occlusion.run(cfg)
    from panodp_mjx.studies import stress
    cfg = stress_config(a)
    check_output_folder(cfg.out)
    if cfg.margins is not None:  # the margin table instead of the panels
        from panodp_mjx.studies import margins
        return margins.run(cfg)
    return stress.run(cfg)


def cmd_render(a) -> int:
    from panodp_mjx import mjcf_input
    cfg = render_config(a)
    for flag, attr, exts in RENDER_OUTPUTS:
        if getattr(cfg, attr):
            check_output(flag, getattr(cfg, attr), exts)
    if not cfg.out and not cfg.save_trajectory:
        raise PanoDPError("--out is required unless --save-trajectory is given")
    for path, what in ((cfg.obstacles, "obstacle"), (cfg.scene, "scene")):
        if path is not None:
            mjcf_input.check_file(mjcf_input.allow_outside(path, cfg.allow_outside_includes), what)
    from panodp_mjx.studies import render
    return render.run(cfg)


def cmd_export(a) -> int:
    from panodp_mjx.policy import onnx_export
    path, err = onnx_export.export(a.checkpoint, a.out)
    check = "not checked (onnxruntime missing)" if err is None else f"matches the JAX policy to {err:.1e}"
    print(f"wrote {path}: inputs {', '.join(onnx_export.INPUTS)}, outputs {', '.join(onnx_export.OUTPUTS)}; {check}")
    return 0


BACKEND_HELP = ("depth caster: 'kernel' (fused Pallas kernel, exact), 'jax' (culled XLA caster) or 'auto' (the "
                "kernel on GPUs, jax elsewhere; default)")


def _add_policy_args(s, default=None) -> None:
    """Options of the learned controllers, shared by `eval` and `render` (see controllers.base.policy_kwargs)."""
    s.add_argument("--checkpoint", default=default, help="policy checkpoint (panodp/dpd); default: shipped")
    s.add_argument("--camera-width", type=_positive_int("--camera-width"), default=default,
                   help="learned controllers: camera width in pixels (default: the policy's, 64); smaller is faster")
    s.add_argument("--backend", choices=SENSOR_BACKENDS, default=default, help=BACKEND_HELP)
    s.add_argument("--stitch", choices=STITCH_MODES, default=default,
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

    s = sub.add_parser("eval", help="circle-swap evaluation of a controller (panodp_mjx/studies/episode.py, EvalRun)")
    S = argparse.SUPPRESS
    _add_config_args(s, "EvalRun", "--set agents=16 --set maps=1")
    s.add_argument("--controller", default=S, choices=list(CONTROLLER_NAMES),
                   help="controller to evaluate (required: here, or controller in --config / --set)")
    _add_scene_args(s, suppress=True)
    s.add_argument("--speed", type=_speed, default=S,
                   help="drone speed m/s, or 'rand' = U[0.75, 3.25] per drone (default rand)")
    s.add_argument("--maps", type=_positive_int("--maps", MAX_MAPS), default=S, help="number of maps (default 3)")
    s.add_argument("--episode-s", type=_number("--episode-s", float, 0.0, MAX_EPISODE_S, lo_open=True), default=S,
                   help="episode length (s); default: the protocol's (paper: min(2 * 2R / v, 80 s))")
    _add_policy_args(s, default=S)
    s.add_argument("--json", default=S, help="write results JSON here")
    s.add_argument("--quiet", action="store_true", default=S, help="no progress bar")
    _add_protocol_arg(s, S)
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

    b = sub.add_parser("bench", help="benchmarks: stress | occlusion")
    studies = b.add_subparsers(dest="which", required=True)
    s = studies.add_parser("stress", help="the circle-swap stress test (panodp_mjx/studies/stress.py, StressConfig)")
    _add_study_args(s, "stress", "StressConfig", "--set maps=2 --set methods=[goal,dcbf]", "all; quick goal,dcbf,apf", [
        ("--maps", "maps per configuration (default 3; quick 1)")])
    s.add_argument("--episode-s", type=_number("--episode-s", float, 0.0, MAX_EPISODE_S, lo_open=True),
                   default=argparse.SUPPRESS, help="episode length, s (default: the protocol's; quick 15)")
    s.add_argument("--shard", type=_shard, default=argparse.SUPPRESS, metavar="K/N",
                   help="run every N-th run starting at K (parallel processes on one --out)")
    s.add_argument("--configs", type=_names("--configs"), default=argparse.SUPPRESS, metavar="KEY,...",
                   help="only these configuration keys, e.g. N64_rho1_vrand,N128_rho1_vrand (default all)")
    s.add_argument("--episode-progress", action="store_true", default=argparse.SUPPRESS,
                   help="per-episode progress bars")
    s.add_argument("--panels", type=_names("--panels"), default=argparse.SUPPRESS, metavar="a,b,c,d",
                   help="panels to run / tabulate, from a,b,c,d (default a,b,c: the paper's; d = moving obstacles, "
                        "beyond the paper)")
    s.add_argument("--margins", type=_floats("--margins"), default=argparse.SUPPRESS, metavar="M,M,...",
                   help="instead of the panels, the margin table at these violation margins in metres, e.g. "
                        "0,0.1,0.2 (methods default panodp,dpd,dcbf,dwa; --configs default N256_rho1_vrand; "
                        "studies/margins.py)")
    _add_protocol_arg(s, argparse.SUPPRESS)
    s.set_defaults(fn=cmd_bench)
    s = studies.add_parser("occlusion", help="the single-camera failure / veer study "
                           "(panodp_mjx/studies/occlusion.py, OcclusionConfig)")
    _add_study_args(s, "occlusion", "OcclusionConfig", "--set seeds=3 --set drones=64", "panodp", [
        ("--seeds", "number of seeds (default 10; quick 2)"), ("--drones", "drones per seed (default 1024; quick 16)"),
        ("--horizon", "control steps T (default 165; quick 45)"),
        ("--world-batch", "worlds per jitted call (default 128; quick 2)")])
    s.add_argument("--modes", type=_names("--modes"), default=argparse.SUPPRESS, metavar="multi,single",
                   help="which modes to run / tabulate (default both; the paper's study is multi-drone only)")
    s.set_defaults(fn=cmd_bench)

    s = sub.add_parser("render", help="offscreen MP4 of an episode (panodp_mjx/studies/render.py, RenderConfig)")
    S = argparse.SUPPRESS
    _add_config_args(s, "RenderConfig", "--set agents=8 --set video.width=320")
    _add_scene_args(s, agents_default=16, suppress=True)
    s.add_argument("--scene", default=S, help="render this scene file instead of generating one")
    s.add_argument("--controller", default=S, choices=list(CONTROLLER_NAMES), help="controller (default goal)")
    _add_policy_args(s, default=S)
    s.add_argument("--speed", type=_speed, default=S, help="drone speed m/s, or 'rand' = U[0.75, 3.25] (default 2)")
    s.add_argument("--view", default=S, choices=["overhead", "chase"], help="camera (default overhead)")
    s.add_argument("--agent", type=_number("--agent", int, 0), default=S,
                   help="drone followed by the chase view (default 0)")
    s.add_argument("--episode-s", type=_number("--episode-s", float, 0.0, MAX_EPISODE_S, lo_open=True), default=S,
                   help="episode length, s (default automatic)")
    s.add_argument("--width", type=_positive_int("--width", MAX_IMAGE_PX), default=S, help="frame width (default 640)")
    s.add_argument("--height", type=_positive_int("--height", MAX_IMAGE_PX), default=S,
                   help="frame height (default 480)")
    s.add_argument("--fps", type=_positive_int("--fps", 240), default=S, help="video frame rate (default 15)")
    s.add_argument("--speedup", type=_number("--speedup", float, 0.0, lo_open=True), default=S,
                   help="simulated seconds per video second (default 1)")
    s.add_argument("--frames", type=_number("--frames", int, 0), default=S,
                   help="stop after this many frames (0 = whole episode; default 0)")
    s.add_argument("--at", type=_nonneg_float("--at"), default=S, help="time (s) of the frame written for a .png --out "
                   "(default: half the episode)")
    s.add_argument("--pano-agents", type=_pano_agents, default=S, metavar="I,J,...",
                   help="drones whose panoramic depth tiles are shown ('none' = no strip; default: 4 spread over "
                        "the swarm, or the chase agent)")
    s.add_argument("--elevation", type=_number("--elevation", float, -90.0, 90.0), default=S,
                   help="overhead camera elevation in degrees (default -75; -90 = straight down)")
    s.add_argument("--pano-every", type=_positive_int("--pano-every"), default=S,
                   help="recompute the depth tiles every K frames (CPU cost; default 1)")
    s.add_argument("--drone-scale", type=_number("--drone-scale", float, 0.0, lo_open=True), default=S,
                   help="draw drones this many times the proxy size (default: auto in the overhead view, 1 in the "
                        "chase view)")
    s.add_argument("--frusta", action="store_true", default=S, help="draw the four camera marks on every drone")
    s.add_argument("--trail-s", type=_nonneg_float("--trail-s"), default=S,
                   help="trail length in simulated seconds (default 2)")
    s.add_argument("--out", default=S, help="output .mp4, .gif or .png (one frame, see --at); required unless "
                   "--save-trajectory is given")
    s.add_argument("--save-trajectory", default=S, metavar="T.npz",
                   help="also write the simulated episode here (e.g. simulate on a GPU machine, render elsewhere)")
    s.add_argument("--trajectory", default=S, metavar="T.npz",
                   help="render this saved episode instead of simulating (same scene arguments as when saved)")
    s.set_defaults(fn=cmd_render)

    s = sub.add_parser("export", help="write an exported policy as an ONNX graph (needs panodp-mjx[export])")
    s.add_argument("--checkpoint", required=True, help="exported policy directory, e.g. RUN/policy or "
                   "assets/policies/paper5k_it1179/panodp")
    s.add_argument("--out", required=True, help="output .onnx file")
    s.set_defaults(fn=cmd_export)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    command = " ".join(x for x in (args.cmd, vars(args).get("which")) if x)  # e.g. "bench stress"
    try:
        check_outputs(args)
        _mjcf_inputs(args)
        return int(args.fn(args) or 0)
    except PanoDPError as e:
        print(f"panodp {command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a file or folder the user named: one line naming it, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"panodp {command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
