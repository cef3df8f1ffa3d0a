"""The last check on a frame's command (team_planner.planning.jit_safety): a robot can always still stop."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from team_planner.planning.jit_safety import SAFE, SLOWED, TOL_M, TRAPPED, TURNED, safe_command

FRAME_S = 1 / 60
DECEL, ACCEL, MAX_YAW = 3.0, 4.0, 12.0
HALF = complex(6.0 - 0.11, 4.5 - 0.11)  # Division A, the centre kept R + 2 cm inside
OUR_AREA = np.array([[-7.0, -4.2 + 0.11, -1.8 - 0.11, 1.8 + 0.11]])  # x0, x1, y0, y1 for the centre
NO_MATES = (np.zeros(0, complex), np.zeros(0, complex))


def _shapes(centres=(), radius_m=0.2):
    """Hard circles (2, 1, M) as the scene lays them out: centres and turns; semi-axes."""
    m = len(centres)
    hc = np.zeros((2, 1, max(m, 0)), dtype=complex)
    hc[0, 0, :] = centres
    hc[1, 0, :] = 1.0
    return hc, np.full((2, 1, m), radius_m)


def check(z, theta, v0, v, w, shapes=None, defense=OUR_AREA, mates=NO_MATES, skip=-1, compiled=True, band_from=None):
    """safe_command on Division A; ``band_from``: the first shape of a placement line's discs (None: none)."""
    hc, hf = _shapes() if shapes is None else shapes
    kernel = safe_command if compiled else safe_command.py_func
    band_from = hc.shape[2] if band_from is None else band_from
    return kernel(complex(z), float(theta), float(v0), float(v), float(w), np.nan, FRAME_S, DECEL, ACCEL, MAX_YAW,
                  hc, hf, 0, skip, band_from, True, HALF.real, HALF.imag, defense, *mates, 0.2)  # fmt: skip


def test_a_command_that_can_stop_is_kept():
    assert check(0j, 0.0, 1.5, 1.5, 2.0) == (1.5, 2.0, SAFE)


def test_driving_at_a_defense_area_too_fast_to_stop_is_slowed():
    # 0.69 m in front of our area's grown front face at 2 m/s: 0.7 m to stop at 3 m/s^2
    v, _, done = check(complex(-4.09 + 0.69, 0.0), math.pi, 2.0, 2.0, 0.0)
    assert done == SLOWED and v < 2.0
    assert 0.5 * (2.0 + v) * FRAME_S + v * v / (2 * DECEL) <= 0.69 + TOL_M
    assert check(complex(-4.09 + 0.4, 0.0), math.pi, 2.0, 2.0, 0.0)[2] == TRAPPED  # too late: a stop


def test_turning_towards_an_obstacle_one_cannot_stop_before_is_refused():
    # driving along a wall 6 cm away at 1.5 m/s: a full turn into it cannot be braked off
    z = complex(0.0, HALF.imag - 0.06)
    v, w, done = check(z, 0.0, 1.5, 1.5, MAX_YAW)
    assert done in (SLOWED, TURNED) and (w < MAX_YAW or v < 1.5)
    assert check(z, 0.0, 1.5, 1.5, 0.0)[2] == SAFE  # straight on is fine


def test_nothing_safe_left_is_a_stop():
    # 5 cm short of a circle's hard outline at 2 m/s, facing it: no command stops in time
    assert check(0j, 0.0, 2.0, 2.0, 0.0, _shapes([0.25 + 0j]))[1:] == (0.0, TRAPPED)
    assert check(0j, 0.0, 2.0, 2.0, 0.0, _shapes([0.25 + 0j]))[0] == 0.0


def test_a_standing_robot_with_nothing_safe_turns_on_the_spot_towards_the_planners_heading():
    # standing in a disc swept over it, facing its centre, no way out within reach (1.85 m of it ahead
    # of the robot every way): every step forward goes deeper, a turn goes nowhere
    shapes = _shapes([0.15 + 0j], radius_m=2.0)
    for compiled in (True, False):
        assert check(0j, 0.0, 0.0, 0.5, MAX_YAW, shapes, compiled=compiled) == (0.0, MAX_YAW, TURNED)
        assert check(0j, 0.0, 0.0, 0.5, 0.0, shapes, compiled=compiled)[1:] == (0.0, TRAPPED)  # no turn asked
        assert check(0j, 0.0, 1.0, 1.0, MAX_YAW, shapes, compiled=compiled)[1:] == (0.0, TRAPPED)  # moving: no turn


