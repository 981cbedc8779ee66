"""Near-degenerate inputs met in practice (finite-difference steps, tiny rotations) that once failed."""

import os
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

import starvoronoi as sv
from starvoronoi.diagram import jacobian as jm
from starvoronoi.geometry.metric_parameters import design_metrics

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402


def test_sliver_clip_of_perturbed_subdivided_octahedra():
    # One metric vertex moved by a finite-difference step (1e-6) put a piece vertex 2e-11 inside a
    # cutting plane, just beyond the clip's on-plane band: the cap could not close and the construction
    # gave up ("a clip was numerically inconsistent"). Both signs of the step must build valid diagrams.
    rng = np.random.default_rng(2026)
    domain = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    base = sv.Metric.subdivided_octahedron()
    sites = np.array([[0.37, 0.58, 0.21], [0.83, 0.14, 0.66], [0.12, 0.41, 0.88], [0.55, 0.79, 0.47],
                      [0.71, 0.33, 0.12], [0.26, 0.86, 0.63], [0.64, 0.52, 0.84], [0.18, 0.19, 0.35]])
    euler = rng.uniform(0.0, 2.0 * np.pi, (8, 3))
    radii = [rng.uniform(0.6, 1.4, len(base.vertices)) for _ in range(8)]
    metrics = list(design_metrics(base, euler, radii))
    for step in (1e-6, -1e-6):
        vertices = metrics[5].vertices.copy()
        vertices[5, 0] -= step
        perturbed = metrics[:5] + [sv.Metric(vertices, metrics[5].faces)] + metrics[6:]
        d = sv.voronoi(sites, perturbed, domain)
        naive.check_diagram(d, sites, perturbed, domain)


def test_faces_matched_in_parallel_ranges_give_a_valid_diagram(monkeypatch):
    # Large enough that face matching is split into one cluster range per thread; the ranges must hold
    # whole planes, or interfaces across a range boundary would be lost.
    from starvoronoi.diagram import _faces

    ranges = []
    match = _faces.match_faces

    def recording(*args):
        ranges.append(args[-3:-1])
        return match(*args)

    monkeypatch.setattr(_faces, "match_faces", recording)
    rng = np.random.default_rng(5)
    sites = rng.uniform(0.02, 0.98, (100, 3))
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0.0, 2.0 * np.pi, 3))
               .with_radii(rng.uniform(0.6, 1.4, 12)) for _ in sites]
    domain = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    d = sv.voronoi(sites, metrics, domain)
    if (os.cpu_count() or 1) > 1:
        assert len(ranges) > 1
    naive.check_diagram(d, sites, metrics, domain)


# the moved staircase's faces are a step away from coplanar, kept so (coplanar_tolerance=0: the Jacobian is
# that of the exact construction): a near-degenerate domain, whose diagram may come out with open cells
# (reported, see diagram.defects); only the matched vertices are compared there
def staircase():
    """A staircase of voxels: faces in one plane with opposite normals (a step's tread and the riser above)."""
    from starvoronoi.geometry.shapes import voxel_surface

    occupied = np.zeros((3, 3, 3), dtype=bool)
    for i in range(3):
        occupied[i, :3 - i, :i + 1] = True
    occupied[0, 0, :] = True
    return sv.Domain(*voxel_surface(occupied))


def assert_domain_jacobian_matches_moved_domains(d):
    """A corner where both orientations of a plane meet follows the triangle holding it: moving the domain's
    vertices (which breaks its coplanar triangles apart) moves the real diagram's vertices as predicted."""
    domain = d.domain
    inputs = jm.vertex_plane_inputs(d)
    step = 1e-6
    direction = np.random.default_rng(8).standard_normal(domain.vertices.shape)
    moved = []
    for sign in (1, -1):
        vertices = domain.vertices + sign * step * direction
        perturbed = sv.voronoi(d.sites, d.metrics, sv.Domain(vertices, domain.faces, coplanar_tolerance=0))
        expected = jm.solve_vertices(inputs, jm.stack_inputs(d.sites, [m.vertices for m in d.metrics], vertices))
        gap, nearest = cKDTree(perturbed.vertices).query(expected)
        assert gap.max() < 1e-9
        moved.append(perturbed.vertices[nearest])
    exact = (d.domain_jacobian() @ direction.ravel()).reshape(-1, 3)
    fd = (moved[0] - moved[1]) / (2 * step)
    assert np.abs(fd - exact).max() < 1e-6 * np.abs(exact).max()


