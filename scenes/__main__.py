"""``python -m warpballoon.scenes``: every scene with the optional hooks it declares."""

from warpballoon.protocol import hooks
from warpballoon.scenes import available, load_scene

for name, module in available().items():
    scene = load_scene(name)
    print(f"{name} ({module}): {scene.DESCRIPTION}")
    print(f"    {len(scene.PARAMETERS)} parameters; hooks: {', '.join(hooks(scene)) or 'none'}")
