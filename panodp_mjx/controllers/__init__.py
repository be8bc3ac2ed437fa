"""Controllers: the interface and a registry of names used across the project."""

from panodp_mjx.controllers.base import Controller, Observation, ObstacleState, CONTROLLER_NAMES, make

__all__ = ["Controller", "Observation", "ObstacleState", "CONTROLLER_NAMES", "make"]
