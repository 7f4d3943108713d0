"""`make package`: a QGIS plugin repository, plugins.xml, beside the plugin's zip.

    python scripts/plugins_xml.py dist/neural_hillshade.zip [--base-url URL]

In QGIS, Plugins > Manage and Install Plugins > Settings > Add... with the URL of that plugins.xml
(file:///.../dist/plugins.xml, or where both files are served) lists the plugin for installing and
updating. Every field comes from the metadata.txt inside the zip, as plugins.qgis.org serves it;
download_url is BASE_URL followed by the zip's name, BASE_URL being by default the file:// URL of the
folder that holds the zip.
"""
import argparse
import configparser
import os
import pathlib
import zipfile
from xml.etree import ElementTree

# plugins.xml element: the metadata.txt key it repeats
FIELDS = {"description": "description", "about": "about", "version": "version",
          "qgis_minimum_version": "qgisMinimumVersion", "qgis_maximum_version": "qgisMaximumVersion",
          "author_name": "author", "homepage": "homepage", "tracker": "tracker", "repository": "repository",
          "tags": "tags", "category": "category", "changelog": "changelog", "experimental": "experimental",
          "deprecated": "deprecated", "server": "server", "plugin_dependencies": "plugin_dependencies"}


def packaged_metadata(zip_path):
    """The plugin's folder in the zip and the [general] section of its metadata.txt."""
    with zipfile.ZipFile(zip_path) as archive:
        folder = archive.namelist()[0].split("/")[0]
        parser = configparser.ConfigParser(interpolation=None)
        parser.read_string(archive.read(f"{folder}/metadata.txt").decode("utf-8"))
    return folder, parser["general"]


def plugins_xml(zip_path, base_url=None):
    """The text of plugins.xml listing the zip."""
    folder, metadata = packaged_metadata(zip_path)
    file_name = os.path.basename(zip_path)
    if file_name != folder + ".zip":   # QGIS installs the plugin under the zip's name
        raise SystemExit(f"{zip_path} holds the plugin {folder}: name it {folder}.zip")
    if base_url is None:
        base_url = pathlib.Path(zip_path).resolve().parent.as_uri() + "/"
    plugins = ElementTree.Element("plugins")
    plugin = ElementTree.SubElement(plugins, "pyqgis_plugin", name=metadata["name"], version=metadata["version"])
    for element, key in FIELDS.items():
        if key in metadata:
            ElementTree.SubElement(plugin, element).text = metadata[key]
    ElementTree.SubElement(plugin, "file_name").text = file_name
    ElementTree.SubElement(plugin, "download_url").text = base_url.rstrip("/") + "/" + file_name
    ElementTree.indent(plugins)
    return ElementTree.tostring(plugins, encoding="unicode", xml_declaration=True) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("zip", help="the plugin's zip; plugins.xml is written beside it")
    parser.add_argument("--base-url", help="where the zip will be served (default: its folder, as file://)")
    arguments = parser.parse_args()
    path = os.path.join(os.path.dirname(arguments.zip), "plugins.xml")
    with open(path, "w", encoding="utf-8") as xml:
        xml.write(plugins_xml(arguments.zip, arguments.base_url))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
