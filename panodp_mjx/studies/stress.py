"""Circle-swap stress-test benchmark (paper Sec. IV "Stress-Test Evaluation", Tab. stress-test).

    panodp bench stress [--quick] [--out DIR] [--methods a,b,...] [--maps M] [--episode-s S] [--shard K/N]
                        [--panels a,b,c,d] [--margins 0,0.1,0.2] ...
    panodp bench stress [--config FILE.yaml] [--set maps=2 --set configs=[N64_rho1_vrand] ...]   (StressConfig)

Three sweeps (docs/STRESS-BENCHMARK.md "Sweeps"), each configuration on `maps` independently generated maps with
scene seeds seed, seed + 1, ... (default 0, 1, 2). The map of a configuration depends only on (seed, N, rho_obs), so
every method is tested on identical maps; the episode seed (per-drone speeds / dynamics, wind) is the map seed, so
it is identical across methods too.

  (a) scale:   N in {64, 128, 256, 512}, rho_obs = 1, v ~ U[0.75, 3.25] m/s
  (b) density: rho_obs in {0.5, 1, 1.5, 2}, N = 256, v ~ U[0.75, 3.25] m/s
  (c) speed:   v in {0.75, 1.5, 2.25, 3.0} m/s, N = 256, rho_obs = 1, static obstacles

(a) N = 256 and (b) rho_obs = 1 are the same configuration and run once (11 distinct configurations).

  (d) moving obstacles (beyond the paper; only with --panels ...d, i.e. StressConfig.panels): dynamic_fraction in {0.25, 0.5}, N = 256,
      rho_obs = 1, v ~ U[0.75, 3.25] m/s; the same maps as (a) N = 256, a fraction of the spheres moving
      (scene.py's mocap motion). Tables of a panel set with (d): stress_table_<ids>.md / .tex.

Methods: the paper's (the privileged planners with their frozen literature / default parameters), then the
reference rows `<planner>_tuned` (the settings chosen earlier on the reported maps: the floor barrier, and
alpha2 = 3 for dcbf / cbfaf), orca and goal, never ranked.
`bench stress --margins 0,0.1,0.2` (StressConfig.margins): the margin table instead (panodp_mjx/studies/margins.py,
`margins.run(cfg)`; cli.py dispatches to it).

Output in DIR (default eval/results/stress, or eval/results/stress_quick with --quick):

* runs/<method>__<config>.json: one file per method x configuration (per-map metrics, mean, std over maps, wall
  time per run and per episode, device, date). A run whose JSON exists is skipped, so an interrupted sweep resumes;
  finished maps of an unfinished run are kept in runs/partial/ and are not recomputed either.
* stress_table.md / stress_table.tex: the three-panel table (SR %, CR, MFCT s; mean ± std over maps; bold best,
  underline second per column among the paper's methods; the `_tuned`, orca and goal rows unranked), then the same
  panels for success with arrival (%: reached the goal, never violated the margin), both in both files; in the
  Markdown file also SR / arrival / success-with-arrival and wall seconds per episode for every configuration.
* paper_comparison.md: our cells beside the paper's (studies/paper_table.py) and each row's mean |difference|.
* stress_summary.json: methods run / skipped (with the reason) / failed, device, date.

On a GPU the maps of a run advance together in one vmapped rollout (panodp_mjx.studies.episode.run_episodes; on the CPU one by
one, which is faster there), and a process compiles one rollout per (method, N, obstacle count): the fixed speeds
of panel (c) reuse the compile of N = 256, rho_obs = 1 (panodp_mjx.studies.episode.RolloutCache). `episode_wall_s` = the run's wall time / maps, including any compile it triggered.
`--quick`: N = 64, one map, 15 s episodes, methods goal, dcbf, apf, one configuration per panel (N = 64 stands in for
N = 256 in panels b and c): a CPU smoke test of the whole pipeline, not a result.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
import traceback
from typing import Callable, Sequence, Tuple

import numpy as np

from panodp_mjx.studies import paper_table, tables
from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES, Protocol, get_protocol
from panodp_mjx import jsonio
from panodp_mjx.config import DynamicsConfig, EvalConfig, _check, _check_episode_s, _check_finite, _is_int
from panodp_mjx.errors import ConfigError
from panodp_mjx.controllers.base import CONTROLLER_NAMES
from panodp_mjx.sim.metrics import METRIC_KEYS
from panodp_mjx.provenance import device_kind, now, today, versions

PAPER_METHODS = ("panodp", "dcbf", "ramft", "cbfaf", "hilcbf", "dwa", "apf", "dpd")
# `<planner>_tuned`: the privileged planners with their pre-freeze settings (panodp_mjx.baselines.TUNED), shown as
# unranked reference rows beside the frozen literature / default planners of PAPER_METHODS.
TUNED_METHODS = tuple(n for n in CONTROLLER_NAMES if n.endswith("_tuned"))
REFERENCE_METHODS = TUNED_METHODS + ("orca", "goal")
ALL_METHODS = PAPER_METHODS + REFERENCE_METHODS
QUICK_METHODS = ("goal", "dcbf", "apf")
QUICK_EPISODE_S = 15.0
DEFAULT_OUT = "eval/results"


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One benchmark configuration: N drones, obstacle density rho_obs, speed (None = v ~ U(max_speed_mps)), and
    the fraction of obstacles that move (SceneConfig.dynamic_fraction; 0 = static, panels a-c)."""

    n_agents: int
    density: float
    speed: float | None = None
    dynamic: float = 0.0

    @property
    def key(self) -> str:
        v = "rand" if self.speed is None else f"{self.speed:g}"
        return f"N{self.n_agents}_rho{self.density:g}_v{v}" + (f"_dyn{self.dynamic:g}" if self.dynamic else "")


