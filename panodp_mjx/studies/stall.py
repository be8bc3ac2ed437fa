"""Where the unfinished drones of an episode are: a jam, a stall or a slow crowd (reads a trajectory file).

    python -m panodp_mjx.studies.stall T.npz [--json OUT.json]

`T.npz` is a `panodp render --save-trajectory` file. "Unfinished" = neither arrived nor collided (frozen) at the
last step. Printed: the arrival timeline (arrived / collided / moving drones at tenths of the episode) and, for the
unfinished drones at the end, their speed, heading against the goal direction, clearances and, on circle-swap
(goal = the start mirrored through the ring centre), their distance to the goal and from the centre, how close to
the centre they ever came (against the arrived drones) and how far round the ring from their start they are. The
numbers are percentiles (10 / 50 / 90) over those drones.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from panodp_mjx import jsonio

MOVING_MPS = 0.3  # "moving" in the timeline
STALLED_MPS = 0.1  # "stalled" at the end
NEIGHBOUR_M = 3.0  # radius of the neighbour count
# the recorded StepInfo fields `summarize` reads (`panodp render --save-trajectory` writes them as step_<name>)
FIELDS = ("pos_w", "vel_w", "goal_vel_w", "arrived", "frozen", "clear_drone", "clear_obstacle")


def _pct(x) -> list[float]:
    return [round(float(v), 2) for v in np.percentile(x, [10, 50, 90])] if np.size(x) else []


def summarize(z) -> dict:
    """The summary of a loaded trajectory (a mapping with the `save_trajectory` keys)."""
    pos, vel, gv = np.asarray(z["step_pos_w"]), np.asarray(z["step_vel_w"]), np.asarray(z["step_goal_vel_w"])
    arrived, frozen = np.asarray(z["step_arrived"], bool), np.asarray(z["step_frozen"], bool)
    meta = json.loads(str(z["meta"])) if "meta" in z else {}
    T, N = arrived.shape
    speed = np.linalg.norm(vel, axis=-1)
    timeline = []
    for k in range(1, 11):
        t = max(0, int(round(k * T / 10)) - 1)
        flying = ~arrived[t] & ~frozen[t]
        timeline.append({"fraction": k / 10, "arrived": int(arrived[t].sum()), "collided": int(frozen[t].sum()),
                         "moving": int((flying & (speed[t] > MOVING_MPS)).sum())})
    t = T - 1
    left = ~arrived[t] & ~frozen[t]
    g, v = gv[t, left, :2], vel[t, left, :2]
    cos = (g * v).sum(-1) / (np.linalg.norm(g, axis=-1) * np.linalg.norm(v, axis=-1) + 1e-9)
    out = {"drones": int(N), "steps": int(T), "meta": meta, "timeline": timeline,
           "unfinished": int(left.sum()), "stalled": int((left & (speed[t] < STALLED_MPS)).sum()),
           "speed_mps": _pct(speed[t, left]), "cos_velocity_goal": _pct(cos),
           "clear_drone_m": _pct(np.asarray(z["step_clear_drone"])[t, left]),
           "clear_obstacle_m": _pct(np.asarray(z["step_clear_obstacle"])[t, left])}
    if meta.get("layout") == "circle-swap":
        c = pos[0, :, :2].mean(0)
        goal = 2 * c - pos[0, :, :2]
        out["to_goal_m"] = _pct(np.linalg.norm(pos[t, left, :2] - goal[left], axis=-1))
        out["from_centre_m"] = _pct(np.linalg.norm(pos[t, left, :2] - c, axis=-1))
        out["ring_radius_m"] = round(float(np.linalg.norm(pos[0, :, :2] - c, axis=-1).mean()), 2)
        # how far in each drone ever came (unfinished against arrived) and how far round the ring it has gone
        closest = np.linalg.norm(pos[:, :, :2] - c, axis=-1).min(0)
        out["closest_to_centre_m"] = _pct(closest[left])
        out["closest_to_centre_arrived_m"] = _pct(closest[arrived[t]])
        a0 = np.arctan2(pos[0, :, 1] - c[1], pos[0, :, 0] - c[0])
        a1 = np.arctan2(pos[t, :, 1] - c[1], pos[t, :, 0] - c[0])
        out["angle_from_start_deg"] = _pct(np.degrees(np.abs((a1 - a0 + np.pi) % (2 * np.pi) - np.pi))[left])
    d = np.linalg.norm(pos[t, :, None] - pos[t, None], axis=-1)
    out[f"neighbours_within_{NEIGHBOUR_M:g}m"] = _pct(((d < NEIGHBOUR_M).sum(1) - 1)[left])
    return out


def render_text(s: dict) -> str:
    m = s["meta"]
    lines = [f"{m.get('controller', '?')} N={s['drones']} {m.get('layout', '')} speed={m.get('speed')} "
             f"seed={m.get('seed')}: {s['steps']} steps",
             "fraction  arrived  collided  moving(>%.1f m/s)" % MOVING_MPS]
    lines += [f"{r['fraction']:8.1f} {r['arrived']:8d} {r['collided']:9d} {r['moving']:8d}" for r in s["timeline"]]
    lines.append(f"unfinished at the end: {s['unfinished']} ({s['stalled']} below {STALLED_MPS} m/s); "
                 "percentiles 10/50/90:")
    skip = {"drones", "steps", "meta", "timeline", "unfinished", "stalled", "ring_radius_m"}
    lines += [f"  {k:27s} {v}" for k, v in s.items() if k not in skip]
    if "ring_radius_m" in s:
        lines.append(f"  ring radius {s['ring_radius_m']} m")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m panodp_mjx.studies.stall", description=__doc__.split("\n")[0])
    p.add_argument("trajectory", help="a `panodp render --save-trajectory` .npz")
    p.add_argument("--json", help="also write the summary here")
    a = p.parse_args(argv)
    try:
        z = np.load(a.trajectory)
    except (OSError, ValueError) as e:
        print(f"panodp_mjx.studies.stall: cannot read {a.trajectory}: {e}", file=sys.stderr)
        return 2
    need = {f"step_{f}" for f in FIELDS}
    if not need <= set(z.files):
        print(f"panodp_mjx.studies.stall: {a.trajectory} is not a `panodp render --save-trajectory` file "
              f"(missing {sorted(need - set(z.files))})", file=sys.stderr)
        return 2
    s = summarize(z)
    print(render_text(s))
    if a.json:
        jsonio.write_json(s, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
