"""The job kinds: ``function(params, inputs, context) -> {"files": {...}, "summary": {...}}``.

``params`` are JSON values (specs in :mod:`starvoronoi.specs`), ``inputs`` map names to ``.npz`` files the client
wrote, ``context`` is a :class:`~.context.JobContext`. Files in the result are ``.npz`` archives whose
arrays are listed in each function's docstring; the summary holds JSON scalars for the user.

``starvoronoi.design`` and ``starvoronoi.grading`` are imported by the jobs that use them: they pull in
matplotlib, which would add a second to every job's start.
"""

import numpy as np

from starvoronoi.geometry.domain import Domain
from starvoronoi.geometry.orientation import orient_pieces, outward_hull
from starvoronoi.io import read_mesh, write_mesh
from scipy.spatial import cKDTree

from starvoronoi.mechanics import FrameHomogenization, HybridHomogenization, Homogenization, sphere_directions
from starvoronoi.mechanics.frame import strut_radii
from starvoronoi.mechanics.hybrid import strut_vertices, struts_on_shell
from starvoronoi.periodic.tiling import tiling
from starvoronoi.solid import block_solid
from starvoronoi.solid.struts import cell_solid, follow_struts, nearest_struts
from starvoronoi.specs.cell import CellSpec
from starvoronoi.specs import MetricSpec, built_metrics, flag, material_from_spec, number, shell_from_spec, take, vector
from starvoronoi.specs.grading import FieldSpec, LayoutSpec

from .context import JobCancelled


def _tiles(params):
    return number(params, "tiles", 1, "params", positive=True, integer=True)


def _cell_mesh(context, cell, shell, k):
    """``(files, summary)`` of a cell's tiled shell: the ``mesh`` file of :func:`unit_cell` and its figures."""
    vertices, triangles, sources, shifts, labels, cells = tiling(shell, k)
    quality = shell.quality()
    mesh = context.save("mesh", vertices=vertices, triangles=triangles, labels=labels, cells=cells,
                        sources=sources, shifts=shifts, sites=cell.sites)
    return {"mesh": mesh}, {
        "sites": len(cell.sites), "size": cell.size, "tiles": k,
        "vertices": len(vertices), "triangles": len(triangles),
        "cell_vertices": len(shell.vertices), "cell_triangles": len(shell.triangles),
        "area": shell.area, "connectivity": shell.connectivity["message"],
        "spanning": shell.connectivity["spanning"], "min_angle": quality["min_angle"],
        "slivers": quality["slivers"]}


STRUCTURES = ("shell", "struts", "hybrid")
"""What a cell or infill is shown as: its walls (the shell), its Voronoi edges as struts of a radius, or both
(a hybrid: the shell with struts on its edges, unit cells only)."""


def _structure(params):
    """``(structure, strut radius in m or None)`` of ``params`` (keys ``structure``, ``strut_radius``)."""
    structure = params.get("structure", "shell")
    if structure not in STRUCTURES:
        raise ValueError(f"params.structure must be one of {STRUCTURES}, got {structure!r}")
    if structure == "shell":
        return structure, None
    if params.get("strut_radius") is None:
        raise ValueError(f"params.strut_radius (m) is required with structure {structure!r}: the struts' radius")
    return structure, number(params, "strut_radius", None, "params", positive=True)


def _strut_network(cell_spec):
    """``(cell, network)`` of a cell spec: its strut network with the spec's interface exclusion and merging."""
    spec = CellSpec.from_dict(cell_spec)
    cell = spec.cell()
    return cell, cell.strut_network(exclude_self=spec.mesh.exclude_self, merge_tolerance=spec.mesh.merge_tolerance)


def _hybrid_structure(cell_spec):
    """``(cell, shell, frame, dropped)`` of a hybrid cell spec: its unrefined shell and the ``PeriodicFrame`` of
    the Voronoi edges with both ends on it (:func:`~starvoronoi.mechanics.hybrid.struts_on_shell`; ``dropped``
    struts are not on the shell), both with the spec's interface exclusion and merging."""
    spec = CellSpec.from_dict(cell_spec)
    if spec.mesh.target_edge_length:
        # as in hybrid designs: the struts join Voronoi vertices, refinement vertices along them would be loose
        raise ValueError("params.cell.mesh.target_edge_length: a hybrid's shell is not refined (its struts join "
                         "the Voronoi vertices), leave it out or turn Refine off")
    cell, shell = spec.shell()
    network = cell.strut_network(exclude_self=spec.mesh.exclude_self, merge_tolerance=spec.mesh.merge_tolerance)
    frame, keep = struts_on_shell(shell, network)
    return cell, shell, frame, int(np.sum(~keep))


