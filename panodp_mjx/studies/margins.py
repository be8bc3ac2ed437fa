"""Margin table: the stress metrics of given methods at several violation margins.

    panodp bench stress --margins 0,0.1,0.2 [--methods panodp,dpd,dcbf,dwa] [--configs N256_rho1_vrand] \
        [--protocol paper] [--maps 3] [--out DIR]
    panodp bench stress --set margins=[0,0.1,0.2] ...   (StressConfig.margins; cli.py dispatches to `run(cfg)`)

Every margin m is the protocol with margin_m = m (a `Protocol` variant; everything else unchanged), run with
`stress.run_one` into DIR/margins/m<m>/runs/ (resumable; the signature holds the margin, the protocol and the
planner / policy digests). DIR defaults to the stress folder of the protocol (eval/results/stress[_<protocol>]).

The learned policies read the margin as an input (the last entry of the onboard state vector). It was drawn from
U(lo, hi) in training (`margin_range` of the policy's meta.json, (0.1, 0.3) for the shipped ones), so at evaluation
the input is clip(m, lo, hi) (EvalConfig.input_margin_m; recorded in the run signature when it differs from m): a
0 m row is scored at 0 m with the policy told 0.1 m. The privileged planners never read it; their own safety
margin is a planner parameter (docs/BASELINES.md).

Output: DIR/margins/margin_table.md / .tex (one block per configuration: rows = methods, column groups = margins,
SR / CR / MFCT / success with arrival, ranked per column among the ranked methods as in the stress table) and
margin_summary.json (this invocation; those of earlier invocations on the same folder under "earlier").
"""

from __future__ import annotations

import dataclasses
import os
from typing import Callable, Sequence

from panodp_mjx import jsonio, resources
from panodp_mjx.config import ConfigError, DynamicsConfig
from panodp_mjx.provenance import device_kind, today, versions
from panodp_mjx.studies import stress, tables
from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, Protocol, get_protocol

DEFAULT_MARGINS = (0.0, 0.1, 0.2)
MARGIN_METHODS = ("panodp", "dpd", "dcbf", "dwa")  # PanoDP, DPD†, D-CBF and DWA
DEFAULT_CONFIG = stress.RunConfig(256, 1.0)  # (a) N = 256 = (b) rho_obs = 1: the cell shared by two panels
QUICK_CONFIG = stress.RunConfig(64, 1.0)
METRICS = tables.METRICS + (tables.ARRIVAL_SAFE,)


def margin_key(m: float) -> str:
    """Column / folder key of margin m: 'm0', 'm0.1', ..."""
    return f"m{m:g}"


def training_margin_range(method: str, controller_kwargs: dict | None = None) -> tuple[float, float] | None:
    """(lo, hi) of the margin input a learned method was trained on (its meta.json train_config.margin_range, else
    the TrainConfig default); None for a method that does not read the margin input."""
    if method not in resources.POLICY_CONTROLLERS:
        return None
    from panodp_mjx.policy import checkpoint
    from panodp_mjx.learn.training import TrainConfig
    try:
        meta = checkpoint.read_meta(resources.policy_dir(method, (controller_kwargs or {}).get("checkpoint")))
        lo, hi = meta.get("train_config", {}).get("margin_range") or TrainConfig().margin_range
    except (OSError, ValueError, TypeError, ConfigError):
        lo, hi = TrainConfig().margin_range
    return float(lo), float(hi)


def input_margin(margin_m: float, train_range: tuple[float, float] | None) -> float | None:
    """The policy's margin input at violation margin `margin_m`: clip(margin_m, lo, hi), or None (= margin_m)
    when that is margin_m itself or the method reads no margin input."""
    if train_range is None:
        return None
    lo, hi = train_range
    v = min(max(margin_m, lo), hi)
    return None if v == margin_m else v


def margin_protocol(protocol: Protocol, margin_m: float) -> Protocol:
    """`protocol` with the violation margin `margin_m` (its name is kept: results stay in its folders)."""
    return dataclasses.replace(protocol, margin_m=float(margin_m))


def margin_eval_config(method: str, margin_m: float, protocol: Protocol, episode_s: float | None = None,
                       controller_kwargs: dict | None = None):
    """(protocol at margin_m, its EvalConfig for `method`: the learned methods' margin input clipped into their
    training range)."""
    proto = margin_protocol(protocol, margin_m)
    rng = training_margin_range(method, controller_kwargs)
    return proto, proto.eval_config(episode_s=episode_s, input_margin_m=input_margin(margin_m, rng))


