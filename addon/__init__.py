"""starvoronoi for Blender: star-shaped Voronoi metamaterials in the 3D View sidebar (N panel > StarVoronoi).

Unit cells, infills of mesh objects (bounded or graded), stretch-test animations and stiffness profiles,
and inverse design. The computing runs in the starvoronoi backend, in a separate Python process kept
alive between jobs (Blender's own Python on the wheels the extension bundles, or an interpreter set in
the add-on preferences) through the job protocol of ``starvoronoi.jobs``, so Blender stays responsive;
small jobs may run in Blender's own Python when starvoronoi imports there.

Modules: :mod:`.client` (job protocol client), :mod:`.meshdata` (array work), :mod:`.properties`
(settings -> job parameters), :mod:`.scene_objects` (results -> Blender data), :mod:`.operators`,
:mod:`.panels`, :mod:`.preferences`, :mod:`.build` (the extension .zip); the catalog browser and grading by
target: :mod:`.catalog_properties`, :mod:`.catalog_operators`, :mod:`.catalog_panels`.
"""

import bpy

from . import (catalog_operators, catalog_panels, catalog_properties, operators, panels, preferences,
               properties)

_CLASSES = (preferences.classes + properties.classes + catalog_properties.classes + operators.classes
            + catalog_operators.classes + panels.classes + catalog_panels.classes)


def register():
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    properties.register_properties()
    catalog_properties.register_properties()


def unregister():
    operators.stop_all()
    catalog_properties.unregister_properties()
    properties.unregister_properties()
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