def _frame_positions(shell, frame):
    """``(vertex, shift)`` of every node of ``frame``: ``node = shell vertex + size * shift``, so a deformed
    node is ``x[vertex] + size * shift @ F.T`` for the shell's deformed vertices ``x``."""
    vertex, shift = strut_vertices(shell, frame)
    free_index = np.cumsum(frame.periodic_source == np.arange(len(frame.nodes))) - 1
    source = free_index[frame.periodic_source]
    return vertex[source], shift[source] + frame.periodic_shift


def _block_struts(frame, k, vertices):
    """``(ends (s, 2), offsets (s, 3))``: the struts of ``frame`` in the cells of the ``k x k x k`` block and
    its neighbours (the strut solid's rods reach in from them) that are the nearest to one of the solid's
    ``vertices``, as node pairs and lattice offsets."""
    r = np.arange(-1, k + 1)
    offsets = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    ends, offsets = np.tile(frame.edges, (len(offsets), 1)), np.repeat(offsets, len(frame.edges), axis=0)
    p0, p1 = (frame.nodes[ends[:, i]] + frame.size * offsets for i in (0, 1))
    used = np.unique(nearest_struts(vertices, p0, p1)[0])  # fewer segments for every step's nearest search
    return ends[used], offsets[used]


def _hybrid_solid(frame, radius, k):
    """The ``k x k x k`` strut solid of a hybrid's struts (placed as the shell's tiling)."""
    return block_solid(cell_solid(frame.nodes, frame.edges, frame.periodic_source, frame.size, radius), k)


def _hybrid_cell_mesh(context, cell, shell, frame, dropped, k, radius):
    """``(files, summary)`` of a hybrid cell: the ``mesh`` file of :func:`unit_cell`, the tiled shell's
    vertices and triangles first, then the strut solid's (``labels`` -1)."""
    strut_radii(radius, frame.lengths)  # the stretch test's radius checks, before the solid's
    vertices, triangles, _, _, labels, cells = tiling(shell, k)
    solid = _hybrid_solid(frame, radius, k)
    centroids = solid.vertices[solid.triangles].mean(axis=1)
    block = np.clip(np.floor(centroids / cell.size + 0.5).astype(np.int64), 0, k - 1)
    strut_cells = (block[:, 0] * k + block[:, 1]) * k + block[:, 2]
    mesh = context.save(
        "mesh", vertices=np.vstack([vertices, solid.vertices]),
        triangles=np.vstack([triangles, solid.triangles + len(vertices)]),
        labels=np.concatenate([labels, np.full(len(solid.triangles), -1, dtype=np.int64)]),
        cells=np.concatenate([cells, strut_cells]), sites=cell.sites,
        shell_vertices=len(vertices), shell_triangles=len(triangles))
    return {"mesh": mesh}, {
        "sites": len(cell.sites), "size": cell.size, "tiles": k, "structure": "hybrid", "strut_radius": radius,
        "vertices": len(vertices) + len(solid.vertices), "triangles": len(triangles) + len(solid.triangles),
        "shell_vertices": len(vertices), "shell_triangles": len(triangles), "struts": len(frame.edges),
        "dropped_struts": dropped, "area": shell.area, "strut_density": solid.relative_density,
        "connectivity": shell.connectivity["message"],
        "spanning": shell.connectivity["spanning"]}


def _strut_tiling(network, k):
    """``(nodes, edges, sources, shifts)`` of the ``k x k x k`` block of a strut network: per block node its
    free node and lattice shift (``nodes = network.nodes[sources] + size * shifts``)."""
    nodes, edges = network.tiled(k)
    a = network.size
    free = np.flatnonzero(network.periodic_source == np.arange(len(network.nodes)))
    tree = cKDTree(np.mod(network.nodes[free] / a, 1.0) % 1.0, boxsize=1.0)
    _, nearest = tree.query(np.mod(nodes / a, 1.0) % 1.0)
    sources = free[nearest]
    shifts = np.rint((nodes - network.nodes[sources]) / a).astype(np.int64)
    return nodes, edges, sources, shifts


def _strut_cell_mesh(context, cell, network, k, radius):
    """``(files, summary)`` of a cell's ``k x k x k`` strut solid, the ``mesh`` file of :func:`unit_cell`."""
    solid = network.solid(radius, k)
    centroids = solid.vertices[solid.triangles].mean(axis=1)
    block = np.clip(np.floor(centroids / cell.size + 0.5).astype(np.int64), 0, k - 1)
    cells = (block[:, 0] * k + block[:, 1]) * k + block[:, 2]
    mesh = context.save("mesh", vertices=solid.vertices, triangles=solid.triangles,
                        labels=np.zeros(len(solid.triangles), dtype=np.int64), cells=cells, sites=cell.sites)
    return {"mesh": mesh}, {
        "sites": len(cell.sites), "size": cell.size, "tiles": k, "structure": "struts", "strut_radius": radius,
        "vertices": len(solid.vertices), "triangles": len(solid.triangles), "struts": len(network.edges),
        "relative_density": solid.relative_density, "connectivity": network.connectivity["message"],
        "spanning": True}


