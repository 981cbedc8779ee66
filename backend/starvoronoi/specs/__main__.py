"""``python -m starvoronoi.specs addon/payload_schema.py``: write the add-on's copy of the payload schema."""

import sys
from pathlib import Path

from starvoronoi.specs.schema import addon_module_text

if len(sys.argv) != 2:
    sys.exit("usage: python -m starvoronoi.specs addon/payload_schema.py")
Path(sys.argv[1]).write_text(addon_module_text())
