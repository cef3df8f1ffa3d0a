"""The built-in team simulator: unicycle limits, latency and timeout, ball, contacts, behaviours, scenarios."""

from __future__ import annotations

import time

import numpy as np
import pytest

from team_planner.planning.obstacles import DIVISION_A, DIVISION_B
from team_planner.planning.protocol import caused_by_us
from team_planner.world_model.frames import event_of
from team_planner.world_model.scenarios import CHALLENGES, MAX_ROBOTS, SCENARIOS, make_sim
from team_planner.world_model.sim import (
    BALL_RADIUS_M,
    CARRY_GAP_M,
    EVENT_KINDS,
    OPPONENT_ID_OFFSET,
    Layout,
    Sim,
    SimParams,
    defense_depth_m,
    outside_field_m,
)

R = 0.09
DT = 0.01
FAR_BALL = 5.0 - 4.0j  # out of every test robot's way
HALF_L, HALF_W = DIVISION_A.field_length_m / 2, DIVISION_A.field_width_m / 2


def sim_with(
    robots, headings=None, ball=FAR_BALL, ball_velocity=0j, opponents=(), behaviours=(), seed=0, **params
) -> Sim:
    """Our robots (ids 0..N-1) at ``robots``; opponents (ids 0..M-1) standing unless told otherwise."""
    robots = np.asarray(robots, complex)
    headings = np.zeros(len(robots)) if headings is None else headings
    opponents = np.asarray(opponents, complex)
    layout = Layout(
        robots,
        headings,
        opponents,
        np.zeros(len(opponents)),
        behaviours,
        ball_position_m=ball,
        ball_velocity_mps=ball_velocity,
    )
    return Sim.from_layout(layout, SimParams(**params), seed)


def drive(sim: Sim, seconds: float, commands: dict[int, tuple[float, float]], dt: float = DT) -> list:
    """Send ``commands`` {id: (speed, yaw rate)} every step for ``seconds``; returns all events."""
    events = []
    for _ in range(round(seconds / dt)):
        for robot_id, (speed, yaw) in commands.items():
            sim.command(robot_id, speed, yaw)
        events.extend(sim.step(dt))
    return events


def record(sim: Sim, seconds: float, commands: dict[int, tuple[float, float]], read, dt: float = DT) -> np.ndarray:
    """Like :func:`drive`, returning ``read(sim)`` after every step, stacked."""
    rows = []
    for _ in range(round(seconds / dt)):
        for robot_id, (speed, yaw) in commands.items():
            sim.command(robot_id, speed, yaw)
        sim.step(dt)
        rows.append(np.copy(read(sim)))
    return np.array(rows)


def kinds(events) -> list[str]:
    return [e.kind for e in events]


# --- our robots: unicycle, limits, latency, timeout -------------------------------------------


def test_straight_line_reaches_the_commanded_speed_after_accelerating():
    sim = sim_with([-3.0 + 0j])
    drive(sim, 2.0, {0: (2.0, 0.0)})
    # 0.5 s at 4 m/s^2 covers 0.5 m, then 1.5 s at 2 m/s
    assert sim.robot_positions_m[0] == pytest.approx(-3.0 + 3.5, abs=1e-9)
    assert sim.robot_velocities_mps[0] == pytest.approx(2.0 + 0j, abs=1e-12)
    assert sim.robot_headings_rad[0] == 0.0


def test_constant_speed_and_yaw_rate_drive_a_circle_of_radius_v_over_omega():
    sim = sim_with([0j])
    drive(sim, 1.0, {0: (1.0, 2.0)})  # up to speed
    pose = record(
        sim, 2 * np.pi / 2.0 * 1.5, {0: (1.0, 2.0)}, lambda s: (s.robot_positions_m[0], s.robot_headings_rad[0])
    )
    z, heading = pose[:, 0], pose[:, 1].real
    centre = z + 1j * 0.5 * np.exp(1j * heading)  # radius v / omega = 0.5 m to the left of the heading
    assert np.ptp(centre.real) < 1e-6 and np.ptp(centre.imag) < 1e-6
    assert np.abs(z - centre) == pytest.approx(np.full(len(z), 0.5), abs=1e-9)


