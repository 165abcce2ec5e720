"""URDF bombs and loose ends (issue 22: high item 5, medium item 12, the low URDF item).

* Super-linear shapes of Pinocchio's parser (urdfdom on tinyxml2) are refused before it
  sees the text: tinyxml2 checks each attribute against the element's earlier ones
  (quadratic: 0.69 s for 10,000 attributes on one tag, 2.7 s for 20,000), and Pinocchio
  recurses once per link of the kinematic tree (a fixed chain 3,800 links deep crashed it
  with SIGSEGV on an 8 MB stack).
* The numbers of ``<viscous_friction>`` go through the same strict reader as the rest.
* Joint limits are reported (``info``, ``summary.json``, a warning), never enforced.

Every bomb here is refused in well under a second; a subprocess with a timeout bounds
what could hang or crash.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from snake_pin import ChainError, FrictionError, URDFError
from snake_pin.model import build_snake_chain
from snake_pin.urdf import (
    MAX_URDF_ATTRIBUTES,
    MAX_URDF_ATTRIBUTES_PER_TAG,
    MAX_URDF_BYTES,
    MAX_URDF_NAMES,
    MAX_URDF_STRING_CHARS,
    MAX_URDF_TAGS,
    parse_urdf_xml,
    read_friction,
)
from snake_pin.urdf_chain import MAX_URDF_LINKS, MAX_URDF_TREE_DEPTH

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

LIMIT = '<limit lower="-{lim}" upper="{lim}" effort="10" velocity="10"/>'


def _link(name, extra=""):
    return (
        f'<link name="{name}"><inertial><origin xyz="0.05 0 0" rpy="0 0 0"/>'
        '<mass value="0.5"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" '
        f'izz="0.002"/></inertial>{extra}</link>'
    )


def _joint(name, parent, child, jtype="revolute", lim="3"):
    limit = LIMIT.format(lim=lim) if jtype == "revolute" else ""
    return (
        f'<joint name="{name}" type="{jtype}"><origin xyz="0.1 0 0" rpy="0 0 0"/>'
        f'<parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/>{limit}</joint>'
    )


def _chain(robot_attrs="", extra="", lim="3", friction=False) -> str:
    """a - j1 - b - j2 - c, revolute joints limited to +-lim rad, then ``extra``."""
    parts = [_link("a"), _link("b"), _link("c")]
    parts += [_joint("j1", "a", "b", lim=lim), _joint("j2", "b", "c", lim=lim)]
    if friction:
        parts += [f'<viscous_friction link="{k}" c_t="1.0" c_n="10.0"/>' for k in "abc"]
    return f'<robot name="bombs"{robot_attrs}>' + "".join(parts) + extra + "</robot>"


def _refused(text, error, *words):
    """build_snake_chain(text) raises exactly ``error``, one line, naming every word."""
    with pytest.raises(error) as info:
        build_snake_chain(text)
    err = info.value
    assert type(err) is error, (type(err), err)
    message = str(err)
    assert "\n" not in message, message
    for word in words:
        assert word in message, (word, message)
    return err


# -- the low item: one strict number reader, <viscous_friction> included ----------------


@pytest.mark.parametrize("raw", ["1_0", "0x10", "inf", "nan", "1e400", "\u0661", "1.0 ", ""])
def test_friction_numbers_are_read_as_strictly_as_the_rest(raw):
    """c_t="1_0" read as 10 (Python's float), though urdfdom would not read it."""
    text = _chain(friction=True).replace('c_t="1.0"', f'c_t="{raw}"', 1)
    with pytest.raises(FrictionError) as info:
        read_friction(parse_urdf_xml(text))
    message = str(info.value)
    assert "c_t" in message and "'a'" in message, message
    assert "decimal number" in message or "range of a float" in message, message


def test_friction_numbers_urdfdom_reads_are_still_accepted():
    text = _chain(friction=True).replace('c_t="1.0"', 'c_t=" 1e-1"', 1)
    friction = read_friction(parse_urdf_xml(text))
    np.testing.assert_allclose(friction["a"], (0.1, 10.0), rtol=0, atol=0)
    np.testing.assert_allclose(friction["b"], (1.0, 10.0), rtol=0, atol=0)


# -- the high item: markup that makes Pinocchio's parser super-linear ---------------------


@pytest.fixture
def no_pinocchio(monkeypatch):
    """Any call into Pinocchio's URDF parser fails: the refusal must come before it."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the URDF reached Pinocchio before being refused")

    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)


def _attrs(n, prefix="a"):
    return "".join(f' {prefix}{i}="1"' for i in range(n))


@pytest.mark.parametrize("where", ["robot", "link", "unknown"])
def test_thousands_of_attributes_on_one_tag_are_refused_before_pinocchio(no_pinocchio, where):
    """20,000 attributes on one tag cost Pinocchio 2.7 s (tinyxml2's duplicate check is
    quadratic); the 900,000 of a 9.8 MB tag, hours."""
    n = 20_000
    if where == "robot":
        text = _chain(robot_attrs=_attrs(n))
    elif where == "link":
        text = _chain().replace('<link name="b">', f'<link name="b"{_attrs(n)}>')
    else:
        text = _chain(extra=f"<gazebo{_attrs(n)}/>")
    count = f"has {n + (where != 'unknown')} attributes"  # name= too
    _refused(text, URDFError, count, str(MAX_URDF_ATTRIBUTES_PER_TAG))


def test_the_attribute_limit_per_tag_is_not_off_by_one(no_pinocchio):
    at_limit = _attrs(MAX_URDF_ATTRIBUTES_PER_TAG - 1)  # and name=
    assert len(parse_urdf_xml(_chain(robot_attrs=at_limit)).attrib) == 64
    _refused(_chain(robot_attrs=at_limit + ' z="1"'), URDFError, "65 attributes")


def test_a_legal_urdf_at_the_attribute_limit_loads():
    """63 extra attributes on <robot> (64 with its name): Pinocchio loads it (in ~1 ms)."""
    sm = build_snake_chain(_chain(robot_attrs=_attrs(MAX_URDF_ATTRIBUTES_PER_TAG - 1)))
    assert sm.link_names == ("a", "b", "c")


def test_too_many_attributes_in_all_are_refused_before_pinocchio(no_pinocchio):
    per_tag = MAX_URDF_ATTRIBUTES_PER_TAG
    n_tags = MAX_URDF_ATTRIBUTES // per_tag + 1
    element = f"<x{_attrs(per_tag)}/>"
    _refused(_chain(extra=element * n_tags), URDFError, str(MAX_URDF_ATTRIBUTES), "in all")


@pytest.mark.parametrize(
    "shape",
    ["value", "name_value", "text", "cdata", "tag_name", "attribute_name"],
)
def test_a_huge_string_is_refused_before_pinocchio(no_pinocchio, shape):
    n = MAX_URDF_STRING_CHARS + 1
    big = "x" * n
    text = {
        "value": _chain(robot_attrs=f' note="{big}"'),
        "name_value": _chain().replace('"a"', f'"{big}"'),
        "text": _chain(extra=f"<gazebo>{big}</gazebo>"),
        "cdata": _chain(extra=f"<gazebo><![CDATA[{big[:100]}]]>{big[100:]}</gazebo>"),
        "tag_name": _chain(extra=f"<{big}/>"),
        "attribute_name": _chain(robot_attrs=f' {big}="1"'),
    }[shape]
    err = _refused(text, URDFError, str(MAX_URDF_STRING_CHARS))
    assert len(str(err)) < 400, str(err)  # the offending string is not echoed


def test_a_9_megabyte_attribute_value_is_refused_before_pinocchio(no_pinocchio):
    _refused(_chain(robot_attrs=f' note="{"x" * 9_000_000}"'), URDFError, "9000000")


def test_strings_at_the_limit_are_accepted():
    at_limit = "x" * MAX_URDF_STRING_CHARS
    root = parse_urdf_xml(_chain(robot_attrs=f' note="{at_limit}"', extra=f"<g>{at_limit}</g>"))
    assert len(root.get("note")) == len(root.find("g").text) == MAX_URDF_STRING_CHARS


def test_text_around_a_comment_counts_as_one_node(no_pinocchio):
    """ElementTree joins the text around a dropped comment: so does the count."""
    half = "y" * (MAX_URDF_STRING_CHARS // 2 + 1)
    _refused(_chain(extra=f"<g>{half}<!-- c -->{half}</g>"), URDFError, "text node")


def test_many_distinct_names_are_refused_before_pinocchio(no_pinocchio):
    text = _chain(extra="".join(f"<t{i}/>" for i in range(MAX_URDF_NAMES)))
    _refused(text, URDFError, "distinct", str(MAX_URDF_NAMES))


def test_namespaces_count_as_attributes_of_the_serialised_root(no_pinocchio):
    """ElementTree declares every namespace on the root it serialises for Pinocchio: 20,000
    namespaces would be 20,000 attributes on one tag there."""
    extra = "".join(f'<p:x xmlns:p="urn:{i}"/>' for i in range(MAX_URDF_ATTRIBUTES_PER_TAG))
    _refused(_chain(extra=extra), URDFError, "namespaces", str(MAX_URDF_ATTRIBUTES_PER_TAG))


def test_a_few_namespaces_still_load():
    extra = '<p:x xmlns:p="urn:a" p:k="1"/><q:y xmlns:q="urn:b"/>'
    assert build_snake_chain(_chain(extra=extra)).link_names == ("a", "b", "c")


def _fixed_chain(n):
    """The chain a - b - c with n more links fixed in series below c (depth n + 3)."""
    parts, parent = [], "c"
    for i in range(n):
        parts.append(_link(f"f{i}") + _joint(f"fj{i}", parent, f"f{i}", jtype="fixed"))
        parent = f"f{i}"
    return _chain(extra="".join(parts))


def test_a_kinematic_tree_deeper_than_the_limit_is_refused_before_pinocchio(no_pinocchio):
    depth = MAX_URDF_TREE_DEPTH + 1
    err = _refused(_fixed_chain(depth - 3), ChainError, str(depth), str(MAX_URDF_TREE_DEPTH))
    assert err.name == f"f{depth - 4}"


def test_a_kinematic_tree_at_the_depth_limit_loads():
    sm = build_snake_chain(_fixed_chain(MAX_URDF_TREE_DEPTH - 3))
    assert sm.link_names == ("a", "b", "c")
    np.testing.assert_allclose(sm.masses[-1], 0.5 * (MAX_URDF_TREE_DEPTH - 2), rtol=1e-12)


def _run(code, timeout):
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=str(ROOT),
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.mark.slow  # a fresh interpreter imports snake_pin: 1 s of CPU, more on a busy machine
def test_a_4000_links_deep_fixed_chain_no_longer_crashes_the_process():
    """Before the bound, Pinocchio's recursive parser overflowed the C stack: SIGSEGV."""
    run = _run(
        f"""
        import sys
        sys.path.insert(0, {str(HERE)!r})
        from test_urdf_bombs_hostile import _fixed_chain
        from snake_pin import ChainError
        from snake_pin.model import build_snake_chain
        try:
            build_snake_chain(_fixed_chain(4000))
        except ChainError as exc:
            print("refused:", exc)
        """,
        timeout=120,
    )
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
    assert "refused:" in run.stdout and str(MAX_URDF_TREE_DEPTH) in run.stdout


@pytest.mark.slow
def test_the_9_8_megabyte_tag_of_900_000_attributes_is_refused_in_bounded_time():
    """The issue's bomb, as a file read by the CLI's path: refused, not hours in Pinocchio."""
    run = _run(
        """
        import json, time
        from snake_pin.errors import URDFError
        from snake_pin.model import build_snake_chain
        text = '<robot name="r"' + "".join(f' a{i}=""' for i in range(900_000)) + "/>"
        t0 = time.perf_counter()
        try:
            build_snake_chain(text)
        except URDFError as exc:
            print(json.dumps([len(text), str(exc), time.perf_counter() - t0]))
        """,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    size, message, _seconds = json.loads(run.stdout)
    assert 9_000_000 < size <= MAX_URDF_BYTES
    assert "900001 attributes" in message and str(MAX_URDF_ATTRIBUTES_PER_TAG) in message


def worst_legal_urdf() -> str:
    """A URDF at the bounds of every super-linear shape measured: 10,000 fixed links on
    one body (Pinocchio's frame lookup is quadratic in them) and attributes up to the
    total limit, 64 per tag."""
    fixed = "".join(
        _link(f"f{i}") + _joint(f"fj{i}", "a", f"f{i}", jtype="fixed")
        for i in range(MAX_URDF_LINKS - 3)
    )
    counted = parse_urdf_xml(_chain(extra=fixed))
    used = sum(len(el.attrib) for el in counted.iter())
    n_tags = (MAX_URDF_ATTRIBUTES - used) // MAX_URDF_ATTRIBUTES_PER_TAG
    element = f"<x{_attrs(MAX_URDF_ATTRIBUTES_PER_TAG)}/>"
    return _chain(extra=fixed + element * n_tags)


@pytest.mark.slow
def test_the_worst_legal_urdf_loads_in_bounded_time():
    run = _run(
        f"""
        import sys, time
        sys.path.insert(0, {str(HERE)!r})
        from test_urdf_bombs_hostile import worst_legal_urdf
        from snake_pin.model import build_snake_chain
        text = worst_legal_urdf()
        t0 = time.perf_counter()
        sm = build_snake_chain(text)
        print(len(text), text.count("<"), sm.n_links, time.perf_counter() - t0)
        """,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    size, tags, n_links, _seconds = run.stdout.split()
    assert int(size) <= MAX_URDF_BYTES and int(tags) <= MAX_URDF_TAGS and n_links == "3"


# -- the medium item: joint limits are reported, not enforced ------------------------------


def _limited_snake(lim):
    from snake_pin import Snake

    return Snake.from_urdf_text(_chain(lim=lim), c_t=1.0, c_n=10.0)


def _short_run(snake, t_final=1.5):
    from snake_control import scenario
    from snake_pin import simulate

    controller = scenario.paper_controller(snake)
    x0 = snake.straight_state(theta_n=0.0, p=(0.0, 0.0))
    traj = simulate(snake, controller, x0, np.zeros(snake.layout.size), t_final, dt_sample=0.05)
    return controller, traj


@pytest.fixture(scope="module")
def limited_runs():
    """The paper's controller on a 3-link snake whose joints are limited to +-0.1 rad, and
    on the same snake with +-50 rad limits (the gait's 30 degrees exceed the first)."""
    tight, wide = _limited_snake("0.1"), _limited_snake("50")
    return (tight, *_short_run(tight)), (wide, *_short_run(wide))


def test_the_summary_reports_the_excess_over_the_limits_computed_from_the_states(limited_runs):
    from snake_control.metrics import run_summary

    snake, controller, traj = limited_runs[0]
    np.testing.assert_allclose(snake.chain.joint_limits, [[-0.1, 0.1]] * 2, atol=1e-12)
    summary = run_summary(traj, controller, joint_limits=snake.chain.joint_limits)
    q1, q2 = traj.x[:, 0], traj.x[:, 1]  # x = [q_1, q_2, theta_N, p_x, p_y]
    assert np.max(np.abs(q1)) > 0.2  # the run does go beyond the limits
    entries = summary["joint_limit_violations"]
    assert [e["joint"] for e in entries] == ["j1", "j2"]
    for entry, q in zip(entries, (q1, q2), strict=True):
        assert (entry["lower_rad"], entry["upper_rad"]) == (-0.1, 0.1)
        np.testing.assert_allclose(entry["max_excess_rad"], np.max(np.abs(q)) - 0.1, atol=1e-12)
        outside = np.trapezoid((np.abs(q) > 0.1).astype(float), traj.t)
        np.testing.assert_allclose(entry["time_outside_s"], outside, atol=1e-12)
        assert 0 < entry["time_outside_s"] < traj.t[-1]
    worst = max(np.max(np.abs(q1)), np.max(np.abs(q2))) - 0.1
    np.testing.assert_allclose(summary["max_joint_limit_excess_rad"], worst, atol=1e-12)
    json.dumps(entries, allow_nan=False)  # plain JSON: null, not inf, for no limit


def test_a_run_within_its_limits_reports_zero_and_the_limits_change_nothing(limited_runs):
    from snake_control.metrics import joint_limit_violations, run_summary

    (_, _, tight_traj), (snake, controller, traj) = limited_runs
    np.testing.assert_array_equal(traj.x, tight_traj.x)  # limits are not enforced
    summary = run_summary(traj, controller)  # default: the controller's model's limits
    for entry in summary["joint_limit_violations"]:
        assert (entry["lower_rad"], entry["upper_rad"]) == (-50.0, 50.0)
        assert entry["max_excess_rad"] == 0.0 and entry["time_outside_s"] == 0.0
    assert summary["max_joint_limit_excess_rad"] == 0.0
    excess, outside = joint_limit_violations(traj, [[-np.inf, np.inf]] * 2)  # continuous
    np.testing.assert_array_equal(excess, [0.0, 0.0])
    np.testing.assert_array_equal(outside, [0.0, 0.0])


@pytest.mark.parametrize(
    "limits", [[[-1, 1]], [[1, -1], [0, 1]], [[np.nan, 1], [0, 1]], "x", [[0, 1, 2]] * 2]
)
def test_bad_joint_limits_are_a_named_error(limited_runs, limits):
    from snake_control.metrics import joint_limit_violations
    from snake_pin import SnakePinError

    with pytest.raises(SnakePinError, match="joint limits"):
        joint_limit_violations(limited_runs[0][2], limits)


def test_info_lists_the_joint_limits(capsys, tmp_path):
    from snake_control.cli import main

    path = tmp_path / "limited.urdf"
    path.write_text(_chain(lim="0.1").replace('type="revolute"', 'type="continuous"', 1))
    assert main(["info", str(path), "--c-t", "1", "--c-n", "10", "--json"]) == 0
    joints = json.loads(capsys.readouterr().out)["joints"]
    assert [(j["lower_limit_rad"], j["upper_limit_rad"]) for j in joints] == [
        (None, None),
        (-0.1, 0.1),
    ]
    assert main(["info", str(path), "--c-t", "1", "--c-n", "10"]) == 0
    text = capsys.readouterr().out
    assert "limits [rad]" in text and "[-0.1, 0.1]" in text and "none" in text
    assert "does not enforce" in text


@pytest.mark.slow  # a 1.5 s run, then the five figures
def test_simulate_writes_the_violations_and_warns_once(capsys, tmp_path):
    from snake_control.cli import main

    path = tmp_path / "limited.urdf"
    path.write_text(_chain(lim="0.1"))
    out = tmp_path / "run"
    args = ["simulate", "--urdf", str(path), "--c-t", "1", "--c-n", "10", "--t-final", "1.5"]
    assert main([*args, "--p0=0,0", "--theta0", "0", "--no-progress", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "limits" in line]
    assert len(warnings) == 1 and warnings[0].startswith("warning: 2 joint(s)"), err
    summary = json.loads((out / "summary.json").read_text())
    from snake_pin import Trajectory

    q = Trajectory.load(out / "trajectory.npz").x[:, :2]
    excess = [e["max_excess_rad"] for e in summary["joint_limit_violations"]]
    np.testing.assert_allclose(excess, np.max(np.abs(q), axis=0) - 0.1, atol=1e-12)
    assert "j1 by" in warnings[0] and "rad for" in warnings[0]