@pytest.mark.filterwarnings("ignore::starvoronoi.diagram.defects.DiagramDefectWarning")
def test_domain_faces_in_one_plane_facing_opposite_ways():
    # The domain's convex split once named the leaf faces on both sides of such a plane by one of the two,
    # so one cell's boundary polygons of both orientations were merged into one face: a two-sided fin
    # outside the domain. Each leaf face must carry the domain plane facing out of it.
    domain = staircase()
    metric = sv.Metric.octahedron().rotated([0.1, 0.2, 0.3])
    for sites in ([[0.8, 2.1, 0.6], [1.45, 1.62, 1.38], [2.4, 0.55, 2.3], [0.6, 0.45, 2.7]], [[0.8, 2.1, 0.6]]):
        d = sv.voronoi(sites, metric, domain)
        naive.check_diagram(d, sites, metric, domain)
        inputs = jm.vertex_plane_inputs(d)
        assert np.abs(jm.solve_vertices(inputs, jm.diagram_inputs(d)) - d.vertices).max() < 1e-11
    assert_domain_jacobian_matches_moved_domains(d)  # (the one cell)


# the convex split's plane choice changes the leaves, and so which triangle names a corner where both
# orientations of a plane meet; the vertices and their derivatives must not depend on it (the
# fewest-cuts plane once missed the finite differences by 4e-6 relative here)
@pytest.mark.filterwarnings("ignore::starvoronoi.diagram.defects.DiagramDefectWarning")
@pytest.mark.parametrize("rule", ["first", "last", "random"])
def test_the_domain_jacobian_does_not_depend_on_the_split_order(rule, monkeypatch):
    from starvoronoi.diagram import bsp

    domain = staircase()
    metric = sv.Metric.octahedron().rotated([0.1, 0.2, 0.3])
    default = sv.voronoi([[0.8, 2.1, 0.6]], metric, domain)
    rng = np.random.default_rng(4)
    pick = {"first": lambda planes: planes[0], "last": lambda planes: planes[-1],
            "random": lambda planes: planes[rng.integers(len(planes))]}[rule]
    monkeypatch.setattr(bsp, "_fewest_cuts_plane", lambda corners, face_plane, *args: int(pick(face_plane)))
    d = sv.voronoi([[0.8, 2.1, 0.6]], metric, domain)
    naive.check_diagram(d, [[0.8, 2.1, 0.6]], metric, domain)
    gap, _ = cKDTree(default.vertices).query(d.vertices)  # the same diagram, whichever the leaves
    assert len(d.vertices) == len(default.vertices) and gap.max() < 1e-12
    assert_domain_jacobian_matches_moved_domains(d)


def test_domain_far_from_the_origin():
    # At 1e4 x its size from the origin a coordinate carries 1e-12 x size of rounding, a tenth of the clip
    # tolerance: planes through such points cut pieces inconsistently (T-junctions, triangles repeating a
    # vertex). The construction works about the domain's centre; the diagram is the same at every offset.
    from starvoronoi.geometry.shapes import holed_box_domain

    base = holed_box_domain(1.0)
    sites = np.array([[0.048083, 0.207439, 0.849866], [0.186336, 0.497268, 0.759467],
                      [0.275983, 0.89479, 0.361856], [0.198584, 0.57282, 0.313625],
                      [0.764126, 0.227891, 0.755952]])
    euler = np.array([[6.033908, 5.40674, 2.536192], [3.515937, 0.38017, 5.911783], [0.946089, 4.512497, 4.253139],
                      [5.794882, 5.917013, 4.718258], [3.645019, 3.340119, 1.082264]])
    metrics = [sv.Metric.octahedron().rotated(e) for e in euler]
    reference = sv.voronoi(sites, metrics, base)
    for offset in (1e4, -1e4):
        domain = sv.Domain(base.vertices + offset, base.faces)
        d = sv.voronoi(sites + offset, metrics, domain)
        naive.check_diagram(d, sites + offset, metrics, domain)
        assert len(d.vertices) == len(reference.vertices)
        assert np.abs(np.sort(d.vertices - offset, axis=0) - np.sort(reference.vertices, axis=0)).max() < 1e-10
        assert np.array_equal(d.sites, sites + offset) and d.domain is domain
        inputs = jm.vertex_plane_inputs(d)
        assert np.abs(jm.solve_vertices(inputs, jm.diagram_inputs(d)) - d.vertices).max() < 1e-9


def test_tilted_domain_far_from_the_origin():
    # A polytope of 1 mm at 10 m from the origin: its plane offsets shifted by n . (shift) kept the rounding
    # of n . x at 10 m (1e-12 of the domain's size, near the clip tolerance): collinear triangles and vertices
    # stored twice. The moved domain's planes are recomputed from its moved corners.
    rng = np.random.default_rng(99)
    p = rng.standard_normal((30, 3))
    vertices, faces = naive.convex_hull_mesh(0.5 * p / np.linalg.norm(p, axis=1)[:, None])
    domain = sv.Domain((vertices + 0.5) * 1e-3 + 10.0, faces)
    rng = np.random.default_rng(0)
    sites = naive.random_sites(12, domain, rng, margin=1e-6, separation=1e-6)
    metrics = [sv.Metric.tetrahedron().rotated(rng.uniform(0.0, 2.0 * np.pi, 3)) for _ in sites]
    d = sv.voronoi(sites, metrics, domain)
    naive.check_diagram(d, sites, metrics, domain)


