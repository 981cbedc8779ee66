"""Tolerances and limits, in one place.

Relative tolerances are multiplied by the scale of the object they apply to
(e.g. the bounding-box diagonal of a domain, or the largest vertex norm of a
metric), so results do not depend on the unit of length. The four of the diagram's
construction and of the input checks, from the coarsest (the names say what they measure and relative to
what):

============================= ====== ================================ ========================================
name                          value  relative to                      what it measures
============================= ====== ================================ ========================================
``SITE_GAP_REL_DIAGONAL``     1e-8   the domain's bounding-box        closest approach of two sites, or of a
                                     diagonal                         site and the boundary (``voronoi``)
``DEGENERATE_REL_SIZE``       1e-10  the input mesh's size (squared   zero area or volume of a metric's or a
                                     for areas, cubed for volumes)    domain's faces, a metric origin on a face
``VERTEX_MERGE_REL_DIAGONAL`` 1e-10  the domain's bounding-box        computed vertices closer are one vertex
                                     diagonal                         (the diagram's resolution)
``CLIP_BAND_REL_DIAGONAL``    1e-11  the domain's bounding-box        distance from a cutting plane within
                                     diagonal                         which a point counts as on it
============================= ====== ================================ ========================================
"""

SITE_GAP_REL_DIAGONAL = 1e-8
"""Smallest distance (x the domain's bounding-box diagonal) between two sites, and between a site and the
domain's boundary, that ``voronoi`` accepts; ``snap_sites`` keeps its grid points this far apart."""

DEGENERATE_REL_SIZE = 1e-10
"""Relative size below which a feature of an input mesh (metric or domain) is degenerate: a face of no
area (x the mesh's size squared), a domain of no volume (cubed), a metric origin on a face (x its largest
vertex norm), a crossing outside a triangle by a barycentric margin (bare)."""

SOLID_ANGLE_TOLERANCE = 1e-8
"""Absolute tolerance (steradians) on the total solid angle 4*pi of a metric."""

PLANE_TOLERANCE = 1e-9
"""Two triangles of a domain lie in the same plane when their unit normals, and
their plane offsets divided by the domain size, differ by less than this."""

COPLANAR_TOLERANCE = 1e-6
"""Relative distance (x a domain's size) within which neighbouring domain triangles are one flat face and
are made exactly flat (``geometry.coplanar``): above float32 rounding (6e-8 of a coordinate), below any
feature a part needs."""

MAX_METRIC_VERTICES = 10_000
"""Largest accepted number of metric vertices; metrics are meant to be small."""

MAX_COORDINATE = 1e50
"""Largest accepted magnitude of a domain or metric coordinate (length units): products of up to a few
lengths (areas, volumes, the convex hull's determinants) must stay far below the float range (1e308);
the hull of a box 1e80 across already fails."""

MIN_EXTENT = 1e-50
"""Smallest accepted size (largest bounding-box side, length units) of a domain or metric: products of up to a
few lengths must stay far above the smallest floats (1e-308), where areas and volumes would underflow to zero
(a box 1e-300 across has no volume)."""

MAX_DOMAIN_TRIANGLES = 1_000_000
"""Largest accepted number of domain triangles."""

SITES_PER_GRID_CELL = 2.0
"""Average sites per cell of the grid that finds each piece's neighbours (shell by shell)."""

CAP_GRID_REFINEMENT = 3
"""How many times per axis the boxes that bound the cells (``diagram._bounds``) split a site-grid cell."""
MAX_CAP_BOXES = 20_000
"""Most boxes looked at to bound one cell; beyond (a site far from all others) its cones start uncapped."""
MAX_PIECES_PER_CELL = 200_000
"""Bound on the convex pieces one cell may be cut into: a safeguard against runaway input, never a hang."""

MAX_TIE_SPLITS = 4
"""How often a face bordering exactly tied sites may be split along their cone separators while labelling."""

CLIP_BAND_REL_DIAGONAL = 1e-11
"""Half-width (x the domain's bounding-box diagonal) of the band around a cutting plane within which the
construction counts a vertex as on the plane; far above rounding (~1e-15), well below any feature a
metamaterial needs."""

VERTEX_MERGE_REL_DIAGONAL = 1e-10
"""Distance (x the domain's bounding-box diagonal) below which the construction merges computed vertices
into one: features of the diagram smaller than this are collapsed."""
