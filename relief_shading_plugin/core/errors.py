"""What the core raises: bad input (its message is shown to the user as is), and a stop asked for."""


class ShadingError(Exception):
    """Input, model or output that cannot be shaded; the message names the problem and the fix."""


class Cancelled(Exception):
    """The user stopped the run; nothing was written."""
