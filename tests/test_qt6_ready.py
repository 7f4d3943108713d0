"""Ready for QGIS 4 (Qt 6), as metadata.txt claims with supportsQt6=True: Qt only through qgis.PyQt and
every enum value fully scoped (PyQt6 drops the short forms: Qt.WindowModal must be written
Qt.WindowModality.WindowModal). QGIS's own checker, scripts/pyqt5_to_pyqt6/pyqt5_to_pyqt6.py in QGIS's
repository, run over relief_shading_plugin/ finds nothing either (README); this test needs no PyQt6."""
import ast
import configparser
import enum
import glob
import importlib
import os

import pytest

from rasters import ROOT

PLUGIN = os.path.join(ROOT, "relief_shading_plugin")
SOURCES = sorted(glob.glob(os.path.join(PLUGIN, "**", "*.py"), recursive=True))


def _is_enum_value(value):
    """A Python enum member (QGIS 3.40's scoped enums, PyQt6) or a sip enum's (PyQt5)."""
    return isinstance(value, enum.Enum) or type(type(value)).__name__ == "enumtype"


def unscoped_enums(source):
    """`Class.Value` where Value is an enum member reached through the class, not through its enum."""
    tree = ast.parse(source)
    imported = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("qgis"):
            module = importlib.import_module(node.module)
            imported.update({alias.asname or alias.name: getattr(module, alias.name) for alias in node.names})
    inner = {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
    return [f"{node.value.id}.{node.attr} (line {node.lineno})" for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and id(node) not in inner and isinstance(node.value, ast.Name)
            and node.value.id in imported and _is_enum_value(getattr(imported[node.value.id], node.attr, None))]


def qt_imported_directly(source):
    return [f"line {node.lineno}" for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.Import, ast.ImportFrom)) and any(
                name.split(".")[0] in ("PyQt5", "PyQt6", "sip") for name in
                ([node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]))]


def test_the_metadata_claims_qt6():
    metadata = configparser.ConfigParser()
    metadata.read(os.path.join(ROOT, "metadata.txt"))
    assert metadata["general"]["supportsQt6"] == "True"


@pytest.mark.parametrize("path", SOURCES, ids=lambda path: os.path.relpath(path, PLUGIN))
def test_qt_through_qgis_pyqt_and_every_enum_fully_scoped(path):
    source = open(path, encoding="utf-8").read()
    assert qt_imported_directly(source) == []
    assert unscoped_enums(source) == []


def test_the_scan_finds_the_short_forms():
    """What the scan is for: the forms that Qt 6 no longer accepts are found."""
    assert unscoped_enums("from qgis.PyQt.QtCore import Qt\nQt.WindowModal\nQt.WindowModality.WindowModal\n") == \
        ["Qt.WindowModal (line 2)"]
    assert unscoped_enums("from qgis.core import QgsProcessing\nQgsProcessing.TypeVectorPolygon\n") == \
        ["QgsProcessing.TypeVectorPolygon (line 2)"]
    assert qt_imported_directly("from PyQt5.QtCore import Qt\nimport qgis.PyQt\n") == ["line 1"]
