"""Evaluation drivers: episodes, stress benchmark, occlusion study, rendering."""
