"""[lens] table validation and the truth record."""

import json
import math

import numpy as np
import pytest

from lenssim.base.errors import ConfigError
from lenssim.lens.config import lens_from_dict

K = np.array([[1000.0, 0, 639.5], [0, 1000.0, 479.5], [0, 0, 1]])


def test_empty_is_identity():
    assert lens_from_dict({}, "s.toml").is_identity
    assert lens_from_dict(None).is_identity
    assert not lens_from_dict({"vignetting": {"natural": True}}).is_identity


def test_full_table_and_truth_order():
    lens = lens_from_dict(
        {
            "mode": "warp",
            "distortion": {
                "model": "opencv",
                "k1": -0.2,
                "k2": 0.05,
                "p1": 0.001,
                "p2": -0.002,
                "k3": 0.01,
                "k4": 0.1,
                "s1": 0.003,
                "s4": 0.004,
            },
            "chromatic": {"model": "tca_poly3", "vr": 1.0005, "cb": -0.0002},
            "vignetting": {
                "natural": True,
                "optical": {"k1": -0.3},
                "mechanical": {"stop_diameter_mm": 20, "stop_distance_mm": 15},
            },
        },
        "s.toml",
    )
    truth = json.loads(json.dumps(lens.to_truth()))
    assert truth["distortion"]["dist_coeffs"] == [
        -0.2,
        0.05,
        0.001,
        -0.002,
        0.01,
        0.1,
        0.0,
        0.0,
        0.003,
        0.0,
        0.0,
        0.004,
    ]
    assert truth["chromatic"]["channels"]["R"]["v"] == 1.0005
    assert truth["chromatic"]["channels"]["B"]["c"] == -0.0002
    assert lens.mechanical.stop_diameter == pytest.approx(0.020, rel=1e-15)
    assert not lens.is_identity
    lens.validate_for_camera(K, (1280, 960), "s.toml")


def test_axial_defaults():
    lens = lens_from_dict({"chromatic": {"model": "axial", "n_d": 1.5168, "V_d": 64.17}})
    assert lens.axial.wavelengths == pytest.approx((610e-9, 550e-9, 465e-9), rel=1e-15)
    assert lens.axial.focus_channel == 1


@pytest.mark.parametrize(
    "table,key,hint",
    [
        ({"distortion": {"model": "opencv", "kk1": 0.1}}, "lens.distortion.kk1", "'k1'"),
        ({"distorsion": {}}, "lens.distorsion", "'distortion'"),
        ({"vignetting": {"natual": True}}, "lens.vignetting.natual", "'natural'"),
        ({"distortion": {"model": "fishey"}}, "lens.distortion.model", "'fisheye'"),
        ({"chromatic": {"model": "axial", "Vd": 60}}, "lens.chromatic.Vd", "'V_d'"),
        ({"mode": "ray"}, "lens.mode", "'rays'"),
        ({"distortion": {"model": "opencv", "K2": 0.1}}, "lens.distortion.K2", "'k2'"),
    ],
)
def test_unknown_keys_suggest_nearest(table, key, hint):
    with pytest.raises(ConfigError) as e:
        lens_from_dict(table, "s.toml")
    assert e.value.key == key and hint in str(e.value) and str(e.value).startswith("s.toml: ")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "0.1", True])
def test_non_finite_or_non_numbers(bad):
    with pytest.raises(ConfigError) as e:
        lens_from_dict({"distortion": {"model": "opencv", "k2": bad}}, "s.toml")
    assert e.value.key == "lens.distortion.k2"


def test_fold_names_key():
    lens = lens_from_dict({"distortion": {"model": "opencv", "k1": -0.4}}, "s.toml")
    with pytest.raises(ConfigError, match="lens.distortion.*fold"):
        lens.validate_for_camera(K, (1280, 960), "s.toml")


def test_bad_ranges():
    with pytest.raises(ConfigError, match="lens.chromatic.n_d"):
        lens_from_dict({"chromatic": {"model": "axial", "n_d": 0.9}})
    with pytest.raises(ConfigError, match="lens.vignetting.mechanical.stop_distance_mm"):
        lens_from_dict({"vignetting": {"mechanical": {"stop_diameter_mm": 3}}})
    with pytest.raises(ConfigError, match="lens.supersample"):
        lens_from_dict({"supersample": 9})
    with pytest.raises(ConfigError, match="lens.vignetting.optical"):
        lens_from_dict({"vignetting": {"optical": {"k1": -2.0}}})


@pytest.mark.parametrize(
    "table",
    [
        {},
        {"distortion": {"model": "fisheye", "k1": 0.01, "k3": -0.002, "field_deg": 150}},
        {
            "distortion": {"model": "ptlens", "a": 0.01, "b": -0.02, "c": 0.003},
            "chromatic": {"model": "tca_poly3", "vr": 1.001, "br": 0.0001, "vb": 0.999},
            "vignetting": {
                "natural": True,
                "optical": {"k1": -0.2, "k3": 0.01},
                "mechanical": {"stop_diameter_mm": 20, "stop_distance_mm": 5},
            },
        },
        {"mode": "rays", "chromatic": {"model": "axial", "n_d": 1.62, "V_d": 36.4, "focus_channel": "R"}},
    ],
)
def test_truth_round_trip(table):
    from lenssim.lens.config import lens_from_truth

    lens = lens_from_dict(table)
    again = lens_from_truth(json.loads(json.dumps(lens.to_truth())))
    assert again == lens
