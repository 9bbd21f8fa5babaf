"""Payload table of §3 recomputed from m2 and [3.3]–[3.6]; parameter loading and errors."""
import numpy as np
import pytest

from obm_plant.params import ParamError, load_rig_params, payload_mass, with_payload

# Table 3.4 (spec §3): width, a2 [1e-2 m], M1 [1e-3 kg m²], M2 [1e-4 kg m²], R [1e-5 kg m²]
TABLE = [
    (0, 1.093, 1.881, 1.065, 4.36), (1, 1.288, 1.901, 1.142, 5.34), (2, 1.467, 1.922, 1.219, 6.33),
    (3, 1.637, 1.944, 1.297, 7.34), (4, 1.793, 1.964, 1.374, 8.33), (5, 1.947, 1.987, 1.457, 9.39),
    (6, 2.081, 2.008, 1.533, 10.38), (7, 2.206, 2.029, 1.610, 11.37), (8, 2.325, 2.050, 1.688, 12.37),
    (9, 2.436, 2.071, 1.765, 13.36), (10, 2.548, 2.093, 1.848, 14.43),
]


@pytest.mark.parametrize("w,a2,M1,M2,R", TABLE)
def test_payload_table(nominal, w, a2, M1, M2, R):
    p = with_payload(nominal, w)
    # table precision: last printed digit (±1 unit, the table itself rounds)
    assert abs(p.a2 * 1e2 - a2) <= 1.5e-3
    assert abs(p.M1 * 1e3 - M1) <= 1.5e-3
    assert abs(p.M2 * 1e4 - M2) <= 1.5e-3
    assert abs(p.R * 1e5 - R) <= 1.5e-2


def test_payload_changes_are_linear_in_dm2(nominal):
    """ΔM1 − ΔM2 = Δm2 l1², ΔR = Δm2 l1 l2 ([3.4]–[3.6])."""
    for w in (0, 3, 10):
        p = with_payload(nominal, w)
        dm2 = p.m2 - nominal.m2
        assert (p.M1 - nominal.M1) - (p.M2 - nominal.M2) == pytest.approx(dm2 * nominal.l1**2, rel=1e-9)
        assert p.R - nominal.R == pytest.approx(dm2 * nominal.l1 * nominal.l2, rel=1e-9)


def test_nominal_is_width_5(nominal):
    p = with_payload(nominal, 5)
    for k in ("m2", "a2", "J2"):
        assert getattr(p, k) == pytest.approx(getattr(nominal, k), rel=1e-12)
    assert nominal.tau_max == (0.2625, 0.0269)
    assert np.rad2deg(nominal.encoder_res) == pytest.approx(0.18)


@pytest.mark.parametrize("w", [-0.1, 10.5, float("nan")])
def test_payload_out_of_range(nominal, w):
    with pytest.raises(ParamError, match="payload_width_mm"):
        with_payload(nominal, w)


def test_interpolated_width():
    assert payload_mass(2.5) == pytest.approx((5.392e-2 + 5.602e-2) / 2)


def test_missing_key(tmp_path):
    f = tmp_path / "rig.yaml"
    f.write_text("nominal: {J1: 1}\n")
    with pytest.raises(ParamError, match="missing key"):
        load_rig_params(f)