def _panel(pid: str, title_md: str, title_tex: str, cols) -> tuple[str, tables.Panel, list[RunConfig]]:
    cfgs = [c for c, _, _ in cols]
    return pid, tables.Panel(title_md, title_tex, tuple(tables.Column(c.key, md, tex) for c, md, tex in cols)), cfgs


def paper_panels() -> list[tuple[str, tables.Panel, list[RunConfig]]]:
    """The paper's three panels: (panel id, table panel, configurations)."""
    return [
        _panel("a", "(a) Scale robustness (ρ_obs = 1.0, v = rand)",
               r"(a) Scale Robustness ($\rho_{\mathrm{obs}}\!=\!1.0$, $v_{\mathrm{drone}}\!=\!\mathrm{rand}$)",
               [(RunConfig(n, 1.0), f"N={n}", rf"$N\!=\!{n}$") for n in (64, 128, 256, 512)]),
        _panel("b", "(b) Obstacle density (N = 256, v = rand)",
               r"(b) Obstacle Density ($N\!=\!256$, $v_{\mathrm{drone}}\!=\!\mathrm{rand}$)",
               [(RunConfig(256, r), f"ρ={r:.1f}", rf"$\rho_{{\mathrm{{obs}}}}\!=\!{r:.1f}$")
                for r in (0.5, 1.0, 1.5, 2.0)]),
        _panel("c", "(c) Drone speed (N = 256, ρ_obs = 1.0, static obstacles)",
               r"(c) Drone Speed ($N\!=\!256$, $\rho_{\mathrm{obs}}\!=\!1.0$, static obstacles)",
               [(RunConfig(256, 1.0, v), f"v={v:g}", rf"$v\!=\!{v:g}$") for v in (0.75, 1.5, 2.25, 3.0)]),
    ]


DYNAMIC_FRACTIONS = (0.25, 0.5)
# How CR counts events in cells with moving obstacles, recorded in their signature: "first" = a frozen drone's
# first violation only (`metrics` module doc). Run files without it counted re-hits of frozen drones.
CR_EVENTS = "first"


def dynamic_panel(n_agents: int = 256, quick: bool = False) -> tuple[str, tables.Panel, list[RunConfig]]:
    """Panel (d), beyond the paper (its stated limitation): moving obstacles, dynamic_fraction in DYNAMIC_FRACTIONS at
    N = 256, rho_obs = 1, v ~ U[0.75, 3.25] m/s. The moving spheres follow scene.py's sinusoidal mocap motion with
    random amplitude, frequency and phase (peak speed up to ~3.8 m/s; docs/STRESS-BENCHMARK.md "Dynamic
    obstacles"); the map itself is that of (a) N = 256 for the same seed. `quick`: N = 64, 0.25 only."""
    fracs = DYNAMIC_FRACTIONS[:1] if quick else DYNAMIC_FRACTIONS
    n = 64 if quick else n_agents
    q = " (quick)" if quick else ""
    return _panel("d", f"(d) Moving obstacles{q} (N = {n}, ρ_obs = 1.0, v = rand; beyond the paper)",
                  rf"(d) Moving Obstacles{q} ($N\!=\!{n}$, $\rho_{{\mathrm{{obs}}}}\!=\!1.0$, "
                  r"$v_{\mathrm{drone}}\!=\!\mathrm{rand}$)",
                  [(RunConfig(n, 1.0, None, f), f"dyn={f:g}", rf"dyn$\,=\!{f:g}$") for f in fracs])


PANEL_IDS = ("a", "b", "c", "d")
DEFAULT_PANELS = ("a", "b", "c")  # the paper's table; (d) runs only when asked for (panels [a, b, c, d] or [d])


def select_panels(ids: Sequence[str] | None = None, quick: bool = False) -> list[tuple[str, tables.Panel,
                                                                                      list[RunConfig]]]:
    """The panels `ids` (default DEFAULT_PANELS) in a, b, c, d order: paper_panels() / quick_panels() plus
    dynamic_panel() for 'd'. Unknown ids raise ValueError naming the allowed ones."""
    ids = list(DEFAULT_PANELS if ids is None else ids)
    bad = [i for i in ids if i not in PANEL_IDS]
    if bad or not ids:
        raise ValueError(f"panels: unknown panel(s) {bad or ids}; choose from {', '.join(PANEL_IDS)}")
    every = (quick_panels() if quick else paper_panels()) + [dynamic_panel(quick=quick)]
    return [p for p in every if p[0] in ids]


def file_suffix(panels) -> str:
    """'' for panels among the paper's (a, b, c); else '_' + the panel ids (e.g. '_abcd', '_d'), so a sweep that
    includes panel (d) writes stress_table_<ids>.md / stress_summary_<ids>.json beside, not over, the paper's."""
    ids = [pid for pid, _, _ in panels]
    return "" if all(pid in DEFAULT_PANELS for pid in ids) else "_" + "".join(ids)


def quick_panels() -> list[tuple[str, tables.Panel, list[RunConfig]]]:
    """CPU smoke-test panels: one N = 64 configuration per panel."""
    return [
        _panel("a", "(a) Scale (quick: N = 64 only, ρ_obs = 1.0, v = rand)", r"(a) Scale (quick)",
               [(RunConfig(64, 1.0), "N=64", r"$N\!=\!64$")]),
        _panel("b", "(b) Obstacle density (quick: N = 64, v = rand)", r"(b) Obstacle Density (quick, $N\!=\!64$)",
               [(RunConfig(64, 2.0), "ρ=2.0", r"$\rho_{\mathrm{obs}}\!=\!2.0$")]),
        _panel("c", "(c) Drone speed (quick: N = 64, ρ_obs = 1.0)", r"(c) Drone Speed (quick, $N\!=\!64$)",
               [(RunConfig(64, 1.0, 3.0), "v=3", r"$v\!=\!3$")]),
    ]


