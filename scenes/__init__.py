"""The scenes: each a module that follows :class:`warpballoon.protocol.Scene`.

The built-in scenes live in this package (installed as ``warpballoon.scenes``).  Another
package adds its own under the entry-point group ``warpballoon.scenes``, one entry per
scene, its value the scene's module, e.g. in its ``pyproject.toml``::

    [project.entry-points."warpballoon.scenes"]
    my_balloon = "mypackage.my_balloon"

``python -m warpballoon.scenes`` lists every scene with the hooks it declares.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from warpballoon.protocol import check_scene

BUILTIN = ("bubble_inflation", "spherical_balloon", "catheter_free_inflation", "balloon_between_plates",
           "catheter_wrinkled_lumen")
ENTRY_POINT_GROUP = "warpballoon.scenes"


def available() -> dict[str, str]:
    """Scene name -> module path: the built-in scenes, then the registered ones (a
    registered name never replaces a built-in one)."""
    found = {name: f"{__name__}.{name}" for name in BUILTIN}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep.value)
    return found


def names() -> list[str]:
    return list(available())


def load_scene(name: str):
    """The scene module called ``name``, checked against the protocol (ValueError for an
    unknown name, TypeError for a module that is not a scene)."""
    modules = available()
    if name not in modules:
        raise ValueError(f"unknown scene {name!r}; available: {', '.join(modules)}")
    scene = importlib.import_module(modules[name])
    check_scene(scene)
    return scene