def unit_cell(params, inputs, context):
    """A periodic unit cell's shell (or strut solid, or both), tiled ``k x k x k``.

    Params: ``cell`` (cell spec), ``tiles`` (k, default 1), ``structure`` (``"shell"``, default,
    ``"struts"``: the printable strut solid ``network.solid(strut_radius, k)``, one closed mesh, its
    ``cells`` the block cell of each triangle, ``labels`` 0, or ``"hybrid"``: the unrefined shell and the
    strut solid of the struts on it (:func:`_hybrid_structure`) joined into one display mesh, the shell's
    ``shell_vertices`` vertices and ``shell_triangles`` triangles first, the struts' ``labels`` -1),
    ``strut_radius`` (m, struts and hybrids).

    Files: ``mesh``: ``vertices (nv, 3)`` m, ``triangles (nt, 3)`` (wound consistently per piece),
    ``labels (nt,)`` (lower site of each triangle), ``cells (nt,)`` (the block's cell each triangle bounds),
    ``sources (nv,)``, ``shifts (nv, 3)`` (see :func:`~starvoronoi.periodic.tiling.tiling`), ``sites (n, 3)`` m.
    A refinement past :data:`~starvoronoi.specs.MAX_TRIANGLES` in the block is refused.
    """
    params = take(params, "params", ("cell", "tiles", "structure", "strut_radius"))
    k = _tiles(params)
    structure, radius = _structure(params)
    if structure == "struts":
        context.report(0.0, "building the periodic diagram and its struts")
        cell, network = _strut_network(params.get("cell"))
        context.check()
        context.report(0.3, f"joining the struts of {k}x{k}x{k} cells")
        files, summary = _strut_cell_mesh(context, cell, network, k, radius)
        return {"files": files, "summary": summary}
    if structure == "hybrid":
        context.report(0.0, "building the periodic diagram, its shell and the struts on it")
        cell, shell, frame, dropped = _hybrid_structure(params.get("cell"))
        context.check()
        context.report(0.3, f"joining the struts of {k}x{k}x{k} cells")
        files, summary = _hybrid_cell_mesh(context, cell, shell, frame, dropped, k, radius)
        return {"files": files, "summary": summary}
    context.report(0.0, "building the periodic diagram and its shell")
    cell, shell = shell_from_spec(params.get("cell"), tiles=k)
    context.check()
    context.report(0.9, f"tiling {k}x{k}x{k}")
    files, summary = _cell_mesh(context, cell, shell, k)
    return {"files": files, "summary": summary}


def _strains(params):
    """The strain steps: ``strains`` (list) or ``max_strain`` and ``steps`` (evenly spaced, 0 excluded)."""
    if "strains" in params:
        strains = np.asarray(params["strains"], dtype=float)
        if strains.ndim != 1 or strains.size == 0 or not np.all(np.isfinite(strains)) or np.any(strains <= -1):
            raise ValueError(f"params.strains must be a non-empty list of numbers > -1, got {params['strains']!r}")
        return strains
    max_strain = number(params, "max_strain", 0.1, "params")
    steps = number(params, "steps", 10, "params", positive=True, integer=True)
    if max_strain == 0 or max_strain <= -1:
        raise ValueError(f"params.max_strain must be nonzero and > -1, got {max_strain}")
    return max_strain * np.arange(1, steps + 1) / steps


