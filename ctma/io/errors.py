"""The errors of ctma.io, in a module of their own so that every io module can raise them without cycles."""


class RunDirError(ValueError):
    """A path is not a run directory, or would overwrite one."""
