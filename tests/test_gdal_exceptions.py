"""GDAL told, wherever it is used, whether its errors are exceptions: GDAL 3.9 and later warn (a
FutureWarning) at the first file opened where nobody said, as `make shade` did with QGIS 3.44.

A module that runs in a process of its own (the command line's main.py, the scripts, the models' tools,
training, the tests) calls UseExceptions() of each of gdal, ogr and osr that it imports, after the import
and in its scope. The modules that run in another's process never change that process's setting: the
core runs inside QGIS, whose setting is QGIS's (3.38 and later turn exceptions on, older ones leave them
off and other plugins count on that), and the command line's cluster tasks and its COG run on Dask
workers (cluster.py, cog.py). Each public call of the core that opens a file runs inside
`gdal_exceptions()`, which turns exceptions on and back as the caller had them."""
import ast
import os
import pathlib
import subprocess
import sys

import pytest

from rasters import dem
from shading import LAMBERT

ROOT = pathlib.Path(__file__).resolve().parent.parent
GDAL_MODULES = ("gdal", "ogr", "osr")
NOT_OURS = {".venv", ".git", "build", "dist", "mutants", "out", "__pycache__"}   # others' code, or made
IN_ANOTHERS_PROCESS = ("relief_shading_plugin/core/", "neural_hillshade_cli/cluster.py", "neural_hillshade_cli/cog.py")


def _modules():
    """The tree's Python modules that import osgeo, as paths from the root."""
    for folder, folders, files in os.walk(ROOT):
        folders[:] = sorted(name for name in folders if name not in NOT_OURS)
        for name in sorted(files):
            path = pathlib.Path(folder, name)
            if name.endswith(".py") and "osgeo" in path.read_text():
                yield path.relative_to(ROOT).as_posix()


MODULES = list(_modules())
OWN_PROCESS = [path for path in MODULES if not path.startswith(IN_ANOTHERS_PROCESS)]
LIBRARIES = [path for path in MODULES if path.startswith(IN_ANOTHERS_PROCESS)]


def _tree(path):
    return ast.parse((ROOT / path).read_text())


def _blocks(tree):
    """Every list of statements of `tree`: the module's, each function's, each branch's."""
    for node in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            block = getattr(node, field, None)
            if isinstance(block, list) and block and isinstance(block[0], ast.stmt):
                yield block


def _setting_calls(statements, functions=("UseExceptions",)):
    """The names whose `functions` (UseExceptions, ...) the statements call, each a statement of its own."""
    return {s.value.func.value.id for s in statements if isinstance(s, ast.Expr) and isinstance(s.value, ast.Call)
            and isinstance(s.value.func, ast.Attribute) and s.value.func.attr in functions
            and isinstance(s.value.func.value, ast.Name)}


def unsaid(tree):
    """(line, name) of each of gdal, ogr and osr imported from osgeo whose UseExceptions() does not follow
    its import in the same block of statements."""
    for block in _blocks(tree):
        for index, statement in enumerate(block):
            if isinstance(statement, ast.ImportFrom) and statement.module == "osgeo":
                for alias in statement.names:
                    name = alias.asname or alias.name
                    if alias.name in GDAL_MODULES and name not in _setting_calls(block[index + 1:]):
                        yield statement.lineno, name


def test_the_rule_finds_an_import_left_unsaid():
    said = "from osgeo import gdal, osr\n\ngdal.UseExceptions()\nosr.UseExceptions()\n"
    inside = "def f():\n    from osgeo import ogr\n    ogr.UseExceptions()\n"
    assert list(unsaid(ast.parse(said))) == [] and list(unsaid(ast.parse(inside))) == []
    assert list(unsaid(ast.parse("from osgeo import gdal, osr\ngdal.UseExceptions()\n"))) == [(1, "osr")]
    assert list(unsaid(ast.parse("gdal.UseExceptions()\nfrom osgeo import gdal\n"))) == [(2, "gdal")]
    assert list(unsaid(ast.parse("from osgeo import gdal\ndef f():\n    gdal.UseExceptions()\n"))) == [(1, "gdal")]
    assert list(unsaid(ast.parse(inside.replace("ogr.UseExceptions()", "pass")))) == [(2, "ogr")]
    assert "scripts/shade.py" in OWN_PROCESS and "relief_shading_plugin/core/raster_io.py" in LIBRARIES


@pytest.mark.parametrize("path", OWN_PROCESS)
def test_a_module_of_its_own_process_says_so(path):
    assert list(unsaid(_tree(path))) == []


@pytest.mark.parametrize("path", LIBRARIES)
def test_a_module_in_anothers_process_leaves_its_setting(path):
    assert _setting_calls(_tree(path).body, ("UseExceptions", "DontUseExceptions")) == set()


def _enters_gdal_exceptions(function):
    return any(isinstance(node, ast.With) and any(isinstance(item.context_expr, ast.Call)
                                                  and getattr(item.context_expr.func, "id", "") == "gdal_exceptions"
                                                  for item in node.items) for node in ast.walk(function))


def test_each_public_call_of_the_core_that_opens_files_turns_exceptions_on():
    """The public calls that open datasets are those that let go of them when they fail (errors.py)."""
    functions = [node for node in _tree("relief_shading_plugin/core/public.py").body
                 if isinstance(node, ast.FunctionDef)
                 and any(getattr(decorator, "id", "") == "letting_go_on_failure" for decorator in node.decorator_list)]
    assert {"shade_dem", "plan_run", "shade_area", "scan_block"} <= {function.name for function in functions}
    assert [function.name for function in functions if not _enters_gdal_exceptions(function)] == []


CALLER = """
import sys
from osgeo import gdal
gdal.DontUseExceptions()   # as QGIS before 3.38 leaves it
from relief_shading_plugin.core import ShadingError, shade_dem
shade_dem(sys.argv[1], sys.argv[2], sys.argv[3])
try:
    shade_dem("/nowhere/dem.tif", sys.argv[2], sys.argv[3])
except ShadingError as error:
    print(error)
print("exceptions", gdal.GetUseExceptions(), gdal.Open("/nowhere/dem.tif"))
"""


def test_a_run_leaves_the_callers_setting_as_it_was(tmp_path):
    """In a process whose GDAL returns None for a failure, the core still reads a failure as its error
    (which needs exceptions), and the process's GDAL returns None again after each run."""
    source = dem("mongon_desert_hills_30m")
    done = subprocess.run([sys.executable, "-c", CALLER, source, str(tmp_path / "out.tif"), LAMBERT], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "The input /nowhere/dem.tif cannot be read as a raster" in done.stdout
    assert done.stdout.strip().endswith("exceptions 0 None")
