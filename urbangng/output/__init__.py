"""The output toolkit: GeoPackage and GeoJSON writing, QGIS styles, maps, the palette and the labels.

It takes plain GeoDataFrames, arrays and duck-typed results and imports no stage
of the pipeline, so every stage's result can reach it (``to_file``, ``plot``,
``explore``) without a reverse import.
"""
