"""The one error type for datasets that cannot be read, written or combined."""


class DatasetError(Exception):
    """A dataset problem a user can act on: the message names the file (or dataset) and the fix."""
