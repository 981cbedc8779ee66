"""Status codes of the cell kernels: :func:`._polytope.clip` and :func:`._cells.cell_pieces`.

Python callers compare with the enum members by name; the kernels use the plain-int copies below
(Numba freezes module-level ints as constants, which compiles exactly as a literal would).
"""

from enum import IntEnum


class ClipStatus(IntEnum):
    """What a half-space clip did."""

    INCONSISTENT = -1  # the cap could not be closed (numerically inconsistent input)
    UNCHANGED = 0  # nothing beyond the plane: the input is returned
    CUT = 1
    EMPTY = 2  # nothing strictly inside


class CellStatus(IntEnum):
    """How building a cell's pieces ended."""

    DONE = 0
    INCONSISTENT = 2  # a clip was numerically inconsistent (the code of before the names: callers may compare)
    TOO_MANY_PIECES = 3  # more than ``max_pieces``
    CAP_TOUCHED = 4  # a finished piece touches a cone cap: build the cell again without caps


CLIP_INCONSISTENT = int(ClipStatus.INCONSISTENT)
CLIP_UNCHANGED = int(ClipStatus.UNCHANGED)
CLIP_CUT = int(ClipStatus.CUT)
CLIP_EMPTY = int(ClipStatus.EMPTY)

CELL_INCONSISTENT = int(CellStatus.INCONSISTENT)
CELL_DONE = int(CellStatus.DONE)
CELL_TOO_MANY_PIECES = int(CellStatus.TOO_MANY_PIECES)
CELL_CAP_TOUCHED = int(CellStatus.CAP_TOUCHED)
