"""Site layouts: lattices clipped to any closed mesh, jittered and random sites, with a boundary clearance."""

import os
import sys

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import grading
from starvoronoi.geometry.shapes import holed_box_domain, l_shape_domain

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

BASES = {  # written out again here, in units of the cell size
    "sc": [(0, 0, 0)],
    "bcc": [(0, 0, 0), (0.5, 0.5, 0.5)],
    "fcc": [(0, 0, 0), (0, 0.5, 0.5), (0.5, 0, 0.5), (0.5, 0.5, 0)],
}


def brute_lattice(lattice, a, origin, rotation, lo, hi, span=40):
    """Every lattice point with cell indices in [-span, span]^3 inside the axis-aligned box (lo, hi)."""
    ks = np.arange(-span, span + 1)
    cells = np.array(np.meshgrid(ks, ks, ks, indexing="ij")).reshape(3, -1).T
    points = np.vstack([origin + (a * (cells + np.array(b))) @ rotation.T for b in BASES[lattice]])
    return points[np.all((points > lo) & (points < hi), axis=1)]


def same_point_sets(p, q):
    assert len(p) == len(q)
    order_p, order_q = np.lexsort(np.round(p, 9).T), np.lexsort(np.round(q, 9).T)
    np.testing.assert_allclose(p[order_p], q[order_q], atol=1e-12)


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
def test_lattice_in_a_box_is_every_lattice_point_clear_of_the_faces(lattice):
    lo, hi = np.array([-1.0, -0.5, 0.0]), np.array([1.3, 0.7, 0.9])
    a, origin, clearance = 0.3, np.array([0.05, -0.02, 0.11]), 0.045
    layout = grading.lattice_layout(sv.Box(lo, hi), lattice, a, origin, clearance=clearance)
    expected = brute_lattice(lattice, a, origin, np.eye(3), lo + clearance, hi - clearance)
    same_point_sets(layout.sites, expected)
    assert layout.lattice == lattice and layout.cell_size == a


def test_rotated_lattice_sites_and_sublattices():
    lo, hi = np.zeros(3), np.array([1.0, 1.2, 0.8])
    euler = [0.3, -0.2, 0.7]
    rotation = naive.rotation_matrix([0.7, -0.2, 0.3])  # Rz(0.7) Ry(-0.2) Rx(0.3): extrinsic x, y, z
    layout = grading.lattice_layout(sv.Box(lo, hi), "fcc", 0.25, [0.5, 0.5, 0.5], rotation=euler, clearance=0.02)
    np.testing.assert_allclose(layout.rotation, rotation, atol=1e-14)
    same_point_sets(layout.sites, brute_lattice("fcc", 0.25, np.full(3, 0.5), rotation, lo + 0.02, hi - 0.02))
    # Same sublattice <=> the difference is a lattice vector a * R k with integer k.
    local = (layout.sites - 0.5) @ rotation / 0.25
    for s in range(4):
        members = local[layout.sublattice == s]
        np.testing.assert_allclose(members - BASES["fcc"][s], np.round(members - BASES["fcc"][s]), atol=1e-9)
        np.testing.assert_array_equal(np.round(members - BASES["fcc"][s]).astype(int),
                                      layout.cell_index[layout.sublattice == s])
    i, j = np.triu_indices(len(layout), 1)
    assert np.array_equal(layout.lattice_equivalent(i, j), layout.sublattice[i] == layout.sublattice[j])


@pytest.mark.parametrize("make_domain", [l_shape_domain, holed_box_domain])
def test_non_convex_domains_keep_exactly_the_lattice_points_inside(make_domain):
    domain = make_domain(1.0)
    layout = grading.lattice_layout(domain, "bcc", 0.12, origin=[0.03, 0.01, 0.02], clearance=0.025)
    # Independent: every lattice point of the bounding box, kept by winding number and mesh distance.
    candidates = brute_lattice("bcc", 0.12, np.array([0.03, 0.01, 0.02]), np.eye(3), -1e-9, 1 + 1e-9)
    winding = naive.winding_number(candidates, domain.vertices, domain.faces)
    gap = naive.point_mesh_distance(candidates, domain.vertices, domain.faces)[0]
    same_point_sets(layout.sites, candidates[(winding > 0.5) & (gap >= 0.025)])
    if make_domain is l_shape_domain:
        assert not np.any((layout.sites[:, 0] > 0.5) & (layout.sites[:, 1] > 0.5))
    else:
        assert not np.any(np.all(np.abs(layout.sites[:, :2] - 0.5) < 1 / 6, axis=1))


