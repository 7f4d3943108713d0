"""The rooms of ARCHITECTURE.md kept apart: every import of each module, read with ast (those inside
functions too), against what its room may import. The core imports no Qt, no QGIS, no dask and
nothing of the adapters; the adapters import the core through its public face
(`relief_shading_plugin.core`) and nothing under it; only the cluster runner imports dask."""
import ast
import pathlib

import pytest

from relief_shading_plugin import core

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORE = "relief_shading_plugin.core"
CORE_MODULES = sorted((ROOT / "relief_shading_plugin" / "core").glob("*.py"))
ADAPTERS = sorted([*(ROOT / "relief_shading_plugin").glob("*.py"), *(ROOT / "neural_hillshade_cli").glob("*.py")])
NOT_IN_THE_CORE = ("qgis", "PyQt5", "PyQt6", "dask", "distributed", "neural_hillshade_cli")
DASK = ("dask", "distributed")
CLUSTER_RUNNER = ROOT / "neural_hillshade_cli" / "cluster.py"


def imports(source, package):
    """(module, names) of each import in `source`, a module of `package` (a dotted name), the module
    resolved to its dotted name; names: what `from module import ...` takes (() for `import module`).
    A name that is a module of its own (a file beside `module`'s) is also its own import."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            yield from ((alias.name, ()) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
            module = ".".join(base + (node.module.split(".") if node.module else []))
            names = tuple(alias.name for alias in node.names)
            yield module, names
            folder = ROOT.joinpath(*module.split("."))
            yield from ((f"{module}.{name}", ()) for name in names
                        if (folder / f"{name}.py").exists() or (folder / name / "__init__.py").exists())


def package_of(path):
    return ".".join(path.parent.relative_to(ROOT).parts)


def core_breaks(source, package):
    """The imports of a core module that leave the core (the adapters, Qt, QGIS, dask), sorted."""
    return sorted({module for module, _ in imports(source, package)
                   if module.split(".")[0] in NOT_IN_THE_CORE
                   or (module.split(".")[0] == "relief_shading_plugin" and not (module == CORE or
                                                                                 module.startswith(CORE + ".")))})


def adapter_breaks(source, package, dask_allowed=False):
    """The imports of an adapter that pass the core's public face (a module under it, a name it does not
    export) and dask outside the cluster runner, sorted."""
    public = set(core.__all__)
    breaks = []
    for module, names in imports(source, package):
        if module.startswith(CORE + "."):
            breaks.append(module)
        elif module == CORE:
            breaks += [f"{module}.{name}" for name in names if name not in public]
        elif module.split(".")[0] in DASK and not dask_allowed:
            breaks.append(module)
    return sorted(set(breaks))


@pytest.mark.parametrize("path", CORE_MODULES, ids=lambda path: path.name)
def test_the_core_imports_nothing_of_the_adapters_nor_qt_qgis_or_dask(path):
    assert core_breaks(path.read_text(encoding="utf-8"), package_of(path)) == []


@pytest.mark.parametrize("path", ADAPTERS, ids=lambda path: str(path.relative_to(ROOT)))
def test_the_adapters_import_the_core_through_its_public_face(path):
    assert adapter_breaks(path.read_text(encoding="utf-8"), package_of(path), path == CLUSTER_RUNNER) == []


def test_the_walk_sees_each_kind_of_break():
    assert core_breaks("def f():\n    from ..dependencies import install_hint\n", CORE) == [
        "relief_shading_plugin.dependencies"]
    assert core_breaks("from qgis.PyQt.QtCore import QTimer\nimport dask.array\nfrom . import tone\n", CORE) == [
        "dask.array", "qgis.PyQt.QtCore"]
    adapter = ("from .core.raster_io import scan_area\nfrom .core import raster_io, shade_dem, _open\n"
               "import relief_shading_plugin.core.tone\nimport distributed\n")
    assert adapter_breaks(adapter, "relief_shading_plugin") == [
        "distributed", "relief_shading_plugin.core._open", "relief_shading_plugin.core.raster_io",
        "relief_shading_plugin.core.tone"]
