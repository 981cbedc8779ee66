"""The job kinds: ``function(params, inputs, context) -> {"files": {...}, "summary": {...}}``.

``params`` are JSON values (specs in :mod:`.specs`), ``inputs`` map names to ``.npz`` files the client
wrote, ``context`` is a :class:`~.protocol.JobContext`. Files in the result are ``.npz`` archives whose
arrays are listed in each function's docstring; the summary holds JSON scalars for the user.
"""

import numpy as np
from scipy.spatial import ConvexHull

from starvoronoi.diagram import voronoi
from starvoronoi.geometry.domain import Domain
from starvoronoi.mechanics import Homogenization, sphere_directions

from .specs import material_from_spec, metrics_from_spec, number, shell_from_spec, take, vector


def tiling(shell, k):
    """The ``k x k x k`` block of a shell with, per block vertex, its free vertex and lattice shift.

    Returns
    -------
    vertices : (nv, 3) float array
    triangles : (nt, 3) int array
    sources : (nv,) int array
        Free vertex (index into ``shell.vertices``) each block vertex repeats.
    shifts : (nv, 3) int array
        ``vertices = shell.vertices[sources] + shell.size * shifts``; a deformation with gradient ``F``
        and free positions ``x`` puts block vertex ``v`` at ``x[sources[v]] + F size shifts[v]``.
    labels : (nt,) int array
        The lower of the two sites each triangle separates.
    """
    vertices, triangles, sources = shell.tiled(k, return_sources=True)
    shifts = np.rint((vertices - shell.vertices[sources]) / shell.size).astype(np.int64)
    labels = np.tile(shell.face_sites.min(axis=1), k**3).astype(np.int64)
    return vertices, triangles, sources, shifts, labels


def _tiles(params):
    return number(params, "tiles", 1, "params", positive=True, integer=True)