def stretch(params, inputs, context):
    """Stretch test of a cell over increasing strains (continuation from the previous equilibrium).

    Params: ``cell``, ``material``, ``direction`` (3 numbers, default x), ``strains`` or ``max_strain``
    and ``steps``, ``tiles``, ``structure`` and ``strut_radius`` (as for :func:`unit_cell`: with struts, the
    frame model, and the strut solid's vertices carried along by the struts' chords, for display; with a
    hybrid, :class:`~starvoronoi.mechanics.HybridHomogenization`, the shell's vertices and the strut solid's
    carried along by the struts, whose ends are shell vertices). Stops at the first step that does not
    converge (the summary says where).

    Files: ``deformation``: ``rest (nv, 3)``, ``positions (s, nv, 3)`` of the tiled block (m) for the
    converged steps, ``strains (s,)``, ``energy (s,)`` J, ``stress (s,)`` Pa, ``F (s, 3, 3)``.
    """
    params = take(params, "params", ("cell", "material", "direction", "strains", "max_strain", "steps",
                                      "tiles", "structure", "strut_radius"))
    direction = vector(params.get("direction", [1.0, 0.0, 0.0]), 3, "params.direction")
    strains = _strains(params)
    k = _tiles(params)
    material = material_from_spec(params.get("material"))
    structure, radius = _structure(params)
    context.report(0.0, "building the cell")
    if structure == "struts":
        _, network = _strut_network(params.get("cell"))
        simulation = FrameHomogenization(network, material, radius=radius)
        nodes, edges, sources, shifts = _strut_tiling(network, k)
        rest = network.solid(radius, k).vertices
        size = network.size

        def block_positions(result):
            moved = result.x[sources] + size * shifts @ result.F.T
            return follow_struts(rest, nodes[edges[:, 0]], nodes[edges[:, 1]], moved[edges[:, 0]],
                                 moved[edges[:, 1]], result.F)
    elif structure == "hybrid":
        _, shell, frame, _ = _hybrid_structure(params.get("cell"))
        simulation = HybridHomogenization(shell, frame, material, radius=radius)
        shell_rest, _, sources, shifts, _, _ = tiling(shell, k)
        strut_rest = _hybrid_solid(frame, radius, k).vertices
        rest = np.vstack([shell_rest, strut_rest])
        node_vertex, node_shift = _frame_positions(shell, frame)
        ends, offsets = _block_struts(frame, k, strut_rest)
        size = shell.size
        p0, p1 = (frame.nodes[ends[:, i]] + size * offsets for i in (0, 1))

        def block_positions(result):
            nodes = result.x[node_vertex] + size * node_shift @ result.F.T
            q0, q1 = (nodes[ends[:, i]] + size * offsets @ result.F.T for i in (0, 1))
            return np.vstack([result.x[sources] + size * shifts @ result.F.T,
                              follow_struts(strut_rest, p0, p1, q0, q1, result.F)])
    else:
        cell, shell = shell_from_spec(params.get("cell"), tiles=k)
        simulation = Homogenization(shell, material)
        rest, _, sources, shifts, _, _ = tiling(shell, k)
        size = shell.size

        def block_positions(result):
            return result.x[sources] + size * shifts @ result.F.T
    results, positions, previous = [], [], None
    message = "all steps converged"
    for step, strain in enumerate(strains):
        context.check()
        context.report(step / len(strains), f"strain {strain:.4g} ({step + 1}/{len(strains)})",
                       step=step, total=len(strains))
        result = simulation.stretch(direction, strain, initial=None if previous is None else previous.dofs)
        if not result.converged:
            message = f"stopped at strain {strain:.4g}: {result.message}"
            break
        results.append(result)
        positions.append(block_positions(result))
        previous = result
    if not results:
        raise ValueError(f"the stretch test did not converge at the first strain {strains[0]:.4g}: {message}")
    path = context.save(
        "deformation", rest=rest, positions=np.array(positions), strains=strains[: len(results)],
        energy=np.array([r.energy for r in results]), stress=np.array([r.stress for r in results]),
        F=np.array([r.F for r in results]))
    return {"files": {"deformation": path}, "summary": {
        "steps": len(results), "requested_steps": len(strains), "vertices": len(rest),
        "max_energy": float(results[-1].energy), "message": message}}


PROFILE_CHUNK = 8
"""Directions per stiffness-profile call between progress reports and cancel checks."""


def profile(params, inputs, context):
    """Stiffness profile: stretch-test energy over quasi-uniform directions (paper §3.5).

    Params: ``cell``, ``material``, ``strain`` (0.01), ``directions`` (count, 64), ``linear`` (false: the
    nonlinear equilibria), ``target`` (``"mean"``: isotropic at the mean energy, or an energy in J).

    Files: ``profile``: ``directions (n, 3)``, ``energy (n,)`` J, ``deviation (n,)`` (``U / target - 1``),
    ``triangles (nt, 3)`` (hull of the unit directions, outward) for the ``n`` converged directions.
    """
    params = take(params, "params", ("cell", "material", "strain", "directions", "linear", "target"))
    strain = number(params, "strain", 0.01, "params")
    count = number(params, "directions", 64, "params", positive=True, integer=True)
    if count < 4:
        raise ValueError(f"params.directions must be at least 4, got {count}")
    linear = flag(params, "linear", False, "params")
    target = params.get("target", "mean")
    if target != "mean":
        target = number(params, "target", None, "params", positive=True)
    material = material_from_spec(params.get("material"))
    context.report(0.0, "building the cell")
    _, shell = shell_from_spec(params.get("cell"))
    simulation = Homogenization(shell, material)
    directions = sphere_directions(count)
    energy = np.empty(count)
    for start in range(0, count, PROFILE_CHUNK):
        context.check()
        context.report(start / count, f"directions {start + 1}-{min(start + PROFILE_CHUNK, count)} of {count}",
                       step=start, total=count)
        chunk = simulation.stiffness_profile(directions[start:start + PROFILE_CHUNK], strain, linear=linear)
        energy[start:start + PROFILE_CHUNK] = chunk.energy
    ok = np.isfinite(energy)
    if ok.sum() < 4:
        raise ValueError(f"only {int(ok.sum())} of {count} stretch tests converged: no profile")
    target_energy = float(np.mean(energy[ok])) if target == "mean" else target
    deviation = energy[ok] / target_energy - 1.0
    path = context.save("profile", directions=directions[ok], energy=energy[ok], deviation=deviation,
                        triangles=outward_hull(directions[ok]))
    return {"files": {"profile": path}, "summary": {
        "directions": int(ok.sum()), "not_converged": int(count - ok.sum()), "target": target_energy,
        "rms_deviation": float(np.sqrt(np.mean(deviation**2))), "max_deviation": float(np.abs(deviation).max()),
        "min_energy": float(energy[ok].min()), "max_energy": float(energy[ok].max())}}


