"""The one exception of the bag library."""
from nnac_ros.interface import UsageError


class BagError(UsageError):
    """A bag could not be written, read, verified or recovered; the message names the file.

    A :class:`~nnac_ros.interface.UsageError`: the bag is the user's input (a missing, corrupt
    or unwritable path), so ``nnac`` reports it in one line with exit status 2."""
