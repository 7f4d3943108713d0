"""dist/plugins.xml, the QGIS plugin repository that `make package` writes beside the zip."""
import configparser
import os
import urllib.parse
import urllib.request
import zipfile
from xml.etree import ElementTree

from plugins_xml import plugins_xml
from qgis_run import ROOT

DIST = os.path.join(ROOT, "dist")


def metadata():
    parser = configparser.ConfigParser(interpolation=None)
    parser.read(os.path.join(ROOT, "metadata.txt"), encoding="utf-8")
    return parser["general"]


def test_plugins_xml_lists_the_zip_at_the_version_of_metadata_txt():
    path = os.path.join(DIST, "plugins.xml")
    assert os.path.exists(path), "make package writes it (make test runs it first)"
    plugins = ElementTree.parse(path).getroot()
    assert plugins.tag == "plugins" and len(plugins) == 1
    plugin, general = plugins.find("pyqgis_plugin"), metadata()
    assert plugin.get("name") == general["name"] == "Neural Hillshade"
    assert plugin.get("version") == plugin.findtext("version") == general["version"]
    assert plugin.findtext("qgis_minimum_version") == general["qgisMinimumVersion"]
    assert plugin.findtext("qgis_maximum_version") == general["qgisMaximumVersion"]
    assert plugin.findtext("changelog").startswith(general["version"])
    # QGIS's installer takes the plugin's name from file_name and downloads download_url
    assert plugin.findtext("file_name") == "neural_hillshade.zip"
    url = urllib.parse.urlparse(plugin.findtext("download_url"))
    zip_path = urllib.request.url2pathname(url.path)
    assert url.scheme == "file" and os.path.samefile(zip_path, os.path.join(DIST, "neural_hillshade.zip"))
    with zipfile.ZipFile(zip_path) as archive:   # the zip is the one listed: its metadata.txt is this one
        assert archive.read("neural_hillshade/metadata.txt").decode("utf-8") == \
            open(os.path.join(ROOT, "metadata.txt"), encoding="utf-8").read()


def test_plugins_xml_points_to_where_the_zip_is_served(tmp_path):
    zip_path = tmp_path / "neural_hillshade.zip"
    with zipfile.ZipFile(zip_path, "w") as archive:
        archive.write(os.path.join(ROOT, "metadata.txt"), "neural_hillshade/metadata.txt")
    plugin = ElementTree.fromstring(plugins_xml(str(zip_path), "https://example.org/qgis/")).find("pyqgis_plugin")
    assert plugin.findtext("download_url") == "https://example.org/qgis/neural_hillshade.zip"
    assert plugin.findtext("version") == metadata()["version"]
