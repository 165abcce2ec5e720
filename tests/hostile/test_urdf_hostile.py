"""Hostile and broken URDFs (issue 13, items 5, 8, 9, 12): each is refused with a named
error whose message names the offending value, in bounded time and memory, and what
loads is what was checked.

Every input here is small or refused before it is read or parsed: no test reads more
than about a megabyte, and none runs longer than a second or so.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading

import numpy as np
import pinocchio as pin
import pytest
from reference.closed_form import ReferenceSnake

from snake_pin import (
    ChainError,
    DesignError,
    InertiaError,
    JointAxisError,
    JointTypeError,
    ModelSizeError,
    Snake,
    SnakeDesign,
    SnakePinError,
    URDFError,
)
from snake_pin.design import MAX_LINKS
from snake_pin.model import MAX_URDF_LINKS, build_snake_chain, parse_urdf_text
from snake_pin.urdf import (
    MAX_URDF_BYTES,
    MAX_URDF_DEPTH,
    MAX_URDF_TAGS,
    parse_urdf_xml,
    read_friction,
    read_urdf_text,
    urdf_string,
)

LIMIT = '<limit lower="-3" upper="3" effort="10" velocity="10"/>'


def _link(name, mass="0.5", izz="0.002", com="0.05 0 0", ixy="0", extra=""):
    return (
        f'<link name="{name}"><inertial><origin xyz="{com}" rpy="0 0 0"/>'
        f'<mass value="{mass}"/><inertia ixx="0.002" ixy="{ixy}" ixz="0" iyy="0.002" iyz="0" '
        f'izz="{izz}"/></inertial>{extra}</link>'
    )


def _joint(name, parent, child, jtype="revolute", xyz="0.1 0 0", axis="0 0 1", extra=LIMIT):
    type_attr = "" if jtype is None else f' type="{jtype}"'
    return (
        f'<joint name="{name}"{type_attr}><origin xyz="{xyz}" rpy="0 0 0"/>'
        f'<parent link="{parent}"/><child link="{child}"/><axis xyz="{axis}"/>{extra}</joint>'
    )


def _robot(*parts, prolog="") -> str:
    return prolog + '<robot name="hostile">' + "".join(parts) + "</robot>"


def _chain(**overrides) -> str:
    """a - j1 - b - j2 - c, revolute joints limited to +-3 rad; overrides replace parts."""
    parts = {
        "a": _link("a"),
        "b": _link("b"),
        "c": _link("c"),
        "j1": _joint("j1", "a", "b"),
        "j2": _joint("j2", "b", "c"),
    }
    parts.update(overrides)
    return _robot(*(p for p in parts.values() if p))


@pytest.fixture
def no_pinocchio(monkeypatch):
    """Any call into Pinocchio's URDF parser fails: the refusal must come before it."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the URDF reached Pinocchio before being refused")

    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)


def _refused(text, error, *words, name=None, source="<string>"):
    """build_snake_chain(text) raises exactly `error`, one line, naming every word."""
    with pytest.raises(error) as info:
        build_snake_chain(text, source=source)
    err = info.value
    assert type(err) is error, (type(err), err)
    assert isinstance(err, SnakePinError) and isinstance(err, ValueError)
    message = str(err)
    assert "\n" not in message and "\r" not in message, message
    for word in words:
        assert word in message, (word, message)
    if name is not None:
        assert err.name == name, (err.name, message)
    return err


# -- one parser: DOCTYPE and entities ------------------------------------------------------


def test_the_chain_loads_as_the_baseline():
    sm = build_snake_chain(_chain())
    assert sm.link_names == ("a", "b", "c")
    np.testing.assert_allclose(sm.masses, [0.5, 0.5, 0.5])


def test_an_entity_declaration_is_refused_before_pinocchio(no_pinocchio):
    """<!ENTITY m "0.3"> passed ElementTree and vanished in urdfdom (mass 0)."""
    text = _chain(b=_link("b", mass="&m;"))
    _refused(
        '<!DOCTYPE robot [<!ENTITY m "0.3">]>' + text,
        URDFError,
        "DOCTYPE",
        "entity",
        name="<string>",
    )


