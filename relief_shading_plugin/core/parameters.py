"""The parameters of a shading run, each defined once (parameter_table.PARAMETERS): its name, what it
holds, its range, its default, its label and help. The Processing algorithm, the command line and
ShadeOptions are built from the table.

A parameter is one name spelt in the manner of each room: `contrast` in ShadeOptions, CONTRAST in
Processing, --contrast on the command line. The core's messages name a parameter through named(),
so each adapter's user reads the name it typed (see naming).
"""
import contextlib
import contextvars

from .colour_parameters import COLOUR_PARAMETERS
from .parameter_table import PARAMETERS

PROCESSING, SHELL = "processing", "shell"   # the namings: Processing's NAME, the command line's --name
_naming = contextvars.ContextVar("naming", default=PROCESSING)


@contextlib.contextmanager
def naming(spelling):
    """Within the block, the core's messages name parameters as `spelling` (PROCESSING or SHELL) does."""
    token = _naming.set(spelling)
    try:
        yield
    finally:
        _naming.reset(token)


def named(name):
    """The parameter `name` (ShadeOptions' spelling) as the user of this run writes it."""
    parameter = parameter_named(name)
    return parameter.flag if _naming.get() == SHELL else parameter.processing_name


def parameter_named(name):
    return _BY_NAME[name]


def group(name):
    """The parameters of a command-line group, in the table's order."""
    return [parameter for parameter in PARAMETERS if parameter.group == name]


_BY_NAME = {parameter.name: parameter for parameter in PARAMETERS + COLOUR_PARAMETERS}
