"""Regenerate the sample unit-cell tilings in this folder (2x2x2 blocks of periodic shells, OBJ).

    .venv/bin/python sample_files/cells/make_cells.py

Cells of size a = 1 cm with interface exclusion and the default sliver merging; the random cell is the
paper's kind of starting design: 3 sites, randomly rotated regular icosahedra, seeded.
"""

from pathlib import Path

import numpy as np

import starvoronoi as sv

HERE = Path(__file__).parent
SIZE = 0.01  # m


def main():
    icosahedron = sv.Metric.icosahedron()
    bcc = sv.UnitCell.bcc(icosahedron, size=SIZE)
    rng = np.random.default_rng(3)
    rotated = [icosahedron.rotated(rng.uniform(0.0, 2.0 * np.pi, 3)) for _ in range(3)]
    random3 = sv.UnitCell.random(3, rotated, size=SIZE, seed=3)
    for name, cell in (("bcc_icosahedra_2x2x2.obj", bcc), ("random3_icosahedra_2x2x2.obj", random3)):
        shell = cell.shell_mesh(exclude_self=True)
        shell.export(HERE / name, k=2)
        print(f"{name}: {len(shell.vertices)} vertices, {len(shell.triangles)} triangles per cell, "
              f"{shell.connectivity['message']}")


if __name__ == "__main__":
    main()