def _load(inputs, name, keys):
    """Arrays ``keys`` of the input archive ``inputs[name]``."""
    if name not in inputs:
        raise ValueError(f"this job needs the input {name!r} (an .npz file with {keys})")
    with np.load(inputs[name]) as archive:
        missing = [key for key in keys if key not in archive]
        if missing:
            raise ValueError(f"input {name!r} ({inputs[name]}) lacks the arrays {missing}")
        return [archive[key] for key in keys]


def layout_from_spec(spec, domain):
    """A :class:`~starvoronoi.grading.SiteLayout` in ``domain`` from a layout spec
    (:class:`~starvoronoi.specs.grading.LayoutSpec`; none: 20 random sites).

    ``{"kind": "random", "count": 20, "seed": 0, "min_separation": null, "clearance": null}`` or
    ``{"kind": "lattice", "lattice": "bcc", "cell_size": ..., "origin": [0, 0, 0], "rotation": [0, 0, 0],
    "jitter": 0, "seed": 0, "clearance": null}`` (lengths in the domain's unit, angles in radians;
    :func:`~starvoronoi.grading.random_layout`, :func:`~starvoronoi.grading.lattice_layout`).
    """
    from starvoronoi.grading.run import build_layout

    layout = LayoutSpec.from_dict(spec or {"kind": "random"}, "params.layout", default_kind=None, default_count=20)
    return build_layout(layout.to_dict(), domain)


def field_from_spec(spec, n_sites):
    """A metric field (or one metric per site) from a field spec (:class:`~starvoronoi.specs.grading.FieldSpec`
    with metric specs).

    ``{"kind": "constant", "metric": spec}`` (random parts drawn per site);
    ``{"kind": "ranges", "axis": "x", "ranges": [{"lo": null, "hi": -4, "metric": spec}, ...]}`` (paper Eq. 20,
    null: open end); ``{"kind": "points", "power": 2, "points": [{"at": [x, y, z], "metric": spec}, ...]}``
    (Shepard blend). Blends need metrics of one shape.
    """
    from starvoronoi import grading

    field = FieldSpec.from_dict(spec, MetricSpec.from_dict, "params.field", kinds=("constant", "ranges", "points"),
                                open_ends_only=False)
    if field.kind == "constant":
        return built_metrics(field.metric, n_sites, "params.field.metric")
    metrics = [built_metrics(e.metric, 1, f"params.field.{field.kind}[{k}].metric")[0]
               for k, e in enumerate(field.entries)]
    if field.kind == "ranges":
        ranges = [[-np.inf if e.lo is None else e.lo, np.inf if e.hi is None else e.hi] for e in field.entries]
        return grading.AxisRanges(metrics, ranges, field.axis if isinstance(field.axis, str) else np.array(field.axis))
    return grading.ControlPoints([np.array(e.at) for e in field.entries], metrics, field.power)