def test_a_billion_laughs_is_refused_before_any_expansion(no_pinocchio):
    entities = ['<!ENTITY lol0 "lol">'] + [
        f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10)
    ]
    text = f"<!DOCTYPE robot [{''.join(entities)}]>" + _chain(a=_link("a", extra="&lol9;"))
    _refused(text, URDFError, "DOCTYPE")


def test_an_external_dtd_is_refused(no_pinocchio):
    _refused('<!DOCTYPE robot SYSTEM "file:///etc/passwd">' + _chain(), URDFError, "DOCTYPE")


def test_pinocchio_gets_the_checked_document_not_the_raw_text(monkeypatch):
    """A literal tab in an attribute is a space for XML (and the checks), not for urdfdom."""
    seen = []
    real = pin.buildModelFromXML

    def spy(xml, *args):
        seen.append(xml)
        return real(xml, *args)

    monkeypatch.setattr(pin, "buildModelFromXML", spy)
    text = _chain(j1=_joint("j1", "a", "b", xyz="0.1\t0\t0"), c=_link("c", mass="0.7"))
    text = "<!-- a comment --><?some instruction?>" + text
    sm = build_snake_chain(text)
    assert len(seen) == 1 and "\t" not in seen[0] and "comment" not in seen[0]
    assert seen[0] == sm.urdf_text
    np.testing.assert_allclose(sm.masses, [0.5, 0.5, 0.7])
    np.testing.assert_allclose(sm.lengths[1], 0.1)


# -- text encoding ---------------------------------------------------------------------------


def test_non_utf8_bytes_are_a_urdf_error(no_pinocchio):
    data = _chain(a=_link("a\xe9")).replace('"a"', '"a\xe9"').encode("latin-1")
    err = _refused(data, URDFError, "UTF-8", "0xe9")
    assert not isinstance(err, UnicodeError)


def test_a_non_utf8_file_is_a_urdf_error(tmp_path):
    path = tmp_path / "latin1.urdf"
    path.write_bytes(_chain().replace("hostile", "h\xf4stile").encode("latin-1"))
    with pytest.raises(URDFError) as info:
        read_urdf_text(path)
    assert "UTF-8" in str(info.value) and info.value.name == str(path)
    with pytest.raises(URDFError):
        read_friction(path)


def test_a_lone_surrogate_in_a_string_is_a_urdf_error(no_pinocchio):
    _refused(_chain().replace("hostile", "h\ud800"), URDFError, "not valid text")


def test_a_utf8_file_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "bom.urdf"
    path.write_bytes(b"\xef\xbb\xbf" + _chain().encode("utf-8"))
    text = read_urdf_text(path)
    assert text.startswith("<robot")
    assert build_snake_chain(text, source=str(path)).n_links == 3


# -- reading files: refused before reading ---------------------------------------------------


def test_dev_zero_is_refused_before_reading():
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    with pytest.raises(URDFError) as info:
        read_urdf_text("/dev/zero")
    assert "device" in str(info.value) and info.value.name == "/dev/zero"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.urdf"
    os.mkfifo(fifo)
    outcome = []

    def read():
        try:
            read_urdf_text(fifo)
        except URDFError as exc:
            outcome.append(exc)

    worker = threading.Thread(target=read, daemon=True)
    worker.start()
    worker.join(timeout=5.0)
    if worker.is_alive():  # unblock the reader before failing
        with open(fifo, "wb"):
            pass
        pytest.fail("read_urdf_text blocked on a FIFO")
    assert len(outcome) == 1 and "FIFO" in str(outcome[0])


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(URDFError) as info:
        read_urdf_text(tmp_path)
    assert "directory" in str(info.value)


def test_a_missing_file_is_a_urdf_error(tmp_path):
    with pytest.raises(URDFError) as info:
        read_urdf_text(tmp_path / "nope.urdf")
    assert "No such file" in str(info.value)


def test_a_file_above_the_size_limit_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.urdf"
    with open(path, "wb") as f:  # sparse: no disk, no memory
        f.truncate(MAX_URDF_BYTES + 1)
    with pytest.raises(URDFError) as info:
        read_urdf_text(path)
    assert str(MAX_URDF_BYTES + 1) in str(info.value) and str(MAX_URDF_BYTES) in str(info.value)