def test_speed_acceleration_and_yaw_rate_stay_within_the_limits():
    sim = sim_with([-4.0 + 0j])
    up = record(sim, 1.5, {0: (10.0, 0.0)}, lambda s: s.robot_forward_speeds_mps[0])
    down = record(sim, 1.0, {0: (0.0, 0.0)}, lambda s: s.robot_forward_speeds_mps[0])
    speed = np.concatenate([[0.0], up, down])
    change = np.diff(speed)
    assert speed.max() == pytest.approx(3.5) and (speed <= 3.5 + 1e-12).all()
    assert change.max() <= 4.0 * DT + 1e-12 and change.min() >= -6.0 * DT - 1e-12
    assert change.max() == pytest.approx(4.0 * DT) and change.min() == pytest.approx(-6.0 * DT)
    assert speed[-1] == 0.0
    spin = record(sim, 0.5, {0: (0.0, -100.0)}, lambda s: (s.robot_yaw_rates_radps[0], s.robot_headings_rad[0]))
    assert (spin[:, 0] == -15.0).all()
    turned = np.angle(np.exp(1j * np.diff(spin[:, 1])))
    assert turned == pytest.approx(np.full(len(turned), -15.0 * DT))


def test_reverse_commands_drive_backwards_under_the_same_limits():
    sim = sim_with([0j])
    speed = record(sim, 1.0, {0: (-1.0, 0.0)}, lambda s: s.robot_forward_speeds_mps[0])
    assert speed[-1] == -1.0 and np.diff(speed).min() >= -4.0 * DT - 1e-12
    assert sim.robot_positions_m[0].real < -0.5 and sim.robot_velocities_mps[0] == pytest.approx(-1.0)


def test_latency_delays_the_response_by_the_configured_time():
    dt, latency = 0.001, 0.02
    prompt, late = sim_with([0j], command_latency_s=0.0), sim_with([0j], command_latency_s=latency)
    speeds = [record(s, 0.3, {0: (2.0, 1.0)}, lambda s: s.robot_forward_speeds_mps[0], dt) for s in (prompt, late)]
    shift = round(latency / dt)
    assert (speeds[1][:shift] == 0).all() and speeds[1][shift] > 0
    assert speeds[1][shift:] == pytest.approx(speeds[0][:-shift], abs=1e-12)


def test_latency_applies_only_the_newest_due_command():
    sim = sim_with([0j], command_latency_s=0.05)
    sim.command(0, 1.0, 0.0, received_time_s=0.0)
    sim.command(0, 2.0, 0.0, received_time_s=0.01)
    sim.command(0, 3.0, 0.0, received_time_s=0.2)  # not due in this test's time span
    for _ in range(10):
        sim.step(DT)
    assert sim.state.drive.speed_command_mps[0] == 2.0
    assert len(sim.state.drive.pending) == 1


def test_a_robot_whose_commands_stop_brakes_to_a_halt_and_stays():
    sim = sim_with([-3.0 + 0j])
    drive(sim, 1.0, {0: (2.0, 0.5)})
    last_command_s = sim.time_s - DT
    speed = record(sim, 2.0, {}, lambda s: (s.time_s, s.robot_forward_speeds_mps[0], s.robot_yaw_rates_radps[0]))
    t, v, yaw = speed.T
    assert (v[t <= last_command_s + 0.2 - 1e-9] == 2.0).all()  # the last command holds until the timeout
    stopped = t >= last_command_s + 0.2 + 2.0 / 6.0 + 2 * DT
    assert (v[stopped] == 0).all() and (yaw[t > last_command_s + 0.2 + DT] == 0).all()
    resting = sim.robot_positions_m[0]
    drive(sim, 1.0, {})
    assert sim.robot_positions_m[0] == resting and sim.robot_velocities_mps[0] == 0


def test_walls_stop_our_robots():
    sim = sim_with([0.0 + 4.0j], headings=[np.pi / 2])
    drive(sim, 3.0, {0: (1.0, 0.0)})
    assert sim.robot_positions_m[0].imag == pytest.approx(HALF_W + 0.3 - R)
    assert sim.robot_forward_speeds_mps[0] < 1.0


# --- ball ----------------------------------------------------------------------------------------