def unique_configs(panels) -> list[RunConfig]:
    seen, out = set(), []
    for _, _, cfgs in panels:
        for c in cfgs:
            if c.key not in seen:
                seen.add(c.key)
                out.append(c)
    return out


def run_name(method: str, cfg: RunConfig) -> str:
    return f"{method}__{cfg.key}"


LEARNED_METHODS = jsonio.LEARNED_METHODS
policy_digest = jsonio.policy_digest  # the run signature's weights digest (shared with the occlusion study)


def planner_params(method: str, controller_kwargs: dict | None = None) -> dict | None:
    """The parameters (dataclass fields, overrides applied) of a privileged planner (panodp_mjx.baselines, frozen
    or `_tuned`); None for any other method."""
    from panodp_mjx.baselines import PLANNER_NAMES
    if method not in PLANNER_NAMES:
        return None
    from panodp_mjx.controllers import make
    return json.loads(json.dumps(dataclasses.asdict(make(method, **(controller_kwargs or {}))), default=str))


def planner_digest(method: str, controller_kwargs: dict | None = None) -> str | None:
    """sha1 (12 hex) of `planner_params`; None for the other methods. Part of the run signature, so a run file of
    other planner settings (e.g. one written before the baselines were frozen) never stands for the planner."""
    params = planner_params(method, controller_kwargs)
    if params is None:
        return None
    return hashlib.sha1(json.dumps(params, sort_keys=True).encode()).hexdigest()[:12]


def _signature(cfg: RunConfig, maps: int, seed: int, ev: EvalConfig, dyn: DynamicsConfig,
               policy: str | None = None, protocol: Protocol | None = None, planner: str | None = None) -> dict:
    """What must match for an existing run JSON to count as this run (`policy`: `policy_digest`, learned only;
    `planner`: `planner_digest`, privileged planners only).

    `protocol` (default DEFAULT_PROTOCOL) enters by name and, for any protocol but v1, with all its parameters, so a run file
    of one protocol never stands for another's cell. v1 files written before protocols existed carry no
    "protocol" key and still match v1 (`signature_matches`). The moving-obstacle fraction and a policy margin
    input other than the margin enter only when set, so the static cells keep their earlier signatures. Cells with
    moving obstacles also record how CR counts events (`"cr_events": CR_EVENTS`); files from before that rule
    counted re-hits of frozen drones and no longer match.
    With static obstacles the two counts are equal, so those cells keep their signatures."""
    protocol = protocol or get_protocol(None)
    sig = {"agents": cfg.n_agents, "density": cfg.density, "speed": cfg.speed, "maps": maps, "seed": seed,
           "episode_s": ev.episode_s, "time_factor": ev.time_factor, "max_episode_s": ev.max_episode_s,
           "margin_m": ev.margin_m, "max_speed_mps": list(dyn.max_speed_mps), "protocol": protocol.name}
    if cfg.dynamic:
        sig["dynamic_fraction"] = cfg.dynamic
        sig["cr_events"] = CR_EVENTS
    if ev.input_margin_m is not None:
        sig["input_margin_m"] = ev.input_margin_m
    if protocol.name != "v1":
        sig["protocol_params"] = protocol.as_dict()
    if policy is not None:
        sig["policy"] = policy
    if planner is not None:
        sig["planner"] = planner
    return sig


def signature_protocol(sig: dict | None) -> str:
    """The protocol a run file's signature names ('v1' for files written before protocols existed)."""
    return (sig or {}).get("protocol", "v1")


def signature_matches(old: dict | None, new: dict) -> bool:
    """True if a stored signature `old` stands for the run `new` (a pre-protocol v1 file matches v1)."""
    if old is None:
        return False
    if "protocol" not in old:
        old = {**old, "protocol": "v1"}
    return old == new


def _write_json(obj: dict, path: str) -> None:
    """Atomic strict write (jsonio.write_json): a killed process never leaves a half-written result."""
    jsonio.write_json(obj, path)


_read_json = jsonio.read_json_or_none  # a missing or broken run file reads as None (the run is redone)


def check_methods(methods: Sequence[str], controller_kwargs: dict | None = None) -> tuple[list[str], dict]:
    """(available methods, {unavailable method: reason}); builds each controller once (policies load here)."""
    from panodp_mjx.controllers import make
    ok, skipped = [], {}
    for m in methods:
        try:
            make(m, **((controller_kwargs or {}).get(m, {})))
            ok.append(m)
        except Exception as e:  # registry miss (ValueError), missing policy (ConfigError), a broken import, ...
            skipped[m] = f"{type(e).__name__}: {e}"
    return ok, skipped