def test_a_text_above_the_size_limit_is_refused(no_pinocchio):
    text = _chain().replace("</robot>", "<!--" + "x" * MAX_URDF_BYTES + "--></robot>")
    _refused(text, URDFError, str(MAX_URDF_BYTES))


def test_a_regular_file_reads_back(tmp_path):
    path = tmp_path / "ok.urdf"
    path.write_text(_chain(), encoding="utf-8")
    assert read_urdf_text(path) == _chain()
    assert read_urdf_text(str(path)) == _chain()


# -- bounded parsing ----------------------------------------------------------------------


def test_too_many_tags_are_refused_before_parsing(no_pinocchio):
    text = _chain().replace("</robot>", "<x/>" * (MAX_URDF_TAGS + 1) + "</robot>")
    _refused(text, URDFError, "tags", str(MAX_URDF_TAGS))


def test_deep_nesting_is_refused():
    depth = MAX_URDF_DEPTH + 5
    text = _chain().replace("</robot>", "<x>" * depth + "</x>" * depth + "</robot>")
    with pytest.raises(URDFError) as info:
        parse_urdf_xml(text)
    assert "nested" in str(info.value) and str(MAX_URDF_DEPTH) in str(info.value)


def test_very_deep_nesting_within_the_size_limit_is_refused_quickly():
    depth = 90_000  # about 0.6 MB, under MAX_URDF_TAGS
    text = "<robot>" + "<x>" * depth + "</x>" * depth + "</robot>"
    with pytest.raises(URDFError, match="nested"):
        build_snake_chain(text)


def test_too_many_urdf_links_are_refused(no_pinocchio):
    extra = "".join(f'<link name="f{i}"/>' for i in range(MAX_URDF_LINKS))
    _refused(_chain(extra=extra), URDFError, "<link>", str(MAX_URDF_LINKS))


def test_too_many_moving_links_are_refused(no_pinocchio):
    n = MAX_LINKS + 1
    parts = [_link(f"l{i}") for i in range(n)]
    parts += [_joint(f"j{i}", f"l{i}", f"l{i + 1}") for i in range(n - 1)]
    _refused(_robot(*parts), ChainError, str(n), str(MAX_LINKS))


# -- numbers: read as urdfdom reads them, bounded -----------------------------------------


@pytest.mark.parametrize("mass", ["inf", "nan", "0x10", "1_0", "0.3 ", "1e400", "\u0663", "", "a"])
def test_a_mass_urdfdom_would_not_read_is_refused(mass, no_pinocchio):
    """urdfdom logs these and loads the link WITHOUT its inertial (mass 0)."""
    _refused(_chain(b=_link("b", mass=mass)), InertiaError, "'b'", "mass", name="b")


@pytest.mark.parametrize("mass", ["3E-1", "+0.3", ".3", "3.", " 0.3"])
def test_a_mass_urdfdom_reads_loads(mass):
    sm = build_snake_chain(_chain(b=_link("b", mass=mass)))
    assert sm.masses[1] == pytest.approx(float(mass))


def test_huge_masses_finite_each_infinite_in_sum_are_refused(no_pinocchio):
    text = _chain(a=_link("a", mass="1e308"), b=_link("b", mass="1e308"))
    _refused(text, InertiaError, "'a'", "1e+308", "1e+06", name="a")


def test_a_body_heavier_than_the_bound_through_fixed_links_is_refused(no_pinocchio):
    text = _chain(
        p1=_link("p1", mass="9e5"),
        p2=_link("p2", mass="9e5"),
        f1=_joint("f1", "b", "p1", "fixed", extra=""),
        f2=_joint("f2", "b", "p2", "fixed", extra=""),
    )
    _refused(text, InertiaError, "'b'", "fixed", "1e+06", name="b")


def test_an_inertial_origin_of_1e300_is_refused(no_pinocchio):
    _refused(_chain(b=_link("b", com="1e300 0 0")), InertiaError, "'b'", "1e+300", name="b")


def test_a_nan_inertia_product_is_refused(no_pinocchio):
    _refused(_chain(c=_link("c", ixy="nan")), InertiaError, "'c'", "ixy", "'nan'", name="c")