def infill(params, inputs, context):
    """The (graded) infill of a mesh domain: sites, a metric per site, the bounded diagram, exclusion.

    Inputs: ``domain`` (``vertices (V, 3)``, ``faces (F, 3)``: a closed outward triangle mesh).
    Params: ``layout`` (:func:`layout_from_spec`, default 20 random sites), ``field`` (:func:`field_from_spec`,
    default a constant icosahedron), ``exclusion`` (``"none"``, ``"same_metric"`` or ``"lattice"``, see
    :mod:`starvoronoi.grading.infill`), ``skin`` (keep the domain boundary, default true). With no exclusion
    and the skin the result is every cell's closed surface: the plain bounded diagram.

    ``structure`` and ``strut_radius``: with ``"struts"``, the infill's strut solid
    (``infill.struts().solid(strut_radius, skin=skin)``, one closed mesh, ``cells`` 0) instead of its shell;
    with ``"hybrid"``, the shell and then the strut solid of its edges (``skin=False``: the shell has the
    skin) as one display mesh, ``cells`` -1 on the struts, ``shell_vertices``/``shell_triangles`` where the
    struts begin (an infill is not simulated, so nothing couples them).

    Files: ``infill``: ``vertices (V, 3)``, ``triangles (T, 3)`` (wound consistently per piece),
    ``cells (T,)`` (the first cell of each triangle), ``sites (n, 3)``, ``metric_index (n,)`` (distinct-metric
    group of each site).
    """
    from starvoronoi import grading

    params = take(params, "params", ("layout", "field", "exclusion", "skin", "structure", "strut_radius"))
    structure, radius = _structure(params)
    vertices, faces = _load(inputs, "domain", ("vertices", "faces"))
    domain = Domain(vertices, faces)
    context.report(0.0, "placing the sites")
    layout = layout_from_spec(params.get("layout"), domain)
    field = field_from_spec(params.get("field") or {"kind": "constant"}, len(layout))
    context.check()
    context.report(0.1, f"building the diagram of {len(layout)} cells")
    result = grading.graded_infill(domain, layout, field, params.get("exclusion", "none"))
    context.check()
    skin = flag(params, "skin", True, "params")
    if structure == "struts":
        context.report(0.5, "joining the struts")
        solid = result.struts().solid(radius, skin=skin)
        path = context.save("infill", vertices=solid.vertices, triangles=solid.triangles,
                            cells=np.zeros(len(solid.triangles), dtype=np.int64), sites=result.sites,
                            metric_index=result.metric_index)
        return {"files": {"infill": path}, "summary": {
            "sites": len(layout), "distinct_metrics": len(result.distinct), "vertices": len(solid.vertices),
            "triangles": len(solid.triangles), "excluded": int(result.excluded.sum()), "structure": "struts",
            "relative_density": solid.relative_density}}
    shell = result.shell(skin=skin)
    triangles = orient_pieces(shell.vertices, shell.triangles)
    summary = {"sites": len(layout), "distinct_metrics": len(result.distinct), "excluded": int(result.excluded.sum())}
    if structure == "hybrid":
        context.report(0.5, "joining the struts on the walls")
        struts = result.struts().solid(radius, skin=False)
        nv, nt = len(shell.vertices), len(triangles)
        path = context.save("infill", vertices=np.vstack([shell.vertices, struts.vertices]),
                            triangles=np.vstack([triangles, struts.triangles + nv]),
                            cells=np.concatenate([shell.triangle_cells[:, 0], np.full(len(struts.triangles), -1)]),
                            shell_vertices=nv, shell_triangles=nt, sites=result.sites,
                            metric_index=result.metric_index)
        return {"files": {"infill": path}, "summary": {
            **summary, "vertices": nv + len(struts.vertices), "triangles": nt + len(struts.triangles),
            "structure": "hybrid", "strut_density": struts.relative_density}}
    path = context.save("infill", vertices=shell.vertices, triangles=triangles,
                        cells=shell.triangle_cells[:, 0], sites=result.sites, metric_index=result.metric_index)
    return {"files": {"infill": path}, "summary": {
        **summary, "vertices": len(shell.vertices), "triangles": len(shell.triangles)}}


def grade(params, inputs, context):
    """A grading run from a configuration file (:func:`starvoronoi.grading.run_grading`).

    Params: ``config_file`` (TOML, :mod:`starvoronoi.grading.settings`) or ``config`` (the same as a dict; its
    ``domain`` may be left out when the input gives it; relative file names against the backend's working
    directory: give absolute ones). Inputs: ``domain`` (optional; as for :func:`infill`), replacing the
    configuration's domain. The run's files stay in ``out_dir``.

    Files: ``infill`` (as for :func:`infill`, from the run's ``shell.obj`` and ``sites.npz``, plus each site's
    pointwise stiffness ``energy (n,)`` in J, NaN where not computed), ``result`` (``result.json``); with a
    ``[target]``, ``target_plot`` (``target.png``), and the summary has ``rms_deviation`` (and ``rms_relative``).
    """
    from starvoronoi import grading

    params = take(params, "params", ("config_file", "config"))
    if ("config" in params) == ("config_file" in params):
        raise ValueError("params: give exactly one of config (a grading configuration as a dict) or config_file")
    config = params["config"] if "config" in params else grading.load_config(params["config_file"] or "")
    if "domain" in inputs:
        path = context.out_dir / "domain.obj"
        write_mesh(path, *_load(inputs, "domain", ("vertices", "faces")))
        config = {**config, "domain": {"mesh": str(path), "scale": 1.0, "translate": [0.0, 0.0, 0.0]}}
    config = grading.load_config(config)
    if "obj" not in config["infill"]["formats"]:
        config["infill"]["formats"].append("obj")
    summary = grading.run_grading(config, context.out_dir, progress=context)
    if summary["status"] == "stopped":
        raise JobCancelled()
    vertices, triangles, cells = read_mesh(summary["files"]["shell_obj"], return_labels=True)
    with np.load(summary["files"]["sites"]) as sites:
        path = context.save("infill", vertices=vertices, triangles=triangles, cells=cells, sites=sites["sites"],
                            metric_index=sites["metric_index"], energy=sites["energy"])
    files = {"infill": path, "result": summary["files"]["result"]}
    out = {"name": summary["name"], **summary["counts"], "out_dir": summary["out_dir"]}
    if "target" in summary:
        files["target_plot"] = summary["files"]["target_plot"]
        out.update(rms_deviation=summary["target"]["rms_deviation"], rms_relative=summary["target"]["rms_relative"],
                   target_property=summary["target"]["property"])
    return {"files": files, "summary": out}


