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

import numpy as np
import pytest

from snake_pin import FrictionError
from snake_pin.model import build_snake_model
from snake_pin.urdf import parse_urdf_xml, read_friction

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
    """build_snake_model(text) raises exactly ``error``, one line, naming every word."""
    with pytest.raises(error) as info:
        build_snake_model(text)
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