def test_a_huge_inertia_is_refused(no_pinocchio):
    _refused(_chain(c=_link("c", izz="1e20")), InertiaError, "'c'", "izz", "1e+20", name="c")


def test_a_joint_origin_of_1e200_is_refused(no_pinocchio):
    _refused(
        _chain(j1=_joint("j1", "a", "b", xyz="1e200 0 0")), URDFError, "'j1'", "1e+200", name="j1"
    )


def test_a_tab_inside_a_vector_is_refused(no_pinocchio):
    """&#9; stays a tab after XML parsing; urdfdom splits vectors on spaces only."""
    _refused(
        _chain(j1=_joint("j1", "a", "b", xyz="0.1&#9;0 0")), URDFError, "'j1'", "spaces", name="j1"
    )


def test_a_huge_axis_is_refused(no_pinocchio):
    _refused(
        _chain(j2=_joint("j2", "b", "c", axis="1e200 1e200 0")), JointAxisError, "'j2'", name="j2"
    )


def test_a_link_longer_than_the_bound_is_refused():
    """An offset within the per-origin bound, but the tail link is then 2e3 m long."""
    text = _chain(j1=_joint("j1", "a", "b", xyz="1000 0 0"))
    _refused(text, URDFError, "'a'", "1999.9 m", "1000 m", name="a")


# -- what urdfdom says becomes one line ---------------------------------------------------


def test_an_error_urdfdom_logs_is_a_one_line_urdf_error(capfd):
    """A malformed <visual> passes the checks; urdfdom logs it (and used to drop it)."""
    bad = '<visual><geometry><box size="a b c"/></geometry></visual>'
    err = _refused(_chain(a=_link("a", extra=bad)), URDFError, "Pinocchio", "[a]")
    assert "at line" not in str(err)
    # fd 2 is restored: what is written to it afterwards is not swallowed
    os.write(2, b"still here\n")
    assert "still here" in capfd.readouterr().err


def test_a_fatal_urdfdom_error_is_one_line():
    bad = LIMIT + '<dynamics damping="abc"/>'
    _refused(
        _chain(j1=_joint("j1", "a", "b", extra=bad)),
        URDFError,
        "damping",
        "abc",
        "The XML stream does not contain a valid URDF model",
    )


# -- joints: mimic, limits, messages ----------------------------------------------------------


def test_a_mimic_joint_is_refused_by_name(no_pinocchio):
    mimic = LIMIT + '<mimic joint="j1" multiplier="1" offset="0"/>'
    _refused(
        _chain(j2=_joint("j2", "b", "c", extra=mimic)),
        JointTypeError,
        "'j2'",
        "mimic joints are not supported",
        name="j2",
    )


def test_a_revolute_joint_without_limit_is_refused_by_name(no_pinocchio):
    _refused(_chain(j2=_joint("j2", "b", "c", extra="")), URDFError, "'j2'", "<limit", name="j2")


def test_a_limit_without_effort_is_refused(no_pinocchio):
    extra = '<limit lower="-1" upper="1" velocity="1"/>'
    _refused(_chain(j2=_joint("j2", "b", "c", extra=extra)), URDFError, "effort", name="j2")


def test_a_limit_with_lower_above_upper_is_refused(no_pinocchio):
    extra = '<limit lower="1" upper="-1" effort="1" velocity="1"/>'
    _refused(_chain(j1=_joint("j1", "a", "b", extra=extra)), URDFError, "lower=1.0", name="j1")


