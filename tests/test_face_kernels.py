"""Cell-local face kernels: which piece faces other pieces of the same cell cover from the other side, and
each vertex's defining planes, against independent constructions."""

import numpy as np
import pytest

from starvoronoi.diagram._faces import covered_faces, piece_faces, select_faces
from starvoronoi.diagram._polytope import box_polytope, clip, clip_workspace, polytope_stack, push_polytope
from starvoronoi.diagram._status import ClipStatus

from naive import clip_polygon

TOL = 1e-11 * np.sqrt(3.0)


def _cut(poly, normal, offset, plane_id):
    """Both sides of ``normal . x + offset = 0`` (the kept side first)."""
    ws = clip_workspace(256)
    n = np.asarray(normal, dtype=float)
    st_in, inside = clip(poly, n, float(offset), plane_id, TOL, ws)
    st_out, outside = clip(poly, -n, -float(offset), plane_id, TOL, ws)
    assert st_in == ClipStatus.CUT and st_out == ClipStatus.CUT
    return inside, outside


def _records(pieces):
    stack = polytope_stack(1)  # (grown by the pushes)
    for n, p in enumerate(pieces):
        stack = push_polytope(stack, n, p, 0, 0, 0)
    return piece_faces(stack, len(pieces), TOL)


def _covered_planes(pieces):
    start, pts, _, _, face_plane, _, normal = _records(pieces)
    covered = covered_faces(start, pts, face_plane, normal, TOL)
    return covered, face_plane, normal, start, pts


def _unit_box():
    return box_polytope(np.zeros(3), np.ones(3), np.arange(6, dtype=np.int64))


def test_the_two_sides_of_one_cut_cover_each_other():
    left, right = _cut(_unit_box(), [1, 0, 0], -0.5, 10)
    covered, plane, _, _, _ = _covered_planes([left, right])
    assert covered[plane == 10].all() and covered.sum() == 2
    assert not covered[plane != 10].any()


def test_a_face_covered_by_several_faces_and_only_by_all_of_them():
    left, right = _cut(_unit_box(), [1, 0, 0], -0.5, 10)
    low, high = _cut(right, [0, 1, 0], -0.3, 11)
    covered, plane, normal, _, _ = _covered_planes([left, low, high])
    on_cut = plane == 10
    assert covered[on_cut].all() and on_cut.sum() == 3  # left's face and the two halves across it
    # without one half, left's face is only partly covered; the other half still is
    covered, plane, normal, _, _ = _covered_planes([left, low])
    left_face = (plane == 10) & (normal[:, 0] > 0)
    low_face = (plane == 10) & (normal[:, 0] < 0)
    assert not covered[left_face].any() and covered[low_face].all()
    # the internal face between the halves has nothing across it once one half is gone
    assert not covered[plane == 11].any()


@pytest.mark.parametrize("corner", [1e-3, 1e-7, 1e-9])
def test_a_small_uncovered_corner_keeps_the_face(corner):
    """A corner of the far side missing (another cell's, say), however small above the clip tolerance,
    keeps the face in the global matching (an area criterion would have dropped it)."""
    left, right = _cut(_unit_box(), [1, 0, 0], -0.5, 10)
    # cut a small tetrahedron, x + y + z <= 0.5 + corner, off the right piece at the cut face's corner
    tip, rest = _cut(right, np.ones(3) / np.sqrt(3.0), -(0.5 + corner) / np.sqrt(3.0), 12)
    covered, plane, normal_f, _, _ = _covered_planes([left, rest])
    left_face = (plane == 10) & (normal_f[:, 0] > 0)
    assert not covered[left_face].any()
    covered, plane, normal_f, _, _ = _covered_planes([left, rest, tip])
    assert covered[(plane == 10)].all()


