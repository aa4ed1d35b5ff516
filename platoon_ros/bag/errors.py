"""The one exception type of the bag layer."""


class BagError(Exception):
    """A bag, or a file in it, cannot be written or read; the message names the file and why."""
