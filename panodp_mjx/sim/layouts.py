"""Evaluation layouts by name: `SCENE_LAYOUTS` (cfg.layout -> world builder) and `make_scene`.

The registry sits above both builders (`scene.circle_swap`, `bamboo.bamboo_forest`, which uses scene's ring and
placement helpers), so neither builder module imports the other's registry and there is no import circle.
"""

from __future__ import annotations

import os

from panodp_mjx.sim import bamboo, scene
from panodp_mjx.config import DynamicsConfig, SceneConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.world import World

# name -> builder(cfg, dyn, obstacles_xml, drone_visual)
SCENE_LAYOUTS = {"circle-swap": scene.circle_swap, "bamboo": bamboo.bamboo_forest}


def make_scene(cfg: SceneConfig, dyn: DynamicsConfig = DynamicsConfig(),
               obstacles_xml: str | os.PathLike | None = None, drone_visual: bool = False) -> World:
    """Builds the evaluation world of cfg.layout (see SCENE_LAYOUTS).

    Raises:
      SceneError: a layout without a world builder ('train' worlds come from `train_worlds.train_template` +
        `train_worlds.sample_train_worlds`).
    """
    if cfg.layout not in SCENE_LAYOUTS:
        hint = "; training worlds are built by train_template + sample_train_worlds" if cfg.layout == "train" else ""
        raise SceneError(f"SceneConfig.layout: no scene builder for {cfg.layout!r}; available: "
                         f"{', '.join(sorted(SCENE_LAYOUTS))}{hint}")
    return SCENE_LAYOUTS[cfg.layout](cfg, dyn, obstacles_xml=obstacles_xml, drone_visual=drone_visual)
