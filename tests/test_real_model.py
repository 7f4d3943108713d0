"""The shipped network on every real DEM: large tiles against the paper's tiling, the light's azimuth."""
import glob
import os
import subprocess

import numpy as np
import pytest

from rasters import DEMS, read
from relief_shading_plugin.core.model import shipped_models
from relief_shading_plugin.core.tiling import SAMPLING_MARGIN
from shading import shade_dem_and_read

NETWORK = shipped_models().get("neural_swisstopo_smr100")
DEM_FILES = sorted(glob.glob(os.path.join(DEMS, "*.tif")))
pytestmark = pytest.mark.skipif(NETWORK is None or not DEM_FILES, reason="needs the trained model and shared data")


def seam_ratio(shading, tile_size, blend=20):
    """Mean step between neighbouring columns inside the paper tiles' blending zones over the mean
    step elsewhere: a seam makes the steps across it larger."""
    step = tile_size - 100 - blend   # output tile minus blend, border 50
    steps = np.abs(np.diff(shading, axis=1)).mean(axis=0)
    lattice = np.arange(steps.size) + blend + SAMPLING_MARGIN
    in_zone = (lattice % step) < blend
    return steps[in_zone].mean() / steps[~in_zone].mean()


@pytest.mark.parametrize("dem", DEM_FILES, ids=[os.path.basename(f)[:-4] for f in DEM_FILES])
def test_large_tiles_agree_with_the_paper_tiling(dem, tmp_path):
    paper = shade_dem_and_read(dem, NETWORK, tmp_path, "paper", tile_size=256, precision="float").levels
    large = shade_dem_and_read(dem, NETWORK, tmp_path, "large", precision="float").levels
    valid = paper > 0
    # grey levels; the shipped network (2026-12-16, replicate padding), measured: 0.0 (Maunga Whau, one tile)
    # - 2.01 (St Helens; San Gabriel 1.68: steep mountains, whose broad forms see more context in a large tile
    # than in the paper's 50-cell border), the rest under 0.9
    assert np.abs(paper - large)[valid].mean() <= 2.1
    if paper.shape[1] > 400:
        assert seam_ratio(paper, 256) < 1.1 and seam_ratio(large, 256) < 1.1


def test_network_lights_from_the_azimuth(tmp_path):
    dem = os.path.join(DEMS, "san_gabriel_mountains_30m.tif")
    neural = shade_dem_and_read(dem, NETWORK, tmp_path, "neural", azimuth=135).levels.ravel()
    correlation = {}
    for azimuth in (135, 315):
        subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", "-az", str(azimuth), dem,
                        str(tmp_path / "h.tif")], check=True)
        correlation[azimuth] = np.corrcoef(neural, read(tmp_path / "h.tif")[0].ravel())[0, 1]
    assert correlation[135] > 0.6 and correlation[315] < -0.3, correlation


def test_the_25_m_network_is_a_second_model_for_smaller_scales(tmp_path):
    """Trained on the same relief at 25 m cells; the Toolbox lists it by name, the log names its cells."""
    from relief_shading_plugin.core import load_model
    model = shipped_models().get("neural_swisstopo_smr100_25m")
    assert model is not None and load_model(model).info.cell_size_m == 25
    dem = os.path.join(DEMS, "mount_st_helens_volcano_30m.tif")
    shading, _, _, log = shade_dem_and_read(dem, model, tmp_path)
    assert shading.max() > shading.min() + 100 and any("on 25 m cells" in line for line in log.infos)