def test_ball_friction_stops_it_after_v_squared_over_2a():
    sim = sim_with([0 - 4.0j], ball=-3.0 + 0j, ball_velocity=2.0 + 0j)
    track = record(sim, 5.0, {}, lambda s: (s.time_s, s.ball_velocity_mps))
    assert sim.ball_position_m == pytest.approx(-3.0 + 2.0**2 / (2 * 0.5), abs=1e-9)
    stopped_at = track[np.flatnonzero(track[:, 1] == 0)[0], 0].real
    assert stopped_at == pytest.approx(2.0 / 0.5, abs=DT + 1e-9)


def test_ball_bounces_off_the_walls_and_stays_inside_them():
    sim = sim_with([0 - 4.0j], ball=4.0 + 2.0j, ball_velocity=6.0 + 3.0j)
    track = record(sim, 15.0, {}, lambda s: (s.ball_position_m, s.ball_velocity_mps))
    z, v = track[:, 0], track[:, 1]
    limit = 0.3 - BALL_RADIUS_M
    assert (np.abs(z.real) <= HALF_L + limit + 1e-12).all() and (np.abs(z.imag) <= HALF_W + limit + 1e-12).all()
    first = np.flatnonzero(v.real < 0)[0]
    assert -v[first].real == pytest.approx(0.6 * v[first - 1].real, rel=0.05)  # restitution, minus a step of friction
    assert (v.imag < 0).any()  # the side wall too
    assert v[-1] == 0


def test_a_robot_driving_into_the_ball_pushes_it():
    sim = sim_with([-1.0 + 0j], ball=-0.5 + 0j)
    events = []
    while not events:
        sim.command(0, 1.0, 0.0)
        events.extend(sim.step(DT))
    assert kinds(events) == ["contact_robot_ball"] and events[0].robot_ids == (0,)
    robot_speed = sim.robot_forward_speeds_mps[0]
    assert sim.ball_velocity_mps.real == pytest.approx(1.1 * robot_speed, rel=0.05)
    events += drive(sim, 3.0, {0: (0.0, 0.0)})
    assert kinds(events) == ["contact_robot_ball"] and sim.totals["contact_robot_ball"] == 1
    assert sim.ball_position_m.real > 0.5 and abs(sim.ball_position_m.imag) < 1e-9


def test_a_ball_rolling_into_a_still_robot_bounces_off_it():
    sim = sim_with([-2.0 + 0j], ball=-1.0 + 0j, ball_velocity=-2.0 + 0j)
    track = record(sim, 1.0, {}, lambda s: (s.ball_position_m, s.ball_velocity_mps))
    assert (np.abs(track[:, 0] - (-2.0)) >= R + BALL_RADIUS_M - 1e-12).all()
    rebound = track[:, 1].real.max()
    assert 0 < rebound < 0.2 * 2.0 and track[-1, 1] == 0  # a weak rebound, then friction stops it
    assert sim.totals["contact_robot_ball"] == 1


# --- contacts --------------------------------------------------------------------------------------


def test_two_robots_driven_into_each_other_count_one_contact():
    sim = sim_with([-1.0 + 0j, 1.0 + 0j], headings=[0.0, np.pi])
    events = drive(sim, 3.0, {0: (1.0, 0.0), 1: (1.0, 0.0)})  # they meet and pass through each other
    assert kinds(events) == ["contact_robot_robot"] and events[0].robot_ids == (0, 1)
    assert sim.totals == {"contact_robot_robot": 1, "contact_robot_ball": 0, "left_field": 0, "defense_area": 0}


def test_a_near_miss_is_no_contact():
    """Two robots passing 1 cm apart, and one passing the ball 1 cm clear: no event."""
    gap = 0.01
    sim = sim_with([-1.0 + 0j, 1.0 + (2 * R + gap) * 1j], headings=[0.0, np.pi])
    events = drive(sim, 3.0, {0: (1.0, 0.0), 1: (1.0, 0.0)})
    assert events == [] and np.abs(np.diff(sim.robot_positions_m))[0] > 1.0, "they passed each other"
    clear = sim_with([-1.0 + (R + sim.params.ball_radius_m + gap) * 1j], ball=0j)
    assert drive(clear, 2.0, {0: (1.0, 0.0)}) == [] and clear.robot_positions_m[0].real > 0.5


def test_a_continuing_contact_is_not_counted_again():
    sim = sim_with([-1.0 + 0j, 0.0 + 0j])
    events = []
    while not events:
        sim.command(0, 0.5, 0.0)
        events.extend(sim.step(DT))
    events += drive(sim, 0.1, {0: (0.5, 0.0)})  # deeper into the contact, then resting in it
    events += drive(sim, 2.0, {0: (0.0, 0.0)})
    assert kinds(events) == ["contact_robot_robot"]
    assert np.abs(np.diff(sim.robot_positions_m))[0] < 2 * R


