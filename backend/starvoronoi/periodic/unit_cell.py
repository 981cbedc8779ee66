"""The periodic unit cell (paper §3.4, math.md §5): sites of one cube repeated on the lattice ``a Z^3``.

The periodic diagram inside the cell is computed as a bounded diagram of enough periodic copies of the
sites (each copy keeping its site's metric), in a box that contains the cell and every copy; the cell's
faces are then cut out of it exactly (:mod:`starvoronoi.periodic._clip`).

Which copies are enough
-----------------------
Split the cell ``W = [-a/2, a/2]^3`` into ``m^3`` sub-boxes ``B``. For every site ``i`` the copy nearest
to the centre of ``B`` bounds the distance of every point of ``B`` to its nearest site:
``D(p) <= U_B = min_i max_{q in B} d_i(q - c_i)`` (the maximum of a piecewise-linear gauge over a box is
attained at a box corner, where a box edge crosses a cone separator, or where a metric vertex's ray
crosses a box face, so it is computed exactly). A copy ``c_k`` can only win somewhere in ``B`` if
``d_k(p) <= U_B`` there, i.e. ``p - c_k`` in ``U_B M_k``: so if ``|p - c_k| <= R_k U_B`` (``R_k`` the
metric's largest radius), ``p - c_k`` lies in the bounding box of ``U_B M_k``, and no face plane of the
convex hull of ``U_B M_k`` separates ``B - c_k`` from it. Copies failing a test for every sub-box cannot
change the diagram inside the cell and are left out: the set is sound, not a guess, and the result does
not depend on how many more copies one adds (tests check this against larger blocks).

Ties
----
The bounded construction gives exact ties (identical cone functions, e.g. cubes on a cubic lattice) to
the lower site index. Copies are therefore ordered lexicographically by ``(lattice shift, site)``: that
order is invariant under lattice translations, so tie-breaking, and with it the diagram, stays periodic.
"""

import warnings
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull

from starvoronoi._checks import positive_number
from starvoronoi.diagram import DiagramDefectWarning, snap_sites, voronoi
from starvoronoi.geometry.domain import Box
from starvoronoi.geometry.mesh_checks import as_point_array
from starvoronoi.geometry.metric import metrics_per_site

from . import lattices
from .lattices import NEAR_DEGENERATE
from .shell import build_shell
from .struts import build_struts

SUBDIVISIONS = 6
"""Sub-boxes per axis used to bound which periodic copies can matter (see the module notes)."""

BOUND_MARGIN = 1e-6
"""Relative slack (x cell size) on the copy-selection tests, far above rounding and the snap tolerance."""

DOMAIN_MARGIN = 0.05
"""Gap (x cell size) between the outermost copy and the bounded construction's box."""


def _box_corners(lo, hi):
    """``(m, 8, 3)`` corners of boxes ``lo, hi (m, 3)``."""
    bits = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    return lo[:, None, :] + bits[None] * (hi - lo)[:, None, :]


def max_distance_over_boxes(metric, lo, hi):
    """Exact ``max_{q in [lo, hi]} metric.distance(q)`` for each box (coordinates relative to the site).

    Parameters
    ----------
    metric : Metric
    lo, hi : (m, 3) array_like
        Box corners, relative to the site.

    Returns
    -------
    (m,) float array
    """
    lo = np.atleast_2d(np.asarray(lo, dtype=float))
    hi = np.atleast_2d(np.asarray(hi, dtype=float))
    m = len(lo)
    candidates = [_box_corners(lo, hi)]
    grad = metric.face_inverse.sum(axis=1)
    convex = bool(np.all(metric.vertices @ grad.T <= 1.0 + 1e-12))
    if not convex:
        # box edges x cone separators (planes through the origin with normal a x b)
        normals = np.cross(metric.vertices[metric.edges[:, 0]], metric.vertices[metric.edges[:, 1]])
        for k in range(3):
            others = [j for j in range(3) if j != k]
            for b0 in (0, 1):
                for b1 in (0, 1):
                    p0 = lo.copy()
                    p0[:, others[0]] = (lo, hi)[b0][:, others[0]]
                    p0[:, others[1]] = (lo, hi)[b1][:, others[1]]
                    nk = normals[:, k]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        # n . (p0 + (x_k - p0_k) e_k) = 0 with p0_k = lo_k
                        xk = lo[:, k, None] - (p0 @ normals.T) / nk[None, :]
                    ok = np.isfinite(xk) & (xk >= lo[:, k, None]) & (xk <= hi[:, k, None])
                    xk = np.where(ok, xk, lo[:, k, None])
                    pts = np.repeat(p0[:, None, :], len(normals), axis=1)
                    pts[:, :, k] = xk
                    candidates.append(pts)
        # metric-vertex rays x box faces
        directions = metric.vertices
        for k in range(3):
            for bound in (lo, hi):
                with np.errstate(divide="ignore", invalid="ignore"):
                    lam = bound[:, k, None] / directions[None, :, k]
                    pts = lam[:, :, None] * directions[None]
                ok = np.isfinite(lam) & (lam > 0)
                ok &= np.all((pts >= lo[:, None, :] - 1e-15) & (pts <= hi[:, None, :] + 1e-15), axis=2)
                pts = np.where(ok[:, :, None], pts, lo[:, None, :])
                candidates.append(pts)
    pts = np.concatenate(candidates, axis=1)
    return metric.distance(pts.reshape(-1, 3)).reshape(m, -1).max(axis=1)