def run_one(method: str, cfg: RunConfig, out_dir: str, maps: int = 3, seed: int = 0, ev: EvalConfig = EvalConfig(),
            dyn: DynamicsConfig = DynamicsConfig(), controller_kwargs: dict | None = None,
            progress: bool = False, log: Callable[[str], None] = print,
            cache=None, protocol: Protocol | None = None) -> tuple[dict, bool]:
    """Runs (or loads) one method x configuration; returns (result, ran). Writes runs/<name>.json.

    Map m uses scene and episode seed `seed + m`. Finished maps are kept in runs/partial/ until the run JSON is
    written, so a crash or kill loses at most the maps in progress. The missing maps run as one vmapped batch
    (episode.run_episodes) on accelerators, one by one on the CPU (episode.evaluate's batch_maps default). `cache` (an episode.RolloutCache) shares the controller and compiled rollouts with the
    other runs of this process. `protocol` (default DEFAULT_PROTOCOL): its scene fields go to every map; `ev` should come from
    `protocol.eval_config` (the signature records both).
    """
    from panodp_mjx.studies import episode
    cache = cache if cache is not None else episode.RolloutCache()
    protocol = protocol or get_protocol(None)
    sig = _signature(cfg, maps, seed, ev, dyn, policy_digest(method, controller_kwargs), protocol,
                     planner_digest(method, controller_kwargs))
    path = os.path.join(out_dir, "runs", run_name(method, cfg) + ".json")
    old = _read_json(path)
    if old is not None:
        if signature_matches(old.get("signature"), sig):
            return old, False
        stale = path[:-5] + ".stale.json"
        os.replace(path, stale)
        log(f"{os.path.basename(path)} was made with other settings {old.get('signature')}; moved to {stale}")
    part_dir = os.path.join(out_dir, "runs", "partial")
    t0 = time.perf_counter()
    rows: dict[int, dict] = {}
    for m in range(maps):
        prev = _read_json(os.path.join(part_dir, f"{run_name(method, cfg)}__map{seed + m}.json"))
        if prev is not None and signature_matches(prev.get("signature"), sig):
            rows[m] = prev["row"]
    missing = [m for m in range(maps) if m not in rows]
    # On an accelerator missing maps run together (one vmapped rollout) when they are contiguous, as they are unless
    # a run was cut between partial files. On the CPU `evaluate` runs maps one after another anyway, so each map is
    # its own call and its partial file is written as soon as it finishes (an interrupted run loses one map at most).
    batched = episode.batch_maps_by_default()
    contiguous = bool(missing) and missing == list(range(missing[0], missing[-1] + 1))
    groups = [missing] if batched and contiguous else [[m] for m in missing]
    for group in groups:
        r = episode.evaluate(method, n_agents=cfg.n_agents, density=cfg.density, speed=cfg.speed, maps=len(group),
                             seed=seed + group[0], dyn=dyn, ev=ev, controller_kwargs=controller_kwargs,
                             dynamic_fraction=cfg.dynamic, progress=progress, cache=cache,
                             scene_overrides=protocol.scene_overrides())
        for m, row in zip(group, r["maps"]):
            rows[m] = row
            _write_json({"signature": sig, "row": row},
                        os.path.join(part_dir, f"{run_name(method, cfg)}__map{seed + m}.json"))
    rows = [rows[m] for m in range(maps)]
    wall = time.perf_counter() - t0
    result = {
        "method": method, "protocol": protocol.name,
        "config": {**sig, "key": cfg.key, "layout": "circle-swap"}, "signature": sig,
        **({"planner_params": planner_params(method, controller_kwargs)} if sig.get("planner") else {}),
        "maps": rows,
        # a map row kept in partial/ from before arrival_safe existed has no such key: NaN, printed as "–"
        "mean": {k: float(np.mean([r.get(k, np.nan) for r in rows])) for k in METRIC_KEYS},
        "std": {k: float(np.std([r.get(k, np.nan) for r in rows])) for k in METRIC_KEYS},
        "wall_s": wall,  # this invocation (0-ish when every map came from partial/)
        "episode_wall_s": float(np.mean([r["wall_s"] for r in rows])),  # per episode, incl. JIT compile
        "episode_sim_s": float(np.mean([r["episode_s"] for r in rows])),
        "device": device_kind(), "date": today(), "written": now(), "versions": versions(),
    }
    _write_json(result, path)
    for m in range(maps):
        try:
            os.remove(os.path.join(part_dir, f"{run_name(method, cfg)}__map{seed + m}.json"))
        except OSError:
            pass
    return result, True


def load_results(out_dir: str, methods: Sequence[str], cfgs: Sequence[RunConfig],
                 controller_kwargs: dict | None = None, protocol: str = DEFAULT_PROTOCOL,
                 current_only: bool = True) -> tuple[dict, list[str]]:
    """({method: {config key: run JSON}} of every run file present, [names of the run files left out, with the
    reason]). A panodp / dpd file counts only if its signature's weight digest is that of the policy the method
    runs now (its --checkpoint, else the shipped one), so a table never shows an old policy's numbers under the
    method's name; likewise a privileged planner's file only if made with the planner's present parameters
    (`planner_digest`: files from before the baselines were frozen are left out). Files of another protocol than
    `protocol` are left out too, and moving-obstacle files from before CR counted first violations only
    (`_signature`). current_only=False keeps files of any policy or planner parameters (for
    comparing two result folders with each other: studies/agree.py)."""
    res, stale = {}, []
    for m in methods:
        digest = policy_digest(m, (controller_kwargs or {}).get(m))  # None: not a policy controller
        pdigest = planner_digest(m, (controller_kwargs or {}).get(m))
        for c in cfgs:
            r = _read_json(os.path.join(out_dir, "runs", run_name(m, c) + ".json"))
            if r is None:
                continue
            if signature_protocol(r.get("signature")) != protocol:
                stale.append(run_name(m, c) + f" (protocol {signature_protocol(r.get('signature'))})")
                continue
            if not current_only:
                res.setdefault(m, {})[c.key] = r
                continue
            if digest is not None and (r.get("signature") or {}).get("policy") != digest:
                stale.append(run_name(m, c))
                continue
            if pdigest is not None and (r.get("signature") or {}).get("planner") != pdigest:
                stale.append(run_name(m, c) + " (other planner parameters)")
                continue
            if c.dynamic and (r.get("signature") or {}).get("cr_events") != CR_EVENTS:
                stale.append(run_name(m, c) + " (CR counted re-hits of frozen drones)")
                continue
            res.setdefault(m, {})[c.key] = r
    return res, stale