def test_contacts_with_opponents_count_but_opponents_bumping_each_other_do_not():
    loops = (((-1.0 + 2j), (-1.0 - 2j)), ((-1.0 - 2j), (-1.0 + 2j)))
    layout = Layout(
        [-3.0 + 0j],
        [0.0],
        [-1.0 + 2j, -1.0 - 2j],
        [0.0, 0.0],
        ("patrol", "patrol"),
        loops,
        ball_position_m=FAR_BALL,
    )
    sim = Sim.from_layout(layout)
    events = drive(sim, 4.0, {})
    assert events == []  # the two opponents crossed through each other
    events = drive(sim, 2.2, {0: (1.0, 0.0)}) + drive(sim, 5.0, {0: (0.0, 0.0)})  # ours waits in their lane
    robot_contacts = [e for e in events if e.kind == "contact_robot_robot"]
    # they ran into ours, standing: they come first, and the verdict does not hold it against us
    assert {e.robot_ids for e in robot_contacts} == {(OPPONENT_ID_OFFSET, 0), (OPPONENT_ID_OFFSET + 1, 0)}
    assert sorted(e.text() for e in robot_contacts)[0].startswith("Y0 ran into B0 at ")
    assert not any(caused_by_us(event_of(e, 1)) for e in robot_contacts)


def test_a_robot_of_ours_that_runs_into_a_standing_opponent_comes_first_and_is_at_fault():
    sim = sim_with([-3.0 + 0j], opponents=[-2.0 + 0j])
    events = [e for e in drive(sim, 2.0, {0: (1.0, 0.0)}) if e.kind == "contact_robot_robot"]
    assert len(events) == 1 and events[0].robot_ids == (0, OPPONENT_ID_OFFSET)
    assert events[0].text("blue").startswith("B0 ran into Y0 at 1.00 m/s (Y0: 0.00 m/s)")
    assert events[0].text("yellow").startswith("Y0 ran into B0")  # ours are yellow: the letters swap
    assert caused_by_us(event_of(events[0], 1))


def test_leaving_the_field_is_one_event_per_exit():
    sim = sim_with([-5.5 + 0j, 0.0 + 4.0j], headings=[0.0, np.pi / 2])
    events = drive(sim, 2.0, {1: (1.0, 0.0)})
    assert kinds(events) == ["left_field"] and events[0].robot_ids == (1,)
    assert events[0].time_s == pytest.approx((HALF_W - R - 4.0) / 1.0 + 0.125, abs=2 * DT)  # incl. the 0.25 s ramp
    events += drive(sim, 2.0, {1: (-1.0, 0.0)})  # back in
    events += drive(sim, 2.0, {1: (1.0, 0.0)})  # and out again
    assert kinds(events) == ["left_field", "left_field"] and sim.totals["left_field"] == 2


def test_a_non_keeper_in_a_defense_area_is_one_event_the_keeper_in_ours_none():
    sim = sim_with([-5.5 + 1.0j, -3.5 + 0j], headings=[np.pi / 2, np.pi])
    events = drive(sim, 1.5, {0: (0.5, 0.0), 1: (1.0, 0.0)})
    assert kinds(events) == ["defense_area"] and events[0].robot_ids == (1,) and "our" in events[0].detail
    assert sim.robot_positions_m[0].imag > 1.5  # the keeper moved inside our area
    events += drive(sim, 1.0, {0: (-0.5, 0.0), 1: (0.0, 0.0)})
    assert sim.totals["defense_area"] == 1


def test_the_keeper_in_the_opponents_defense_area_counts():
    sim = sim_with([3.5 + 0j, -5.5 - 3.0j], keeper_id=0)
    events = drive(sim, 2.0, {0: (1.0, 0.0)})
    assert kinds(events) == ["defense_area"] and events[0].robot_ids == (0,) and "their" in events[0].detail


def test_keeper_id_is_configurable():
    sim = sim_with([-3.5 + 1.0j, -3.5 - 1.0j], headings=[np.pi, np.pi], keeper_id=1)
    events = drive(sim, 1.5, {0: (1.0, 0.0), 1: (1.0, 0.0)})  # both drive into our area; robot 1 keeps goal
    assert kinds(events) == ["defense_area"] and events[0].robot_ids == (0,) and sim.keeper_id == 1


