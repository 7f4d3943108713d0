"""The one exception the core raises for bad input: its message is shown to the user as is."""


class ShadingError(Exception):
    """Input, model or output that cannot be shaded; the message names the problem and the fix."""