def test_inside_a_shape_already_it_may_leave_but_not_go_deeper():
    shapes = _shapes([0.1 + 0j])  # the robot 0.1 m inside a circle of 0.2 m
    assert check(0j, math.pi, 0.5, 0.5, 0.0, shapes)[2] == SAFE  # away from its centre
    assert check(0j, 0.0, 0.5, 0.5, 0.0, shapes)[2] != SAFE  # towards it
    assert check(0j, 0.0, 0.5, 0.5, 0.0, shapes, skip=0)[2] == SAFE  # its own circle is left out


def test_it_yields_to_a_team_mate_of_higher_priority_crossing_its_way():
    # a team-mate 0.35 m ahead and 0.35 m to the side, coming across at 1.5 m/s: braking, both meet
    mates = (np.array([0.35 - 0.35j]), np.array([1.5j]))
    done = check(0j, 0.0, 1.5, 1.5, 0.0, mates=mates)[2]
    assert done != SAFE
    still = (np.array([0.35 - 0.35j]), np.array([0j]))
    assert check(0j, 0.0, 1.5, 1.5, 0.0, mates=still)[2] == SAFE  # standing aside: nothing to yield to


def test_inside_a_movers_swept_shape_it_keeps_clear_of_the_mover_itself():
    """bench goals seed 1, frame 2768: a robot deep in the swept shape of an opponent passing below
    it at 1 m/s (going no deeper in that shape is all the shape asks) and in a second mover's band,
    driving down at 0.59 m/s and turning: the planner's command passes the shapes but runs into
    the mover itself. With the mover kept clear of as a team-mate is (team_planner.agents.core._movers_near)
    nothing but a stop is safe."""
    hc = np.zeros((2, 1, 2), dtype=complex)
    hc[0, 0, :] = [2.082 - 1.890j, 1.993 - 1.659j]
    hc[1, 0, :] = [np.exp(-0.09j), np.exp(0.76j)]
    hf = np.array([[[0.646, 0.382]], [[0.495, 0.232]]])
    z, command = 1.993 - 1.933j, (-1.87, 0.59, 0.65, -12.0)
    assert check(z, *command, (hc, hf))[2] == SAFE
    mover = (np.array([1.910 - 2.137j]), np.array([1.0 - 0.09j]))
    assert check(z, *command, (hc, hf), mates=mover) == (0.0, 0.0, TRAPPED)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-5.5, 5.5),
    y=st.floats(-4.0, 4.0),
    theta=st.floats(-math.pi, math.pi),
    v0=st.floats(-2.5, 2.5),
    v=st.floats(-2.5, 2.5),
    w=st.floats(-12.0, 12.0),
    cx=st.floats(-1.0, 1.0),
    cy=st.floats(-1.0, 1.0),
    band=st.integers(0, 2),
)
def test_the_compiled_kernel_is_its_python_reference(x, y, theta, v0, v, w, cx, cy, band):
    z = complex(x, y)
    shapes = _shapes([z + complex(cx, cy), z - complex(cy, cx)], 0.25)
    mates = (np.array([z + complex(cy, cx)]), np.array([complex(cx, -cy)]))
    compiled = check(z, theta, v0, v, w, shapes, mates=mates, band_from=band)
    reference = check(z, theta, v0, v, w, shapes, mates=mates, compiled=False, band_from=band)
    assert compiled[2] == reference[2] and np.allclose(compiled[:2], reference[:2], atol=1e-12)