# --- opponents' behaviours ------------------------------------------------------------------------


def test_patrol_visits_its_waypoints_in_order():
    loop = (-2.0 + 2j, 2.0 + 2j, 0.0 - 2j)
    layout = Layout([-5.5 + 0j], [0.0], [loop[0]], [0.0], ("patrol",), (loop,), ball_position_m=FAR_BALL)
    sim = Sim.from_layout(layout)
    z = record(sim, 30.0, {}, lambda s: s.opponent_positions_m[0])
    near = np.abs(z[:, None] - np.array(loop)[None, :]) < 0.15
    visits = [int(np.argmax(row)) for row in near if row.any()]
    order = [k for i, k in enumerate(visits) if i == 0 or k != visits[i - 1]]
    assert len(order) >= 6 and order == [i % 3 for i in range(len(order))]
    assert np.abs(np.diff(z)).max() <= 2.0 * DT + 1e-9  # never faster than the opponents' top speed


def test_chase_closes_in_on_the_ball_and_stops_short_of_it():
    sim = sim_with(
        [-5.5 + 0j], ball=0.0 + 0j, ball_velocity=0.5 + 0.5j, opponents=[3.0 + 1.0j], behaviours=("chase_ball",)
    )
    gap = record(sim, 8.0, {}, lambda s: abs(s.opponent_positions_m[0] - s.ball_position_m))
    start = abs(3.0 + 1.0j)
    assert gap[100] < start and gap[-1] == pytest.approx(R + BALL_RADIUS_M + 0.05, abs=0.02)
    assert sim.totals["contact_robot_ball"] == 0


def test_random_walk_stays_inside_the_field_for_a_minute_and_moves_smoothly():
    starts = [-3.0 + 2j, 0.0 - 3j, 4.0 + 0j]
    sim = sim_with([-5.5 + 0j], opponents=starts, behaviours=("random_walk",) * 3)
    dt = 1 / 60
    track = record(sim, 60.0, {}, lambda s: (s.opponent_positions_m, s.opponent_velocities_mps), dt)
    z, v = track[:, 0], track[:, 1]
    assert (outside_field_m(z.ravel(), sim.params) <= 0).all()
    assert (np.abs(v) <= 1.0 + 1e-9).all()  # walk_speed_mps
    assert np.abs(np.diff(v, axis=0)).max() <= 3.0 * dt + 1e-9  # opponent_max_accel_mps2
    travelled = np.abs(np.diff(z, axis=0)).sum(axis=0)
    assert (travelled > 10.0).all()
    assert (sim.state.script.walk_count >= 3).all()  # several goals reached and redrawn


def test_stand_stays_still():
    sim = sim_with([-5.5 + 0j], opponents=[1.0 + 1.0j, 2.0 - 1.0j], behaviours=("stand", "stand"))
    before = sim.opponent_positions_m.copy()
    drive(sim, 5.0, {})
    assert (sim.opponent_positions_m == before).all() and (sim.opponent_velocities_mps == 0).all()


# --- scenarios --------------------------------------------------------------------------------------


def assert_valid_start(sim: Sim) -> None:
    p = sim.params
    z = np.concatenate([sim.robot_positions_m, sim.opponent_positions_m])
    gaps = np.abs(z[:, None] - z[None, :])[np.triu_indices(len(z), 1)]
    assert (gaps >= 2 * R).all(), "robots overlap"
    assert (np.abs(z - sim.ball_position_m) >= R + BALL_RADIUS_M).all(), "the ball overlaps a robot"
    assert (outside_field_m(z, p) <= 0).all(), "a robot is not inside the field"
    depth = defense_depth_m(sim.robot_positions_m, p)
    keeper = (sim.robot_ids == p.keeper_id) & (sim.robot_positions_m.real < 0)
    assert (depth[~keeper] <= 0).all(), "a field player starts in a defense area"
    assert (depth[keeper] > 0).all(), "the keeper does not start in our defense area"


