"""Height field to what a mint, a CNC router or a slicer takes: watertight solids in mm, dies, height maps.

``relief_solid(heights, mask, cfg)`` builds the solid (rectangle, ellipse or coin, optionally the
mirrored incuse die); ``simplified(solid, max_error_mm)`` simplifies its top within a proven bound
(an RTIN, :mod:`.rtin`: the default, a fraction of a second), ``decimate(solid, ...)`` reaches a
triangle budget by quadric decimation (seconds); ``export_relief(heights, mask, path, cfg)`` does
what ``cfg`` asks, measures the deviation on the full grid, and writes it as STL, OBJ, PLY, GLB, 3MF,
or a 16-bit PNG / float TIFF height map in mm (always at full resolution), and returns its stats.
trimesh is imported only for the formats it writes and for the quadric path.
"""

from .decimate import decimate, deviation, rasterize_top
from .formats import export_relief, export_solid, ordered_top, read_binary_stl, write_heightmap, write_mesh
from .mesh import Lattice, ReliefSolid, relief_solid, simplified, solid_checks

__all__ = ["relief_solid", "simplified", "export_relief", "export_solid", "ordered_top", "decimate", "deviation", "rasterize_top",
           "write_mesh", "read_binary_stl", "write_heightmap", "solid_checks", "Lattice", "ReliefSolid"]
