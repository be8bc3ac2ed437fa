"""Linear-time tracing of `mjx.step` for worlds of many drones (installed when panodp_mjx is imported).

MJX groups a model's bodies and actuators when it traces a step (`mujoco.mjx._src.scan.flat`), and for every
actuator and body it recomputes the qpos-address -> joint / body tables from scratch (`_q_jointid`, `_q_bodyid`:
one Python loop over all joints each). With three actuators and one body per drone that is quadratic in the number
of drones: tracing one `mjx.step` of a circle-swap world took 7.6 s at N = 128, 130 s at N = 512 and did not finish
for N = 4 096 (mujoco-mjx 4.1.0, this project's 2-core CPU, 2026-12-16, `python bench/bench_trace.py`).

`install()` wraps both functions in a small cache keyed by the identity of the model's joint arrays (the wrapped
function is pure; the tables depend on nothing else), so each is computed once per model: the traced program is
the same (tests/test_mjx_trace.py compares the lowered text with and without) and tracing takes 1.4 s at N = 128,
1.8 s at N = 512 and 10.7 s at N = 4 096. If a future MJX renames or drops the two functions, `install()` leaves
MJX as it is and reports False.
"""

from __future__ import annotations

import collections
import functools

_CACHE_SIZE = 8  # models whose tables are kept (a process traces few distinct models at once)


def _cached(fn):
    """fn(m) memoised on the identity of m's joint arrays; the entry holds those arrays, so an id is never reused
    while its entry lives."""
    memo: collections.OrderedDict = collections.OrderedDict()

    @functools.wraps(fn)
    def wrapper(m):
        key = (id(m.jnt_type), id(m.jnt_bodyid))
        hit = memo.get(key)
        if hit is not None and hit[0] is m.jnt_type and hit[1] is m.jnt_bodyid:
            memo.move_to_end(key)
            return hit[2]
        out = fn(m)
        memo[key] = (m.jnt_type, m.jnt_bodyid, out)
        if len(memo) > _CACHE_SIZE:
            memo.popitem(last=False)
        return out

    wrapper.__wrapped_by_panodp__ = True
    return wrapper


def install() -> bool:
    """Caches MJX's per-model qpos tables (idempotent); True if MJX has them (and they are now cached)."""
    try:
        from mujoco.mjx._src import scan
    except ImportError:
        return False
    done = True
    for name in ("_q_jointid", "_q_bodyid"):
        fn = getattr(scan, name, None)
        if not callable(fn):
            done = False
            continue
        if not getattr(fn, "__wrapped_by_panodp__", False):
            setattr(scan, name, _cached(fn))
    return done
