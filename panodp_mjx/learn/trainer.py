"""`panodp train`: the training loop around panodp_mjx.learn.training (configs, checkpoints, logs, curves)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from panodp_mjx import jsonio, provenance, resources
from panodp_mjx.learn import training
from panodp_mjx.policy import checkpoint, network as policy
from panodp_mjx.config import from_dict, load_yaml, merge_overrides, parse_overrides, to_dict
from panodp_mjx.errors import ConfigError, FileFormatError, RunDirError
from panodp_mjx.learn import tb_log

CONFIG_DIR = resources.config_dir()  # train/configs (installed: package data panodp_mjx/configs)
LOG_FILE = "log.jsonl"
CURVE_FILE = "curves.png"
CONFIG_FILE = "config.yaml"
# Table-I columns (paper) in the order the log and the curves show them: Jerk = l_jrk, Snap = snap_dir, Acc. = l_acc,
# G.Aff. = g_aff_ref (losses.table_metrics; logs before 2026-12-16 have no snap_dir / g_aff_ref).
TABLE_KEYS = ("loss", "succ", "ar", "col", "l_v", "l_obj", "l_jrk", "snap_dir", "l_acc", "g_aff_ref", "speed")


def config_algo(path: str) -> str:
    """A config file's training algorithm: its top-level `algo` key ("ppo" in learn/ppo.py's configs), else "bptt"."""
    import yaml
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except (OSError, yaml.YAMLError):
        return "bptt"  # load_yaml reports the problem
    return str(data.get("algo", "bptt")) if isinstance(data, dict) else "bptt"


def available_configs() -> list[str]:
    """Names of the BPTT configs in train/configs (panodp_mjx/learn/ppo.py lists the PPO ones)."""
    return sorted(f[:-5] for f in os.listdir(CONFIG_DIR)
                  if f.endswith(".yaml") and config_algo(os.path.join(CONFIG_DIR, f)) == "bptt")


def load_config(name_or_path: str, overrides: dict | None = None) -> training.TrainConfig:
    """A TrainConfig from a YAML path or a name in train/configs; unknown keys and bad values are refused.

    Args:
      name_or_path: a YAML file or a config name.
      overrides: a nested mapping merged in depth over the file's values (e.g. from `--set`, `parse_overrides`).
    """
    path = name_or_path if os.path.isfile(name_or_path) else os.path.join(CONFIG_DIR, f"{name_or_path}.yaml")
    if not os.path.isfile(path):
        raise ConfigError(f"{name_or_path}: no such config file or name; names: {available_configs()}")
    if config_algo(path) == "ppo":
        raise ConfigError(f"{name_or_path}: a PPO config (algo: ppo); run it with `panodp train --algo ppo`")
    tc = load_yaml(training.TrainConfig, path)
    if overrides:
        tc = from_dict(training.TrainConfig, merge_overrides(to_dict(tc), overrides), where=f"{path} with --set")
    return tc


def _write_yaml(tc: training.TrainConfig, path: str) -> None:
    import yaml
    with open(path, "w") as f:
        yaml.safe_dump(to_dict(tc), f, sort_keys=False)


def read_log(run_dir: str, tolerate_torn_tail: bool = False) -> list[dict]:
    """The rows of run_dir/log.jsonl ([] if there is none).

    Args:
      tolerate_torn_tail: drop an unreadable last line (a process killed while writing it) instead of refusing.
    Raises:
      FileFormatError: a line is not a JSON object (naming the file and line).
    """
    path = os.path.join(run_dir, LOG_FILE)
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        lines = [(i + 1, line) for i, line in enumerate(f) if line.strip()]
    rows = []
    for k, (no, line) in enumerate(lines):
        try:
            row = json.loads(line)
            if not isinstance(row, dict) or "iter" not in row:
                raise ValueError("not a log row with 'iter'")
        except ValueError as e:
            if tolerate_torn_tail and k == len(lines) - 1:
                print(f"warning: {path}:{no}: dropped a torn last line ({e})", file=sys.stderr, flush=True)
                break
            raise FileFormatError(f"{path}:{no}: not a JSON log row ({e})") from None
        rows.append(row)
    return rows


def truncate_log(run_dir: str, step: int) -> list[dict]:
    """Cuts run_dir/log.jsonl back to the rows of iterations <= step (atomically); returns the rows kept."""
    rows = [r for r in read_log(run_dir, tolerate_torn_tail=True) if r["iter"] <= step]
    path = os.path.join(run_dir, LOG_FILE)
    if os.path.isfile(path):
        with open(path + ".tmp", "w") as f:
            f.writelines(_json_line(r) for r in rows)
        os.replace(path + ".tmp", path)
    return rows


def _json_line(row: dict) -> str:
    return jsonio.dumps(row) + "\n"


def prepare_run_dir(run_dir: str, resume: bool, overwrite: bool) -> str | None:
    """Applies the run-folder rules (docs/TRAINING.md) before anything is written; returns where an old run moved.

    A new run needs an empty or missing folder; with `overwrite` an old run there is renamed to
    run_dir.old-<date-time> (never deleted). `resume` needs a checkpoint in the folder.

    Raises:
      RunDirError: the folder holds another run (new run without `overwrite`), or has no checkpoint (`resume`).
    """
    if resume and overwrite:
        raise RunDirError(f"--resume {run_dir} and --overwrite exclude each other: resume continues the run, "
                          "overwrite moves it aside and starts a new one")
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise RunDirError(f"{run_dir}: exists and is not a folder")
    if resume:
        if not checkpoint.list_checkpoints(run_dir):
            raise RunDirError(f"--resume {run_dir}: no checkpoint (ckpt_<step>) there to resume from; "
                              "start a new run with --out (and --overwrite to move this folder aside)")
        return None
    if os.path.isdir(run_dir) and os.listdir(run_dir):
        if not overwrite:
            held = sorted(os.listdir(run_dir))
            raise RunDirError(f"{run_dir}: already holds a run ({', '.join(held[:6])}{', ...' if len(held) > 6 else ''}); "
                              f"pass --resume {run_dir} to continue it, --overwrite to move it aside to "
                              f"{os.path.normpath(run_dir)}.old-<date-time>, or another --out")
        moved = checkpoint.set_aside(run_dir, "old-" + time.strftime("%Y%m%d-%H%M%S"))
        print(f"[train] moved the old run in {run_dir} to {moved}", flush=True)
        return moved
    return None


def plot_curves(run_dir: str, rows: list[dict] | None = None, title: str | None = None) -> str | None:
    """Training curves (the Table-I metrics against iteration) as a PNG beside the checkpoints."""
    rows = read_log(run_dir) if rows is None else rows
    if not rows:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k in TABLE_KEYS if k in rows[0]]
    cols = 4
    fig, axes = plt.subplots(math.ceil(len(keys) / cols), cols, figsize=(4 * cols, 2.6 * math.ceil(len(keys) / cols)))
    it = np.array([r["iter"] for r in rows])
    for ax, k in zip(np.ravel(axes), keys):
        y = np.array([r[k] for r in rows], float)
        ax.plot(it, y, lw=0.8, alpha=0.5)
        if len(y) >= 5:
            w = max(1, len(y) // 20)
            ax.plot(it[w - 1:], np.convolve(y, np.ones(w) / w, mode="valid"), lw=1.5)
        ax.set_title(k)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    for ax in np.ravel(axes)[len(keys):]:
        ax.axis("off")
    fig.suptitle(title or os.path.basename(os.path.abspath(run_dir)))
    fig.tight_layout()
    out = os.path.join(run_dir, CURVE_FILE)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _log_row(log: dict, it: int, wall: float, iter_s: float, skipped: int) -> dict:
    row = {"iter": it, "wall_s": round(wall, 2), "iter_s": round(iter_s, 4), "skipped": skipped}
    for k, v in jax.device_get(log).items():
        row[k] = float(v)
    return row


def export(run_dir: str, tr: training.Trainer, ts, extra: dict) -> str:
    meta = {"variant": tr.tc.variant, "policy": to_dict(tr.pcfg), "train_config": to_dict(tr.tc),
            "iteration": int(ts.step), "versions": provenance.versions(), **extra}
    meta["total_iterations"] = int(ts.step) + int(extra.get("init_iterations") or 0)
    return checkpoint.export_policy(os.path.join(run_dir, "policy"), ts.params, meta)


def _policy_iterations(policy_dir: str) -> int | None:
    """Total training iterations behind an exported policy (its own run plus any warm start before it)."""
    try:
        with open(os.path.join(policy_dir, checkpoint.META_FILE)) as f:
            meta = json.load(f)
    except (OSError, json.JSONDecodeError):
        return None
    return meta.get("total_iterations", meta.get("iteration"))


def warm_start_params(policy_dir: str, tr: training.Trainer, ts):
    """The weights of an exported policy, placed like ts.params; refuses another variant or policy config."""
    meta = checkpoint.read_meta(policy_dir)
    mine = tr.pcfg.network_fields()
    try:
        theirs = from_dict(policy.PolicyConfig, meta.get("policy") or {}, where=f"{policy_dir}/meta.json").network_fields()
    except ConfigError:
        theirs = None
    if meta.get("variant") != tr.tc.variant or theirs != mine:
        raise ConfigError(f"--init {policy_dir}: policy variant/config {meta.get('variant')!r} does not match the "
                          f"training config's {tr.tc.variant!r} (network fields must be equal: "
                          f"{json.loads(json.dumps(mine))})")
    params, _ = checkpoint.load_policy(policy_dir, jax.device_get(ts.params))
    return jax.device_put(params, jax.tree_util.tree_map(lambda x: x.sharding, ts.params))


def _num(v) -> float:
    """A log value for display: NaN where the log holds null (a non-finite number)."""
    return float("nan") if v is None else v


def run(tc: training.TrainConfig, run_dir: str, iters: int | None = None, minutes: float | None = None,
        resume: bool = False, progress: bool = True, trainer: training.Trainer | None = None,
        init_policy: str | None = None, overwrite: bool = False, tensorboard: bool = True,
        continue_schedule: bool = False) -> dict:
    """Trains until `iters` total iterations (default tc.iters) or `minutes` of wall time; returns a summary.

    Checkpoints (Orbax) every tc.checkpoint_every iterations or tc.checkpoint_minutes, whichever comes first, and
    at the end, with the exported policy, the JSONL log and the curves PNG in `run_dir`. With resume=True the
    newest readable checkpoint in run_dir is restored (same step count, optimizer state and RNG), the log is cut
    back to that step and appended. A new run refuses a folder holding another run unless `overwrite`, which
    moves it aside (prepare_run_dir). `trainer` reuses an already compiled Trainer of `tc`.
    `init_policy` (an exported policy directory, e.g. assets/policies/cpu_1050/panodp) warm-starts a new run from those
    weights with a fresh optimizer; its variant and policy config must match `tc`'s (ConfigError otherwise).
    With `continue_schedule` the new run starts at the policy's total iterations on `tc`'s schedule (iteration
    numbers, learning rate and worlds continue; Adam's moments start from zero): how a run goes on from its export
    when its checkpoint is gone (a checkpoint holds Adam's moments too; `resume` is exact, this is not).
    `tensorboard` also writes TensorBoard event files into run_dir (panodp_mjx/learn/tb_log.py).

    Raises:
      RunDirError: see prepare_run_dir. ConfigError: negative iters / minutes, or a mismatching init_policy.
      FileFormatError: no readable checkpoint to resume from.
    """
    if iters is not None and iters < 0:
        raise ConfigError(f"--iters must be >= 0, got {iters}")
    if minutes is not None and not (math.isfinite(minutes) and minutes > 0):
        raise ConfigError(f"--minutes must be a finite number > 0, got {minutes}")
    if continue_schedule and not init_policy:
        raise ConfigError("--continue-schedule goes with --init POLICY_DIR (the policy whose schedule continues)")
    if continue_schedule and resume:
        raise ConfigError("--continue-schedule applies to a new run from --init, not to --resume")
    n_cont = _policy_iterations(init_policy) if continue_schedule else None
    if continue_schedule and not (n_cont and n_cont < tc.iters):
        raise ConfigError(f"--continue-schedule: {init_policy} has {n_cont} iterations; need 0 < n < the config's "
                          f"schedule length iters={tc.iters}")
    if tensorboard:
        tb_log.require_writer()
    prepare_run_dir(run_dir, resume, overwrite)
    os.makedirs(run_dir, exist_ok=True)
    tr = trainer if trainer is not None else training.make_trainer(tc)
    ts = tr.init_state()
    print(f"[train] {tc.name}: variant={tc.variant} params={policy.param_count(ts.params):,} "
          f"B={tc.batch_drones} ({tc.n_worlds} worlds x {tc.drones_per_world}) T={tc.horizon} "
          f"devices={len(tr.mesh.devices.ravel())}x{jax.devices()[0].device_kind}", flush=True)
    wall_before, warm = 0.0, {}
    if resume:
        restored, path = checkpoint.restore_latest(run_dir, ts)
        ts = jax.device_put(restored, jax.sharding.NamedSharding(tr.mesh, jax.sharding.PartitionSpec()))
        kept = truncate_log(run_dir, int(ts.step))
        wall_before = float(kept[-1].get("wall_s") or 0.0) if kept else 0.0
        print(f"[train] resumed {path} at iteration {int(ts.step)} (log cut back to {len(kept)} rows)", flush=True)
    else:
        _write_yaml(tc, os.path.join(run_dir, CONFIG_FILE))
        if init_policy:
            ts = ts.replace(params=warm_start_params(init_policy, tr, ts))
            warm = {"init_policy": init_policy, "init_iterations": _policy_iterations(init_policy)}
            print(f"[train] initialised the policy from {init_policy}", flush=True)
            if continue_schedule:
                n = n_cont
                ts = jax.device_put(ts.replace(step=jnp.asarray(n, ts.step.dtype),
                                               opt_state=training.at_schedule_step(ts.opt_state, n),
                                               rng=jax.random.fold_in(ts.rng, n)),
                                    jax.sharding.NamedSharding(tr.mesh, jax.sharding.PartitionSpec()))
                warm = {"init_policy": init_policy, "init_iterations": 0, "continued_from_iteration": n}
                print(f"[train] continuing the schedule at iteration {n} with a fresh Adam state", flush=True)
    target = tc.iters if iters is None else min(iters, tc.iters)
    start_it = saved_it = int(ts.step)
    if resume:  # the restored checkpoint's own export: keep its warm-start record
        warm = {k: v for k, v in _read_policy_meta(run_dir).items()
                if k in ("init_policy", "init_iterations", "continued_from_iteration")}
    t0 = time.perf_counter()
    deadline = t0 + 60.0 * minutes if minutes else math.inf
    last_ckpt = t0
    compile_s = None
    stop = {"flag": False}
    old = signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__("flag", True))
    bar = tqdm(total=target, initial=start_it, desc=tc.name, unit="it", disable=not progress)
    logf = open(os.path.join(run_dir, LOG_FILE), "a")
    tb = tb_log.TensorBoardLog(run_dir, tr, start_iter=start_it) if tensorboard else None
    row = {}

    def save(it):
        checkpoint.save_train_state(run_dir, it, ts)
        export(run_dir, tr, ts, {"last_log": row, **warm})
        plot_curves(run_dir, title=tc.name)

    try:
        while int(ts.step) < target and time.perf_counter() < deadline and not stop["flag"]:
            t_it = time.perf_counter()
            ts, log = tr.step(ts)
            it = int(ts.step)  # blocks until the step is done
            dt = time.perf_counter() - t_it
            if compile_s is None:
                compile_s = dt
                print(f"[train] first iteration (compile + run) {compile_s:.1f} s", flush=True)
            bar.update(1)
            if it % tc.log_every == 0 or it == target or it == start_it + 1:
                row = jsonio.strict(_log_row(log, it, wall_before + time.perf_counter() - t0, dt, int(ts.skipped)))
                logf.write(_json_line(row))
                logf.flush()
                if tb is not None:
                    tb.scalars(row)
                bar.set_postfix(loss=f"{row['loss']:.3f}" if row["loss"] is not None else "nan",
                                succ=f"{_num(row.get('succ')):.2f}", skip=row["skipped"])
            if tb is not None:
                tb.maybe_images(it)
            due = tc.checkpoint_every and it % tc.checkpoint_every == 0
            if due or time.perf_counter() - last_ckpt > 60.0 * tc.checkpoint_minutes:
                logf.flush()
                save(it)
                saved_it, last_ckpt = it, time.perf_counter()
    finally:
        bar.close()
        logf.close()
        if tb is not None:
            tb.close()
        signal.signal(signal.SIGTERM, old)
        it = int(ts.step)
        if it != saved_it or not checkpoint.list_checkpoints(run_dir):
            save(it)
    wall = time.perf_counter() - t0
    summary = {"run_dir": run_dir, "iterations": it, "wall_s": wall, "compile_s": compile_s,
               "skipped": int(ts.skipped), "last": row, "versions": provenance.versions()}
    jsonio.write_json(summary, os.path.join(run_dir, "summary.json"))
    print(f"[train] stopped at iteration {it} after {wall:.0f} s; checkpoint and policy in {run_dir}", flush=True)
    return summary


def _read_policy_meta(run_dir: str) -> dict:
    try:
        return checkpoint.read_meta(os.path.join(run_dir, "policy"))
    except (ConfigError, FileFormatError):
        return {}


def main(args) -> int:
    seed = getattr(args, "seed", None)
    if args.resume:
        run_dir = args.resume
        cfg_path = os.path.join(run_dir, CONFIG_FILE)
        if not os.path.isfile(cfg_path) and not args.config:
            raise ConfigError(f"--resume {run_dir}: no {CONFIG_FILE} there; pass --config NAME_OR_PATH")
        tc = load_config(cfg_path if os.path.isfile(cfg_path) else args.config)
        if seed is not None and seed != tc.seed:
            raise ConfigError(f"--seed {seed}: the run in {run_dir} was started with seed {tc.seed}; "
                              "a resumed run keeps its seed")
        for flag, value in (("--init", getattr(args, "init", None)), ("--overwrite", getattr(args, "overwrite", False)),
                            ("--continue-schedule", getattr(args, "continue_schedule", False)),
                            ("--set", getattr(args, "set", None))):
            if value:
                raise ConfigError(f"{flag} applies to a new run, not to --resume {run_dir}")
        if args.out and os.path.abspath(args.out) != os.path.abspath(run_dir):
            raise ConfigError(f"--out {args.out}: a resumed run stays in its folder ({run_dir}); leave --out out")
    else:
        if not args.config:
            raise ConfigError("panodp train: --config NAME_OR_PATH is required for a new run (or --resume DIR)")
        overrides = parse_overrides(getattr(args, "set", None))
        if seed is not None:
            overrides["seed"] = seed
        tc = load_config(args.config, overrides)
        run_dir = args.out or os.path.join("runs", f"{tc.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    run(tc, run_dir, iters=args.iters, minutes=args.minutes, resume=bool(args.resume),
        init_policy=getattr(args, "init", None), overwrite=bool(getattr(args, "overwrite", False)),
        tensorboard=not getattr(args, "no_tensorboard", False),
        continue_schedule=bool(getattr(args, "continue_schedule", False)))
    return 0
