"""Privileged classical baseline planners of the paper's comparison (Sec. IV, "Selection of Baselines").

One module per planner, each a frozen dataclass implementing the `Controller` protocol
(panodp_mjx/controllers/base.py); docs/BASELINES.md gives every control law, its parameters and whether it is the
cited paper's exact law or a documented reconstruction. Importing this package registers the names
dcbf, ramft, cbfaf, hilcbf, dwa, apf and orca with `panodp_mjx.controllers.base.register`.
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


def _factory(cls):
    def make(**kwargs):
        return cls(**kwargs)
    make.__name__ = f"make_{cls.__name__.lower()}"
    make.__doc__ = f"Builds a {cls.__name__} planner (keyword arguments override its fields)."
    return make


for _name, _cls in BASELINES.items():
    register(_name)(_factory(_cls))

__all__ = ["APF", "CBFAF", "DCBF", "DWA", "HILCBF", "ORCA", "RAMFT", "BASELINES"]
