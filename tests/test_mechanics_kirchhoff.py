"""The Kirchhoff-weighted hinge energy (``Material(bending="kirchhoff")``).

Oracles: pure cylindrical bending of flat periodic plates (several triangulations and refinements) against
the plate's ``D kappa^2 A / 2``; the hinge weight against an independent computation (the plate's
piecewise-linear interpolant unfolded in the plane, directions averaged numerically); element derivatives
and the homogenized energy's rest sensitivities against finite differences; the spec round trip.
"""

import json

import numpy as np
import pytest
from scipy.spatial import Delaunay

from starvoronoi import specs
from starvoronoi.mechanics import Homogenization, Material, NewtonOptions, PeriodicShell
from starvoronoi.mechanics import _shell_kernels as kernels
from starvoronoi.mechanics.energy import ShellEnergy, hinge_parameters
from starvoronoi.mechanics.meshes import corrugated_sheet, cubic_foam
from starvoronoi.specs import MaterialSpec

import naive
from test_mechanics_shell_cell import perturbed

A = 0.01
MATERIAL = Material(bending="kirchhoff")
KIRCHHOFF = hinge_parameters(MATERIAL)
PAPER = hinge_parameters(Material())
ANGLES = np.pi * np.arange(4) / 4
"""Cylinder directions; their mean of a degree-4 trigonometric polynomial is its average over all directions."""


# ----------------------------------------------------------------------------- flat periodic plates


def _hinges(points, triangles):
    """Hinges ``(nh, 4, 2)`` (edge, then the two opposite vertices) of the edges whose midpoint is in ``[0, 1)^2``."""
    opposite = {}
    for t in triangles:
        for k in range(3):
            a, b, c = t[k], t[(k + 1) % 3], t[(k + 2) % 3]
            opposite.setdefault((min(a, b), max(a, b)), []).append(c)
    hinges = []
    for (a, b), wings in opposite.items():
        middle = 0.5 * (points[a] + points[b])
        if len(wings) == 2 and np.all((middle >= 0) & (middle < 1)):
            hinges.append(points[[a, b, *wings]])
    return np.array(hinges)


def _tiled(points):
    """``points`` in the unit square and their eight periodic neighbours."""
    offsets = np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1)], dtype=float)
    return (points[None] + offsets[:, None]).reshape(-1, 2)


def square_grid(n):
    """Right isosceles triangles: an ``n x n`` grid of squares, each cut along one diagonal (unit cell)."""
    ij = np.arange(-n, 2 * n + 1)
    points = np.stack(np.meshgrid(ij, ij, indexing="ij"), -1).reshape(-1, 2) / n
    m = ij.size
    corner = np.arange(m * m).reshape(m, m)[:-1, :-1].ravel()
    quads = np.stack([corner, corner + m, corner + m + 1, corner + 1], axis=1)
    return _hinges(points, np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]))


def delaunay_plate(n, jitter, seed):
    """The periodic Delaunay triangulation of an ``n x n`` grid of points moved by ``jitter`` grid steps (or of
    ``n^2`` uniform random points for ``jitter = None``)."""
    rng = np.random.default_rng(seed)
    if jitter is None:
        points = rng.random((n * n, 2))
    else:
        g = (np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2) + 0.5) / n
        points = np.mod(g + jitter / n * rng.standard_normal(g.shape), 1.0)
    tiled = _tiled(points)
    return _hinges(tiled, Delaunay(tiled).simplices)


def _cylinder(flat, kappa, angle):
    """Isometric wrap of the plane onto a cylinder of curvature ``kappa`` curved along the direction ``angle``."""
    d = np.array([np.cos(angle), np.sin(angle)])
    u, v = flat @ d, flat @ np.array([-d[1], d[0]])
    return np.column_stack([np.sin(kappa * u) / kappa, v, (1.0 - np.cos(kappa * u)) / kappa])


def bending_ratio(hinges, area, params, kappa, angle):
    """Hinge energy of the wrapped plate over the Kirchhoff plate's ``D kappa^2 area / 2``."""
    rest = np.concatenate([hinges, np.zeros((*hinges.shape[:2], 1))], axis=2)
    constants = kernels.all_constants(rest, kernels.HINGE, params)
    total = 0.0
    for flat, c in zip(hinges, constants):
        total += kernels.element_energy(_cylinder(flat, kappa, angle), kernels.HINGE, c, 0)[0]
    return total / (0.5 * MATERIAL.flexural_rigidity * kappa**2 * area)


_LATTICE = np.array([[1.0, 0.0], [0.5, np.sqrt(3.0) / 2.0]])
_E1, _E2 = _LATTICE