def _catalog(params):
    """The :class:`~starvoronoi.catalog.Catalog` of ``params.catalog`` (an existing file: a missing one is not
    created)."""
    from pathlib import Path

    from starvoronoi.catalog.store import Catalog

    path = params.get("catalog")
    if not isinstance(path, str) or not Path(path).is_file():
        raise ValueError(f"params.catalog: {path!r} is not a catalog file (starvoronoi sweep writes catalog.sqlite)")
    return Catalog(path)


def catalog_map(params, inputs, context):
    """The property maps of a catalog (``starvoronoi catalog plot``) and its designs, for a browser.

    Params: ``catalog`` (the SQLite file). Files: ``stiffness_poisson`` and ``anisotropy_density`` (PNG).
    Summary: ``designs``, ``entries`` (per design, oldest first: ``id``, ``name``, ``relative_density``, ``E_hill``,
    ``E_min``, ``E_max`` (Pa), ``nu`` (mean axis Poisson's ratio), ``specific_stiffness`` (``E_hill / (rho E_s)``),
    ``buildable`` (whether its cell has a payload spec for the Mechanics panel)).
    """
    from starvoronoi.catalog.plots import MAP_NAMES, map_columns, plot_maps
    from starvoronoi.catalog.sweep import payload_cell_spec

    params = take(params, "params", ("catalog",))
    catalog = _catalog(params)
    context.report(0.0, f"plotting {catalog.path.name}")
    plot_maps(catalog, context.out_dir)
    records = catalog.records()
    columns = map_columns(records)
    entries = [{"id": r["id"], "name": r["name"], "relative_density": r["relative_density"], "E_hill": r["E_hill"],
                "E_min": r["E_min"], "E_max": r["E_max"], "nu": float(columns["nu"][k]),
                "specific_stiffness": float(columns["E_hill"][k]), "buildable": payload_cell_spec(r) is not None}
               for k, r in enumerate(records)]
    files = {name.removesuffix(".png"): str(context.out_dir / name) for name in MAP_NAMES}
    return {"files": files, "summary": {"designs": len(records), "entries": entries}}


def catalog_cell(params, inputs, context):
    """One catalog design's cell, meshed as it was evaluated, tiled ``k x k x k``.

    Params: ``catalog``, ``id`` (a design's id), ``tiles`` (k, default 1). Files: ``mesh`` (as for
    :func:`unit_cell`). Summary: as for :func:`unit_cell`, plus ``name``, ``E_hill``, ``relative_density`` and
    ``cell`` (the payload cell spec that rebuilds it, or None: :func:`~starvoronoi.catalog.sweep.payload_cell_spec`).
    """
    from starvoronoi.catalog.cells import mesh_settings
    from starvoronoi.catalog.sweep import payload_cell_spec

    params = take(params, "params", ("catalog", "id", "tiles"))
    catalog = _catalog(params)
    k = _tiles(params)
    found = [r for r in catalog.records("WHERE id = ?", (str(params.get("id")),))]
    if not found:
        raise ValueError(f"params.id: {params.get('id')!r} is no design of {catalog.path}")
    record = found[0]
    context.report(0.0, f"building {record['name']}")
    cell = catalog.build(record)
    shell = mesh_settings(record["cell"]).build(cell)
    context.check()
    files, summary = _cell_mesh(context, cell, shell, k)
    summary.update(name=record["name"], E_hill=record["E_hill"], relative_density=record["relative_density"],
                   cell=payload_cell_spec(record))
    return {"files": files, "summary": summary}