@pytest.mark.parametrize("name", sorted(n for n in SCENARIOS if not n.startswith("challenge")))
def test_every_scenario_builds_for_every_team_size_without_overlaps(name):
    for robots in range(1, MAX_ROBOTS + 1):
        for opponents in range(MAX_ROBOTS + 1):
            sim = make_sim(name, robots=robots, opponents=opponents, seed=robots * 13 + opponents)
            assert len(sim.robot_ids) == robots
            assert len(sim.opponent_ids) == (0 if name == "empty" else opponents)
            assert_valid_start(sim)
    sim = make_sim(name, robots=11, opponents=11, division=DIVISION_B)
    assert_valid_start(sim)
    assert sim.step(1 / 60) == ()  # nothing starts in contact


@pytest.mark.parametrize("number", sorted(CHALLENGES))
def test_a_challenge_builds_its_own_team_on_division_b_and_refuses_other_sizes(number):
    c = CHALLENGES[number]
    sim = make_sim(f"challenge-{number}", robots=1, opponents=len(c.theirs_m))
    assert sim.division == DIVISION_B and sim.params.opponent_max_speed_mps == 1.0
    assert sim.robot_positions_m.tolist() == [c.start_m] and sim.opponent_positions_m.tolist() == list(c.theirs_m)
    assert sim.step(1 / 60) == ()  # nothing starts in contact
    with pytest.raises(ValueError, match=f"--robots 1 --opponents {len(c.theirs_m)}"):
        make_sim(f"challenge-{number}", robots=6, opponents=6)


def test_a_carrier_patrols_with_the_ball_at_its_front_in_their_ball_placement():
    sim = make_sim("challenge-2", robots=1, opponents=5)
    for _ in range(90):
        sim.step(1 / 60, "BALL_PLACEMENT")  # the others keep off the ball; the carrier is its own
    carrier, heading = sim.opponent_positions_m[0], sim.opponent_headings_rad[0]
    front = carrier + np.exp(1j * heading) * (R + BALL_RADIUS_M + CARRY_GAP_M)
    assert abs(sim.ball_position_m - front) < 1e-9
    assert abs(sim.ball_velocity_mps - sim.opponent_velocities_mps[0]) < 1e-9
    assert abs(sim.opponent_velocities_mps[0]) > 0.9 and carrier.real < 3.93 - 1.0  # carrying it along at 1 m/s


def test_random_scenario_keeps_opponents_out_of_the_defense_areas():
    for seed in range(20):
        sim = make_sim("random", robots=11, opponents=11, seed=seed)
        assert (defense_depth_m(sim.opponent_positions_m, sim.params) <= 0).all()


def test_kickoff_puts_each_team_in_its_half_and_the_ball_at_the_centre():
    sim = make_sim("kickoff", robots=11, opponents=11)
    assert (sim.robot_positions_m.real < 0).all() and (sim.opponent_positions_m.real > 0).all()
    assert sim.ball_position_m == 0 and sim.ball_velocity_mps == 0
    drive(sim, 10.0, {})
    assert (sim.opponent_positions_m.real > 0).all()  # their random walk stays in their half


def test_crossing_opponents_pass_through_our_robots_region():
    sim = make_sim("crossing", robots=6, opponents=4)
    ours = sim.robot_positions_m.copy()
    theirs = record(sim, 8.0, {}, lambda s: s.opponent_positions_m)
    assert np.ptp(theirs.imag, axis=0).min() > 6.0  # each one crosses the field along its lane
    inside = (theirs.real > ours.real.min()) & (theirs.real < ours.real.max())
    assert inside.all(axis=0).sum() >= 2  # lanes run between our robots


def test_a_kicker_kicks_a_slow_ball_on_away_from_itself_and_the_same_seed_kicks_the_same():
    def kicks(seed):
        sim = sim_with([-5.5 + 0j], ball=0j, opponents=[3.0 + 0j], behaviours=("kick",), seed=seed)
        return record(sim, 12.0, {}, lambda s: s.ball_velocity_mps), sim

    velocity, sim = kicks(0)
    first = velocity[np.flatnonzero(velocity)[0]]  # the ball lay still until the first kick
    assert sim.state.script.kick_count[0] >= 2
    assert first.real < 0 and abs(np.angle(-first)) <= 0.8  # away from the kicker, which came from +x
    assert 0.6 * 2.5 <= abs(first) <= 1.4 * 2.5  # kick_speed_mps
    assert np.array_equal(kicks(0)[0], velocity) and not np.array_equal(kicks(1)[0], velocity)


