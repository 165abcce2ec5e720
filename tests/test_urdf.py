"""URDF generation, friction elements, round trip through Snake.from_urdf, shipped files."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import snake_pin
from snake_pin import FrictionError, Snake, SnakeDesign, URDFError

REPO = Path(__file__).resolve().parents[1]
URDF_DIR = REPO / "urdf"
SHIPPED = sorted(snake_pin.SHIPPED_DESIGNS)

ODD = SnakeDesign(
    n_links=3,
    link_length=(0.1, 0.25, 0.07),
    link_mass=(0.4, 1.1, 0.2),
    link_inertia=(0.0011, 0.007, 0.0002),
    c_t=(0.3, 0.0, 2.5),
    c_n=(3.0, 7.5, 0.0),
    name="odd",
    visual="capsule",
)
DESIGNS = {name: snake_pin.get_design(name) for name in SHIPPED} | {"odd": ODD}


def _strip_friction(text: str) -> str:
    robot = ET.fromstring(text)
    for el in robot.findall("viscous_friction"):
        robot.remove(el)
    return ET.tostring(robot, encoding="unicode")


# -- the generated document ---------------------------------------------------------


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_urdf_string_is_deterministic_and_write_urdf_writes_it(name, tmp_path):
    design = DESIGNS[name]
    text = snake_pin.urdf_string(design)
    assert text == snake_pin.urdf_string(design)
    path = snake_pin.write_urdf(design, tmp_path / "robot.urdf")
    assert isinstance(path, Path)
    assert path.read_text(encoding="utf-8") == text


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_generated_urdf_is_a_standard_urdf(name, tmp_path):
    """Other tools read the file: yourdfpy validates it, plain Pinocchio loads the chain."""
    design = DESIGNS[name]
    path = snake_pin.write_urdf(design, tmp_path / "robot.urdf")
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    assert robot.validate()
    assert robot.robot.name == design.name
    assert [j.type for j in robot.robot.joints] == ["continuous"] * design.n_joints
    model = pin.buildModelFromUrdf(str(path))  # fixed base, no snake_pin involved
    assert model.nv == design.n_joints
    # body 1..N-1 are links 2..N; the root link 1 is merged into the universe
    masses = [model.inertias[j].mass for j in range(1, model.njoints)]
    np.testing.assert_allclose(masses, design.link_mass[1:], rtol=1e-15)
    for j in range(1, model.njoints):
        axis = model.joints[j].shortname()
        assert axis in ("JointModelRUBZ", "JointModelRZ"), axis


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_read_friction_returns_the_per_link_coefficients(name, tmp_path):
    design = DESIGNS[name]
    path = snake_pin.write_urdf(design, tmp_path / "robot.urdf")
    expected = {f"link_{i + 1}": (design.c_t[i], design.c_n[i]) for i in range(design.n_links)}
    assert snake_pin.read_friction(path) == expected
    assert snake_pin.read_friction(str(path)) == expected
    assert snake_pin.read_friction(ET.parse(path).getroot()) == expected


def test_read_friction_of_a_urdf_without_friction_is_empty(tmp_path):
    path = tmp_path / "bare.urdf"
    path.write_text(_strip_friction(snake_pin.urdf_string(ODD)))
    assert snake_pin.read_friction(path) == {}


@pytest.mark.parametrize(
    "element",
    [
        '<viscous_friction link="link_1" c_t="-1" c_n="1"/>',
        '<viscous_friction link="link_1" c_t="1" c_n="nan"/>',
        '<viscous_friction link="link_1" c_t="abc" c_n="1"/>',
        '<viscous_friction link="link_1" c_n="1"/>',
        '<viscous_friction c_t="1" c_n="1"/>',
        '<viscous_friction link="link_1" c_t="1" c_n="1"/>'
        '<viscous_friction link="link_1" c_t="2" c_n="2"/>',
    ],
    ids=["negative", "nan", "not-a-number", "missing-c_t", "no-link", "twice"],
)
def test_read_friction_rejects_bad_elements(element, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(f'<robot name="r"><link name="link_1"/>{element}</robot>')
    with pytest.raises(FrictionError):
        snake_pin.read_friction(path)


def test_read_friction_of_unreadable_files_raises_urdf_error(tmp_path):
    with pytest.raises(URDFError):
        snake_pin.read_friction(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'></robot>")
    with pytest.raises(URDFError):
        snake_pin.read_friction(bad)


# -- round trip through Snake.from_urdf -------------------------------------------


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_round_trip_reproduces_the_design(name, tmp_path):
    design = DESIGNS[name]
    snake = Snake.from_urdf(snake_pin.write_urdf(design, tmp_path / "robot.urdf"))
    assert snake.n_links == design.n_links
    assert snake.link_names == tuple(f"link_{i}" for i in range(1, design.n_links + 1))
    assert snake.joint_names == tuple(f"joint_{i}" for i in range(1, design.n_links))
    np.testing.assert_allclose(snake.link_masses, design.link_mass, rtol=1e-14)
    np.testing.assert_allclose(snake.link_lengths, design.link_length, rtol=1e-14)
    np.testing.assert_allclose(snake.link_inertias, design.link_inertia, rtol=1e-14)
    np.testing.assert_allclose(snake.c_t, design.c_t, rtol=0, atol=0)
    np.testing.assert_allclose(snake.c_n, design.c_n, rtol=0, atol=0)
    assert snake.total_mass == pytest.approx(design.total_mass, rel=1e-14)
    assert snake.design is None
    # the same as building from the design directly
    direct = Snake.from_design(design)
    assert direct.design is design
    np.testing.assert_allclose(direct.link_masses, snake.link_masses, rtol=0)
    np.testing.assert_allclose(direct.c_n, snake.c_n, rtol=0)


def test_explicit_friction_overrides_the_urdf(tmp_path):
    design = snake_pin.get_design("tapered6")
    path = snake_pin.write_urdf(design, tmp_path / "t6.urdf")
    snake = Snake.from_urdf(path, c_t=0.25, c_n=[1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(snake.c_t, [0.25] * 6)
    np.testing.assert_array_equal(snake.c_n, [1, 2, 3, 4, 5, 6])
    # only one of them given: the other is read from the file
    half = Snake.from_urdf(path, c_n=0.0)
    np.testing.assert_array_equal(half.c_t, design.c_t)
    np.testing.assert_array_equal(half.c_n, [0.0] * 6)
    # and the override reaches the dynamics
    x = snake.straight_state(0.3)
    xdot = np.linspace(-1.0, 1.0, 8)
    f_file = Snake.from_urdf(path).friction_force(x, xdot)
    f_none = Snake.from_urdf(path, c_t=0, c_n=0).friction_force(x, xdot)
    np.testing.assert_allclose(f_none, 0.0, atol=0)
    assert np.max(np.abs(f_file)) > 0.1


@pytest.mark.parametrize(
    "kwargs",
    [{"c_t": [1.0, 2.0]}, {"c_n": -1.0}, {"c_t": float("nan")}, {"c_n": np.ones((2, 3))}],
    ids=["wrong-length", "negative", "nan", "2d"],
)
def test_invalid_explicit_friction_raises_friction_error(kwargs, tmp_path):
    path = snake_pin.write_urdf(ODD, tmp_path / "odd.urdf")
    with pytest.raises(FrictionError) as info:
        Snake.from_urdf(path, **kwargs)
    assert isinstance(info.value, snake_pin.SnakePinError)


def test_missing_friction_raises_friction_error_naming_the_links(tmp_path):
    path = tmp_path / "bare.urdf"
    path.write_text(_strip_friction(snake_pin.urdf_string(ODD)))
    with pytest.raises(FrictionError) as info:
        Snake.from_urdf(path)
    for link in ("link_1", "link_2", "link_3"):
        assert link in str(info.value)
    with pytest.raises(FrictionError):
        Snake.from_urdf(path, c_t=1.0)  # c_n still missing
    snake = Snake.from_urdf(path, c_t=1.0, c_n=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(snake.c_n, [1.0, 2.0, 3.0])


def test_partly_missing_friction_names_only_the_missing_link(tmp_path):
    robot = ET.fromstring(snake_pin.urdf_string(ODD))
    robot.remove([el for el in robot.findall("viscous_friction") if el.get("link") == "link_2"][0])
    path = tmp_path / "partial.urdf"
    path.write_text(ET.tostring(robot, encoding="unicode"))
    with pytest.raises(FrictionError) as info:
        Snake.from_urdf(path)
    msg = str(info.value)
    assert "link_2" in msg and "link_1" not in msg and "link_3" not in msg


# -- shipped files --------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_urdf_equals_the_generator(name):
    path = URDF_DIR / f"{name}.urdf"
    assert path.is_file(), f"{path} missing: run python tools/regenerate_urdf.py"
    assert path.read_text(encoding="utf-8") == snake_pin.urdf_string(snake_pin.get_design(name)), (
        f"{path} drifted from snake_pin.urdf_string: run python tools/regenerate_urdf.py"
    )


def test_no_stale_shipped_urdf():
    assert sorted(p.stem for p in URDF_DIR.glob("*.urdf")) == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_urdf_loads_as_its_design(name):
    design = snake_pin.get_design(name)
    snake = Snake.from_urdf(URDF_DIR / f"{name}.urdf")
    np.testing.assert_allclose(snake.link_masses, design.link_mass, rtol=1e-14)
    np.testing.assert_allclose(snake.link_lengths, design.link_length, rtol=1e-14)
    np.testing.assert_array_equal(snake.c_t, design.c_t)
    np.testing.assert_array_equal(snake.c_n, design.c_n)


@pytest.mark.slow
def test_regenerate_script_writes_the_shipped_files(tmp_path):
    script = REPO / "tools" / "regenerate_urdf.py"
    run = subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{n}.urdf" for n in SHIPPED]
    for name in SHIPPED:
        assert (tmp_path / f"{name}.urdf").read_bytes() == (URDF_DIR / f"{name}.urdf").read_bytes()
    # --check reports a stale file
    (tmp_path / "paper.urdf").write_text("stale")
    check = subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert check.returncode == 1 and "paper.urdf" in check.stdout


def test_capsule_visual_is_a_cylinder_with_hemispherical_ends_one_link_long():
    design = SnakeDesign(
        n_links=3,
        link_length=(0.1, 0.2, 0.14),
        link_mass=0.3,
        link_inertia=1e-3,
        visual="capsule",
        link_width=0.04,
    )
    robot = ET.fromstring(snake_pin.urdf_string(design))
    for link, length in zip(robot.findall("link"), design.link_length, strict=True):
        visuals = link.findall("visual")
        cyl = [v for v in visuals if v.find("geometry/cylinder") is not None]
        spheres = [v for v in visuals if v.find("geometry/sphere") is not None]
        assert len(cyl) == 1 and len(spheres) == 2
        r = float(cyl[0].find("geometry/cylinder").get("radius"))
        body = float(cyl[0].find("geometry/cylinder").get("length"))
        assert r == pytest.approx(0.02)
        assert body + 2 * r == pytest.approx(length, rel=1e-12)
        ends = sorted(float(v.find("origin").get("xyz").split()[0]) for v in spheres)
        assert ends == pytest.approx([r, length - r], rel=1e-12)