def write_tables(out_dir: str, panels, methods: Sequence[str], summary: dict | None = None,
                 title: str = "Stress test (circle swap)", controller_kwargs: dict | None = None,
                 protocol: str = DEFAULT_PROTOCOL) -> tuple[str, str]:
    """Renders stress_table.md and stress_table.tex (stress_table_<panel ids>.* when the panels include (d),
    `file_suffix`) from the run files in out_dir; returns their paths.

    `controller_kwargs` ({method: {"checkpoint": DIR}}) names the policies the learned rows must come from
    (default: the shipped ones); run files of other policies are left out and counted in the Markdown head."""
    cfgs = unique_configs(panels)
    res, stale = load_results(out_dir, methods, cfgs, controller_kwargs, protocol)
    tpanels = [p for _, p, _ in panels]
    shown = [m for m in methods if m in res] + [m for m in methods if m not in res]
    md = tables.render_markdown(res, tpanels, methods=shown, reference=REFERENCE_METHODS)
    tex = tables.render_latex(res, tpanels, methods=shown, reference=REFERENCE_METHODS)
    # success with arrival (reached the goal, never violated the margin), ranked like the paper's metrics
    arr = (tables.ARRIVAL_SAFE,)
    md_arr = tables.render_markdown(res, tpanels, methods=shown, reference=REFERENCE_METHODS, metrics=arr)
    tex_arr = tables.render_latex(res, tpanels, methods=shown, reference=REFERENCE_METHODS, metrics=arr)
    devices = sorted({r.get("device", "?") for per in res.values() for r in per.values()})
    n_maps = sorted({len(r.get("maps", [])) for per in res.values() for r in per.values()})
    dates = sorted({r.get("date", "?") for per in res.values() for r in per.values()})
    seeds = sorted({m["seed"] for per in res.values() for r in per.values() for m in r.get("maps", []) if "seed" in m})
    proto = get_protocol(protocol)
    head = [f"# {title} — protocol `{protocol}`", "",
            f"Protocol `{protocol}` (docs/STRESS-BENCHMARK.md): margin {proto.margin_m:g} m, clear discs "
            f"{proto.clear_radius_m:g} m, ρ_obs unit {proto.density_area_m2:g} m², episode "
            f"min({proto.time_factor:g}·2R/v_{proto.episode_speed}, {proto.max_episode_s:g} s).", "",
            f"Device(s): {', '.join(devices) or '–'}; date(s) {', '.join(dates) or '–'}; maps per configuration: "
            f"{', '.join(map(str, n_maps)) or '–'} (scene seeds {', '.join(map(str, seeds)) or '–'}; identical for every "
            "method). "
            "Cells: mean ± std over maps (population std). **Bold** = best, <ins>underline</ins> = second per "
            "column among the ranked methods; reference rows are not ranked. Privileged planners read neighbour and "
            "obstacle state (exact, within r_s = 24 m) and run their frozen literature / default parameters; "
            "`<planner> tuned` rows are the settings chosen earlier on the reported maps: the shared floor barrier "
            "for every planner, and α₂ = 3 /s for D-CBF and CBF-AF (docs/BASELINES.md). "
            "PanoDP / DPD† use onboard depth only.", ""]
    if summary and summary.get("skipped"):
        head += ["Not run: " + "; ".join(f"`{m}` ({why})" for m, why in summary["skipped"].items()), ""]
    if stale:
        head += [f"Left out: {len(stale)} run file(s) made with another policy, planner parameters, protocol or CR rule "
                 f"than the current one ({', '.join(stale)}); rerun the sweep to replace them.", ""]
    all_cols = [tables.Column(c.key, c.key, c.key) for c in cfgs]
    timing = ["", "**Success with arrival (%)** (reached the goal within the episode and never violated the margin; "
              "ranked like the columns above)", "", md_arr,
              "", "**SR / arrival / success-with-arrival (%), mean over maps, every configuration** (arrival: "
              "reached the goal within the episode, collided or not; success-with-arrival: reached the goal and "
              "never violated the margin)", "", tables.render_sr_arrival_markdown(res, all_cols, methods=shown),
              "", "**What the first violations hit: drone / obstacle / floor (% of all first violations over the maps; "
              "– for run files written before this was recorded)**", "", tables.render_cause_markdown(res, all_cols, methods=shown),
              "", "**Wall seconds per episode (includes JIT compile; device as in the run files)**", "",
              tables.render_timing_markdown(res, all_cols, methods=shown)]
    stem = os.path.join(out_dir, "stress_table" + file_suffix(panels))
    md_path, tex_path = stem + ".md", stem + ".tex"
    with open(md_path, "w") as f:
        f.write("\n".join(head) + "\n" + md + "\n".join(timing))
    with open(stem.replace("stress_table", "paper_comparison") + ".md", "w") as f:
        f.write("\n".join([f"# {title}: ours beside the paper — protocol `{protocol}`", "", head[2], "",
                           "Our cells: mean over maps (stress_table.md has the spread). Paper: its three-panel "
                           "stress table, transcribed in panodp_mjx/studies/paper_table.py.", "", ""])
                + paper_table.render_comparison_markdown(res, shown, [c.key for c in cfgs]))
    with open(tex_path, "w") as f:
        f.write(f"% panodp-mjx stress test, protocol {protocol}, generated by panodp_mjx/studies/stress.py; device(s): "
                f"{', '.join(devices)}\n" + tex
                + "\n% Success with arrival (%): reached the goal and never violated the margin (beyond the paper)\n"
                + tex_arr)
    return md_path, tex_path


