"""Array-module namespaces for the lens kernels: one formula, run on numpy or on Dr.Jit.

Every lens formula that both the float64 ground truth and a Dr.Jit kernel need is written once,
as arithmetic on array-like values plus calls through a small namespace ``xp``:

``xp.sqrt, atan2, sin, cos, tan, acos, abs, maximum, minimum, clip, floor, where``

:data:`NP` is the numpy namespace (float64 reference); :func:`dr_math` the Dr.Jit one (``where``
is ``drjit.select``; ``xp.mod`` is the backend module, drjit.llvm or drjit.cuda, for kernels that
create arrays; ``xp.dr`` is drjit itself). Importing this module does not import drjit.
"""

from __future__ import annotations

import types

import numpy as np

#: The numpy namespace (float64 reference computations).
NP = types.SimpleNamespace(
    sqrt=np.sqrt,
    atan2=np.arctan2,
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    acos=np.arccos,
    where=np.where,
    abs=np.abs,
    maximum=np.maximum,
    minimum=np.minimum,
    clip=np.clip,
    floor=np.floor,
)


def dr_math(backend: str = "llvm"):
    """The namespace the generic lens kernels take as ``xp`` for Dr.Jit arrays (any Dr.Jit type:
    mi.Float in a Mitsuba variant works too). ``backend`` ("llvm" or "cuda") picks ``xp.mod``
    (drjit.llvm or drjit.cuda) for the arrays a kernel creates."""
    import drjit as dr

    mod = dr.cuda if backend == "cuda" else dr.llvm
    return types.SimpleNamespace(
        sqrt=dr.sqrt,
        atan2=dr.atan2,
        sin=dr.sin,
        cos=dr.cos,
        tan=dr.tan,
        acos=dr.acos,
        where=dr.select,
        abs=dr.abs,
        maximum=dr.maximum,
        minimum=dr.minimum,
        clip=dr.clip,
        floor=dr.floor,
        mod=mod,
        dr=dr,
    )