def test_face_cut_by_a_nearly_degenerate_edge_keeps_its_plane():
    # Two sites with random non-convex metrics (from a periodic cell after a finite-difference step): a
    # face of one cell met a neighbour's face with an edge about 1e-9 long. Its line through the two end
    # points was off by 1e-5 in direction, so the cut put a vertex 8e-5 (4e-7 of the size) off the plane
    # it was labelled with, and one interface triangle went missing: both cells were open. Cut lines now
    # come from the plane across the edge where that is better conditioned.
    sites = [[19.601363134015923, -37.41751171611784, 51.04421459337117],
             [5.835638864373954, -57.460696391153164, 44.80384737640805]]
    cube = sv.Metric(
        [[-0.008105201394717279, 0.48006264002502863, 0.8517415428356574],
         [1.0483534334879612, 0.5140472522907678, 0.1718342556653456],
         [-0.5865631691386105, 0.5733723025453736, -0.014831346265983989],
         [0.11941492287915945, 0.4231214069955466, -0.48895251886989743],
         [-0.23861177300990666, -0.8454764577807785, 0.9770211816501572],
         [0.9066820651972634, -0.8862932077141529, 0.02292437859133755],
         [-0.5165596753432574, -0.25328825512196046, -0.08466868327612787],
         [0.010777296399555087, -0.6384885655493329, -1.1328238367055345]],
        [[0, 2, 6], [6, 4, 0], [0, 4, 5], [5, 1, 0], [4, 6, 5], [5, 6, 7], [3, 2, 0], [0, 1, 3], [3, 6, 2],
         [7, 6, 3], [1, 5, 3], [3, 5, 7]])
    icosahedron = sv.Metric(
        [[0.2902763760163166, -0.2603976168333813, -0.11361931004212214],
         [0.4690021460940872, 0.19071482583977384, -0.9257058224785141],
         [-0.35508238002286946, -0.9796930378609163, -1.1867714641823777],
         [-1.3889847083511582, -0.49555380261371096, -0.05359337906588804],
         [0.4732904814657764, -0.30204113028132, 0.5943049094678362],
         [0.1982294569238619, 1.3428067901446308, -0.335651685634997],
         [1.0588621148846056, 0.3777757610255276, 0.04085586658268885],
         [-0.7029805275193295, 0.44862431096302596, -0.8827274496596981],
         [-0.08750016912206997, -0.5927105765860985, 0.1481569044299048],
         [-0.48047429289867033, 0.43102029120858565, 0.1880713965565639],
         [-0.501801798075272, -0.20405196321927857, 0.9904475492142208],
         [0.270278250856384, 0.7457178907232157, 0.9033390875664954]],
        [[0, 2, 1], [1, 5, 6], [4, 0, 6], [6, 0, 1], [8, 3, 2], [8, 0, 4], [2, 0, 8], [7, 5, 1], [1, 2, 7],
         [2, 3, 7], [3, 9, 7], [7, 9, 5], [5, 9, 11], [11, 6, 5], [4, 6, 11], [10, 8, 4], [10, 9, 3],
         [3, 8, 10], [10, 11, 9], [4, 11, 10]])
    domain = sv.Box([-83.10651900620252, -59.960696391153164, -57.69615262359195],
                    [58.335638864373955, 65.08248828388216, 53.54421459337117])
    d = sv.voronoi(sites, [cube, icosahedron], domain)
    assert (d.vertex_planes >= 0).all()  # every vertex lies on the planes it is labelled with
    naive.check_diagram(d, sites, [cube, icosahedron], domain)


def test_ear_whose_apex_lies_on_its_diagonal_is_not_cut():
    # Two sites 1e-6 x the size apart: a boundary loop had a vertex 4e-12 off the line of its neighbours
    # (within the weld tolerance, though its corner was not flat by area). Ear clipping cut that corner,
    # leaving a flat triangle and a T-junction on the new diagonal.
    sites = np.array([[-2.37653837469281, -2.12196252979023, -2.69497002905665],
                      [-2.37653797627738, -2.12196344324488, -2.69497011191639]])
    domain = sv.Box([-3.0] * 3, [-2.0] * 3)
    metric = sv.Metric.subdivided_octahedron()
    d = sv.voronoi(sites, metric, domain)
    naive.check_diagram(d, sites, metric, domain)