def table_methods(out_dir: str, methods: Sequence[str], cfgs: Sequence[RunConfig]) -> list[str]:
    """The rows of the tables a sweep writes: the methods it was asked for plus every other known method with a run
    file in out_dir (so running a subset, e.g. `--methods dwa`, updates the folder's tables instead of shrinking
    them to that subset), in the paper's order (ALL_METHODS), then any unknown names as given."""
    runs_dir = os.path.join(out_dir, "runs")
    names = set(os.listdir(runs_dir)) if os.path.isdir(runs_dir) else set()
    present = {m for m in ALL_METHODS if any(run_name(m, c) + ".json" in names for c in cfgs)}
    known = [m for m in ALL_METHODS if m in methods or m in present]
    return known + [m for m in methods if m not in ALL_METHODS]


def run_sweep(panels, methods: Sequence[str], out_dir: str, maps: int = 3, seed: int = 0,
              ev: EvalConfig = EvalConfig(), dyn: DynamicsConfig = DynamicsConfig(),
              controller_kwargs: dict | None = None, progress: bool = True, episode_progress: bool = False,
              shard: tuple[int, int] = (0, 1), title: str = "Stress test (circle swap)",
              log: Callable[[str], None] = print, only: Sequence[str] | None = None,
              protocol: Protocol | None = None) -> dict:
    """Runs every (available method) x (configuration) not yet on disk, then writes the tables.

    Args:
      panels: `paper_panels()` or `quick_panels()` (or any list of (id, tables.Panel, [RunConfig])).
      methods: controller names; unavailable ones (not registered yet, no shipped policy) are skipped with the
        reason in the summary. maps, seed: map m has scene / episode seed seed + m. ev, dyn: episode configs.
      controller_kwargs: {method: kwargs for controllers.make} (e.g. {"panodp": {"checkpoint": "..."}}).
      shard: (k, n): run only runs k, k + n, k + 2n, ... of the run list (parallel processes / GPUs on one DIR;
        the tables are written from whatever is on disk).
      only: configuration keys (`RunConfig.key`, e.g. "N64_rho1_vrand") to run; None = all (StressConfig.configs).
      protocol: the stress-test protocol (default DEFAULT_PROTOCOL; `ev` should be its `eval_config`).
    Returns:
      the summary dict (also written to stress_summary.json).
    """
    from tqdm.auto import tqdm
    from panodp_mjx.studies import episode
    protocol = protocol or get_protocol(None)
    os.makedirs(out_dir, exist_ok=True)
    available, skipped = check_methods(methods, controller_kwargs)
    for m, why in skipped.items():
        log(f"skipping {m}: {why}")
    cfgs = unique_configs(panels)
    run_cfgs = [c for c in cfgs if only is None or c.key in only]
    # Method-major within a shard, so one process runs all configurations of a method back to back and its
    # RolloutCache compiles once per (method, static scene): the maps and speeds of a configuration share a compile.
    runs = [(m, c) for c in run_cfgs for m in available][shard[0]::shard[1]]
    runs.sort(key=lambda mc: available.index(mc[0]))
    cache = episode.RolloutCache()
    failed, ran, loaded = {}, [], []
    bar = tqdm(runs, desc="stress runs", unit="run", disable=not progress)
    for m, c in bar:
        bar.set_postfix_str(run_name(m, c))
        kw = (controller_kwargs or {}).get(m)
        try:
            res, did = run_one(m, c, out_dir, maps=maps, seed=seed, ev=ev, dyn=dyn,
                               controller_kwargs=kw, progress=episode_progress, log=log, cache=cache,
                               protocol=protocol)
        except KeyboardInterrupt:
            raise
        except Exception as e:
            failed[run_name(m, c)] = f"{type(e).__name__}: {e}"
            log(f"run {run_name(m, c)} FAILED: {type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}")
            continue
        (ran if did else loaded).append(run_name(m, c))
        if did:
            mm = res["mean"]
            bar.write(f"{run_name(m, c)}: SR {100 * mm['sr']:.1f}% CR {mm['cr']:.2f} MFCT {mm['mfct']:.1f}s "
                      f"({res['wall_s']:.0f} s wall)")
    bar.close()
    summary = {"protocol": protocol.name, "methods": list(methods), "available": available, "skipped": skipped, "failed": failed,
               "ran": ran, "already_done": loaded, "configs": [c.key for c in cfgs], "maps": maps, "seed": seed,
               "episode_s": ev.episode_s, "device": device_kind(), "date": today(), "shard": list(shard),
               "versions": versions()}
    md, tex = write_tables(out_dir, panels, table_methods(out_dir, methods, cfgs), summary, title=title,
                           controller_kwargs=controller_kwargs, protocol=protocol.name)
    summary["tables"] = [md, tex]
    suffix = file_suffix(panels)
    _write_json(summary, os.path.join(out_dir, f"stress_summary{suffix}.json" if shard[1] == 1
                                      else f"stress_summary{suffix}_shard{shard[0]}of{shard[1]}.json"))
    log(f"ran {len(ran)} runs, {len(loaded)} already done, {len(failed)} failed, {len(skipped)} methods skipped; "
        f"wrote {md} and {tex}")
    return summary


