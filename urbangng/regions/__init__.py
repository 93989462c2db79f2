"""A region simplified where it lies: every tile read, meshed, trained and reconstructed on the Dask workers.

:func:`urbangng.simplify` with ``tiles`` trains on the workers, but the
calling process reads the layer, meshes it, plans the tiles over every point
and rebuilds the mesh: it holds the whole region. :func:`simplify_region`
takes a GeoParquet region (``urbangng convert``, :mod:`urbangng.loaders.conversion`)
and keeps in this process only the plan (arrays over a fixed grid of cells,
the same size for any region) and the ``M`` nodes. The seam rule is
:mod:`urbangng.gng.tiling`'s, with these differences, each because no point
is read here:

1. **Cells.** The grid is the conversion's: ``1024 x 1024`` cells over the
   file's extent (the footer's), ordered by the classic Hilbert curve, the
   order of the file's row groups, so that a tile's window reads few of them.
2. **The plan from the workers' counts.** Each worker reads only the bbox
   column (and the weight column) of a run of row groups and returns the
   weight in each cell of its features' box centres. Here those sums are
   added, in a fixed order; the occupied area (on blocks of 4 x 4 cells), the
   node spacing, the halo, the cuts of the tiles along the curve and each
   tile's share of the nodes come from them. The node mass of rule 3 is
   counted on blocks of cells about :data:`~urbangng.gng.tiling.MASS_CELL`
   node spacings wide (the plan's grid, not the points' own cells).
3. **A tile on its worker.** The worker reads the features whose boxes meet
   the window of its tile's cells and halo (:func:`urbangng.read_region`),
   keeps those whose centroid lies in one of those cells, and meshes them
   (:func:`urbangng.mesh_from`). Its points stay on the worker: the training,
   the seam polish, the error and the reconstruction run where they are.
4. **A stitched mesh.** Each tile keeps the triangles of its mesh whose
   centroid lies in its own cells. A triangle near the centre of a tile and its
   halo, at least :data:`~urbangng.gng.tiling.HALO_SPACINGS` node
   spacings from the halo's edge, is a triangle of the whole region's
   Delaunay mesh, and every triangle has its centroid in one tile: the seams
   have no overlap and no gap, and the tiles' triangles are the mesh
   ``mesh_from`` makes of the whole layer (tested). Each tile checks this of
   its share (every kept triangle's circumcircle, and every corner's circle
   of the clip's local spacing, inside the cells it read) and counts the
   triangles it cannot show (``per_tile[t]["unshown_triangles"]``: a sliver's
   circle can reach past the halo, and it is still the whole layer's
   unless a point lies in the circle beyond).
5. **The reconstruction, per tile.** Each tile maps its triangles to node
   triples, votes on their folds, lists its adjacent nodes and sums its own
   vertices' weights per node (:func:`urbangng.reconstruction.triangle_votes`,
   :func:`~urbangng.reconstruction.node_pairs`). Here the pieces are added in
   tile order and the paper's step 4 joins the isolated nodes
   (:func:`~urbangng.reconstruction.paper_mesh`): the same simplified mesh as
   :func:`urbangng.reconstruction.reconstruct` over the whole mesh.

Same seed, same nodes and triangles, bit for bit, on any number of workers
or in this process (``workers=0``). One tile is :func:`urbangng.simplify` of
the whole layer, exactly. Only points from centroids (``points="centroid"``)
and the paper's reconstruction are offered on a region.
"""

from __future__ import annotations

from urbangng.regions.plan import MAX_POINTS_PER_TILE, NODES_PER_TILE, PLAN_LEVEL, RegionPlan, auto_tiles, plan_region
from urbangng.regions.run import RegionSimplification, simplify_region
from urbangng.regions.tiles import RegionTile, load_tile

__all__ = ["MAX_POINTS_PER_TILE", "NODES_PER_TILE", "PLAN_LEVEL", "RegionPlan", "RegionSimplification", "RegionTile",
           "auto_tiles", "load_tile", "plan_region", "simplify_region"]
