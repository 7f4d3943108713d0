"""Shade a list of runs with the core of the source tree at ROOT (this one, or an older commit's):

    python tests/identity_shade.py ROOT JOBS.json

JOBS.json holds [{"dem": path, "output": path, "model": path, "options": {ShadeOptions field: value}}]. It
uses only what the core has offered since before its redesign (shade_dem, ShadeOptions), so the same
runs made with two trees can be compared byte for byte (tests/test_redesign_identity.py).
"""
import json
import sys

sys.path.insert(0, sys.argv[1])
from relief_shading_plugin.core import ShadeOptions, shade_dem  # noqa: E402

for job in json.load(open(sys.argv[2])):
    options = dict(job["options"])
    if options.get("extent"):
        options["extent"] = tuple(options["extent"])
    shade_dem(job["dem"], job["output"], job["model"], ShadeOptions(**options))