def unit_cell(params, inputs, context):
    """A periodic unit cell's shell, tiled ``k x k x k``.

    Params: ``cell`` (cell spec), ``tiles`` (k, default 1).

    Files: ``mesh``: ``vertices (nv, 3)`` m, ``triangles (nt, 3)``, ``labels (nt,)`` (lower site of each
    triangle), ``sources (nv,)``, ``shifts (nv, 3)`` (see :func:`tiling`), ``sites (n, 3)`` m.
    """
    params = take(params, "params", ("cell", "tiles"))
    k = _tiles(params)
    context.progress(0.0, "building the periodic diagram and its shell")
    cell, shell = shell_from_spec(params.get("cell"))
    context.check()
    context.progress(0.9, f"tiling {k}x{k}x{k}")
    vertices, triangles, sources, shifts, labels = tiling(shell, k)
    quality = shell.quality()
    mesh = context.save("mesh", vertices=vertices, triangles=triangles, labels=labels, sources=sources,
                        shifts=shifts, sites=cell.sites)
    return {"files": {"mesh": mesh}, "summary": {
        "sites": len(cell.sites), "size": cell.size, "tiles": k,
        "vertices": len(vertices), "triangles": len(triangles),
        "cell_vertices": len(shell.vertices), "cell_triangles": len(shell.triangles),
        "area": shell.area, "connectivity": shell.connectivity["message"],
        "spanning": shell.connectivity["spanning"], "min_angle": quality["min_angle"],
        "slivers": quality["slivers"]}}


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
    and ``steps``, ``tiles``. Stops at the first step that does not converge (the summary says where).

    Files: ``deformation``: ``rest (nv, 3)``, ``positions (s, nv, 3)`` of the tiled block (m) for the
    converged steps, ``strains (s,)``, ``energy (s,)`` J, ``stress (s,)`` Pa, ``F (s, 3, 3)``.
    """
    params = take(params, "params", ("cell", "material", "direction", "strains", "max_strain", "steps",
                                      "tiles"))
    direction = vector(params.get("direction", [1.0, 0.0, 0.0]), 3, "params.direction")
    strains = _strains(params)
    k = _tiles(params)
    material = material_from_spec(params.get("material"))
    context.progress(0.0, "building the cell")
    cell, shell = shell_from_spec(params.get("cell"))
    simulation = Homogenization(shell, material)
    rest, _, sources, shifts, _ = tiling(shell, k)
    results, positions, previous = [], [], None
    message = "all steps converged"
    for step, strain in enumerate(strains):
        context.check()
        context.progress(step / len(strains), f"strain {strain:.4g} ({step + 1}/{len(strains)})",
                         step=step, total=len(strains))
        result = simulation.stretch(direction, strain, initial=None if previous is None else previous.dofs)
        if not result.converged:
            message = f"stopped at strain {strain:.4g}: {result.message}"
            break
        results.append(result)
        positions.append(result.x[sources] + shell.size * shifts @ result.F.T)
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


def outward_hull(points):
    """Triangles ``(nt, 3)`` of the convex hull of ``points`` around the origin, oriented outward."""
    faces = ConvexHull(points).simplices.copy()
    corners = points[faces]
    inward = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) < 0
    faces[inward] = faces[inward][:, ::-1]
    return faces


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
    linear = params.get("linear", False)
    if not isinstance(linear, bool):
        raise ValueError(f"params.linear must be true or false, got {linear!r}")
    target = params.get("target", "mean")
    if target != "mean":
        target = number(params, "target", None, "params", positive=True)
    material = material_from_spec(params.get("material"))
    context.progress(0.0, "building the cell")
    _, shell = shell_from_spec(params.get("cell"))
    simulation = Homogenization(shell, material)
    directions = sphere_directions(count)
    energy = np.empty(count)
    for start in range(0, count, PROFILE_CHUNK):
        context.check()
        context.progress(start / count, f"directions {start + 1}-{min(start + PROFILE_CHUNK, count)} of {count}",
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


def random_sites_in(domain, n, seed, margin):
    """``n`` uniform random points inside ``domain``, each farther than ``margin`` from its boundary.

    Raises
    ------
    ValueError
        If the domain is too thin to place them after many tries.
    """
    rng = np.random.default_rng(seed)
    lo, hi = domain.bounds
    found = []
    count = 0
    for _ in range(200):
        points = rng.uniform(lo, hi, (max(64, 4 * n), 3))
        points = points[domain.contains(points)]
        if len(points):
            points = points[domain.distance_to_boundary(points) > margin]
        found.append(points)
        count += len(points)
        if count >= n:
            return np.vstack(found)[:n]
    raise ValueError(f"could not place {n} sites inside the domain farther than {margin:.3g} from its boundary")


def infill(params, inputs, context):
    """The bounded diagram of random sites in a mesh domain.

    Inputs: ``domain`` (``vertices (V, 3)`` m, ``faces (F, 3)``: a closed outward triangle mesh).
    Params: ``n_sites`` (20), ``seed`` (0), ``metric`` (spec; random parts drawn per site), ``margin``
    (smallest site distance to the boundary, relative to the domain's bounding-box diagonal, 1e-3).

    Files: ``diagram``: ``vertices``, ``interfaces``, ``interface_sites``, ``boundary``, ``boundary_sites``
    (as on :class:`~starvoronoi.Diagram`), ``sites (n, 3)``.
    """
    params = take(params, "params", ("n_sites", "seed", "metric", "margin"))
    n = number(params, "n_sites", 20, "params", positive=True, integer=True)
    seed = number(params, "seed", 0, "params", integer=True)
    vertices, faces = _load(inputs, "domain", ("vertices", "faces"))
    domain = Domain(vertices, faces)
    diagonal = float(np.linalg.norm(domain.bounds[1] - domain.bounds[0]))
    margin = number(params, "margin", 1e-3, "params", positive=True) * diagonal
    context.progress(0.0, f"placing {n} sites")
    sites = random_sites_in(domain, n, seed, margin)
    metrics = metrics_from_spec(params.get("metric"), n, "params.metric")
    context.check()
    context.progress(0.1, f"building the diagram of {n} cells")
    diagram = voronoi(sites, metrics, domain)
    path = context.save("diagram", vertices=diagram.vertices, interfaces=diagram.interfaces,
                        interface_sites=diagram.interface_sites, boundary=diagram.boundary,
                        boundary_sites=diagram.boundary_sites, sites=sites)
    return {"files": {"diagram": path}, "summary": {
        "sites": n, "vertices": len(diagram.vertices), "interfaces": len(diagram.interfaces),
        "boundary": len(diagram.boundary)}}


JOB_KINDS = {
    "unit_cell": unit_cell,
    "stretch": stretch,
    "profile": profile,
    "infill": infill,
}
"""Job kind -> function."""