def test_default_clearance_is_a_tenth_of_the_cell_and_sites_on_faces_are_dropped():
    box = sv.Box([0, 0, 0], [1, 1, 1])
    layout = grading.lattice_layout(box, "sc", 0.25)  # lattice planes on the faces x = 0, x = 1, ...
    assert layout.clearance == pytest.approx(0.025)
    same_point_sets(layout.sites, brute_lattice("sc", 0.25, np.zeros(3), np.eye(3), 0.025, 0.975))
    assert len(layout) == 27
    gap = naive.point_mesh_distance(layout.sites, box.vertices, box.faces)[0]
    assert gap.min() >= 0.025
    # The floor applies even to a tiny request.
    tiny = grading.lattice_layout(box, "sc", 0.25, origin=[1e-9, 0.1, 0.1], clearance=1e-15)
    assert tiny.clearance == pytest.approx(1e-6 * np.sqrt(3))
    assert naive.point_mesh_distance(tiny.sites, box.vertices, box.faces)[0].min() >= tiny.clearance
    assert len(tiny) == 3 * 4 * 4  # the lattice plane x = 1e-9 is dropped


def test_jitter_is_seeded_bounded_and_keeps_the_lattice_labels():
    box = sv.Box([0, 0, 0], [2, 2, 2])
    plain = grading.lattice_layout(box, "bcc", 0.5, [0.25] * 3, clearance=0.01)
    a = grading.lattice_layout(box, "bcc", 0.5, [0.25] * 3, jitter=0.2, seed=4, clearance=0.01)
    b = grading.lattice_layout(box, "bcc", 0.5, [0.25] * 3, jitter=0.2, seed=4, clearance=0.01)
    c = grading.lattice_layout(box, "bcc", 0.5, [0.25] * 3, jitter=0.2, seed=5, clearance=0.01)
    np.testing.assert_array_equal(a.sites, b.sites)
    assert not np.array_equal(a.sites, c.sites)
    # Every jittered site is within 0.2 * 0.5 of its own lattice point.
    lattice_point = 0.25 + 0.5 * (a.cell_index + np.array(BASES["bcc"])[a.sublattice])
    moved = np.linalg.norm(a.sites - lattice_point, axis=1)
    assert moved.max() <= 0.1 + 1e-12 and moved.min() > 0
    # Jitter comes before clipping: lattice points on the faces may move in, never a site out.
    assert len(a) >= len(plain)
    assert naive.point_mesh_distance(a.sites, box.vertices, box.faces)[0].min() >= 0.01
    assert np.all(naive.winding_number(a.sites, box.vertices, box.faces) > 0.5)
    sv.voronoi(a.sites, sv.Metric.icosahedron(), box)  # valid sites: apart and inside


def test_random_layout_count_separation_clearance_and_seed():
    domain = l_shape_domain(1.0)
    layout = grading.random_layout(domain, 150, seed=3, min_separation=0.06, clearance=0.03)
    again = grading.random_layout(domain, 150, seed=3, min_separation=0.06, clearance=0.03)
    np.testing.assert_array_equal(layout.sites, again.sites)
    assert len(layout) == 150 and np.all(layout.sublattice == -1)
    assert np.all(naive.winding_number(layout.sites, domain.vertices, domain.faces) > 0.5)
    assert naive.point_mesh_distance(layout.sites, domain.vertices, domain.faces)[0].min() >= 0.03
    distances = np.linalg.norm(layout.sites[:, None] - layout.sites[None], axis=2)
    assert distances[np.triu_indices(150, 1)].min() >= 0.06
    assert not layout.lattice_equivalent(0, 1)
    with pytest.raises(ValueError, match="could not place 500 random sites"):
        grading.random_layout(domain, 500, seed=0, min_separation=0.2)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"lattice": "hcp"}, "lattice must be one of"),
        ({"cell_size": 0.0}, "cell_size must be a positive"),
        ({"cell_size": float("nan")}, "cell_size must be a positive"),
        ({"jitter": 0.3}, "jitter must be a number in"),
        ({"origin": [0, 0]}, "origin must be 3"),
        ({"rotation": np.diag([1.0, 1.0, -1.0])}, "not orthonormal with determinant"),
        ({"cell_size": 5.0}, "no bcc lattice site"),
        ({"clearance": -1.0}, "clearance must be a positive"),
        ({"cell_size": 1e-4}, "MAX_LATTICE_POINTS"),
    ],
)
def test_bad_lattice_arguments_raise(kwargs, message):
    args = {"lattice": "bcc", "cell_size": 0.5, "origin": [0.1, 0.1, 0.1]} | kwargs
    with pytest.raises(ValueError, match=message):
        grading.lattice_layout(sv.Box([0, 0, 0], [1, 1, 1]), **args)


def test_layouts_need_a_domain_object():
    with pytest.raises(ValueError, match="domain must be"):
        grading.lattice_layout(([0, 0, 0], [1, 1, 1]), "sc", 0.5)
    for count in (0, 2.5, 10**9):
        with pytest.raises(ValueError, match="count must be an integer in"):
            grading.random_layout(sv.Box([0, 0, 0], [1, 1, 1]), count)