def check_method_names(methods, cls: str) -> None:
    """Refuses an empty method list or a name that is not a registered controller, naming `cls`.methods."""
    from panodp_mjx.controllers.base import CONTROLLER_NAMES
    if methods is None:
        return
    _check(isinstance(methods, tuple) and len(methods) > 0 and all(isinstance(m, str) for m in methods), cls,
           "methods", f"must be a non-empty list of controller names, got {methods!r}")
    bad = [m for m in methods if m not in CONTROLLER_NAMES]
    _check(not bad, cls, "methods", f"unknown controller(s) {bad}; allowed: {', '.join(CONTROLLER_NAMES)}")


def check_study_options(cfg, cls: str, counts: Sequence[str]) -> None:
    """The options the stress and occlusion configs share: out, seed, checkpoints, flags, and `counts` (int >= 1 or
    None), each refused by field name."""
    _check(isinstance(cfg.out, str) and cfg.out.strip() != "", cls, "out", f"must be a folder name, got {cfg.out!r}")
    _check(_is_int(cfg.seed) and cfg.seed >= 0, cls, "seed", f"must be an integer >= 0, got {cfg.seed!r}")
    for name in counts:
        v = getattr(cfg, name)
        _check(v is None or (_is_int(v) and v >= 1), cls, name, f"must be an integer >= 1 or null, got {v!r}")
    for m in LEARNED_METHODS:
        v = getattr(cfg, f"{m}_checkpoint")
        _check(v is None or (isinstance(v, str) and v != ""), cls, f"{m}_checkpoint",
               f"must be a policy folder or null, got {v!r}")
    for name in ("quick", "tables_only", "quiet"):
        _check(isinstance(getattr(cfg, name), bool), cls, name, f"must be true or false, got {getattr(cfg, name)!r}")


def checkpoint_kwargs(cfg) -> dict:
    """{learned method: {"checkpoint": DIR}} from a study config's `<method>_checkpoint` fields that are set."""
    return {m: {"checkpoint": getattr(cfg, f"{m}_checkpoint")} for m in LEARNED_METHODS
            if getattr(cfg, f"{m}_checkpoint") is not None}


def out_dir_for(out: str, name: str, quick: bool = False, protocol: str = DEFAULT_PROTOCOL) -> str:
    """`out` as given, except that the default eval/results gets a per-study subfolder `<name>[_<protocol>][_quick]`
    (the protocol suffix for a stress sweep of any protocol but v1, so the default folders of two protocols never
    mix)."""
    if os.path.normpath(out) == os.path.normpath(DEFAULT_OUT):
        suffix = "" if protocol == "v1" or name != "stress" else f"_{protocol}"
        out = os.path.join(out, name + suffix + ("_quick" if quick else ""))
    return out


