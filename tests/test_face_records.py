"""Face records (``diagram.face_records``): concatenation against a plain loop, and the domain's faces
against the domain's own planes."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.diagram.face_records import FaceRecords, domain_faces
from starvoronoi.geometry.shapes import l_shape_domain


def _random_records(rng, n_faces):
    sizes = rng.integers(3, 7, n_faces)
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    rows = int(start[-1])
    return FaceRecords(start, rng.normal(size=(rows, 3)), rng.integers(0, 99, (rows, 3)),
                       rng.integers(0, 99, rows), rng.integers(0, 99, n_faces), rng.integers(-1, 99, n_faces),
                       rng.normal(size=(n_faces, 3)))


def test_concatenated_records_hold_every_face_in_order():
    rng = np.random.default_rng(3)
    parts = [_random_records(rng, n) for n in (4, 0, 1, 7, 250)]
    whole = FaceRecords.concatenate(parts)
    faces = [(part, k) for part in parts for k in range(len(part))]
    assert len(whole) == len(faces)
    for f, (part, k) in enumerate(faces):
        rows, own = slice(whole.start[f], whole.start[f + 1]), slice(part.start[k], part.start[k + 1])
        for name in ("points", "vertex_planes", "edge_planes"):
            assert np.array_equal(getattr(whole, name)[rows], getattr(part, name)[own])
        for name in ("plane", "cone", "normal"):
            assert np.array_equal(getattr(whole, name)[f], getattr(part, name)[k])
    assert whole.start[-1] == len(whole.points)


def _plane(domain, plane_id):
    """``(normal, offset)`` of a construction plane id of ``domain`` (0..5 the box planes, then its own)."""
    if plane_id >= 6:
        return domain.plane_normals[plane_id - 6], domain.plane_offsets[plane_id - 6]
    lo, hi = domain.bounds
    axis, upper = divmod(plane_id, 2)
    normal = np.zeros(3)
    normal[axis] = 1.0 if upper else -1.0
    return normal, -(hi[axis] if upper else lo[axis]) * normal[axis]


@pytest.mark.parametrize("domain", [sv.Box([-1.0, 0.0, 2.0], [1.0, 0.5, 3.0]), l_shape_domain()],
                         ids=["box", "l_shape"])
def test_domain_faces_lie_on_their_planes(domain):
    faces = domain_faces(domain)
    size = float(np.linalg.norm(np.subtract(*domain.bounds)))
    area = 0.0
    for f in range(len(faces)):
        rows = np.arange(faces.start[f], faces.start[f + 1])
        pts = faces.points[rows]
        normal, offset = _plane(domain, faces.plane[f])
        assert np.abs(pts @ normal + offset).max() <= 1e-12 * size
        assert np.allclose(faces.normal[f], normal / np.linalg.norm(normal))
        assert faces.cone[f] == -1
        # every point lies on its three planes; every edge on the plane across it (and the face's own)
        for row, p in zip(rows, pts):
            assert faces.plane[f] in faces.vertex_planes[row]
            for q in faces.vertex_planes[row]:
                n, b = _plane(domain, q)
                assert abs(p @ n + b) <= 1e-12 * size
        for k, row in enumerate(rows):
            n, b = _plane(domain, faces.edge_planes[row])
            assert abs(pts[k] @ n + b) <= 1e-12 * size and abs(pts[(k + 1) % len(pts)] @ n + b) <= 1e-12 * size
        # counter-clockwise seen from outside: Newell's normal points along the outward normal
        area += 0.5 * np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0) @ faces.normal[f]
    corners = domain.vertices[domain.faces]
    triangle_area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    assert area == pytest.approx(0.5 * triangle_area.sum(), rel=1e-12)
