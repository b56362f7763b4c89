"""Scene files: the key tree (:mod:`~lenssim.scene.keys`, :mod:`~lenssim.scene.tree`), ``--set``
overrides, the loader that validates a file into a :class:`Scene` (SI units, resolved paths),
the files it names and the camera built from ``[camera]``.

The scene's API is the loader's: ``lenssim.scene.load(path, overrides)``,
``lenssim.scene.from_dict(raw)``, :meth:`Scene.with_overrides`, and the overrides applied to a
raw table (:func:`apply_overrides`, :func:`apply_values`).
"""

from lenssim.scene.loader import Scene, from_dict, load
from lenssim.scene.overrides import apply_overrides, apply_values

__all__ = ["Scene", "apply_overrides", "apply_values", "from_dict", "load"]
