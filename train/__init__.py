"""Training entry points and configs."""