def equilateral_hinges(edge):
    """The three hinges at a vertex of an equilateral mesh (one of each direction) and the area per vertex."""
    hinges = [(_E1, _E2, _E1 - _E2), (_E2, _E2 - _E1, _E1), (_E2 - _E1, -_E1, _E2)]
    return edge * np.array([[[0.0, 0.0], e, u, v] for e, u, v in hinges]), np.sqrt(3.0) / 2.0 * edge**2


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.0, 2.0])
def test_equilateral_meshes_bend_like_the_plate_in_every_direction(angle):
    radius = A
    errors = []
    for edge in radius * np.array([0.2, 0.1, 0.05]):
        hinges, area = equilateral_hinges(edge)
        errors.append(abs(bending_ratio(hinges, area, KIRCHHOFF, 1.0 / radius, angle) - 1.0))
        # the paper's hinge energy: three times the plate on the same mesh
        assert bending_ratio(hinges, area, PAPER, 1.0 / radius, angle) == pytest.approx(3.0, rel=0.03)
    assert errors[-1] < 1e-3
    np.testing.assert_allclose(np.array(errors[:-1]) / errors[1:], 4.0, rtol=0.05)  # O(edge^2)


@pytest.mark.parametrize("plate", ["square grid", "jittered grid", "random points"])
def test_irregular_meshes_bend_like_the_plate_on_average_over_directions(plate):
    build = {"square grid": square_grid, "jittered grid": lambda n: delaunay_plate(n, 0.25, 1),
             "random points": lambda n: delaunay_plate(n, None, 2)}[plate]
    kappa = 0.5  # per unit cell: kappa l = 0.06 .. 0.03
    errors = []
    for n in (8, 16):
        hinges = build(n)
        ratios = [bending_ratio(hinges, 1.0, KIRCHHOFF, kappa, angle) for angle in ANGLES]
        errors.append(abs(np.mean(ratios) - 1.0))
        paper = np.mean([bending_ratio(hinges, 1.0, PAPER, kappa, angle) for angle in ANGLES])
        assert paper > 2.9  # the paper's weight: 3 to 5 times the plate on these meshes
    assert errors[-1] < 2e-4 and errors[-1] < errors[0]


def independent_weight(rest):
    """The Kirchhoff weight of one flat hinge ``(4, 3)``, from its vertices unfolded into the plane.

    The dihedral angle of a curvature ``S`` is the jump of the normal slope of the piecewise linear
    interpolant of ``x^T S x / 2`` across the edge: the interpolant on a wing has the slope
    ``d/dn (I f) = d/dn f(mid) +- (apex - x0)^T S (apex - x1) / (2 h)``. The mean of ``theta^2`` over cylinders
    ``S = d d^T`` is taken numerically here (64 directions).
    """
    x0, x1, a, b = rest
    t = (x1 - x0) / np.linalg.norm(x1 - x0)

    def planar(p):  # unfolded coordinates (along the edge, distance from its line)
        r = p - x0
        return np.array([r @ t, np.linalg.norm(r - (r @ t) * t)])

    e, pa, pb = planar(x1), planar(a), planar(b) * [1.0, -1.0]  # wing B on the other side
    heights = pa[1], -pb[1]
    area = 0.5 * e[0] * (heights[0] + heights[1])
    total = []
    for phi in np.linspace(0.0, np.pi, 64, endpoint=False):
        d = np.array([np.cos(phi), np.sin(phi)])
        jump = sum((apex @ d) * ((apex - e) @ d) / (2 * h) for apex, h in ((pa, heights[0]), (pb, heights[1])))
        total.append(jump**2)
    return area / 3.0 / np.mean(total)


def test_the_weight_is_the_unfolded_interpolants(rng=np.random.default_rng(5)):
    for _ in range(5):
        flat = np.array([[0.0, 0.0], [1.0, 0.0], [rng.uniform(-0.5, 1.5), rng.uniform(0.2, 1.5)],
                         [rng.uniform(-0.5, 1.5), -rng.uniform(0.2, 1.5)]])
        fold = rng.uniform(-2.0, 2.0)  # the weight depends on the unfolded wings only
        rest = np.column_stack([flat, np.zeros(4)])
        rest[3] = [flat[3, 0], flat[3, 1] * np.cos(fold), -flat[3, 1] * np.sin(fold)]
        constants = kernels.element_constants(rest, kernels.HINGE, np.array([1.0, kernels.KIRCHHOFF_HINGE]))
        assert constants[1] == pytest.approx(independent_weight(rest), rel=1e-12)


# ----------------------------------------------------------------------------- derivatives




def _energy(x, X, order):
    return kernels.element_energy(x, kernels.HINGE, kernels.element_constants(X, kernels.HINGE, KIRCHHOFF), order)


