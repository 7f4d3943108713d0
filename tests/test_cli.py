"""The command `neural-hillshade` in one process: a COG with the core's pixels, options, messages, exit status."""
import os
import pty
import signal
import subprocess

import pytest
from osgeo import gdal

from command_line import COMMAND, assert_same_shading, bad, cli, cli_meanwhile
from odd_inputs import MID_RUN, ODD_INPUTS, odd_input, sentence
from rasters import crop_dem, end_of_tiles, read, tiled_copy
from relief_shading_plugin.core import ShadeOptions, shade_dem
from shading import LAMBERT

gdal.UseExceptions()


def test_help_speaks_of_the_map():
    done = cli("--help")
    assert done.returncode == 0 and done.stderr == ""
    for words in ("Cloud-Optimized GeoTIFF", "Multiply", "--azimuth", "--k-min", "--cell-size", "--workers",
                  "--scheduler", "--block-size", "exit status"):
        assert words in done.stdout


@pytest.mark.parametrize("options", [[], ["--azimuth", "100", "--cell-size", "45", "--k-max", "0.6", "--blend", "10"],
                                     ["--tile-size", "256", "--z-min", "0", "--z-max", "3000", "--k-min", "0.1",
                                      "--k-max", "0.5"]], ids=["defaults", "turned-resampled", "paper-tiles"])
