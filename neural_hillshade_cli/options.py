"""The options of `neural-hillshade` and of its subcommand `colour`, built from the core's parameter table:
a number in its range for each number, a choice for each choice, the help in the table's words."""
import argparse
import re

from relief_shading_plugin.core import DEFAULT_MODEL, shipped_models

BAD_INPUT = 2   # the exit status of bad input or options
EXIT_STATUS = """\
exit status: 0 shaded, 1 failed, 2 bad input or options, 130 cancelled; a run that does not
finish leaves no OUTPUT."""
# the groups of the core's parameters in --help, and what heads them
GROUPS = {"colour": None, "shading": None,
          "tone": "  Adjust the network's shading to your map; each leaves it as it is by default.",
          "water": None, "advanced": None}


def _number(text, low=None, high=None, whole=False):
    try:
        value = int(text) if whole else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {'whole ' if whole else ''}number") from None
    if (low is not None and value < low) or (high is not None and value > high):
        span = f"from {low:g} to {high:g}" if high is not None else f"at least {low:g}"
        raise argparse.ArgumentTypeError(f"{text} is out of range: give {span}")
    return value


def _count(low):
    return lambda text: _number(text, low, whole=True)


def _between(low, high):
    return lambda text: _number(text, low, high)


def _address(text):
    if not re.fullmatch(r"\w+://.+:\d+", text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address such as tcp://10.0.0.1:8786")
    return text


class Parser(argparse.ArgumentParser):
    def error(self, message):
        """One line, and the exit status of bad input; the subcommand's named as the command, as its other errors."""
        self.exit(BAD_INPUT, f"{self.prog.split()[0]}: error: {message}\n")


def _value_type(parameter):
    """What argparse makes of the option's text: a number in the parameter's range, or the text."""
    if parameter.kind in ("band", "integer"):
        return _count(parameter.minimum)
    if parameter.kind == "number" and parameter.minimum is not None:
        return _between(parameter.minimum, parameter.maximum)
    return _number if parameter.kind in ("number", "extent") else None


def _add(where, parameter, models):
    """The option (or positional argument) of a parameter of the core's table."""
    text = parameter.shell_help.format(default=parameter.default, models=", ".join(models),
                                       default_model=DEFAULT_MODEL)
    if parameter.group == "tone":
        text = f"{parameter.minimum:g} to {parameter.maximum:g}: {text}"
    if parameter.kind in ("raster", "destination"):
        return where.add_argument(parameter.name, metavar=parameter.metavar, help=text)
    if parameter.kind == "flag":
        return where.add_argument(parameter.flag, action="store_true", help=text)
    extra = {"choices": list(models) if parameter.kind == "model" else parameter.choices or None,
             "nargs": 4 if parameter.kind == "extent" else None, "type": _value_type(parameter)}
    return where.add_argument(parameter.flag, default=parameter.default, help=text,
                              metavar=None if parameter.kind == "choice" else parameter.metavar,
                              **{key: value for key, value in extra.items() if value is not None})


def parser(prog, description, epilog, parameters):
    """The parser of a command whose options are the command-line ones of `parameters` (the core's table,
    or the colour run's), with the options of a cluster after them."""
    models = shipped_models()
    p = Parser(prog=prog, description=description, epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    shown = [parameter for parameter in parameters if parameter.shell]
    groups = {name: p.add_argument_group(name, heading) for name, heading in GROUPS.items()
              if any(parameter.group == name for parameter in shown)}
    which = groups["shading"].add_mutually_exclusive_group()   # a shipped model, or a file of one's own
    for parameter in shown:
        where = p if parameter.kind in ("raster", "destination") else \
            which if parameter.kind in ("model", "file") else groups[parameter.group]
        _add(where, parameter, models)
    cluster = p.add_argument_group("beyond one machine", "  The DEM, the model and the folder of OUTPUT must be at the "
                                   "same paths on every worker\n  (a shared file system; the DEM may also be a GDAL "
                                   "network path).\n  The result is the same, cell for cell, as in one process.")
    where = cluster.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_count(1), metavar="N", help="shade on N processes of this computer, one "
                       "core each (a local Dask cluster)")
    where.add_argument("--scheduler", type=_address, metavar="tcp://HOST:PORT", help="shade on the workers of a "
                       "running Dask cluster (started with dask scheduler and dask worker)")
    cluster.add_argument("--block-size", type=_count(1), metavar="CELLS", help="cells per side of square blocks "
                         "for the workers to shade one at a time (default: blocks along the tile lattice, as few "
                         "and as large as keep every worker busy, so that few tiles at their edges are shaded "
                         "twice; sides on 256 cells let the COG take the blocks' tiles as they are)")
    return p
