"""What the core raises: bad input (its message is shown to the user as is), and a stop asked for; and
how a failed call lets go of what it opened."""
import functools
import traceback


class ShadingError(Exception):
    """Input, model or output that cannot be shaded; the message names the problem and the fix."""


class Cancelled(Exception):
    """The user stopped the run; nothing was written."""


def letting_go_on_failure(function):
    """`function`, which lets go of what it opened when it fails: the error's traceback keeps the frames
    of the calls that failed and their locals, GDAL datasets among them, for as long as the caller keeps
    the error (a dialog, a test, a log). A file of the run left open cannot be removed or unmounted, and a
    dataset that outlives QGIS's exit crashes the interpreter."""
    @functools.wraps(function)
    def run(*args, **kwargs):
        try:
            return function(*args, **kwargs)
        except BaseException as error:
            seen = set()
            while error is not None and id(error) not in seen:   # the error and those it was raised from
                seen.add(id(error))
                traceback.clear_frames(error.__traceback__)   # this frame, still running, keeps its locals
                error = error.__cause__ or error.__context__
            raise
    return run