def margin_dir(out_dir: str, margin_m: float) -> str:
    return os.path.join(out_dir, "margins", margin_key(margin_m))


def run_margins(methods: Sequence[str], cfgs: Sequence[stress.RunConfig], margins: Sequence[float], out_dir: str,
                maps: int = 3, seed: int = 0, protocol: Protocol | None = None, episode_s: float | None = None,
                dyn: DynamicsConfig = DynamicsConfig(), controller_kwargs: dict | None = None,
                progress: bool = False, log: Callable[[str], None] = print) -> dict:
    """Runs (or loads) every method x configuration x margin and writes the margin table.

    Args:
      methods: controller names (unavailable ones are skipped with the reason, as in the stress sweep).
      cfgs: configurations (stress.RunConfig). margins: violation margins (m).
      out_dir: the stress folder; runs go to out_dir/margins/m<m>/runs/, tables to out_dir/margins/.
      maps, seed, episode_s, dyn: as the stress sweep. protocol: the base protocol (default DEFAULT_PROTOCOL).
      controller_kwargs: {method: kwargs for controllers.make} (e.g. a learned method's checkpoint).
    Returns:
      the summary (also margin_summary.json), with the table paths under "tables".
    """
    from panodp_mjx.studies import episode
    protocol = protocol or get_protocol(None)
    available, skipped = stress.check_methods(methods, controller_kwargs)
    for m, why in skipped.items():
        log(f"skipping {m}: {why}")
    cache = episode.RolloutCache()
    ran, loaded, failed, inputs = [], [], {}, {}
    for method in available:
        kw = (controller_kwargs or {}).get(method)
        for mg in margins:
            proto, ev = margin_eval_config(method, mg, protocol, episode_s, kw)
            if ev.input_margin_m is not None:
                inputs[f"{method} {margin_key(mg)}"] = ev.input_margin_m
            for c in cfgs:
                name = f"{margin_key(mg)}/{stress.run_name(method, c)}"
                try:
                    _, did = stress.run_one(method, c, margin_dir(out_dir, mg), maps=maps, seed=seed, ev=ev, dyn=dyn,
                                            controller_kwargs=kw, progress=progress, log=log, cache=cache,
                                            protocol=proto)
                except KeyboardInterrupt:
                    raise
                except Exception as e:
                    failed[name] = f"{type(e).__name__}: {e}"
                    log(f"run {name} FAILED: {failed[name]}")
                    continue
                (ran if did else loaded).append(name)
    summary = {"protocol": protocol.name, "margins": list(margins), "methods": list(methods),
               "available": available, "skipped": skipped, "failed": failed, "ran": ran, "already_done": loaded,
               "configs": [c.key for c in cfgs], "maps": maps, "seed": seed, "episode_s": episode_s,
               "input_margins": inputs, "device": device_kind(), "date": today(), "versions": versions()}
    summary["tables"] = list(write_margin_tables(out_dir, methods, cfgs, margins, protocol.name, controller_kwargs,
                                                 summary))
    path = os.path.join(out_dir, "margins", "margin_summary.json")
    prev = jsonio.read_json_or_none(path)
    if prev:  # one folder, several invocations (e.g. N = 64, later N = 256): keep the record of the earlier ones
        summary["earlier"] = prev.pop("earlier", []) + [prev]
    jsonio.write_json(summary, path)
    log(f"margin table: ran {len(ran)}, {len(loaded)} already done, {len(failed)} failed; wrote "
        f"{', '.join(summary['tables'])}")
    return summary


def load_margin_results(out_dir: str, methods: Sequence[str], cfg: stress.RunConfig, margins: Sequence[float],
                        protocol: str, controller_kwargs: dict | None = None) -> tuple[dict, list[str]]:
    """({method: {margin key: run JSON}} of configuration `cfg`, [run files left out, with the reason])."""
    res, stale = {}, []
    for mg in margins:
        r, s = stress.load_results(margin_dir(out_dir, mg), methods, [cfg], controller_kwargs, protocol)
        stale += [f"{margin_key(mg)}/{x}" for x in s]
        for m, per in r.items():
            if cfg.key in per:
                res.setdefault(m, {})[margin_key(mg)] = per[cfg.key]
    return res, stale


