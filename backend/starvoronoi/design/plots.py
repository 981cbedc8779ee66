"""PNG plots of design runs (matplotlib, headless Agg backend): objective history, stiffness profile
surfaces coloured by relative deviation from the target (paper Table 2), stress-strain curves (Table 3),
transverse strains (Fig. 4), stiffness per weight against the Hashin-Shtrikman bound."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import cm, colors  # noqa: E402

from starvoronoi.mechanics.bounds import hashin_shtrikman_upper  # noqa: E402


def hemisphere_grid(n_theta):
    """Polar angles ``(n_theta,)`` in ``[0, pi/2]`` and azimuths ``(2 n_theta,)`` in ``[0, 2 pi)`` of a surface
    grid, and its unit directions ``(n_theta, 2 n_theta, 3)``."""
    theta = np.linspace(0.0, 0.5 * np.pi, n_theta)
    phi = np.linspace(0.0, 2.0 * np.pi, 2 * n_theta, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return theta, phi, np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def full_sphere(values):
    """Values ``(n_theta, 2 n_theta)`` on the upper hemisphere grid -> ``(2 n_theta - 1, 2 n_theta + 1)`` on the
    whole sphere (polar angles to ``pi``, azimuth closed at ``2 pi``), using ``U(-d) = U(d)``."""
    n_theta, n_phi = values.shape
    lower = np.roll(values[-2::-1], n_phi // 2, axis=1)  # (pi - theta, phi) is (theta, phi + pi)
    sphere = np.vstack([values, lower])
    return np.hstack([sphere, sphere[:, :1]])


def sphere_directions_grid(n_theta):
    """Unit directions on the whole-sphere grid of :func:`full_sphere`."""
    theta = np.linspace(0.0, np.pi, 2 * n_theta - 1)
    phi = np.linspace(0.0, 2.0 * np.pi, 2 * n_theta + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def plot_profiles(path, panels, n_theta):
    """Stiffness-profile surfaces, one panel per design.

    Parameters
    ----------
    path : str or Path
    panels : list of dict
        ``title``, ``surface`` (hemisphere-grid energies divided by the fitted scale ``w*``, shape
        ``(n_theta, 2 n_theta)``), ``target`` (same grid, ``Ubar``), ``points`` ``(k, 3)`` target points
        ``Ubar_i d_i``.
    n_theta : int
    """
    d = sphere_directions_grid(n_theta)
    deviations = [full_sphere(p["surface"] / p["target"] - 1.0) for p in panels]
    limit = max(max(float(np.abs(dv).max()) for dv in deviations), 1e-3)
    norm = colors.TwoSlopeNorm(vmin=-limit, vcenter=0.0, vmax=limit)
    fig = plt.figure(figsize=(5.2 * len(panels), 5.0))
    for k, (panel, deviation) in enumerate(zip(panels, deviations)):
        ax = fig.add_subplot(1, len(panels), k + 1, projection="3d")
        xyz = full_sphere(panel["surface"])[..., None] * d
        ax.plot_surface(xyz[..., 0], xyz[..., 1], xyz[..., 2], facecolors=cm.coolwarm(norm(deviation)),
                        rstride=1, cstride=1, linewidth=0, antialiased=False, shade=False, alpha=0.85)
        pts = np.asarray(panel["points"])
        both = np.vstack([pts, -pts])  # the profile is symmetric: mark both ends
        ax.scatter(both[:, 0], both[:, 1], both[:, 2], color="k", s=8, depthshade=False)
        r = float(np.abs(xyz).max())
        ax.set_xlim(-r, r), ax.set_ylim(-r, r), ax.set_zlim(-r, r)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x"), ax.set_ylabel("y"), ax.set_zlabel("z")
        ax.set_title(panel["title"])
    mappable = cm.ScalarMappable(norm=norm, cmap="coolwarm")
    fig.subplots_adjust(left=0.02, right=0.88, wspace=0.05)
    fig.colorbar(mappable, cax=fig.add_axes([0.91, 0.2, 0.015, 0.6]), label="U / (w* Ubar) - 1")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_stress_strain(path, strains, target, curves):
    """``sqrt(U)`` against strain: the scaled target (line) and each design's measured points.

    Parameters
    ----------
    path : str or Path
    strains : (k,) float array
    target : callable
        ``target(eps) -> Ubar`` for plotting the target shape densely.
    curves : list of dict
        ``label``, ``energies`` ``(k,)`` (J), ``scale`` (``w*`` of that design).
    """
    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    dense = np.linspace(0.0, float(strains[-1]), 200)
    for k, curve in enumerate(curves):
        color = f"C{k}"
        ax.plot(dense, np.sqrt(curve["scale"] * target(dense)), color=color, linestyle="--", linewidth=1,
                label=f"target (scaled to {curve['label']})")
        ax.plot(np.concatenate([[0.0], strains]), np.sqrt(np.concatenate([[0.0], curve["energies"]])), "o-",
                color=color, label=curve["label"])
    ax.set_xlabel("strain")
    ax.set_ylabel("sqrt(U)  [J^1/2]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_history(path, history):
    """Objective per iteration (log scale), accepted steps marked by kind; the best so far where it differs."""
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    it = [h["iteration"] for h in history]
    obj = [h["objective"] for h in history]
    ax.semilogy(it, obj, "-", color="0.5")
    best = np.minimum.accumulate(obj)
    if np.any(best < obj):  # hops or Adam moved away from the best
        ax.semilogy(it, best, "-", color="k", linewidth=1.5, label="best")
    markers = (("gn", "o"), ("mma", "s"), ("gn+mma", "^"), ("adam", "."), ("jump", "+"), ("restart", "D"),
               ("hop", "x"), ("start", "*"))
    for kind, marker in markers:
        sel = [(h["iteration"], h["objective"]) for h in history if h["step"] == kind and h["accepted"]]
        if sel:
            ax.semilogy(*zip(*sel), marker, linestyle="none", label=kind)
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_transverse(path, reports):
    """Bar chart of the transverse strains ``eps_y``, ``eps_z`` (stretch ``eps_x`` along x) of each design."""
    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    width = 0.8 / len(reports)
    for k, (label, report) in enumerate(reports.items()):
        values = [report["strain_x"], report["strain_y"], report["strain_z"]]
        ax.bar(np.arange(3) + k * width, values, width, label=label)
    ax.set_xticks(np.arange(3) + 0.4 - width / 2, ["eps_x", "eps_y", "eps_z"])
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_specific_stiffness(path, designs, poisson_ratio):
    """Hill's ``E_H / E_s`` against relative density (log-log) of each design, with the Hashin-Shtrikman upper
    bound and the Voigt bound ``rho`` of a solid with Poisson's ratio ``poisson_ratio``.

    Parameters
    ----------
    path : str or Path
    designs : dict
        ``{label: stiffness report}`` (:func:`~starvoronoi.design.density.stiffness_report`).
    poisson_ratio : float
    """
    rho = np.geomspace(1e-3, 1.0, 200)
    bound = [hashin_shtrikman_upper(r, 1.0, poisson_ratio)["youngs_modulus"] for r in rho]
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.loglog(rho, bound, "k-", label=f"Hashin-Shtrikman upper bound (nu_s = {poisson_ratio:g})")
    ax.loglog(rho, rho, "k:", linewidth=1, label="Voigt bound rho")
    for k, (label, report) in enumerate(designs.items()):
        x, y = report["relative_density"], report["specific_modulus"] * report["relative_density"]
        ax.loglog([x], [y], "o", color=f"C{k}",
                  label=f"{label}: {report['ratio_to_hs']:.2f} of HS, E_min/E_max {report['e_min_over_e_max']:.2f}")
    ax.set_xlabel("relative density rho")
    ax.set_ylabel("E_H / E_s (Hill)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def hashin_shtrikman_envelope(density, poisson_ratio, nu):
    """The largest ``E / (rho E_s)`` an isotropic porous solid of relative density ``density`` can have at
    Poisson's ratio ``nu`` (array in ``(-1, 0.5)``) under the Hashin-Shtrikman upper bounds ``K <= K_HS``,
    ``G <= G_HS``: ``E = 2 G (1 + nu) = 3 K (1 - 2 nu)``, so ``E <= min(2 G_HS (1 + nu), 3 K_HS (1 - 2 nu))``,
    which is ``E_HS`` at the bound's own ``nu``."""
    bound = hashin_shtrikman_upper(density, 1.0, poisson_ratio)
    nu = np.asarray(nu, dtype=float)
    return np.minimum(2.0 * bound["shear"] * (1.0 + nu), 3.0 * bound["bulk"] * (1.0 - 2.0 * nu)) / density