def test_revolute_limits_are_recorded_in_the_paper_sign_convention():
    lim = '<limit lower="-0.1" upper="0.2" effort="1" velocity="1"/>'
    text = _chain(
        j1=_joint("j1", "a", "b", extra=lim),
        j2=_joint("j2", "b", "c", jtype="continuous", extra=""),
    )
    sm = build_snake_chain(text)
    assert sm.joint_limits.shape == (2, 2)
    # q_1 = theta_1 - theta_2 = -(URDF angle of j1, which turns b relative to a)
    assert sm.joint_sign[0] == -1.0
    np.testing.assert_allclose(sm.joint_limits[0], [-0.2, 0.1], rtol=0, atol=1e-15)
    assert sm.joint_limits[1, 0] == -math.inf and sm.joint_limits[1, 1] == math.inf
    # a flipped axis flips the sign: q_1 = +(URDF angle)
    flipped = build_snake_chain(
        _chain(
            j1=_joint("j1", "a", "b", axis="0 0 -1", extra=lim),
            j2=_joint("j2", "b", "c", jtype="continuous", extra=""),
        )
    )
    assert flipped.joint_sign[0] == 1.0
    np.testing.assert_allclose(flipped.joint_limits[0], [-0.1, 0.2], rtol=0, atol=1e-15)
    # head at the URDF root: links reversed, q_1 is the URDF's j2 (continuous)
    root = build_snake_chain(text, head="root")
    assert root.joint_names == ("j2", "j1")
    assert np.all(np.isinf(root.joint_limits[0]))
    expected = sorted(root.joint_sign[1] * np.array([-0.1, 0.2]) + root.joint_offset[1])
    np.testing.assert_allclose(root.joint_limits[1], expected, rtol=0, atol=1e-15)


def test_limits_follow_the_neutral_offset_of_a_bent_pose():
    """A joint origin rotated by 0.5 rad: q_1 = 0.5 + URDF angle, limits shift with it."""
    lim = '<limit lower="-0.1" upper="0.1" effort="1" velocity="1"/>'
    bent = (
        '<joint name="j1" type="revolute"><origin xyz="0.1 0 0" rpy="0 0 -0.5"/>'
        f'<parent link="a"/><child link="b"/><axis xyz="0 0 1"/>{lim}</joint>'
    )
    sm = build_snake_chain(_chain(j1=bent))
    c, d = sm.joint_offset[0], sm.joint_sign[0]
    np.testing.assert_allclose(sm.joint_limits[0], sorted([c - 0.1 * d, c + 0.1 * d]), atol=1e-15)
    assert abs(c) > 0.1  # the offset really moved the limits


def test_a_design_snake_has_no_limits():
    sm = build_snake_chain(urdf_string(SnakeDesign(4, 0.14, 0.3, 0.0016)))
    assert sm.joint_limits.shape == (3, 2) and np.all(np.isinf(sm.joint_limits))


def test_a_joint_without_type_says_so(no_pinocchio):
    err = _refused(
        _chain(j2=_joint("j2", "b", "c", jtype=None)), JointTypeError, "'j2'", "no type", name="j2"
    )
    assert "None" not in str(err)


def test_an_interior_zero_length_link_is_not_called_an_end_link():
    text = _chain(j2=_joint("j2", "b", "c", xyz="0 0 0.2"))  # j2 on j1's axis
    err = _refused(text, URDFError, "'b'", "'j1'", "'j2'", "same place", name="b")
    assert "end link" not in str(err)


def test_an_end_link_with_its_cm_on_the_axis_is_still_called_so():
    _refused(_chain(c=_link("c", com="0 0 0.03")), URDFError, "'c'", "end link", name="c")


def test_duplicate_and_unnamed_joints_are_refused(no_pinocchio):
    _refused(_chain(j3=_joint("j1", "a", "c")), URDFError, "'j1'", "twice", name="j1")
    unnamed = _joint("x", "b", "c").replace(' name="x"', "")
    _refused(_chain(j2=unnamed), URDFError, "no name")


# -- designs ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("link_length", 1e300, ["link_length", "1e+300", "1000"]),
        ("link_mass", 1e308, ["link_mass", "1e+308"]),
        ("link_mass", float("nan"), ["link_mass", "nan"]),
        ("link_inertia", 1e13, ["link_inertia", "10000000000000.0", "1e+12"]),
        ("link_length", -0.0, ["link_length", "> 0"]),
        ("c_n", 1e10, ["c_n", "10000000000.0", "1e+09"]),
        ("c_t", float("inf"), ["c_t", "inf"]),
        ("n_links", MAX_LINKS + 1, ["n_links", str(MAX_LINKS)]),
        ("link_width", 1e300, ["link_width"]),
        ("name", "x" * 10_000, ["name", "200"]),
        ("name", "snake\x00", ["name"]),
    ],
)
def test_an_out_of_bounds_design_is_a_design_error(field, value, words):
    kwargs = dict(n_links=4, link_length=0.14, link_mass=0.3, link_inertia=0.0016)
    kwargs[field] = value
    with pytest.raises(DesignError) as info:
        SnakeDesign(**kwargs)
    assert info.value.field == field
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    assert len(str(info.value)) < 1000