def optimize(params, inputs, context):
    """An inverse-design run (:func:`starvoronoi.design.run_optimization`) and the mesh of its best design.

    Params: ``config`` (a design configuration as a dict) or ``config_file`` (TOML), ``resume`` (continue
    the run in ``out_dir``), ``tiles`` (k of the mesh). Progress once per iteration (the fraction spans
    every start). A cancel stops the run cleanly (checkpoint kept, resumable) and the ``cancelled`` event
    carries the best design so far.

    Files: ``mesh`` (as for :func:`unit_cell`, of the final design), ``result`` (``result.json``).
    Summary: status, objective before and after, iterations, ``cell`` (the final design as a cell spec),
    ``stiffness_per_weight`` (the final design's, when measured) and ``thickness`` (when a design variable).
    """
    from starvoronoi import design

    params = take(params, "params", ("config", "config_file", "resume", "tiles"))
    if ("config" in params) == ("config_file" in params):
        raise ValueError("params: give exactly one of config (a dict) or config_file (a TOML path)")
    settings = design.DesignSettings.read(params["config"] if "config" in params else params["config_file"])
    k = _tiles(params)
    result = design.run_optimization(settings, context.out_dir, resume=flag(params, "resume", False, "params"),
                                     progress=context)
    if "parameters" not in result:  # stopped before the first evaluation
        raise JobCancelled()
    final = result["parameters"]["final"]
    cell = settings.space.cell(design.Design(np.array(final["sites"]), np.array(final["euler"]),
                                             tuple(np.array(r) for r in final["radii"])))
    shell = settings.mesh.build(cell)
    spec = settings.cell_spec(cell, final).to_dict()
    files, summary = _cell_mesh(context, cell, shell, k)
    files["result"] = str(context.out_dir / "result.json")
    summary.update(status=result["status"], stop_reason=result["stop_reason"], iterations=result["iterations"],
                   objective_initial=result["objective"]["initial"], objective_final=result["objective"]["final"],
                   cell=spec, out_dir=str(context.out_dir))
    summary.update(_design_figures(result))
    if result["status"] == "stopped":
        raise JobCancelled({"files": files, "summary": summary})
    return {"files": files, "summary": summary}


def _design_figures(result):
    """The final design's stiffness per weight (``properties.final.stiffness_per_weight`` of ``result.json``:
    ``E_H / (rho E_s)``, the HS bound at ``rho`` and the ratio) and its thickness if it was a design variable,
    for the summary; empty for a stopped run, which has no properties."""
    out = {}
    figures = result.get("properties", {}).get("final", {}).get("stiffness_per_weight")
    if isinstance(figures, dict):
        out["stiffness_per_weight"] = figures
    if "thickness" in result["parameters"]["final"]:
        out["thickness"] = result["parameters"]["final"]["thickness"]
    return out


def printable(params, inputs, context):
    """A cell's ``k x k x k`` block thickened into a printable solid (``shell.solid``), placed as the
    ``unit_cell`` job's tiling is; or, given the input ``infill``, an infill's walls and its part's skin
    as one body (:func:`starvoronoi.solid.infill_mesh_solid`).

    Params: ``cell``, ``tiles`` (k, default 1), ``thickness`` (m), ``chamfer`` (m, default 0); for an
    infill ``skin`` (default true) and ``skin_thickness`` (m, default the walls'). Inputs (infill only):
    ``infill`` (``vertices``, ``triangles``: the infill's mesh, its skin triangles may be among them) and
    ``domain`` (``vertices``, ``faces``: the part). Cancelling stops it between its steps.

    Files: ``solid``: ``vertices (nv, 3)`` m, ``triangles (nt, 3)`` (one closed, outward-oriented
    2-manifold). Summary: the solid's report (:meth:`starvoronoi.solid.Solid.report`, with ``message``).
    """
    params = take(params, "params", ("cell", "tiles", "thickness", "chamfer", "skin", "skin_thickness"))
    thickness = number(params, "thickness", None, "params", positive=True)
    if "infill" in inputs:
        solid = _infill_solid(params, inputs, thickness, context)
    else:
        k = _tiles(params)
        chamfer = number(params, "chamfer", 0.0, "params")
        context.report(0.0, "building the cell")
        _, shell = shell_from_spec(params.get("cell"), tiles=k)
        solid = shell.solid(thickness, k=k, chamfer=chamfer, progress=context)
    context.report(0.95, "measuring the report")
    report = solid.report()
    path = context.save("solid", vertices=solid.vertices, triangles=solid.triangles)
    return {"files": {"solid": path}, "summary": report}


def _infill_solid(params, inputs, thickness, context):
    """The ``printable`` job's infill case (its notes)."""
    from starvoronoi.solid import infill_mesh_solid

    if "cell" in params or "tiles" in params or params.get("chamfer"):
        raise ValueError("params: cell, tiles and chamfer are for cells; an infill is one part")
    vertices, triangles = _load(inputs, "infill", ("vertices", "triangles"))
    part_vertices, part_faces = _load(inputs, "domain", ("vertices", "faces"))
    skin_thickness = None
    if "skin_thickness" in params:
        skin_thickness = number(params, "skin_thickness", None, "params", positive=True)
    context.report(0.0, f"thickening {len(triangles)} triangles")
    return infill_mesh_solid(vertices, triangles, part_vertices, part_faces, thickness,
                             flag(params, "skin", True, "params"), skin_thickness, progress=context)