def _bounding_boxes(metrics):
    lo = np.array([m.vertices.min(axis=0) for m in metrics])
    hi = np.array([m.vertices.max(axis=0) for m in metrics])
    return lo, hi


def _separated_by_hull(metric, centres, lo, hi, scale, eta):
    """``(m,)``: whether a face plane of the convex hull of ``metric`` separates each box ``[lo, hi]``
    (``(m, 3)``) from ``centre + scale * hull`` (``centres (m, 3)``, ``scale (m,)``), with slack ``eta``.
    The hull contains the metric's ball, so a copy separated from a box cannot win in it."""
    equations = ConvexHull(metric.vertices).equations  # n . x + offset <= 0 inside
    normals, reach = equations[:, :3], -equations[:, 3]
    box_min = 0.5 * (lo + hi) @ normals.T - 0.5 * (hi - lo) @ np.abs(normals).T  # min over the box of n . y
    gap = box_min - centres @ normals.T - scale[:, None] * reach[None, :]
    return np.any(gap > eta, axis=1)


def select_copies(sites, metrics, size, subdivisions=SUBDIVISIONS):
    """The periodic copies that can own a point of the cell (module notes).

    Returns
    -------
    shifts : (m, 3) int array
        Lattice shift of each copy.
    base : (m,) int array
        The cell site each copy repeats. Copies are ordered by ``(shift, base)`` lexicographically.
    """
    a = size
    n = len(sites)
    k = subdivisions
    ticks = -0.5 * a + a * np.arange(k + 1) / k
    idx = np.array([[x, y, z] for x in range(k) for y in range(k) for z in range(k)])
    b_lo = ticks[idx]
    b_hi = ticks[idx + 1]
    eta = BOUND_MARGIN * a
    b_lo = b_lo - eta
    b_hi = b_hi + eta
    centre = 0.5 * (b_lo + b_hi)
    upper = np.full(len(b_lo), np.inf)
    for i in range(n):
        nearest = sites[i] + a * np.round((centre - sites[i]) / a)
        upper = np.minimum(upper, max_distance_over_boxes(metrics[i], b_lo - nearest, b_hi - nearest))
    upper = upper * (1.0 + BOUND_MARGIN)
    m_lo, m_hi = _bounding_boxes(metrics)
    r_max = np.array([m.r_max for m in metrics])
    reach = float(np.max(r_max[:, None] * upper[None, :]))
    span = int(np.ceil(reach / a)) + 1
    rng = np.arange(-span, span + 1)
    shifts = np.array(np.meshgrid(rng, rng, rng, indexing="ij")).reshape(3, -1).T
    keep_shift, keep_base = [], []
    for i in range(n):
        c = sites[i][None, :] + a * shifts  # (s, 3)
        # Euclidean distance from each copy to each sub-box
        gap = np.maximum(0.0, np.maximum(b_lo[None] - c[:, None], c[:, None] - b_hi[None]))
        dist = np.linalg.norm(gap, axis=2)  # (s, B)
        near = dist <= r_max[i] * upper[None, :] + eta
        # c + U [m_lo, m_hi] overlaps the sub-box
        r_lo = c[:, None, :] + upper[None, :, None] * m_lo[i]
        r_hi = c[:, None, :] + upper[None, :, None] * m_hi[i]
        overlap = np.all((r_lo <= b_hi[None] + eta) & (r_hi >= b_lo[None] - eta), axis=2)
        s_idx, b_idx = np.nonzero(near & overlap)
        inside = ~_separated_by_hull(metrics[i], c[s_idx], b_lo[b_idx], b_hi[b_idx], upper[b_idx], eta)
        hit = np.zeros(len(shifts), dtype=bool)
        hit[s_idx[inside]] = True
        keep_shift.append(shifts[hit])
        keep_base.append(np.full(int(hit.sum()), i, dtype=np.int64))
    shifts = np.vstack(keep_shift).astype(np.int64)
    base = np.concatenate(keep_base)
    order = np.lexsort((base, shifts[:, 2], shifts[:, 1], shifts[:, 0]))
    return shifts[order], base[order]


