"""Simulation layer: world and scene builders, dynamics (mjx.step), depth sensing, panorama, metrics, env."""