def test_a_huge_per_link_sequence_is_refused_before_conversion():
    with pytest.raises(DesignError) as info:
        SnakeDesign(4, range(10**8), 0.3, 0.0016)
    assert "100000000 items" in str(info.value)


def test_the_largest_design_values_load():
    d = SnakeDesign(2, 1e3, 1e6, 1e12, c_t=1e9, c_n=1e9)
    sm = build_snake_chain(urdf_string(d))
    np.testing.assert_allclose(sm.masses, [1e6, 1e6])
    assert np.all(np.isfinite(sm.lengths)) and np.all(np.isfinite(sm.inertias))


# -- loading cost ------------------------------------------------------------------------


def test_a_300_link_snake_loads_correctly():
    """Loading used to build a pin.Data per joint (O(N^4)); now it builds none."""
    rng = np.random.default_rng(13)
    n = 300
    d = SnakeDesign(
        n,
        link_length=rng.uniform(0.05, 0.2, n),
        link_mass=rng.uniform(0.1, 1.0, n),
        link_inertia=rng.uniform(1e-4, 1e-2, n),
    )
    sm = build_snake_chain(urdf_string(d), source="<n300>")
    assert sm.n_links == n and sm.n_joints == n - 1
    assert sm.model.njoints == n + 1  # universe, planar root, N - 1 joints
    np.testing.assert_allclose(sm.masses.sum(), d.total_mass, rtol=1e-12)
    np.testing.assert_allclose(sm.masses, d.link_mass, rtol=1e-12)
    np.testing.assert_allclose(sm.lengths, d.link_length, rtol=1e-9)
    np.testing.assert_allclose(sm.lengths.sum(), d.total_length, rtol=1e-9)
    np.testing.assert_allclose(sm.inertias, d.link_inertia, rtol=1e-9)
    np.testing.assert_array_equal(sm.joint_sign, -np.ones(n - 1))  # q_i = -(URDF angle)
    np.testing.assert_allclose(sm.joint_offset, 0.0, atol=1e-12)
    np.testing.assert_array_equal(sm.head_path, np.ones(n - 1))


def test_a_snake_whose_pinocchio_data_does_not_fit_is_refused_before_allocating(monkeypatch):
    """A Data costs O(nv^3) memory (Pinocchio 4.1); a Snake too long for the free memory
    is a named ModelSizeError, and Pinocchio is never asked for the Data."""
    import snake_pin.pin_data as pin_data

    monkeypatch.setattr(pin_data, "available_memory", lambda: 2**20)  # 1 MiB free

    def no_data(*args):
        raise AssertionError("pin.Data was called")

    monkeypatch.setattr(pin_data.pin, "Data", no_data)
    with pytest.raises(ModelSizeError) as info:
        Snake.from_design(SnakeDesign(60, 0.1, 0.3, 1e-3))
    err = info.value
    assert isinstance(err, SnakePinError) and isinstance(err, MemoryError)
    assert err.n_links == 60 and err.available_bytes == 2**20
    assert err.needed_bytes == pin_data.data_bytes(62)  # nv = N + 2
    assert "60 links" in str(err) and "GiB" in str(err)


def test_available_memory_reads_meminfo_then_falls_back_to_physical_memory(monkeypatch):
    import builtins

    import snake_pin.pin_data as pin_data

    meminfo = os.path.exists("/proc/meminfo")
    if meminfo:
        with open("/proc/meminfo", encoding="ascii") as f:
            line = next(ln for ln in f if ln.startswith("MemTotal:"))
        total = int(line.split()[1]) * 1024
        assert 0 < pin_data.available_memory() <= total
    real_open = builtins.open

    def no_proc(path, *args, **kwargs):
        if str(path) == "/proc/meminfo":
            raise FileNotFoundError(path)
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", no_proc)  # as on macOS
    physical = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    assert pin_data.available_memory() == physical
    if meminfo:
        assert physical == pytest.approx(total, rel=0.01)