def test_the_cog_holds_the_cores_shading(piece, out_dir, tmp_path, options):
    reference = tmp_path / "core.tif"
    values = dict(zip(options[::2], options[1::2]))
    numbers = {name.lstrip("-").replace("-", "_"): (int if name in ("--blend", "--tile-size") else float)(value)
               for name, value in values.items()}
    shade_dem(piece, str(reference), LAMBERT, ShadeOptions(**numbers))
    done = cli("--model-file", LAMBERT, *options, piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert done.stderr == "" and "Writing the Cloud-Optimized GeoTIFF" in done.stdout
    assert_same_shading(out_dir / "out.tif", reference)


def test_the_shipped_network_by_name(piece, out_dir, tmp_path):
    reference = tmp_path / "core.tif"
    shade_dem(piece, str(reference), "models/neural_swisstopo_smr100.onnx")
    done = cli("--model", "neural_swisstopo_smr100", piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert "Model: neural_swisstopo_smr100" in done.stdout and "chosen from the terrain" in done.stdout
    assert_same_shading(out_dir / "out.tif", reference)


def test_the_same_pixels_as_processing_run(piece, out_dir, tmp_path, qgis_processing):
    import processing
    from qgis.core import QgsApplication

    from relief_shading_plugin.provider import NeuralHillshadeProvider
    registry, provider = QgsApplication.processingRegistry(), NeuralHillshadeProvider()
    assert registry.addProvider(provider)
    try:
        reference = str(tmp_path / "qgis.tif")
        processing.run("neuralhillshade:shade", {"INPUT": piece, "AZIMUTH": 135, "CELL_SIZE": 40, "OUTPUT": reference})
    finally:
        registry.removeProvider(provider)
    done = cli("--azimuth", "135", "--cell-size", "40", piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert_same_shading(out_dir / "out.tif", reference)


def test_progress_lines_without_a_terminal_and_a_bar_on_one(piece, out_dir):
    done = cli("--model-file", LAMBERT, "--tile-size", "256", piece, out_dir / "out.tif")
    assert "100%" in done.stdout.splitlines() and "\r" not in done.stdout
    main, terminal = pty.openpty()
    process = subprocess.Popen([COMMAND, "--model-file", LAMBERT, "--tile-size", "256", piece, out_dir / "out.tif"],
                               stdout=terminal, stderr=subprocess.PIPE)
    os.close(terminal)
    shown = b""
    while True:
        try:
            chunk = os.read(main, 4096)
        except OSError:   # the command closed its end
            break
        if not chunk:
            break
        shown += chunk
    os.close(main)
    assert process.wait(timeout=120) == 0
    assert b"\r[" in shown and b"] 100%" in shown


@pytest.mark.parametrize("options, message", [
    (["--azimuth", "west"], "argument --azimuth: 'west' is not a number"),
    (["--azimuth", "400"], "argument --azimuth: 400 is out of range: give from 0 to 360"),
    (["--k-min", "1.5"], "argument --k-min: 1.5 is out of range"),
    (["--k-min", "0.9", "--k-max", "0.1"], "--k-min (0.9) must be smaller than --k-max (0.1)"),
    (["--z-min", "100"], "Give both --z-min and --z-max"),
    (["--cell-size", "-30"], "--cell-size must be a positive number"),
    (["--cell-size", "1"], "--cell-size 1 m is more than 4 times finer than the DEM's cells"),
    (["--tile-size", "500"], "The tile size 500 must be a multiple of 32"),
    (["--band", "2"], "band 2 does not exist"),
    (["--band", "0"], "argument --band: 0 is out of range: give at least 1"),
    (["--workers", "0"], "argument --workers: 0 is out of range"),
    (["--workers", "two"], "argument --workers: 'two' is not a whole number"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not allowed with argument"),
    (["--scheduler", "nowhere"], "'nowhere' is not a scheduler address"),
    (["--block-size", "4096"], "--block-size splits the work over a cluster"),
    (["--precision", "fp16"], "argument --precision: invalid choice: 'fp16'"),
    (["--model", "nonesuch"], "argument --model: invalid choice: 'nonesuch'"),
    (["--model-file", "absent.onnx"], "does not exist"),
], ids=lambda value: "_".join(value) if isinstance(value, list) else None)
def test_bad_option_values(piece, out_dir, options, message):
    bad([*options, piece, out_dir / "out.tif"], message, out_dir)


def test_a_missing_dem(out_dir):
    bad(["/nowhere/dem.tif", out_dir / "out.tif"], "The input /nowhere/dem.tif cannot be read as a raster", out_dir)


def test_an_output_that_cannot_be_written(piece, out_dir):
    bad([piece, out_dir / "missing" / "out.tif"], "does not exist or is not writable", out_dir)
    (out_dir / "file").write_text("")
    bad([piece, out_dir / "file" / "out.tif"], "does not exist or is not writable", out_dir)
    os.remove(out_dir / "file")
    bad([piece, out_dir / "out.png"], "must end in .tif", out_dir)
    (out_dir / "folder.tif").mkdir()
    bad([piece, out_dir / "folder.tif"], "is a folder", out_dir)
    os.rmdir(out_dir / "folder.tif")


@pytest.mark.parametrize("spelling", ["same path", "relative", "symlink"])
def test_the_output_is_never_the_dem(piece, tmp_path, spelling):
    dem = tmp_path / "dem.tif"
    dem.write_bytes(open(piece, "rb").read())
    before = dem.read_bytes()
    (tmp_path / "link.tif").symlink_to(dem)
    output = {"same path": dem, "relative": "dem.tif", "symlink": tmp_path / "link.tif"}[spelling]
    bad([dem, output], "is the input DEM", tmp_path, cwd=tmp_path)
    assert dem.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["dem.tif", "link.tif"]


def test_the_output_is_never_the_model(piece, tmp_path, models):
    model = tmp_path / "model.tif"
    model.write_bytes(open(models["lambert"], "rb").read())
    before = model.read_bytes()
    bad(["--model-file", model, piece, model], "is the model file", tmp_path)
    assert model.read_bytes() == before and os.listdir(tmp_path) == ["model.tif"]


def one_sentence(done, sentence, out_dir):
    """Exit status 2, the one line "neural-hillshade: error: <sentence>" on stderr, no output."""
    assert done.returncode == 2 and done.stderr == f"neural-hillshade: error: {sentence}\n", done.stderr
    assert not (out_dir / "out.tif").exists()


def shell_name(field):
    return "--" + field.replace("_", "-")


@pytest.mark.parametrize("case", ODD_INPUTS)
def test_odd_input_gets_one_sentence(case, tmp_path, out_dir):
    source, options = odd_input(case, tmp_path)
    flags = [text for field, value in options.items() for text in (shell_name(field), value)]
    done = cli("--model-file", LAMBERT, *flags, source, out_dir / "out.tif")
    one_sentence(done, sentence(case, source, shell_name), out_dir)


def test_a_dem_that_goes_away_during_the_run_gets_one_sentence(piece, tmp_path, out_dir):
    """Planned on the whole DEM, then cut short: the shading's reads fail."""
    source = tiled_copy(piece, tmp_path / "dem.tif")
    done = cli_meanwhile("Shading ", f"os.truncate({source!r}, {end_of_tiles(source)})",
                         "--model-file", LAMBERT, source, out_dir / "out.tif")
    one_sentence(done, MID_RUN.format(dem=source), out_dir)


def test_a_vrt_that_loses_a_file_names_it(piece, tmp_path, out_dir):
    """A DEM whose second half is missing (a VRT of two files, one deleted): GDAL fails while reading."""
    halves = [crop_dem(piece, tmp_path / f"{side}.tif", col, 0, 350, 400) for side, col in (("west", 0), ("east", 350))]
    gdal.BuildVRT(str(tmp_path / "dem.vrt"), halves)
    os.remove(halves[1])
    done = cli("--model-file", LAMBERT, tmp_path / "dem.vrt", out_dir / "out.tif")
    one_sentence(done, f"The DEM {tmp_path / 'dem.vrt'} cannot be read from row 0, column 256 on in its file "
                       f"{halves[1]}: the file is damaged or incomplete, or its disk went away during the run; copy "
                       "it again whole (or reconnect its disk) and shade again.", out_dir)


def test_any_other_failure_is_one_line_and_exit_status_1(piece, out_dir):
    """A fault of the command itself (its COG writer gone), not of the input: one line, exit status 1."""
    done = cli_meanwhile("Shading ", "main.write_here = None", "--model-file", LAMBERT, piece, out_dir / "out.tif")
    assert done.returncode == 1, done.stderr
    assert done.stderr == "neural-hillshade: failed: the first argument must be callable\n"
    assert not (out_dir / "out.tif").exists()


@pytest.mark.parametrize("sign", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_run_leaves_nothing(piece, out_dir, sign):
    process = subprocess.Popen([COMMAND, "--tile-size", "256", "--cell-size", "10", piece, out_dir / "out.tif"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    next(line for line in process.stdout if line.startswith("Shading"))
    process.send_signal(sign)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and stderr.strip() == "neural-hillshade: cancelled: no output was written"
    assert not (out_dir / "out.tif").exists()


def test_ctrl_c_stops_writing_the_cog(piece, tmp_path):
    """Ctrl-C while the COG's tiles are copied stops the copy: no OUTPUT, and the partial file stays in the
    run's folder, which the command removes."""
    from neural_hillshade_cli.cog import write_here
    shading, output = tmp_path / "shading.tif", tmp_path / "out.tif"
    shade_dem(piece, str(shading), LAMBERT)
    with pytest.raises(KeyboardInterrupt):
        write_here(str(shading), str(output), str(tmp_path), lambda fraction: os.kill(os.getpid(), signal.SIGINT))
    assert not output.exists() and (tmp_path / "cog.tif").exists()


def test_an_existing_output_is_replaced_whole(piece, out_dir):
    (out_dir / "out.tif").write_text("an older shading")
    assert cli("--model-file", LAMBERT, piece, out_dir / "out.tif").returncode == 0
    assert read(out_dir / "out.tif")[0].shape == (400, 700)