@dataclasses.dataclass(frozen=True)
class StressConfig:
    """Options of `panodp bench stress` (`--config FILE.yaml`, `--set key=value` and the flags of the same names).

    Attributes:
      quick: the CPU smoke subset (quick_panels; QUICK_METHODS, one map, QUICK_EPISODE_S episodes by default).
      out: results folder; the default eval/results gets a per-study subfolder (out_dir_for).
      methods: controller names (null: ALL_METHODS; quick: QUICK_METHODS; with margins: margins.MARGIN_METHODS).
      maps: maps per configuration (null: 3; quick 1); map m has scene / episode seed seed + m.
      seed: first scene seed.
      episode_s: episode length, s (null: the protocol's automatic length; quick QUICK_EPISODE_S).
      shard: (K, N): run every N-th run of the run list starting at K (parallel processes on one folder).
      configs: only these configuration keys, e.g. [N64_rho1_vrand] (null: all of the panels; with margins: the
        keys of every panel a-d, null = N256_rho1_vrand, quick N64_rho1_vrand).
      panels: the panels to run / tabulate, from PANEL_IDS a, b, c, d (null: DEFAULT_PANELS a, b, c, the paper's;
        d = moving obstacles, beyond the paper; a set with d writes stress_table_<ids>.*).
      margins: instead of the panels, the margin table at these violation margins in metres, e.g. [0, 0.1, 0.2]
        (panodp_mjx/studies/margins.py; methods default panodp, dpd, dcbf, dwa). null: the panel sweep.
      protocol: stress-test protocol (studies/protocol.py PROTOCOL_NAMES).
      panodp_checkpoint, dpd_checkpoint: policy folder of the learned method (null: the shipped policy).
      episode_progress: per-episode progress bars.
      tables_only: only (re)write the tables from the run files in the folder; nothing is computed.
      quiet: no progress bars.
    """

    quick: bool = False
    out: str = DEFAULT_OUT
    methods: Tuple[str, ...] | None = None
    maps: int | None = None
    seed: int = 0
    episode_s: float | None = None
    shard: Tuple[int, int] = (0, 1)
    configs: Tuple[str, ...] | None = None
    protocol: str = DEFAULT_PROTOCOL
    panodp_checkpoint: str | None = None
    dpd_checkpoint: str | None = None
    episode_progress: bool = False
    tables_only: bool = False
    quiet: bool = False
    panels: Tuple[str, ...] | None = None
    margins: Tuple[float, ...] | None = None

    def __post_init__(self):
        c = "StressConfig"
        _check_finite(self, c)
        check_study_options(self, c, ("maps",))
        check_method_names(self.methods, c)
        _check_episode_s(self, c)
        _check(len(self.shard) == 2 and all(_is_int(x) for x in self.shard) and 0 <= self.shard[0] < self.shard[1],
               c, "shard", f"must be [K, N] with 0 <= K < N, got {self.shard!r}")
        _check(self.protocol in PROTOCOL_NAMES, c, "protocol",
               f"unknown protocol {self.protocol!r}; allowed: {', '.join(PROTOCOL_NAMES)}")
        _check(isinstance(self.episode_progress, bool), c, "episode_progress",
               f"must be true or false, got {self.episode_progress!r}")
        if self.panels is not None:
            _check(isinstance(self.panels, tuple) and len(self.panels) > 0
                   and all(isinstance(p, str) for p in self.panels), c, "panels",
                   f"must be a non-empty list of panel ids, got {self.panels!r}; allowed: {', '.join(PANEL_IDS)}")
            bad = [p for p in self.panels if p not in PANEL_IDS]
            _check(not bad, c, "panels", f"unknown panel(s) {bad}; allowed: {', '.join(PANEL_IDS)}")
            _check(len(set(self.panels)) == len(self.panels), c, "panels", f"a panel is given twice: {self.panels!r}")
        if self.margins is not None:
            _check(isinstance(self.margins, tuple) and len(self.margins) > 0
                   and all(isinstance(m, (int, float)) and not isinstance(m, bool) for m in self.margins), c,
                   "margins", f"must be a non-empty list of margins in metres (numbers >= 0, e.g. [0, 0.1, 0.2]), "
                   f"got {self.margins!r}")
            bad = [m for m in self.margins if m < 0]
            _check(not bad, c, "margins", f"{bad} must be margins >= 0 m (e.g. [0, 0.1, 0.2])")
            twice = sorted({m for m in self.margins if self.margins.count(m) > 1})
            _check(not twice, c, "margins", f"{twice} given twice")
            _check(self.panels is None, c, "panels",
                   "applies to the panel sweep, not the margin table (margins is set); leave panels null")
            _check(tuple(self.shard) == (0, 1), c, "shard",
                   "applies to the panel sweep, not the margin table (margins is set); leave it [0, 1]")
        if self.configs is not None:
            allowed = [k.key for k in unique_configs(self.config_panels())]
            bad = [k for k in self.configs if k not in allowed]
            _check(not bad, c, "configs", f"unknown configuration(s) {bad}"
                   f"{' of the quick panels' if self.quick else ''}; allowed: {', '.join(allowed)}")

    def panel_set(self) -> list[tuple[str, tables.Panel, list[RunConfig]]]:
        """The panels of the sweep: `panels` (default a, b, c) of paper_panels() / quick_panels() + dynamic_panel()."""
        return select_panels(self.panels, self.quick)

    def config_panels(self) -> list[tuple[str, tables.Panel, list[RunConfig]]]:
        """The panels whose configuration keys `configs` may name: the sweep's, or with margins every panel a-d."""
        return select_panels(PANEL_IDS if self.margins is not None else self.panels, self.quick)

    @property
    def method_names(self) -> tuple[str, ...]:
        return self.methods if self.methods is not None else QUICK_METHODS if self.quick else ALL_METHODS

    @property
    def n_maps(self) -> int:
        return self.maps if self.maps is not None else 1 if self.quick else 3

    @property
    def episode_length_s(self) -> float | None:
        return self.episode_s if self.episode_s is not None else QUICK_EPISODE_S if self.quick else None

    @property
    def out_dir(self) -> str:
        return out_dir_for(self.out, "stress", self.quick, self.protocol)

    @property
    def title(self) -> str:
        return "Stress test (circle swap)" + (" — quick CPU smoke subset, not a result" if self.quick else "")


def run(cfg: StressConfig) -> int:
    """`panodp bench stress`: the sweep of `cfg` (or, with cfg.tables_only, its tables); 1 if a run failed.
    A config with `margins` is the margin table's: `margins.run(cfg)` (cli.py dispatches; this module never imports
    margins.py)."""
    if cfg.margins is not None:
        raise ValueError("StressConfig.margins is set: that is the margin table, panodp_mjx.studies.margins.run(cfg)")
    panels, methods, out = cfg.panel_set(), list(cfg.method_names), cfg.out_dir
    protocol = get_protocol(cfg.protocol)
    ev = protocol.eval_config(episode_s=cfg.episode_length_s)
    kwargs = checkpoint_kwargs(cfg)
    if cfg.tables_only:
        runs_dir = os.path.join(out, "runs")
        if not os.path.isdir(runs_dir) or not any(f.endswith(".json") for f in os.listdir(runs_dir)):
            raise ConfigError(f"StressConfig.tables_only: {runs_dir} holds no run files to make tables from; run the "
                              "sweep first (without --tables-only) or give the folder that has them (--out DIR)")
        md, tex = write_tables(out, panels, methods,
                               _read_json(os.path.join(out, f"stress_summary{file_suffix(panels)}.json")),
                               title=cfg.title, controller_kwargs=kwargs, protocol=protocol.name)
        print(f"wrote {md} and {tex} from the run files in {out}")
        return 0
    episode_s = cfg.episode_length_s
    print(f"stress test (protocol {protocol.name}): {len(unique_configs(panels))} configurations x "
          f"{len(methods)} methods, {cfg.n_maps} map(s), "
          f"episode {'auto' if episode_s is None else f'{episode_s:g} s'}, device {device_kind()}, out {out}")
    summary = run_sweep(panels, methods, out, maps=cfg.n_maps, seed=cfg.seed, ev=ev, controller_kwargs=kwargs,
                        progress=not cfg.quiet, episode_progress=cfg.episode_progress, shard=tuple(cfg.shard),
                        only=cfg.configs, protocol=protocol, title=cfg.title)
    return 1 if summary["failed"] else 0
