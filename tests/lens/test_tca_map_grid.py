"""The warp's cached source maps (what every frame resamples with) against the float64 model.

The maps are evaluated on the Dr.Jit device once per camera and stored as float32 ideal-image
positions; they must agree with the float64 inverse (:func:`lenssim.lens.warp.source_normalized`
through K_ideal) to better than 1e-3 px, every channel, over the whole frame, for strong
distortion with lateral CA. Ideal positions up to ~9000 px (a 4096-px-wide frame, 2× overscan)
are where a float32 evaluation of the lens model fails that (up to 3.7e-3 px at 4096 × 3072).
"""

import numpy as np
import pytest

from lenssim.lens import warp
from lenssim.lens.config import lens_from_dict

pytest.importorskip("drjit")

STRONG_TCA = {  # barrel k1 = -0.3 with decentring, and TCA of 0.4 % + radial terms on R and B
    "distortion": {"model": "opencv", "k1": -0.3, "k2": 0.09, "p1": 0.001, "p2": -0.001, "k3": -0.01},
    "chromatic": {"model": "tca_poly3", "vr": 1.004, "cr": 0.002, "br": -0.001, "vb": 0.996, "cb": -0.002, "bb": 0.001},
}
LENSFUN_TCA = {
    "distortion": {"model": "poly3", "k1": -0.05},
    "chromatic": {"model": "tca_poly3", "vr": 1.003, "cr": 0.001, "vb": 0.997},
}


def _map_errors(spec, size, focal_ratio, step):
    """Max |map − float64 truth| per channel (ideal px) over every ``step``-th pixel and the
    frame's last row and column; and the largest |position| in the maps (ideal px)."""
    W, H = size
    f = focal_ratio * W
    K = np.array([[f, 0, (W - 1) / 2 + 0.3], [0, f, (H - 1) / 2 - 0.2], [0, 0, 1.0]])
    lens = lens_from_dict(spec)
    Ki, _ = warp.overscan(K, size, lens, supersample=2)
    qx, qy, _, n_maps = warp._source_maps(K, Ki, size, lens, 3, warp.dr_math("llvm"), None, float("inf"))
    assert n_maps == 3
    qx, qy = np.asarray(qx).reshape(3, H, W), np.asarray(qy).reshape(3, H, W)
    us, vs = np.r_[0:W:step, W - 1], np.r_[0:H:step, H - 1]
    uu, vv = np.meshgrid(us, vs)
    px = np.stack([uu.ravel(), vv.ravel()], -1).astype(np.float64)
    errs = []
    for ch in range(3):
        xy = warp.source_normalized(px, K, size, lens, ch)
        ex = Ki[0, 0] * xy[:, 0] + Ki[0, 1] * xy[:, 1] + Ki[0, 2]
        ey = Ki[1, 1] * xy[:, 1] + Ki[1, 2]
        errs.append(float(np.hypot(qx[ch][vv, uu].ravel() - ex, qy[ch][vv, uu].ravel() - ey).max()))
    return errs, float(max(np.abs(qx).max(), np.abs(qy).max()))


@pytest.mark.parametrize("spec", [STRONG_TCA, LENSFUN_TCA], ids=["opencv+tca", "poly3+tca"])
def test_tca_maps_within_1e3_px_at_12mp_coordinates(spec):
    # 12 MP with 2× overscan: ideal positions beyond 8192 px (float32 ulp 9.8e-4 px there)
    errs, q_max = _map_errors(spec, (4096, 3072), 0.9, 23)
    assert q_max > 8192
    assert max(errs) < warp.MAP_ERROR_BUDGET_PX, errs


def test_tca_maps_within_1e3_px_full_frame():
    errs, _ = _map_errors(STRONG_TCA, (640, 480), 0.8, 3)
    assert max(errs) < warp.MAP_ERROR_BUDGET_PX, errs


def test_constant_vignetting_is_not_stored_per_value():
    W, H = 64, 48
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1.0]])
    lens = lens_from_dict(STRONG_TCA)
    Ki, _ = warp.overscan(K, (W, H), lens, supersample=2)
    *_, vg, n_maps = warp._source_maps(K, Ki, (W, H), lens, 3, warp.dr_math("llvm"), None, float("inf"))
    import drjit as dr

    assert n_maps == 3 and dr.width(vg) == 1 and float(vg[0]) == 1.0
