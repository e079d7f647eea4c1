"""The presets reproduce the supplement's sec. 2.5 values from the authors' simulation units."""
import math

import pytest

from wormenv import params as P
from wormenv.params import Params, preset


def test_unit_mapping_reproduces_supplement_values():
    slow = P.preset("paper-slow")
    w, d = slow.worm, slow.drive
    # sec. 2.5 and reference/README.md, to the precision they are printed with
    assert w.radius == pytest.approx(0.5, rel=1e-3)
    assert w.youngs_modulus == pytest.approx(1000.0, rel=1e-3)          # 1 kPa
    assert w.density == pytest.approx(1e-3, rel=1e-3)
    assert w.viscosity == pytest.approx(0.37, rel=0.01)
    assert w.skin_drag == pytest.approx(0.011, rel=0.05)
    assert w.friction == pytest.approx(0.27, rel=0.01)
    assert w.force_noise == pytest.approx(1e-3, rel=0.05)
    assert w.twist_noise == pytest.approx(3e-3, rel=0.07)
    assert w.contact_stiffness == pytest.approx(17e3, rel=0.02)         # K = 17 kPa
    assert d.alpha == pytest.approx(8.43, rel=1e-3)
    assert d.force == pytest.approx(27.8, rel=1e-2)                      # 28 uN
    assert d.rotational_noise == pytest.approx(5.4, rel=0.01)
    assert d.force_noise == pytest.approx(3e-6, rel=0.05)
    assert slow.dt == pytest.approx(0.373e-3, rel=1e-3)
    assert w.edge_length == pytest.approx(40 / 41)


def test_fast_preset():
    fast = P.preset("paper-fast")
    assert fast.vertex_contact is True
    assert fast.worm.stretching_stiffness == pytest.approx(10 * P.preset("paper-slow").worm.stretching_stiffness)
    # high-speed runs: E_b = E_stretch / 100 (sec. 2.5)
    assert fast.worm.bending_modulus == pytest.approx(fast.worm.stretch_factor * fast.worm.youngs_modulus / 100)
    assert fast.drive.alpha == pytest.approx(253, rel=1e-2)
    assert fast.drive.force == pytest.approx(556, rel=1e-2)              # 0.56 mN
    assert fast.dt == pytest.approx(37e-6, rel=1e-2)
    assert fast.worm.friction == pytest.approx(0.20, rel=0.01)


def test_derived_gait_numbers_round_trip():
    alpha = 8.4
    lam = P.flip_rate(alpha, 2.0)
    assert P.chirality_number(alpha, lam) == pytest.approx(2.0)
    assert lam == pytest.approx(alpha / (4 * math.pi))
    # supplement: v = 110 mm/s, l = 5 mm, alpha = 8.4/s -> R = 2.6
    assert P.loop_number(110, 8.4, 5.0) == pytest.approx(2.62, rel=1e-2)
    assert P.preset("paper-slow", drive__gamma=0.5).drive.flip_rate == pytest.approx(
        P.flip_rate(P.preset("paper-slow").drive.alpha, 0.5))


@pytest.mark.parametrize("changes, name", [
    (dict(worm__radius=0.0), "radius"),
    (dict(worm__youngs_modulus=-1.0), "youngs_modulus"),
    (dict(worm__poisson_ratio=0.5), "poisson_ratio"),
    (dict(worm__n_edges=1), "n_edges"),
    (dict(worm__density=float("nan")), "density"),
    (dict(drive__gamma=0.0), "gamma"),
    (dict(drive__alpha=-2.0), "alpha"),
    (dict(dt=0.0), "dt"),
    (dict(dt=float("inf")), "dt"),
    (dict(nonsense=1), "nonsense"),
])
def test_bad_parameters_name_themselves(changes, name):
    with pytest.raises(ValueError, match=name):
        P.preset("paper-slow", **changes)


def test_unknown_preset():
    with pytest.raises(ValueError, match="preset"):
        P.preset("paper-medium")


def test_dict_round_trip():
    fast = P.preset("paper-fast")
    assert P.Params.from_dict(fast.to_dict()) == fast


@pytest.mark.parametrize("key, suggestion", [("drives__gamma", "drive__gamma"),
                                             ("worm__bogus", None), ("bogus", None),
                                             ("drive__gama", "drive__gamma"),
                                             ("worm__", None), ("__dt", None)])
def test_unknown_change_keys_raise_naming_them_and_listing_the_valid_ones(key, suggestion):
    """Issue 9 item 3: a typo used to be dropped (drives__gamma ran with gamma 2) or gave TypeError."""
    from wormenv._validate import UnknownArgumentError

    for make in (lambda: preset("paper-slow", **{key: 0.1}),
                 lambda: Params().replace(**{key: 0.1})):
        with pytest.raises(ValueError, match=f"unexpected keyword argument '{key}'") as err:
            make()
        assert isinstance(err.value, UnknownArgumentError) and isinstance(err.value, TypeError)
        message = str(err.value)
        for valid in ("drive__gamma", "worm__friction", "dt", "vertex_contact"):
            assert valid in message
        if suggestion:
            assert f"did you mean '{suggestion}'" in message
    # a valid change next to the typo does not slip through either
    with pytest.raises(ValueError, match=key):
        preset("paper-slow", drive__alpha=5.0, **{key: 0.1})


def test_simulator_from_preset_refuses_a_typo():
    from wormenv.sim import Simulator

    with pytest.raises(ValueError, match="drives__gamma.*did you mean 'drive__gamma'"):
        Simulator.from_preset("paper-slow", drives__gamma=0.1)


def test_from_dict_refuses_unknown_keys():
    data = Params().to_dict()
    data["drive"]["gamm"] = 1.0
    with pytest.raises(ValueError, match="'gamm'.*did you mean 'gamma'"):
        Params.from_dict(data)
    data = Params().to_dict()
    data["bogus"] = 1
    with pytest.raises(ValueError, match="'bogus'"):
        Params.from_dict(data)
    with pytest.raises(ValueError, match="dict"):
        Params.from_dict([1, 2])


def test_paper_s10_is_paper_slow_with_the_calibrated_head_force():
    slow, s10 = P.preset("paper-slow"), P.preset("paper-s10")
    assert s10.drive.force == P.S10_HEAD_FORCE
    assert s10.drive.force > 1.4 * slow.drive.force      # 160 mm/s against ~120
    assert s10.replace(drive__force=slow.drive.force) == slow