@pytest.mark.parametrize("seed", range(3))
def test_element_derivatives_match_finite_differences(seed):
    rng = np.random.default_rng(seed)
    fold = rng.uniform(-2.5, 2.5)
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.3, 1.0, 0], [0.6, -np.cos(fold), np.sin(fold)]])
    X[2, :2] += rng.normal(scale=0.1, size=2)
    X = 1e-3 * X + rng.normal(scale=1e-3, size=3)
    x = X + 1.5e-4 * rng.normal(size=X.shape)
    energy, gradient, hessian = _energy(x, X, 2)
    assert energy > 0
    h = 1e-9
    np.testing.assert_allclose(gradient, naive.central_difference(lambda z: _energy(z, X, 0)[0], x, h), rtol=0,
                               atol=1e-6 * np.abs(gradient).max())
    np.testing.assert_allclose(hessian, naive.central_difference(lambda z: _energy(z, X, 1)[1], x, h), rtol=0,
                               atol=1e-6 * np.abs(hessian).max())
    rest_gradient, mixed = kernels.element_rest_derivatives(x, X, kernels.HINGE, KIRCHHOFF)
    np.testing.assert_allclose(rest_gradient, naive.central_difference(lambda Z: _energy(x, Z, 0)[0], X, h), rtol=0,
                               atol=1e-6 * np.abs(rest_gradient).max())
    np.testing.assert_allclose(mixed, naive.central_difference(lambda Z: _energy(x, Z, 1)[1], X, h), rtol=0,
                               atol=1e-6 * np.abs(mixed).max())


def test_energy_sensitivity_of_a_stretch_matches_finite_differences():
    shell = perturbed(cubic_foam(A, 2, 0.05), 0.01, 21)
    tight = NewtonOptions(tolerance=1e-12)
    direction = np.array([1.0, 0.35, -0.2])

    def stretched(s):
        return Homogenization(s, MATERIAL, tight).stretch(direction, 0.05)

    result = stretched(shell)
    assert result.converged
    sens = Homogenization(shell, MATERIAL, tight).sensitivities(result)
    delta = np.random.default_rng(0).normal(size=shell.rest_vertices.shape)[shell.periodic_source]
    h = 1e-6 * A

    def moved(sign):
        return PeriodicShell(shell.rest_vertices + sign * h * delta, shell.triangles, shell.size,
                             shell.periodic_source, shell.periodic_shift)

    fd = (stretched(moved(1)).energy - stretched(moved(-1)).energy) / (2 * h)
    assert np.sum(sens.energy * delta) == pytest.approx(fd, rel=1e-5)


# ----------------------------------------------------------------------------- the option's path


def test_only_the_bending_energy_changes():
    sheet = corrugated_sheet(A, 8, 0.05)
    energies = {}
    for bending in ("hinge", "kirchhoff"):
        energy = ShellEnergy(sheet, Material(bending=bending))
        y = sheet.rest_vertices[energy.topology.free] * [1.0, 1.0, 0.6]  # flattened waves
        energies[bending] = energy.evaluate(y, np.eye(3), np.zeros((9, 6)), order=0)
    assert energies["kirchhoff"].stretch == energies["hinge"].stretch
    # A ruled grid bent across its rulings: the paper's hinges give 3 plates; the Kirchhoff weights, exact
    # only on average over directions on such a grid (test_irregular_meshes_...), 0.78 plates on the flat grid
    # and less on these waves' stretched squares (measured 0.224 of the paper's).
    assert 0.2 < energies["kirchhoff"].bend / energies["hinge"].bend < 0.775 / 3.0


def test_the_material_spec_round_trips_the_bending_model():
    spec = MaterialSpec.from_dict({"thickness": 1e-4, "bending": "kirchhoff"})
    assert spec.material() == Material(thickness=1e-4, bending="kirchhoff")
    assert MaterialSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert "bending" not in MaterialSpec().to_dict()  # files written before the option read alike
    assert specs.json_schema()["$defs"]["material"]["properties"]["bending"]["enum"] == ["hinge", "kirchhoff"]
    with pytest.raises(ValueError, match=r"material\.bending: must be one of 'hinge', 'kirchhoff', got 'plate'"):
        MaterialSpec.from_dict({"bending": "plate"})
    with pytest.raises(ValueError, match="bending must be one of"):
        Material(bending="Kirchhoff")


def test_design_configs_and_job_payloads_take_the_bending_model():
    import tomllib
    from pathlib import Path

    from starvoronoi.design import build, validate_config

    config = tomllib.loads((Path(__file__).parents[1] / "sample_files/design/table2_axial.toml").read_text())
    assert "bending" not in validate_config(config)["material"]  # left out when not given
    config["material"] = {**config.get("material", {}), "bending": "kirchhoff"}
    assert build(validate_config(config))["material"].bending == "kirchhoff"
    config["material"]["bending"] = "plate"
    with pytest.raises(ValueError, match="bending"):
        validate_config(config)
    assert specs.material_from_spec({"bending": "kirchhoff"}) == Material(bending="kirchhoff")  # job payloads
