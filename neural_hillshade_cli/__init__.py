"""`neural-hillshade DEM OUTPUT`: Neural Hillshade from the shell, without QGIS.

A thin adapter over the same core as the QGIS layer: main.py reads the options and runs the core in
this process or, with --workers or --scheduler, on a Dask cluster (cluster.py, the only module of
the project that imports dask); cog.py writes the one output, a Cloud-Optimized GeoTIFF.
"""
