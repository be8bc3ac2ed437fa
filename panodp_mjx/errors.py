"""Exception types whose messages name the file, field and allowed values."""


class PanoDPError(Exception):
    """Base class of every error this package raises on bad input."""


class ConfigError(PanoDPError, ValueError):
    """A configuration value or file is invalid."""


class SceneError(PanoDPError, ValueError):
    """A scene (generated or user MJCF) is invalid."""


class InputError(PanoDPError, ValueError):
    """An array passed to the public API has the wrong shape (the message names it and the expected shape)."""


class FileFormatError(PanoDPError, ValueError):
    """An input file (checkpoint, exported policy, log, trajectory) is missing, truncated or not what was expected."""


class RunDirError(PanoDPError):
    """A training run folder does not allow the requested action (new run into an old run, resume without one)."""


class RenderError(PanoDPError):
    """Rendering is impossible (no OpenGL backend, bad arguments)."""
