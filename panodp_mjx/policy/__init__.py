"""Learned-policy control layer: the Flax network, checkpoints, the panodp / dpd controllers, inference, ONNX."""
