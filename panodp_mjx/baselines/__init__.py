"""Privileged classical baseline planners of the paper's comparison (Sec. IV, "Selection of Baselines").

One module per planner, each a frozen dataclass implementing the `Controller` protocol
(panodp_mjx/controllers/base.py); docs/BASELINES.md gives every control law, its parameters and whether it is the
cited paper's exact law or a documented reconstruction. Importing this package registers the names
dcbf, ramft, cbfaf, hilcbf, dwa, apf and orca with `panodp_mjx.controllers.base.register`, and `<name>_tuned`
for each of them.

Frozen baselines (docs/BASELINES.md): `<name>` is the planner with its literature / default parameters (the
dataclass defaults; each value and its source in docs/BASELINES.md "Frozen baselines"). Where the value used before
was chosen by looking at a reported map (scene seeds 0, 1, 2), it is kept in TUNED and `<name>_tuned` builds the
planner with it: an extra reference row, never ranked. Keyword arguments override either set.
"""

from __future__ import annotations

from panodp_mjx.baselines.apf import APF
from panodp_mjx.baselines.cbfaf import CBFAF
from panodp_mjx.baselines.dcbf import DCBF
from panodp_mjx.baselines.dwa import DWA
from panodp_mjx.baselines.hilcbf import HILCBF
from panodp_mjx.baselines.orca import ORCA
from panodp_mjx.baselines.ramft import RAMFT
from panodp_mjx.controllers.base import register

BASELINES = {"dcbf": DCBF, "ramft": RAMFT, "cbfaf": CBFAF, "hilcbf": HILCBF, "dwa": DWA, "apf": APF, "orca": ORCA}

# The settings chosen on a reported map (docs/BASELINES.md "Frozen baselines", column "chosen on"): the D-CBF rates
# 3, 3 /s (16-drone circle swap, scene seed 0; CBF-AF took them over), and the shared floor barrier (added after a
# first stress run on the reported maps). `<name>_tuned` = `<name>` with these fields: the settings of every run
# before the freeze (2026-12-16).
TUNED = {
    "dcbf": {"alpha1": 3.0, "alpha2": 3.0, "floor_guard": True},
    "cbfaf": {"alpha1": 3.0, "alpha2": 3.0, "floor_guard": True},
    "ramft": {"floor_guard": True},
    "hilcbf": {"floor_guard": True},
    "dwa": {"floor_guard": True},
    "apf": {"floor_guard": True},
    "orca": {"floor_guard": True},
}
TUNED_SUFFIX = "_tuned"
TUNED_NAMES = tuple(name + TUNED_SUFFIX for name in BASELINES)
PLANNER_NAMES = tuple(BASELINES) + TUNED_NAMES  # every registered privileged planner


def base_name(name: str) -> str:
    """'dcbf_tuned' -> 'dcbf'; any other name unchanged."""
    return name[: -len(TUNED_SUFFIX)] if name.endswith(TUNED_SUFFIX) and name[: -len(TUNED_SUFFIX)] in BASELINES \
        else name


def _factory(cls, preset: dict | None = None, name: str | None = None):
    preset = {**(preset or {}), **({"name": name} if name else {})}

    def make(**kwargs):
        return cls(**{**preset, **kwargs})
    make.__name__ = f"make_{(name or cls.__name__).lower()}"
    make.__doc__ = (f"Builds a {cls.__name__} planner" + (f" with the tuned settings {TUNED[base_name(name)]}"
                    if name else " with its frozen literature / default parameters")
                    + " (keyword arguments override its fields).")
    return make


for _name, _cls in BASELINES.items():
    register(_name)(_factory(_cls))
    register(_name + TUNED_SUFFIX)(_factory(_cls, TUNED[_name], _name + TUNED_SUFFIX))

__all__ = ["APF", "CBFAF", "DCBF", "DWA", "HILCBF", "ORCA", "RAMFT", "BASELINES", "TUNED", "TUNED_NAMES",
           "PLANNER_NAMES", "base_name"]