def test_the_play_scenario_keeps_the_ball_and_the_opponents_moving():
    sim = make_sim("play", robots=6, opponents=6, seed=0)
    ball = record(sim, 30.0, {}, lambda s: s.ball_position_m, dt=1 / 60)
    assert sim.state.script.kick_count.sum() >= 5
    assert np.ptp(ball.real) > 6.0  # over both halves
    moving = [np.abs(ball[k + 60] - ball[k]) > 0.05 for k in range(0, len(ball) - 60, 60)]
    assert np.mean(moving) > 0.7  # the ball is still most seconds of a kickoff; here it rarely is


def test_chase_scenario_opponents_converge_on_the_ball():
    sim = make_sim("chase", robots=6, opponents=6)
    before = np.abs(sim.opponent_positions_m - sim.ball_position_m)
    drive(sim, 6.0, {})
    assert (np.abs(sim.opponent_positions_m - sim.ball_position_m) < before / 3).all()


def test_same_seed_same_trajectories_different_seed_different():
    def run(scenario, seed):
        sim = make_sim(scenario, robots=6, opponents=6, seed=seed)
        commands = {i: (1.5, 0.8 * (-1) ** i) for i in range(6)}
        return record(sim, 3.0, commands, everything)

    def everything(sim):
        return np.concatenate([sim.robot_positions_m, sim.opponent_positions_m, [sim.ball_position_m]])

    for scenario in ("random", "kickoff", "crossing", "chase"):
        first, again, other = run(scenario, 7), run(scenario, 7), run(scenario, 8)
        assert np.array_equal(first, again)
        assert not np.allclose(first, other)


def test_accessors_have_the_documented_shapes_and_are_read_only():
    sim = make_sim("kickoff", robots=5, opponents=3, command_latency_s=0.02)
    assert sim.robot_ids.tolist() == [0, 1, 2, 3, 4] and sim.opponent_ids.tolist() == [0, 1, 2]
    for array, dtype, n in (
        (sim.robot_positions_m, complex, 5),
        (sim.robot_velocities_mps, complex, 5),
        (sim.robot_headings_rad, float, 5),
        (sim.robot_yaw_rates_radps, float, 5),
        (sim.opponent_positions_m, complex, 3),
        (sim.opponent_velocities_mps, complex, 3),
        (sim.opponent_headings_rad, float, 3),
    ):
        assert array.shape == (n,) and array.dtype == dtype and not array.flags.writeable
    assert isinstance(sim.ball_position_m, complex) and isinstance(sim.ball_velocity_mps, complex)
    assert sim.totals == dict.fromkeys(EVENT_KINDS, 0)
    assert sim.keeper_id == 0 and sim.division == DIVISION_A and sim.time_s == 0.0
    assert sim.params.command_latency_s == 0.02


def test_a_step_of_eleven_against_eleven_is_fast():
    sim = make_sim("crossing", robots=11, opponents=11)
    drive(sim, 0.5, {i: (1.0, 0.3) for i in range(11)})
    durations = []
    for _ in range(200):
        for i in range(11):
            sim.command(i, 1.0, 0.3)
        start = time.perf_counter()
        sim.step(1 / 60)
        durations.append(time.perf_counter() - start)
    assert np.median(durations) < 2e-3  # typically well under 1 ms; the bound is loose against CI noise


# --- bad arguments -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scenario": "nope"}, "unknown scenario 'nope'; known: play, game, kickoff, crossing, chase, empty, random"),
        ({"robots": 0}, "robots must be an int in 1..11"),
        ({"robots": 12}, "robots must be an int in 1..11"),
        ({"robots": 2.0}, "robots must be an int in 1..11"),
        ({"robots": True}, "robots must be an int in 1..11"),
        ({"opponents": -1}, "opponents must be an int in 0..11"),
        ({"opponents": 12}, "opponents must be an int in 0..11"),
        ({"seed": -1}, "seed must be an int >= 0"),
        ({"max_sped_mps": 3.0}, "unknown sim parameter(s) max_sped_mps; known: division,"),
        ({"max_speed_mps": -1.0}, "max_speed_mps must be > 0"),
        ({"command_latency_s": float("nan")}, "command_latency_s must be a finite number"),
        ({"command_timeout_s": 0.0}, "command_timeout_s must be > 0"),
        ({"ball_wall_restitution": 1.5}, "ball_wall_restitution must be in [0, 1]"),
        ({"keeper_id": -1}, "keeper_id must be an int >= 0"),
        ({"division": "A"}, "division must be a Division"),
    ],
)
def test_bad_make_sim_arguments_raise_a_clear_value_error(kwargs, message):
    with pytest.raises(ValueError) as info:
        make_sim(**kwargs)
    assert message in str(info.value)


