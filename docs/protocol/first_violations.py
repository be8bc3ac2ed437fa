"""What the first violations hit (drone / obstacle / floor), per method, on development maps (seeds >= 100).

    JAX_PLATFORMS=cpu nice .venv/bin/python docs/protocol/first_violations.py \
        --methods hilcbf,hilcbf_tuned,dcbf:floor,... --seeds 100,101 --agents 64 --out eval/results/first_violations_dev

Each METHOD is a controller name of `panodp eval`, or `<planner>:floor`: the frozen planner with only the shared
floor barrier switched on (`floor_guard=True`; the `_tuned` rows of D-CBF and CBF-AF also change `alpha2`). Runs
the `paper` protocol (circle swap, ρ_obs = 1, random speeds), one JSON per method in --out (an existing file is
kept: rerunning resumes), then prints the Markdown table of docs/BASELINES.md "What the frozen planners hit".
"""
import argparse
import json
import os
import sys

from panodp_mjx.sim.metrics import first_violation_counts
from panodp_mjx.studies import episode
from panodp_mjx.studies.protocol import get_protocol


def run(method: str, seeds: list[int], agents: int, protocol: str) -> dict:
    name, _, variant = method.partition(":")
    if variant not in ("", "floor"):
        sys.exit(f"first_violations.py: {method!r}: the only variant is ':floor'")
    p = get_protocol(protocol)
    res = episode.evaluate(name, n_agents=agents, density=1.0, maps=len(seeds), seed=seeds[0],
                           controller_kwargs={"floor_guard": True} if variant else None,
                           ev=p.eval_config(), progress=False, scene_overrides=p.scene_overrides())
    res["protocol"] = p.as_dict()
    res["config"]["protocol"] = p.name
    return res


def row(method: str, res: dict) -> str:
    n = first_violation_counts(res["maps"])
    floor = f"{100 * n[2] / sum(n):.0f}" if sum(n) else "–"
    return (f"| {method} | {100 * res['mean']['sr']:.1f} ± {100 * res['std']['sr']:.1f} | {res['mean']['mfct']:.1f} | "
            f"{sum(n)} | {n[0]} | {n[1]} | {n[2]} | {floor} |")


def main(argv=None):
    a = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    a.add_argument("--methods", required=True, help="comma-separated, e.g. hilcbf,hilcbf_tuned,dcbf:floor")
    a.add_argument("--seeds", default="100,101", help="consecutive scene seeds, all >= 100")
    a.add_argument("--agents", type=int, default=64)
    a.add_argument("--protocol", default="paper")
    a.add_argument("--out", required=True)
    o = a.parse_args(argv)
    seeds = [int(s) for s in o.seeds.split(",")]
    if min(seeds) < 100 or seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        sys.exit(f"--seeds {o.seeds}: development maps only, consecutive seeds >= 100 (0-2 are the reported maps)")
    os.makedirs(o.out, exist_ok=True)
    lines = ["| method | SR (%) | MFCT (s) | first violations | drone | obstacle | floor | floor share (%) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for m in o.methods.split(","):
        path = os.path.join(o.out, m.replace(":", "_") + ".json")
        if os.path.exists(path):
            with open(path) as f:
                res = json.load(f)
        else:
            res = run(m, seeds, o.agents, o.protocol)
            episode.write_json(res, path)
        lines.append(row(m, res))
        print(lines[-1], flush=True)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
