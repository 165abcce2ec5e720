"""Pegs, peg fields, the named fields of the reading notes, and their named errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_pin
from snake_pin.contact import FIELD_NAMES, Peg, PegField, contact_side, named_field, peg_gaps
from snake_pin.contact.geometry import link_segments
from snake_pin.designs import get_design
from snake_pin.errors import NarrowGapError, ObstacleError, ObstacleOverlapError

ROBOT = get_design("liljeback2010")  # the shipped VIII-B robot
THETA0 = np.deg2rad([7, -32, -57, -46, -8, 33, 53, 45, 12, -23])


@pytest.fixture(scope="module")
def snake():
    return snake_pin.Snake.from_design(ROBOT)


def x0_of(snake, theta=THETA0, p=(0.0, 0.0)):
    return snake.layout.join(theta[:-1] - theta[1:], theta[-1], np.asarray(p))


def test_structured_field_is_the_digitised_one():
    f = named_field("structured")
    c, r = f.centres, f.radii
    assert np.all(r == 0.05) and f.mu == 0.2 and f.name == "structured"
    for y, x_first in ((0.25, -0.586), (0.0, -0.460), (-0.25, -0.586)):
        xs = np.sort(c[c[:, 1] == y, 0])
        np.testing.assert_allclose(xs, x_first + 0.25 * np.arange(len(xs)), atol=1e-12)
        assert xs[-1] >= 4.0 > xs[-2]  # extended to x >= 4 m (ambiguity 2)
    assert len(f.pegs) == 20 + 19 + 20


def test_named_fields_pass_A4_and_the_paper_starts(snake):
    named_field("structured").check(snake, x0_of(snake))
    named_field("unstructured").check(snake, x0_of(snake))
    # digitised, the unstructured field breaks A4 by 1.3 cm at most (+-1 cm digitising)
    gap, pair = named_field("unstructured").min_gap()
    assert 0.14 - 0.015 < gap < 0.14 and pair == (11, 13)
    with pytest.raises(NarrowGapError):
        named_field("unstructured", allow_narrow_gaps=False).check(snake, x0_of(snake))
    assert len(named_field("unstructured").pegs) == 25
    f = named_field("transeth2008")
    assert len(f.pegs) == 7 and np.all(f.radii == 0.125)
    assert set(FIELD_NAMES) == {"structured", "unstructured", "transeth2008"}
    # with R = 10 cm (the text's value, ambiguity 1) the structured start cuts into pegs
    wide = PegField(tuple(Peg(p.x, p.y, 0.10) for p in named_field("structured").pegs))
    with pytest.raises(NarrowGapError):
        wide.check(snake, x0_of(snake))
    wide = PegField(wide.pegs, allow_narrow_gaps=True)
    with pytest.raises(ObstacleOverlapError):
        wide.check(snake, x0_of(snake))


def test_bad_pegs_and_fields_are_named_errors():
    for bad in (
        {"x": math.nan, "y": 0, "radius": 1},
        {"x": 0, "y": 0, "radius": 0},
        {"x": 0, "y": "1", "radius": 1},
        {"x": 0, "y": 0, "radius": -0.1},
    ):
        with pytest.raises(ObstacleError):
            Peg(**bad)
    peg = Peg(0.0, 0.0, 0.1)
    for kw in (
        {"mu": 1.5},
        {"mu": -0.1},
        {"detach_tolerance": 0.0},
        {"detach_tolerance": 0.2},
        {"allow_narrow_gaps": "yes"},
    ):
        with pytest.raises(ObstacleError):
            PegField((peg,), **kw)
    with pytest.raises(ObstacleError):
        PegField(())
    with pytest.raises(ObstacleError):
        PegField(((0.0, 0.0, 0.1),))
    with pytest.raises(ObstacleError):
        named_field("nowhere")
    with pytest.raises(ObstacleError):
        named_field("structured", pegs=())
    assert issubclass(ObstacleError, snake_pin.SnakePinError)


def test_description_round_trips():
    for name in FIELD_NAMES:
        f = named_field(name, mu=0.1, detach_tolerance=2e-4)
        assert PegField.from_description(f.describe()) == f
    with pytest.raises(ObstacleError):
        PegField.from_description({"type": "PegField", "pegs": [[0, 0]]})
    with pytest.raises(ObstacleError):
        PegField.from_description({"type": "Other"})


def test_gap_and_side_by_hand(snake):
    # a straight snake along x at the origin; a peg 0.1 m above link 3's CM
    x = snake.straight_state(0.0)
    c = link_segments(snake, x).centre
    field = PegField((Peg(c[3, 0], 0.1, 0.05),))
    gaps, sides = peg_gaps(link_segments(snake, x), field.centres, field.radii)
    np.testing.assert_allclose(gaps[3, 0], 0.05, atol=1e-12)
    # peg on the +y side: alpha = -1 (32); mirrored: +1
    assert contact_side(snake, x, field, 3) == -1 and sides[3, 0] == -1
    assert contact_side(snake, x, field.mirrored(), 3) == 1
    # the gap to the end of the body is measured to the segment's end point
    tip = c[-1] + np.array([0.07, 0.0])
    gaps, _ = peg_gaps(link_segments(snake, x), np.array([tip + [0.3, 0.4]]), np.array([0.1]))
    np.testing.assert_allclose(gaps[-1, 0], 0.5 - 0.1, atol=1e-12)


def test_event_values_against_pinocchio_frames(snake):
    """The compiled event functions (61)-(62) against a NumPy computation on Pinocchio's CM
    frames: gap = |P - c - clip((P - c) . t, +-l) t| - R, side = -sgn(n . (P - c)),
    impact = max(gap, side v_n) for free links, detach = min gap - tol for links in contact."""
    from snake_pin.contact.geometry import EVENT_RANGE, event_values

    rng = np.random.default_rng(7)
    half = 0.5 * np.asarray(snake.chain.lengths)
    for _ in range(20):
        x = x0_of(snake, rng.uniform(-1.0, 1.0, snake.n_links), rng.uniform(-0.2, 0.2, 2))
        xdot = rng.normal(size=x.shape)
        centres = rng.uniform(-0.8, 0.8, (15, 2))
        radii = rng.uniform(0.02, 0.1, 15)
        alpha = rng.integers(-1, 2, snake.n_links).astype(np.int64)
        imp, det, gaps, sides = event_values(
            x, xdot, snake._geometry, half, centres, radii, alpha, 1e-4
        )
        c = snake.link_positions(x)
        theta = snake.link_angles(x)
        t = np.column_stack([np.cos(theta), np.sin(theta)])
        n = np.column_stack([-t[:, 1], t[:, 0]])
        v_n = np.einsum("nd,nd->n", snake.link_velocities(x, xdot), n)
        r = centres[None] - c[:, None]  # (N, K, 2)
        along = np.einsum("nkd,nd->nk", r, t)
        s = np.clip(along, -half[:, None], half[:, None])
        nearest = c[:, None] + s[..., None] * t[:, None]
        expect = np.linalg.norm(centres[None] - nearest, axis=2) - radii[None]
        # out of range (the peg farther than l + R + EVENT_RANGE from the CM): +inf
        far = np.linalg.norm(r, axis=2) > half[:, None] + radii[None] + EVENT_RANGE
        assert far.any() and (~far).any()
        expect[far] = np.inf
        np.testing.assert_allclose(gaps, expect, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(sides, -np.sign(np.einsum("nkd,nd->nk", r, n)))
        free = alpha == 0
        np.testing.assert_allclose(
            imp[free], np.maximum(expect, sides * v_n[:, None])[free], rtol=0, atol=1e-12
        )
        assert np.all(imp[~free] == np.inf) and np.all(det[free] == -np.inf)
        np.testing.assert_allclose(det[~free], expect.min(axis=1)[~free] - 1e-4, atol=1e-12)


def test_gaps_of_misshapen_pegs_are_a_named_error(snake):
    from snake_pin.contact.physical import capsule_contacts

    seg = link_segments(snake, snake.straight_state(0.0))
    for centres, radii in (
        (np.zeros((3, 3)), np.ones(3)),  # (K, 3) centres
        (np.zeros((3, 2)), np.ones(2)),  # radii of another length
        (np.zeros(2), np.ones(1)),  # one centre, not in a (K, 2) array
    ):
        with pytest.raises(ObstacleError, match="centres"):
            peg_gaps(seg, centres, radii)
        with pytest.raises(ObstacleError, match="centres"):
            capsule_contacts(seg, centres, radii, 0.02, 0.01)