def test_bad_commands_steps_and_layouts_raise_value_errors():
    sim = make_sim("empty", robots=2)
    with pytest.raises(ValueError, match=r"no robot of ours has id 7; ids are \[0, 1\]"):
        sim.command(7, 1.0, 0.0)
    with pytest.raises(ValueError, match="forward_speed_mps must be a finite number"):
        sim.command(0, float("inf"), 0.0)
    with pytest.raises(ValueError, match="robot_id must be an int"):
        sim.command("0", 1.0, 0.0)
    for dt in (0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="dt_s must be"):
            sim.step(dt)
    with pytest.raises(ValueError, match="headings"):
        Sim.from_layout(Layout([0j, 1j], [0.0]))
    with pytest.raises(ValueError, match="at least one robot"):
        Sim.from_layout(Layout([], []))
    with pytest.raises(ValueError, match="patrols but has no waypoints"):
        Sim.from_layout(Layout([0j], [0.0], [1 + 1j], [0.0], ("patrol",)))
    with pytest.raises(ValueError, match="behaviours from"):
        Sim.from_layout(Layout([0j], [0.0], [1 + 1j], [0.0], ("dance",)))
    with pytest.raises(ValueError, match="ball position must be one finite point"):
        Sim.from_layout(Layout([0j], [0.0], ball_position_m=complex("nan")))


def test_in_a_stoppage_an_opponent_stops_short_of_our_standing_robot_instead_of_pushing_into_it():
    """An opponent patrolling through our robot standing in its way: in STOP it keeps a gap between
    their bodies (two of theirs sent off our placement line drove into B5), in RUNNING it runs
    into it (the adversarial opponents whose contacts are theirs)."""
    from team_planner.world_model.sim import YIELD_GAP_M

    for state in ("STOP", "RUNNING"):
        layout = Layout(np.array([0j]), np.zeros(1), np.array([-2.0 + 0.05j]), np.zeros(1), ("patrol",),
                        opponent_waypoints_m=((2.0 + 0.05j, -2.0 + 0.05j),), ball_position_m=FAR_BALL)  # fmt: skip
        sim = Sim.from_layout(layout, SimParams(), 0)
        gaps = []
        for _ in range(round(3.0 / DT)):
            sim.step(DT, state)
            gaps.append(abs(sim.opponent_positions_m[0] - sim.robot_positions_m[0]))
        if state == "STOP":
            assert sim.totals["contact_robot_robot"] == 0 and min(gaps) >= 2 * R + YIELD_GAP_M - 0.02, min(gaps)
        else:
            assert sim.totals["contact_robot_robot"] >= 1


def test_in_our_penalty_the_opponents_but_their_keeper_go_a_metre_behind_the_ball():
    """PREPARE_PENALTY ours (the ball on the mark at x = -2): walkers and strikers in their half
    come back behind the ball, body and margin included (the game controller starts the penalty
    only then); their keeper (id 0) keeps patrolling its goal mouth."""
    from team_planner.world_model.sim import PENALTY_BEHIND_M

    mark = -2.0 + 0j
    layout = Layout(np.array([-4.0 + 3j]), np.zeros(1), np.array([5.0 + 0j, 1.0 + 1j, 3.0 - 2j]), np.zeros(3),
                    ("patrol", "random_walk", "strike"), opponent_waypoints_m=((5.0 + 1j, 5.0 - 1j), (), ()),
                    ball_position_m=mark)  # fmt: skip
    sim = Sim.from_layout(layout, SimParams(), 0)
    for _ in range(round(6.0 / DT)):
        sim.step(DT, "PREPARE_PENALTY", "ours")
    keeper, *others = sim.opponent_positions_m
    assert all(z.real <= mark.real - PENALTY_BEHIND_M - R for z in others), others
    assert keeper.real > 4.0, "their keeper stays in its goal"
    assert sim.ball_position_m == mark, "nobody touched the ball"
