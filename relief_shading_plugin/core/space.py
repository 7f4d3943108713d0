"""Disk space: the files of a run checked together before the work, and a write that fails for want
of space said in the project's one line, never GDAL's. The line names the folder the user chose: a
run's own folder (hidden, its name starting with a dot) by the visible folder that holds it."""
import contextlib
import os
import shutil
import traceback

from .errors import ShadingError


def _chosen(folder):
    folder = os.path.abspath(folder)
    while os.path.basename(folder).startswith("."):
        folder = os.path.dirname(folder)
    return folder


def check_free_space(folder, needed, what):
    """Stop, in one line, where `folder` has less than `needed` bytes free for `what`: before the work
    where the size is known, and when a write fails (a full disk is why, or the error stays GDAL's)."""
    free = shutil.disk_usage(folder).free
    if free < needed:
        raise ShadingError(f"Not enough space in {_chosen(folder)}: {what} needs up to {needed / 1e6:.1f} MB there "
                           f"and {free / 1e6:.1f} MB are free. Free some space or choose a folder on another disk.")


def check_space(files):
    """Stop before the work where the files of a run, [(folder, bytes at most, what)], need more space
    than their disk has free: files on one disk add up, and the line names the first one's folder and
    what they are. A folder that does not exist is left to the check of the file written there."""
    disks = {}
    for folder, needed, what in files:
        if needed and os.path.isdir(folder):
            disks.setdefault(os.stat(folder).st_dev, []).append((folder, needed, what))
    for on_disk in disks.values():
        (folder, _, first), others = on_disk[0], [what for _, _, what in on_disk[1:]]
        what = f"{first}, together with {_listed(others)}," if others else first
        check_free_space(folder, sum(needed for _, needed, _ in on_disk), what)


def _listed(things):
    return " and ".join(filter(None, (", ".join(things[:-1]), things[-1])))


@contextlib.contextmanager
def disk_space_checked(folder, needed, what):
    """A write of `what` (up to `needed` bytes) into `folder` that fails where the disk is full says so
    in one line (check_free_space); another failure stays as it is."""
    try:
        yield
    except (RuntimeError, OSError, ValueError) as error:   # GDAL's, the system's, a file closed half written read back
        traceback.clear_frames(error.__traceback__)   # GDAL's frames hold its datasets: the caller closes them
        check_free_space(folder, needed, what)
        raise