def _drive(z, theta, speed, v, w, substeps=4):
    """The robot obeys (v, w) for one frame, its speed changing at the limits the check assumes."""
    h = FRAME_S / substeps
    for _ in range(substeps):
        rate = DECEL if speed * (v - speed) < 0 else ACCEL
        reach = min(abs(v - speed) / rate, h)  # at the limit until the speed is v
        after = speed + math.copysign(rate * reach, v - speed)
        theta += w * h
        z += (0.5 * (speed + after) * reach + after * (h - reach)) * complex(math.cos(theta), math.sin(theta))
        speed = after
    return z, theta, speed


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_a_robot_obeying_the_check_never_enters_what_it_avoids_and_is_never_trapped(seed):
    """Random planner commands for 3 s near our defense area's corner and two posts: each frame's
    command through the check, the robot's speed changing at the limits the check assumes. It
    starts at rest, so it can always stop, and must never be left without a safe command; it
    grazes a hard shape's outline (2 cm beyond contact) by TOL_M at most, the area's not at all."""
    rng = np.random.default_rng(seed)
    shapes = _shapes([complex(-3.3, 2.4), complex(-3.0, 1.2)], 0.2)
    z, theta, speed = complex(rng.uniform(-3.8, -2.6), rng.uniform(1.9, 3.5)), rng.uniform(-math.pi, math.pi), 0.0
    if any(abs(z - c) < 0.2 for c in shapes[0][0, 0]):
        return
    for _ in range(180):
        wanted, yaw = rng.uniform(-2.5, 2.5), rng.uniform(-12.0, 12.0)
        v, w, done = check(z, theta, speed, wanted, yaw, shapes)
        assert done != TRAPPED
        z, theta, speed = _drive(z, theta, speed, v, w)
        assert min(abs(z - c) for c in shapes[0][0, 0]) >= 0.2 - TOL_M  # a graze of 2 mm, 18 mm from contact
        x0, x1, y0, y1 = OUR_AREA[0]
        assert min(z.real - x0, x1 - z.real, z.imag - y0, y1 - z.imag) <= 1e-9  # the area: never


def test_a_robot_at_rest_inside_a_corridor_of_discs_turns_to_the_way_out_and_takes_it():
    """The planner, its every step refused, leaves a robot standing on a ball placement's line (a
    chain of discs): the check turns it to the way out, across the line, and drives it there."""
    shapes = _shapes([-0.25 + 0j, 0j, 0.25 + 0j, 0.5 + 0j], 0.6)
    v, w, done = check(0.1 + 0.05j, 0.0, 0.0, 0.0, 0.0, shapes, defense=np.zeros((0, 4)))
    assert done == TURNED and v == 0.0 and abs(w) == MAX_YAW  # along the line: turn first
    v, w, done = check(0.1 + 0.05j, math.pi / 2, 0.0, 0.0, 0.0, shapes, defense=np.zeros((0, 4)))
    assert done == TURNED and v > 0 and w == 0.0  # facing away from it: drive out
    v, w, done = check(0.1 - 0.05j, math.pi / 2, 0.0, 0.0, 0.0, shapes, defense=np.zeros((0, 4)))
    assert done == TURNED and v < 0 and w == 0.0  # on the other side: backwards, its nearer way
    assert check(2.0 + 0j, 0.0, 0.0, 0.0, 0.0, shapes)[2] == SAFE  # outside them a standing robot stands


def test_a_robot_on_a_placement_line_beside_an_area_crosses_the_line_to_leave_it_in_time():
    """A defender 0.1 m from their placement line, our area 3 cm behind it and the line's discs
    reaching 1.6 m along it: the only way out within reach is across the line (0.7 m), which it
    may take because the discs are one band it is leaving. From rest, facing along the line, the
    planner refusing every step, it is out within the rules' 2 s grace and never in the area."""
    centres = [complex(x, 0.0) for x in np.arange(-1.0, 1.01, 0.25)]
    shapes, area = _shapes(centres, 0.6), np.array([[-3.0, 3.0, 0.13, 2.0]])
    z, theta, speed = 0.1j, 0.0, 0.0
    assert check(z, theta, 0.0, 0.0, 0.0, shapes, defense=area)[:2] == (0.0, 0.0)  # plain shapes: it stands
    frames = 0
    while min(abs(z - c) for c in centres) < 0.6 and frames < 120:
        frames += 1
        v, w, done = check(z, theta, speed, 0.0, 0.0, shapes, defense=area, band_from=0)
        assert done == TURNED
        z, theta, speed = _drive(z, theta, speed, v, w)
        assert z.imag < 0.13  # the area: never
    assert min(abs(z - c) for c in centres) >= 0.6 and z.imag < 0.0 and frames * FRAME_S < 2.0