def write_margin_tables(out_dir: str, methods: Sequence[str], cfgs: Sequence[stress.RunConfig],
                        margins: Sequence[float], protocol: str = DEFAULT_PROTOCOL, controller_kwargs: dict | None = None,
                        summary: dict | None = None) -> tuple[str, str]:
    """Renders out_dir/margins/margin_table.md and .tex from the run files; returns their paths."""
    cols = tuple(tables.Column(margin_key(m), f"margin {m:g} m", rf"margin ${m:g}$\,m") for m in margins)
    md_blocks, tex_blocks, left_out = [], [], []
    for c in cfgs:
        res, stale = load_margin_results(out_dir, methods, c, margins, protocol, controller_kwargs)
        left_out += stale
        panel = tables.Panel(f"{c.key}", rf"\texttt{{{c.key.replace('_', chr(92) + '_')}}}", cols)
        shown = [m for m in methods if m in res] + [m for m in methods if m not in res]
        md_blocks.append(tables.render_markdown(res, [panel], methods=shown, reference=stress.REFERENCE_METHODS,
                                                metrics=METRICS))
        tex_blocks.append(tables.render_latex(res, [panel], methods=shown, reference=stress.REFERENCE_METHODS,
                                              metrics=METRICS))
    proto = get_protocol(protocol)
    inputs = (summary or {}).get("input_margins") or {}
    head = [f"# Margin table — protocol `{protocol}`", "",
            f"Protocol `{protocol}` (docs/STRESS-BENCHMARK.md) with the violation margin of each column group "
            f"(the protocol's own margin is {proto.margin_m:g} m). Cells: mean ± std over maps; **bold** best, "
            "<ins>underline</ins> second per column among the ranked methods; reference rows are not ranked. "
            "SR+arr = success with arrival (reached the goal, never violated the margin).", "",
            "The learned policies' margin input is the margin clipped to their training range "
            + ("(" + "; ".join(f"{k}: {v:g} m" for k, v in sorted(inputs.items())) + ")" if inputs else
               "(here equal to the margin everywhere)") + ".", ""]
    if summary and summary.get("skipped"):
        head += ["Not run: " + "; ".join(f"`{m}` ({why})" for m, why in summary["skipped"].items()), ""]
    if left_out:
        head += [f"Left out: {', '.join(left_out)}.", ""]
    base = os.path.join(out_dir, "margins")
    os.makedirs(base, exist_ok=True)
    md_path, tex_path = os.path.join(base, "margin_table.md"), os.path.join(base, "margin_table.tex")
    with open(md_path, "w") as f:
        f.write("\n".join(head) + "\n" + "\n".join(md_blocks))
    with open(tex_path, "w") as f:
        f.write(f"% panodp-mjx margin table, protocol {protocol}, generated by panodp_mjx/studies/margins.py\n"
                + "\n".join(tex_blocks))
    return md_path, tex_path


def run(cfg: stress.StressConfig) -> int:
    """`panodp bench stress --margins M,...` (a StressConfig with `margins`): the margin table of cfg.methods
    (default MARGIN_METHODS) on cfg.configs (default DEFAULT_CONFIG, quick QUICK_CONFIG; keys of any panel a-d) at
    cfg.margins, or with cfg.tables_only only its tables; 1 if a run failed. Maps, seed, episode length, protocol,
    folder and checkpoints as the stress sweep (the StressConfig properties)."""
    if cfg.margins is None:
        raise ValueError("StressConfig.margins is null: that is the panel sweep, panodp_mjx.studies.stress.run(cfg)")
    margins = tuple(float(m) for m in cfg.margins)
    methods = list(cfg.methods) if cfg.methods is not None else list(MARGIN_METHODS)
    by_key = {c.key: c for c in stress.unique_configs(cfg.config_panels())}
    cfgs = [by_key[k] for k in cfg.configs] if cfg.configs else [QUICK_CONFIG if cfg.quick else DEFAULT_CONFIG]
    protocol = get_protocol(cfg.protocol)
    out, kwargs = cfg.out_dir, stress.checkpoint_kwargs(cfg)
    if cfg.tables_only:
        md, tex = write_margin_tables(out, methods, cfgs, margins, protocol.name, kwargs,
                                      jsonio.read_json_or_none(os.path.join(out, "margins", "margin_summary.json")))
        print(f"wrote {md} and {tex} from the run files in {os.path.join(out, 'margins')}")
        return 0
    print(f"margin table (protocol {protocol.name}): margins {', '.join(f'{m:g}' for m in margins)} m x "
          f"{len(methods)} methods x {len(cfgs)} configuration(s), {cfg.n_maps} map(s), out {out}/margins")
    summary = run_margins(methods, cfgs, margins, out, maps=cfg.n_maps, seed=cfg.seed, protocol=protocol,
                          episode_s=cfg.episode_length_s, controller_kwargs=kwargs, progress=cfg.episode_progress)
    return 1 if summary["failed"] else 0