class UnitCell:
    """Sites of one cubic cell, repeated periodically (api.md, paper §3.4).

    Parameters
    ----------
    sites : (n, 3) array_like
        Site positions in the half-open cube ``[-size/2, size/2)^3``, m.
    metrics : Metric or sequence of n Metric
        One metric for all sites or one per site; every periodic copy of a site keeps its metric.
    size : float
        Cell side ``a``, m.

    Raises
    ------
    ValueError
        A size that is not a positive number; wrong shapes, NaN, sites outside the half-open cube, two
        sites at the same place modulo the lattice; a wrong number of metrics, or metrics that are not
        ``Metric`` objects.
    """

    def __init__(self, sites, metrics, size=0.01):
        a = positive_number(size, "size")
        sites = as_point_array(sites, "sites")
        outside = np.flatnonzero(np.any((sites < -0.5 * a) | (sites >= 0.5 * a), axis=1))
        if outside.size:
            k = int(outside[0])
            raise ValueError(f"site {k} at {sites[k].tolist()} is not in the cell [-size/2, size/2)^3 "
                             f"(size {a})")
        metrics = metrics_per_site(metrics, len(sites))
        for i in range(len(sites)):
            delta = sites[i + 1:] - sites[i]
            delta -= a * np.round(delta / a)
            close = np.flatnonzero(np.linalg.norm(delta, axis=1) <= 1e-8 * a)
            if close.size:
                raise ValueError(f"sites {i} and {i + 1 + int(close[0])} coincide (modulo the lattice)")
        sites.flags.writeable = False
        self.sites = sites
        self.metrics = metrics
        self.size = a

    def __repr__(self):
        return f"UnitCell({len(self.sites)} sites, size {self.size})"

    # ------------------------------------------------------------------ lattice helpers

    @classmethod
    def sc(cls, metric, size=0.01):
        """Simple cubic cell (:func:`lattices.sc_sites`)."""
        return cls(lattices.sc_sites(size), metric, size)

    @classmethod
    def bcc(cls, metrics, size=0.01):
        """Body-centred cubic cell (:func:`lattices.bcc_sites`): corner site, then centre site."""
        return cls(lattices.bcc_sites(size), metrics, size)

    @classmethod
    def fcc(cls, metrics, size=0.01):
        """Face-centred cubic cell (:func:`lattices.fcc_sites`): corner site, then the three face centres."""
        return cls(lattices.fcc_sites(size), metrics, size)

    @classmethod
    def random(cls, n, metrics, size=0.01, seed=None, min_separation=0.05):
        """``n`` random sites (:func:`lattices.random_sites`)."""
        return cls(lattices.random_sites(n, size, seed, min_separation), metrics, size)

    def snapped(self, bits=16):
        """The cell with its sites on a grid of ``2**bits`` steps per side (:func:`starvoronoi.snap_sites`
        over the cell), where sites jittered off a lattice or a tie become exactly on it; each site moves
        by at most ``2**-(bits + 1)`` of the size (8e-6 by default). A site snapped onto a ``+`` face is
        put on the ``-`` face (the same point of the tiling)."""
        a = self.size
        sites = snap_sites(self.sites, Box(np.full(3, -0.5 * a), np.full(3, 0.5 * a)), bits, periodic=True)
        return UnitCell(np.where(sites >= 0.5 * a, sites - a, sites), self.metrics, a)

    # ------------------------------------------------------------------ the periodic diagram

    @cached_property
    def copies(self):
        """``(shifts (m, 3), base (m,))``: the periodic copies the cell's diagram is built from
        (:func:`select_copies`)."""
        return select_copies(self.sites, self.metrics, self.size)

    def copy_sites(self, shifts=None, base=None):
        """Positions and metrics of copies (default: :attr:`copies`)."""
        if shifts is None:
            shifts, base = self.copies
        return self.sites[base] + self.size * shifts, [self.metrics[b] for b in base]

    @cached_property
    def periodic_diagram(self):
        """The bounded :class:`~starvoronoi.Diagram` of the copies, in a box containing the cell and every copy.

        Inside the closed cell it is the periodic diagram; outside, it is not used.

        Raises
        ------
        ValueError
            If the diagram has defects (:class:`~starvoronoi.DiagramDefectWarning`): the sites are within
            about 1e-6 of the size of a degenerate configuration; the message says to snap them.
        """
        with warnings.catch_warnings():
            warnings.simplefilter("error", DiagramDefectWarning)
            try:
                return self._tiled_diagram(*self.copies)
            except DiagramDefectWarning as warning:
                defects = str(warning).split(":")[0].removeprefix("the diagram has ")
                raise ValueError(f"the periodic diagram of these sites has {defects}: {NEAR_DEGENERATE}") from None

    def _tiled_diagram(self, shifts, base):
        sites, metrics = self.copy_sites(shifts, base)
        a = self.size
        lo = np.minimum(sites.min(axis=0), -0.5 * a) - DOMAIN_MARGIN * a
        hi = np.maximum(sites.max(axis=0), 0.5 * a) + DOMAIN_MARGIN * a
        return voronoi(sites, metrics, Box(lo, hi))

    def shell_mesh(self, exclude_self=True, target_edge_length=None, merge_tolerance=None):
        """The periodic shell of the cell: its triangulated interfaces (api.md).

        Parameters
        ----------
        exclude_self : bool
            Drop the faces between a site and its own periodic copies (paper §3.4, interface exclusion).
        target_edge_length : float, optional
            Refine until no edge is longer than this (m). New vertices are fixed affine combinations
            (edge midpoints, recursively) of the Voronoi-derived vertices, so derivatives follow.
        merge_tolerance : float, optional
            ``δ``, relative to the cell size, in ``[0, 0.05]``: features smaller than ``δ a`` (short
            Voronoi edges, Voronoi vertices next to a cell plane or nearly on an edge) are collapsed, so
            that they make no needle or cap triangles; vertices stay fixed affine combinations of
            Voronoi-derived points. Default :data:`shell.MERGE_TOLERANCE` (``1e-2``, what it costs is
            documented there); ``0`` keeps the exact diagram.

        Returns
        -------
        ShellMesh

        Raises
        ------
        ValueError
            If nothing is left (e.g. one site with ``exclude_self``), the bad arguments, or sites a jitter
            away from a lattice or a tie that the diagram does not resolve (the message says to use
            :meth:`snapped`).
        RuntimeError
            If the cut-out diagram is not periodic or not conforming, or the shell would have a free edge
            or stacked triangles (a bug; the message says where).
        """
        return build_shell(self, exclude_self=exclude_self, target_edge_length=target_edge_length,
                           merge_tolerance=merge_tolerance)

    def strut_network(self, exclude_self=True, merge_tolerance=None):
        """The periodic network of the cell's Voronoi edges (api.md, "Struts"; :mod:`.struts`).

        Parameters
        ----------
        exclude_self : bool
            Drop the struts that bound only faces between a site and its own copies.
        merge_tolerance : float, optional
            As for :meth:`shell_mesh` (default :data:`shell.MERGE_TOLERANCE`): Voronoi vertices closer
            than ``merge_tolerance * size`` are one node, so no strut is shorter.

        Returns
        -------
        StrutNetwork

        Raises
        ------
        ValueError
            If no strut is left, or the bad arguments.
        """
        return build_struts(self, exclude_self=exclude_self, merge_tolerance=merge_tolerance)
