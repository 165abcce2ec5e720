"""SnakeDesign: broadcasting, validation (DesignError with .field/.value), shipped designs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import snake_pin
from snake_pin import DesignError, DesignNotFoundError, SnakeDesign, SnakePinError

BASE = dict(n_links=4, link_length=0.14, link_mass=0.3, link_inertia=0.0016)


def make(**changes) -> SnakeDesign:
    return SnakeDesign(**{**BASE, **changes})


# -- broadcasting -----------------------------------------------------------------


def test_scalars_broadcast_to_one_float_per_link():
    d = SnakeDesign(n_links=5, link_length=0.2, link_mass=1, link_inertia=0.003, c_t=2, c_n=0)
    assert d.n_links == 5 and d.n_joints == 4
    for name, value in [
        ("link_length", 0.2),
        ("link_mass", 1.0),
        ("link_inertia", 0.003),
        ("c_t", 2.0),
        ("c_n", 0.0),
    ]:
        got = getattr(d, name)
        assert isinstance(got, tuple) and len(got) == 5, name
        assert all(type(v) is float for v in got), name
        assert got == (value,) * 5, name


@pytest.mark.parametrize(
    "seq", [[0.1, 0.2, 0.3], (0.1, 0.2, 0.3), np.array([0.1, 0.2, 0.3])], ids=type
)
def test_per_link_sequences_are_kept_in_order(seq):
    d = SnakeDesign(n_links=3, link_length=seq, link_mass=seq, link_inertia=0.001, c_n=seq)
    for name in ("link_length", "link_mass", "c_n"):
        assert getattr(d, name) == (0.1, 0.2, 0.3), name
    assert d.link_inertia == (0.001,) * 3


def test_defaults_are_the_papers_friction():
    d = make()
    assert d.c_t == (1.0,) * 4 and d.c_n == (10.0,) * 4


def test_numpy_integer_n_links_is_accepted_and_stored_as_int():
    d = make(n_links=np.int64(3))
    assert type(d.n_links) is int and d.n_links == 3
    assert len(d.link_mass) == 3


def test_derived_properties():
    d = SnakeDesign(
        n_links=3,
        link_length=(0.1, 0.2, 0.3),
        link_mass=(1.0, 2.0, 4.0),
        link_inertia=0.01,
    )
    assert d.n_joints == 2
    assert d.total_mass == pytest.approx(7.0, rel=1e-15)
    assert d.total_length == pytest.approx(0.6, rel=1e-15)
    assert not d.is_uniform
    assert make().is_uniform
    assert not make(c_n=(10.0, 10.0, 10.0, 9.0)).is_uniform
    # visual width defaults to 0.3 x the shortest link
    assert d.link_width == pytest.approx(0.03, rel=1e-15)


def test_design_is_frozen_and_replace_revalidates():
    d = make()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.link_mass = (1.0,) * 4
    e = d.replace(link_mass=0.5, name="heavy")
    assert e.link_mass == (0.5,) * 4 and e.name == "heavy"
    assert d.link_mass == (0.3,) * 4  # the original is untouched
    with pytest.raises(DesignError) as info:
        d.replace(link_mass=-0.5)
    assert info.value.field == "link_mass"


# -- validation -------------------------------------------------------------------

NAN = float("nan")

INVALID = [
    # (field, value, other changes)
    ("n_links", 1, {}),
    ("n_links", 0, {}),
    ("n_links", -3, {}),
    ("n_links", 4.0, {}),
    ("n_links", 2.5, {}),
    ("n_links", "4", {}),
    ("n_links", True, {}),
    ("link_length", 0.0, {}),
    ("link_length", -0.14, {}),
    ("link_length", (0.14, 0.14, 0.0, 0.14), {}),
    ("link_length", NAN, {}),
    ("link_length", math.inf, {}),
    ("link_length", (0.14, 0.14, 0.14), {}),  # 3 values for 4 links
    ("link_length", (0.14,) * 5, {}),
    ("link_length", [[0.14, 0.14], [0.14, 0.14]], {}),
    ("link_length", "long", {}),
    ("link_mass", 0.0, {}),
    ("link_mass", -0.3, {}),
    ("link_mass", (0.3, 0.3, 0.3, -0.3), {}),
    ("link_mass", (0.3, NAN, 0.3, 0.3), {}),
    ("link_inertia", 0.0, {}),
    ("link_inertia", -1e-4, {}),
    ("link_inertia", (0.0016, 0.0016), {}),
    ("c_t", -1.0, {}),
    ("c_t", (1.0, 1.0, -0.1, 1.0), {}),
    ("c_t", NAN, {}),
    ("c_n", -10.0, {}),
    ("c_n", (10.0, 10.0, 10.0), {}),
    ("c_n", (10.0, 10.0, 10.0, NAN), {}),
    ("name", "", {}),
    ("name", "a<b", {}),
    ("visual", "sphere", {}),
    ("link_width", 0.0, {}),
    ("link_width", NAN, {}),
]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return a is b or a == b


@pytest.mark.parametrize(
    ("field", "value", "other"), INVALID, ids=[f"{f}={v!r}" for f, v, _ in INVALID]
)
def test_invalid_parameter_raises_design_error_naming_it(field, value, other):
    with pytest.raises(DesignError) as info:
        make(**{field: value}, **other)
    err = info.value
    assert isinstance(err, SnakePinError) and isinstance(err, ValueError)
    assert err.field == field
    assert err.value is value or _same(err.value, value)
    assert field in str(err)


def test_zero_friction_is_allowed():
    d = make(c_t=0, c_n=(0.0, 1.0, 0.0, 2.0))
    assert d.c_t == (0.0,) * 4 and d.c_n == (0.0, 1.0, 0.0, 2.0)


# -- shipped designs --------------------------------------------------------------


def test_paper_design_has_section_vi_parameters():
    d = snake_pin.PAPER_DESIGN
    assert d.n_links == 4
    assert d.link_length == (0.14,) * 4
    assert d.link_mass == (0.3,) * 4
    assert d.link_inertia == (0.0016,) * 4
    assert d.c_t == (1.0,) * 4 and d.c_n == (10.0,) * 4
    assert snake_pin.get_design("paper") is d


def test_shipped_designs():
    assert set(snake_pin.SHIPPED_DESIGNS) == {
        "paper",
        "uniform10",
        "tapered6",
        "liljeback2010",
        "transeth2008",
    }
    lil = snake_pin.get_design("liljeback2010")  # Liljeback et al. 2010, VIII-B
    assert (lil.n_links, lil.link_length, lil.link_mass, lil.link_inertia) == (
        10,
        (0.14,) * 10,
        (1.0,) * 10,
        (0.0016,) * 10,
    )
    tr = snake_pin.get_design("transeth2008")  # its VIII-A: l = 0.061 m, stated J
    assert (tr.n_links, tr.link_length, tr.link_mass, tr.link_inertia) == (
        11,
        (0.122,) * 11,
        (0.682,) * 11,
        (0.0013,) * 11,
    )
    u10 = snake_pin.get_design("uniform10")
    assert u10.n_links == 10 and u10.is_uniform and u10.link_mass == (0.3,) * 10
    t6 = snake_pin.get_design("tapered6")
    assert t6.n_links == 6 and not t6.is_uniform
    assert t6.link_length == (0.10, 0.12, 0.14, 0.14, 0.14, 0.16)
    assert t6.link_mass == (0.15, 0.2, 0.3, 0.3, 0.3, 0.45)
    assert t6.c_n == (6.0, 8.0, 10.0, 10.0, 10.0, 12.0)
    for name, design in snake_pin.SHIPPED_DESIGNS.items():
        assert snake_pin.load(name).n_links == design.n_links


@pytest.mark.parametrize("name", ["nope", "Paper", None, 3])
def test_unknown_design_raises_design_not_found(name):
    with pytest.raises(DesignNotFoundError) as info:
        snake_pin.get_design(name)
    err = info.value
    assert isinstance(err, SnakePinError) and isinstance(err, KeyError)
    assert err.name == name
    assert set(err.available) == set(snake_pin.SHIPPED_DESIGNS)
    for valid in snake_pin.SHIPPED_DESIGNS:
        assert valid in str(err)


def test_every_exported_error_derives_from_snake_pin_error():
    names = [n for n in snake_pin.__all__ if n.endswith("Error")]
    # every error class of snake_pin.errors is exported from the package
    assert sorted(names) == sorted(snake_pin.errors.__all__)
    for name in names:
        assert issubclass(getattr(snake_pin, name), SnakePinError), name
    for sub in ("ChainError", "JointTypeError", "JointAxisError", "InertiaError", "MeshError"):
        assert issubclass(getattr(snake_pin, sub), snake_pin.URDFError), sub


def test_replace_n_links_carries_uniform_fields_and_rejects_ambiguous_ones():
    d = snake_pin.PAPER_DESIGN.replace(n_links=7)
    assert d.n_links == 7
    assert d.link_mass == (0.3,) * 7
    assert d.c_n == (10.0,) * 7
    tapered = snake_pin.get_design("tapered6")
    with pytest.raises(DesignError, match="link_length") as info:
        tapered.replace(n_links=3)
    assert info.value.field == "link_length"
    short = tapered.replace(
        n_links=2, link_length=0.1, link_mass=0.2, link_inertia=1e-3, c_t=1.0, c_n=5.0
    )
    assert short.link_mass == (0.2, 0.2)
    assert short.link_width == pytest.approx(0.3 * 0.1)