_MEASURE_DATA = """
import sys, psutil, pinocchio as pin
from snake_pin.design import SnakeDesign
from snake_pin.model import build_snake_chain
from snake_pin.pin_data import data_bytes
from snake_pin.urdf import urdf_string
sm = build_snake_chain(urdf_string(SnakeDesign(150, 0.1, 0.3, 1e-3)), source="<n150>")
process = psutil.Process()
before = process.memory_info().rss
data = pin.Data(sm.model)
print(process.memory_info().rss - before, data_bytes(sm.model.nv), data.M.shape[0])
"""


def test_data_bytes_is_what_pinocchio_allocates():
    """The estimate behind that refusal, against the resident memory a Data really adds
    (in a fresh process: in this one, freed memory would be reused)."""
    pytest.importorskip("psutil")
    out = subprocess.run(
        [sys.executable, "-c", _MEASURE_DATA], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    grown, estimate, nv = (int(v) for v in out.stdout.split())
    assert nv == 152
    # 4 nv^3 doubles = 112 MB at nv = 152; the rest of the Data is O(nv^2).
    np.testing.assert_allclose(grown, estimate, rtol=0.25)


def test_a_200_link_snake_builds_with_the_reference_dynamics():
    """The whole Snake at N = 200 (its Data is 0.27 GiB; the bench times it): M_x and h_x
    of the long chain against the independent closed-form model."""
    rng = np.random.default_rng(200)
    n = 200
    snake = Snake.from_design(SnakeDesign(n, 0.07, 0.3, 1e-4, c_t=1.0, c_n=10.0))
    # x = [q (N - 1 joint angles) [rad], theta_N [rad], p_x, p_y [m]] and its rate
    x = np.concatenate([rng.uniform(-0.3, 0.3, n - 1), [0.2, 0.5, -0.1]])
    xdot = rng.uniform(-0.1, 0.1, n + 2)
    reference = ReferenceSnake.uniform(n, 0.07, 0.3, 1e-4, c_t=1.0, c_n=10.0)
    M_ref, h_ref = reference.mass_matrix(x), reference.bias(x, xdot)
    np.testing.assert_allclose(snake.mass_matrix(x), M_ref, rtol=0, atol=1e-11 * abs(M_ref).max())
    np.testing.assert_allclose(snake.bias(x, xdot), h_ref, rtol=0, atol=1e-11 * abs(h_ref).max())


def test_parse_accepts_bytes_and_reports_the_chain():
    robot, chain = parse_urdf_text(_chain().encode("utf-8"))
    assert robot.tag == "robot" and chain.joints == ("j1", "j2")
    np.testing.assert_allclose(chain.limits, [[-3.0, 3.0], [-3.0, 3.0]])


def test_recorded_limits_match_pinocchio_and_the_state_conversion(tmp_path):
    """joint_limits in paper coordinates map back onto the URDF limits Pinocchio read."""
    from snake_pin import Snake

    lim = '<limit lower="-0.1" upper="0.2" effort="1" velocity="1"/>'
    text = _chain(
        j1=_joint("j1", "a", "b", extra=lim),
        j2=_joint("j2", "b", "c", axis="0 0 -1", extra=lim.replace("-0.1", "-0.3")),
    )
    path = tmp_path / "limited.urdf"
    path.write_text(text, encoding="utf-8")
    snake = Snake.from_urdf(path, c_t=1.0, c_n=10.0)
    sm = snake.chain
    for i, jid in enumerate(sm.joint_ids):
        idx = sm.model.joints[jid].idx_q
        pin_limits = (sm.model.lowerPositionLimit[idx], sm.model.upperPositionLimit[idx])
        for q_paper in sm.joint_limits[i]:
            x = snake.straight_state()
            x[snake.layout.q] = 0.0
            x[i] = q_paper
            q_pin, _ = snake.to_pinocchio(x)
            assert min(abs(q_pin[idx] - b) for b in pin_limits) < 1e-12, (i, q_pin[idx])


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