def test_random_tilings_against_the_area_of_what_is_across():
    """A box cut by random planes into convex pieces, some of them removed: a face is covered exactly when
    the faces across it, from the pieces left, add up to its area (they tile what is across it)."""
    rng = np.random.default_rng(5)
    for trial in range(20):
        pieces = [_unit_box()]
        for k in range(6):
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            offset = -n @ rng.uniform(0.2, 0.8, 3)
            grown = []
            for p in pieces:
                ws = clip_workspace(256)
                for sign in (1.0, -1.0):
                    st, part = clip(p, sign * n, sign * offset, 20 + k, TOL, ws)
                    assert st != ClipStatus.INCONSISTENT
                    if st != ClipStatus.EMPTY:
                        grown.append(part)
            pieces = grown
        kept = [p for p in pieces if rng.random() > 0.25]
        start, pts, vpl, epl, plane, cone, normal = _records(kept)
        covered = covered_faces(start, pts, plane, normal, TOL)
        for f in range(len(plane)):
            across = np.flatnonzero((plane == plane[f]) & (normal @ normal[f] < 0))
            area = _area(pts[start[f]:start[f + 1]], normal[f])
            overlap = sum(_overlap_area(pts[start[f]:start[f + 1]], pts[start[g]:start[g + 1]], normal[f])
                          for g in across)
            assert covered[f] == (overlap > area * (1 - 1e-9)), (trial, f, overlap, area)
        # selecting keeps every record of the faces kept, in order
        sel = select_faces(start, pts, vpl, epl, plane, cone, normal, ~covered)
        rows = np.concatenate([np.arange(start[f], start[f + 1]) for f in np.flatnonzero(~covered)])
        assert np.array_equal(sel[1], pts[rows]) and np.array_equal(sel[4], plane[~covered])
        assert np.array_equal(np.diff(sel[0]), np.diff(start)[~covered])


def _basis(normal):
    u = np.cross(np.eye(3)[np.argmin(np.abs(normal))], normal)
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def _area(poly, normal):
    u, v = _basis(normal)
    x, y = poly @ u, poly @ v
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _overlap_area(a, b, normal):
    """Area of the intersection of two coplanar convex polygons (clipping in the plane's basis)."""
    u, v = _basis(normal)
    pa = np.column_stack([a @ u, a @ v])
    pb = np.column_stack([b @ u, b @ v])
    if _signed(pb) < 0:
        pb = pb[::-1]
    poly = list(pa)
    for k in range(len(pb)):
        p, q = pb[k], pb[(k + 1) % len(pb)]
        poly = clip_polygon(poly, lambda s: (q[0] - p[0]) * (s[1] - p[1]) - (q[1] - p[1]) * (s[0] - p[0]))
        if len(poly) < 3:
            return 0.0
    return abs(_signed(np.array(poly)))


def _signed(p):
    return 0.5 * (np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))


def test_small_linear_algebra_of_vertex_definitions():
    """The 3 x 3 solve and smallest eigenvalue used per vertex, against LAPACK, down to near-singular."""
    from numba import njit

    from starvoronoi.diagram._definitions import _smallest_eigenvalue, _solve3

    @njit
    def solve(a, b):
        x = np.empty(3)
        _solve3(a.copy(), b.copy(), x)
        return x

    smallest = njit(lambda g: _smallest_eigenvalue(g))
    rng = np.random.default_rng(2)
    for k in range(300):
        a = rng.normal(size=(3, 3))
        if k % 3 == 1:
            a[2] = a[0] + 10.0 ** rng.uniform(-9, -3) * rng.normal(size=3)  # nearly dependent rows
        if k % 3 == 2:
            a = np.diag(rng.uniform(-2, 2, 3))[rng.permutation(3)]  # needs pivoting
        b = rng.normal(size=3)
        expected = np.linalg.solve(a, b)
        cond = np.linalg.cond(a)
        assert np.allclose(solve(a, b), expected, rtol=0, atol=1e-14 * cond * (1 + np.abs(expected).max()))
        g = a.T @ a
        assert abs(smallest(g) - np.linalg.eigvalsh(g)[0]) <= 1e-13 * np.abs(g).max()


def test_a_covering_face_with_a_repeated_vertex():
    """Coincident vertices (jittered lattices put them within rounding of each other) give an edge of no
    length: it cuts nothing, and the faces still cover each other."""
    square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    across = square[[0, 3, 3, 2, 1]]  # reversed, one corner twice
    start = np.array([0, 4, 9], dtype=np.int64)
    pts = np.vstack([square, across])
    normal = np.array([[0.0, 0, 1], [0, 0, -1]])
    covered = covered_faces(start, pts, np.array([7, 7], dtype=np.int64), normal, TOL)
    assert covered.all()
    half = np.array([[0.0, 0, 0], [0, 1, 0], [0, 1, 0], [0.5, 1, 0], [0.5, 0, 0]])
    pts = np.vstack([square, half])
    covered = covered_faces(start, pts, np.array([7, 7], dtype=np.int64), normal, TOL)
    assert not covered[0] and covered[1]
