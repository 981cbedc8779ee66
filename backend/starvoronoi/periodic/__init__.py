"""Periodic unit cells and their metamaterial shells (paper §3.4, math.md §5)."""

from .lattices import bcc_sites, fcc_sites, random_sites, sc_sites
from .shell import MERGE_TOLERANCE, ShellMesh
from .unit_cell import UnitCell

__all__ = ["MERGE_TOLERANCE", "ShellMesh", "UnitCell", "bcc_sites", "fcc_sites", "random_sites", "sc_sites"]
