"""The learning layer: the loss terms (losses.py), one training iteration (training.py), the Playground-style envs
(envs.py), and the training drivers (formerly the top-level train/ folder's code): the BPTT run loop, Brax PPO,
TensorBoard logs, run summaries. The named configs stay in the checkout's train/configs/ (installed: package data
panodp_mjx/configs)."""
