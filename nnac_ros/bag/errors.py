"""The one exception of the bag library."""


class BagError(Exception):
    """A bag could not be written, read, verified or recovered; the message names the file."""
