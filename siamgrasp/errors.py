"""The project's error types.

Every error a user can cause (a bad config value, a malformed dataset, a missing version,
a diverging loss) is a `SiamgraspError`; the CLI prints its message on one line and exits
non-zero. Anything else escaping is a bug.
"""


class SiamgraspError(Exception):
    """Base class: a user-facing, one-line error."""


class ConfigError(SiamgraspError, ValueError):
    """A configuration value is out of range or of the wrong kind."""


class DatasetError(SiamgraspError):
    """A dataset or version is missing, malformed, or does not match the expected features."""


class PhysicsFault(SiamgraspError):
    """The simulation left its valid state (NaN, an object off the table); never a trial result."""


class TrainingDiverged(SiamgraspError):
    """A loss became NaN/inf or diverged; no version is written."""
