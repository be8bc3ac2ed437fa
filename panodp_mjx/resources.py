"""Where the shipped data lives: policies and MJCF templates (`assets/`), the named training configs
(`train/configs/`).

Installed from a wheel they are package data, `panodp_mjx/assets/` and `panodp_mjx/configs/` (pyproject.toml's
package-dir maps the checkout's top-level `assets/` and `train/configs/` there), found with importlib.resources; in
a checkout (editable install, or the repository on sys.path) the package folder has neither, and the top-level
folders next to it are used.
"""

from __future__ import annotations

import importlib.resources
import os

# The learned controllers: the registered controllers (controllers.base.CONTROLLER_NAMES) that run an exported
# policy, shipped under assets/policies/ (DEFAULT_POLICIES) and replaceable with --checkpoint; the studies' learned
# rows (their configs' `<name>_checkpoint` fields). The one list of them.
LEARNED_CONTROLLERS = ("panodp", "dpd")
# The Table I ablations (docs/TRAINING.md), also controllers that run an exported policy (--checkpoint applies),
# shipped from the paper-size Table I's runs (ABLATION_POLICIES); not rows of the studies' defaults.
ABLATION_CONTROLLERS = ("no_gru", "no_circular", "concat_mlp")
# Every controller that runs an exported policy.
POLICY_CONTROLLERS = LEARNED_CONTROLLERS + ABLATION_CONTROLLERS
# The default policies of the learned controllers, relative to assets/policies/: the paper-size pair, each at the
# iteration picked on development maps (docs/TRAINING.md, "Which iteration, chosen on development maps"). The
# reduced pair that was the default before (1 050 CPU iterations each) is shipped under cpu_1050/<name>.
DEFAULT_POLICIES = {"panodp": "paper5k_it1179/panodp", "dpd": "paper5k_dpd_it5000/dpd"}
# The ablations' shipped policies, relative to assets/policies/: each the end of its paper-size run's 5 000-iteration
# schedule, the budget of the paper-size PanoDP export paper5k_it5000 it is compared with in Table I (no iteration
# was picked for them). The reduced Table I's five (1 050 iterations each) are under table1_1050/<name>.
ABLATION_POLICIES = {n: f"paper5k_{n}_it5000/{n}" for n in ABLATION_CONTROLLERS}
# controller -> its shipped policy folder, relative to assets/policies/
SHIPPED_POLICIES = {**DEFAULT_POLICIES, **ABLATION_POLICIES}

# name -> its folder in the checkout, relative to the repository root (the package's parent folder).
CHECKOUT_DIRS = {"assets": ("assets",), "configs": ("train", "configs")}


def data_dir(name: str) -> str:
    """The folder of the package data `name` ("assets" or "configs"): installed, else the checkout's."""
    if name not in CHECKOUT_DIRS:
        raise KeyError(f"no package data {name!r}; known: {', '.join(CHECKOUT_DIRS)}")
    installed = importlib.resources.files("panodp_mjx").joinpath(name)
    if installed.is_dir():
        return os.fspath(installed)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.join(root, *CHECKOUT_DIRS[name])


def assets_dir() -> str:
    """Shipped policies (`policies/<name>/`) and MJCF files (quadrotor.xml, example_scene.xml, ...)."""
    return data_dir("assets")


def config_dir() -> str:
    """The named training configs (`<name>.yaml`, BPTT and PPO)."""
    return data_dir("configs")


def shipped_policy_dir(variant: str) -> str:
    """The shipped policy of a policy controller (POLICY_CONTROLLERS): assets/policies/<SHIPPED_POLICIES[variant]>."""
    if variant not in SHIPPED_POLICIES:
        raise KeyError(f"no shipped policy for {variant!r}; known: {', '.join(SHIPPED_POLICIES)}")
    return os.path.join(assets_dir(), "policies", *SHIPPED_POLICIES[variant].split("/"))


def policy_dir(variant: str, checkpoint: str | None = None) -> str:
    """The policy directory a `variant` controller loads: `checkpoint` if given, else the shipped policy."""
    return checkpoint or shipped_policy_dir(variant)