def plot_gamut(path, designs, poisson_ratio):
    """Stiffness per weight ``E_H / (rho E_s)`` against Hill's Poisson's ratio of each design, with the
    Hashin-Shtrikman envelope (:func:`hashin_shtrikman_envelope`) at the smallest and largest density among them.

    Parameters
    ----------
    path : str or Path
    designs : dict
        ``{label: stiffness report}`` (:func:`~starvoronoi.design.density.stiffness_report`).
    poisson_ratio : float
        The solid's.
    """
    nu = np.linspace(-0.999, 0.499, 600)
    densities = sorted({min(r["relative_density"] for r in designs.values()),
                        max(r["relative_density"] for r in designs.values())})
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    for density, style in zip(densities, ("k-", "k--")):
        ax.plot(nu, hashin_shtrikman_envelope(density, poisson_ratio, nu), style, linewidth=1,
                label=f"Hashin-Shtrikman, rho = {density:.3g}")
    for k, (label, report) in enumerate(designs.items()):
        ax.plot([report["hill_poisson_ratio"]], [report["specific_modulus"]], "o^sDv<>p*hX"[k % 11],
                color=f"C{k % 10}", linestyle="none",
                label=f"{label}: rho {report['relative_density']:.3f}, E_min/E_max {report['e_min_over_e_max']:.2f}")
    ax.set_xlabel("Hill's Poisson's ratio nu_H")
    ax.set_ylabel("E_H / (rho E_s)")
    ax.set_xlim(-1.0, 0.5)
    ax.set_ylim(0.0, None)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
