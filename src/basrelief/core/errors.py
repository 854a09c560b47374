"""One exception family, so callers can catch everything basrelief refuses with one ``except``.

Every message names the thing at fault and what is wrong with it, because the command line prints
it as the one line a user sees.
"""


class BasReliefError(Exception):
    """Base of every error basrelief raises on purpose."""


class InputError(BasReliefError):
    """An input file is missing, unreadable, not an image, truncated, or too large."""


class ConfigError(BasReliefError, ValueError):
    """A parameter is out of range or inconsistent with another."""


class FaceNotFoundError(BasReliefError):
    """No face was found in a photograph (and the whole-image fallback was not asked for)."""


class OutputError(BasReliefError):
    """An output path cannot be written (unwritable folder, a file where a folder is needed...)."""
