"""SSL-Vision packets (encoded with the project's own .proto files) to the team's picture of the field."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from team_planner.planning import protocol
from team_planner.world_model import ssl
from team_planner.world_model.tracker import Tracker
from team_planner.world_model.vision import Cameras, VisionError, decode_packet, detections_of, field_of, mirrored


def detection(camera: int = 0, frame: int = 1, t: float = 100.0, blue=(), yellow=(), balls=()) -> bytes:
    """A wrapper packet with one camera's frame: robots as (id, x_mm, y_mm, orientation, confidence),
    balls as (x_mm, y_mm, confidence)."""
    packet = ssl.WrapperPacket()
    d = packet.detection
    d.frame_number, d.t_capture, d.t_sent, d.camera_id = frame, t, t + 0.004, camera
    for team, robots in ((d.robots_blue, blue), (d.robots_yellow, yellow)):
        for robot_id, x, y, theta, confidence in robots:
            team.add(confidence=confidence, robot_id=robot_id, x=x, y=y, orientation=theta, pixel_x=0, pixel_y=0)
    for x, y, confidence in balls:
        d.balls.add(confidence=confidence, x=x, y=y, pixel_x=0, pixel_y=0)
    return packet.SerializeToString()


def geometry(length=12000, width=9000, depth=1800, area=3600, goal=1800, radius=None) -> bytes:
    packet = ssl.WrapperPacket()
    f = packet.geometry.field
    f.field_length, f.field_width, f.goal_width, f.goal_depth, f.boundary_width = length, width, goal, 180, 300
    f.penalty_area_depth, f.penalty_area_width = depth, area
    if radius is not None:
        f.max_robot_radius = radius
    return packet.SerializeToString()


def test_detections_come_out_in_metres_and_radians():
    p = decode_packet(detection(3, 7, 12.5, blue=[(4, 1000, -500, 0.5, 0.9)], balls=[(-250, 125, 0.8)]))
    assert p.field is None and p.problems == ()
    f = p.frame
    assert (f.camera_id, f.frame_number, f.t_capture_s) == (3, 7, 12.5)
    (robot,) = f.blue
    assert robot.id == 4 and robot.z == pytest.approx(1.0 - 0.5j) and robot.theta_rad == pytest.approx(0.5)
    assert f.yellow == () and f.balls[0].z == pytest.approx(-0.25 + 0.125j)


def test_an_absurd_detection_is_dropped_and_named_the_rest_kept():
    payload = detection(
        blue=[(1, 100, 100, 0.0, 0.9), (2, float("nan"), 0, 0.0, 0.9), (3, 1e9, 0, 0.0, 0.9)],
        yellow=[(5, 0, 0, 0.0, 1.5)],
        balls=[(0, 0, 0.5), (float("inf"), 0, 0.5)],
    )
    p = decode_packet(payload)
    assert [r.id for r in p.frame.blue] == [1] and p.frame.yellow == () and len(p.frame.balls) == 1
    assert len(p.problems) == 4
    assert any("blue robot 2" in why and "not finite" in why for why in p.problems)
    assert any("yellow robot 5" in why and "confidence" in why for why in p.problems)


def test_a_robot_without_id_or_heading_is_dropped():
    packet = ssl.WrapperPacket()
    d = packet.detection
    d.frame_number, d.t_capture, d.t_sent, d.camera_id = 1, 1.0, 1.0, 0
    d.robots_blue.add(confidence=1, x=0, y=0, orientation=0, pixel_x=0, pixel_y=0)  # no id
    d.robots_blue.add(confidence=1, robot_id=2, x=0, y=0, pixel_x=0, pixel_y=0)  # no orientation
    p = decode_packet(packet.SerializeToString())
    assert p.frame.blue == () and ["no robot_id" in p.problems[0], "orientation" in p.problems[1]] == [True, True]


@pytest.mark.parametrize(
    "payload, why",
    [
        (detection(blue=[(1, 0, 0, 0.0, 1.0)])[:-3], "not an SSL_WrapperPacket"),
        (b"\xff\x00garbage\x13", "not an SSL_WrapperPacket"),
        (b"\x0a\x02\x08\x01", "missing detection.t_capture"),  # a detection frame with only its number
        (b"", "neither"),
        (b"\x00" * 70_000, "at most"),
    ],
)
def test_a_packet_that_is_no_wrapper_is_rejected_with_why(payload, why):
    with pytest.raises(VisionError, match=why):
        decode_packet(payload)


@settings(max_examples=300, derandomize=True)
@given(st.binary(max_size=300))
def test_any_bytes_decode_or_raise_a_vision_error(payload):
    try:
        p = decode_packet(payload)
    except VisionError:
        return
    assert p.frame is not None or p.field is not None


def test_the_field_comes_from_the_geometry_packet():
    p = decode_packet(geometry(10400, 7400, 1000, 2000, 1000, radius=90))
    assert p.frame is None
    assert p.field == protocol.Field(10.4, 7.4, 1.0, 2.0, 1.0, 0.09)
    assert decode_packet(geometry()).field.robot_radius_m == 0.09  # no max_robot_radius: the default


@pytest.mark.parametrize("sizes", [dict(length=0), dict(depth=7000), dict(area=9500), dict(radius=900)])
def test_an_impossible_field_is_rejected(sizes):
    with pytest.raises(VisionError, match="geometry"):
        decode_packet(geometry(**sizes))


def test_geometry_without_defense_area_sizes_is_rejected():
    packet = ssl.WrapperPacket()
    f = packet.geometry.field
    f.field_length, f.field_width, f.goal_width, f.goal_depth, f.boundary_width = 12000, 9000, 1800, 180, 300
    with pytest.raises(VisionError, match="missing"):
        field_of(ssl.WrapperPacket.FromString(packet.SerializeToString()).geometry)


def grsim_geometry(length=12000, width=9000, depth=1800, area=3600, goal=1800, line=10, halves="LR") -> bytes:
    """A geometry packet laid out as grSim's (src/sslworld.cpp, addFieldLinesArcs): no
    penalty_area_depth / _width and no max_robot_radius, the defense area only as field lines; the
    goal lines centred a line in from the field's end, each penalty stretch half a line short of
    the full depth, its side lines from the goal line to the full depth. ``halves``: which halves'
    stretches are drawn (L, R)."""
    packet = ssl.WrapperPacket()
    f = packet.geometry.field
    f.field_length, f.field_width, f.goal_width, f.goal_depth, f.boundary_width = length, width, goal, 180, 300
    x_goal, y_touch = (length - 2 * line) / 2, (width - line) / 2

    def add(name, x1, y1, x2, y2):
        segment = f.field_lines.add(name=name, thickness=line)
        segment.p1.x, segment.p1.y, segment.p2.x, segment.p2.y = x1, y1, x2, y2

    add("TopTouchLine", -x_goal - line / 2, y_touch, x_goal + line / 2, y_touch)
    add("BottomTouchLine", -x_goal - line / 2, -y_touch, x_goal + line / 2, -y_touch)
    add("LeftGoalLine", -x_goal, -y_touch, -x_goal, y_touch)
    add("RightGoalLine", x_goal, -y_touch, x_goal, y_touch)
    add("HalfwayLine", 0, -y_touch, 0, y_touch)
    add("CenterLine", -x_goal, 0, x_goal, 0)
    for side, name in ((-1, "Left"), (1, "Right")):
        if name[0] in halves:
            x_stretch = side * (x_goal - depth + line / 2)
            add(f"{name}PenaltyStretch", x_stretch, -area / 2, x_stretch, area / 2)
        for end, y in (("Left", -side * area / 2), ("Right", side * area / 2)):  # from the goal line to the full depth
            add(f"{name}Field{end}PenaltyStretch", side * x_goal, y, side * (x_goal - depth), y)
    arc = f.field_arcs.add(name="CenterCircle", radius=500 - line / 2, a1=0, a2=2 * math.pi, thickness=line)
    arc.center.x, arc.center.y = 0, 0
    return packet.SerializeToString()


def test_grsims_geometry_gives_the_defense_area_from_its_field_lines():
    """grSim sends no penalty_area_depth / _width (issue 28): its Division A and B defaults."""
    a = decode_packet(grsim_geometry()).field
    assert (a.length_m, a.width_m, a.goal_width_m, a.robot_radius_m) == (12.0, 9.0, 1.8, 0.09)
    assert (a.defense_depth_m, a.defense_width_m) == (pytest.approx(1.8), pytest.approx(3.6))
    b = decode_packet(grsim_geometry(9000, 6000, 1000, 2000, 1000)).field
    assert (b.length_m, b.width_m, b.defense_depth_m, b.defense_width_m, b.goal_width_m) == pytest.approx(
        (9.0, 6.0, 1.0, 2.0, 1.0)
    )
    for half in "LR":  # one half's lines are enough
        assert decode_packet(grsim_geometry(halves=half)).field == a


def test_the_sizes_when_given_win_over_the_lines():
    packet = ssl.WrapperPacket.FromString(grsim_geometry())
    packet.geometry.field.penalty_area_depth, packet.geometry.field.penalty_area_width = 1200, 2400
    assert decode_packet(packet.SerializeToString()).field.defense_depth_m == pytest.approx(1.2)


def test_field_lines_whose_halves_disagree_or_lie_askew_are_rejected_with_what_is_wrong():
    packet = ssl.WrapperPacket.FromString(grsim_geometry())
    (right,) = [line for line in packet.geometry.field.field_lines if line.name == "RightPenaltyStretch"]
    right.p1.x = right.p2.x = right.p1.x + 100  # the right area 100 mm shallower
    with pytest.raises(VisionError, match=r"defense areas disagree: left 1800 x 3600 mm, right 1700 x 3600 mm"):
        decode_packet(packet.SerializeToString())
    right.p2.x += 300
    with pytest.raises(VisionError, match=r"RightPenaltyStretch .* is not parallel to the goal lines"):
        decode_packet(packet.SerializeToString())


def test_geometry_without_sizes_or_penalty_stretches_names_what_it_looked_at():
    packet = ssl.WrapperPacket.FromString(grsim_geometry(halves=""))
    with pytest.raises(VisionError, match=r"missing or 0 \(0, 0 mm\) and no LeftPenaltyStretch .* among its 10 field "
                                          r"lines \(looked at: BottomTouchLine, CenterLine"):  # fmt: skip
        field_of(packet.geometry)


def test_mirroring_turns_the_field_by_half_a_turn():
    f = decode_packet(detection(blue=[(1, 2000, 1000, 3.0, 1.0)], balls=[(500, -100, 1.0)])).frame
    m = mirrored(f)
    assert m.blue[0].z == pytest.approx(-2.0 - 1.0j) and m.balls[0].z == pytest.approx(-0.5 + 0.1j)
    assert m.blue[0].theta_rad == pytest.approx(3.0 - math.pi) and -math.pi <= m.blue[0].theta_rad <= math.pi
    again = mirrored(m)
    assert again.blue[0].z == pytest.approx(f.blue[0].z) and again.blue[0].theta_rad == pytest.approx(3.0)


def test_two_cameras_seeing_one_robot_give_one_track_between_them():
    tracker = Tracker()
    for k in range(30):  # camera 0 sees robot 1 at x = 1.000 m, camera 1 at 1.004 m (calibrations differ)
        t = 10.0 + k / 60
        first = detection(0, k, t, blue=[(1, 1000, 0, 0.1, 0.9)])
        second = detection(1, k, t + 0.002, blue=[(1, 1004, 0, 0.1, 0.9)], yellow=[(1, -3000, 0, 0.0, 1.0)])
        tracker.update(detections_of(decode_packet(first).frame))
        tracked = tracker.update(detections_of(decode_packet(second).frame))
    (one,) = tracked.blue
    assert one.id == 1 and 1.000 < one.z.real < 1.004 and abs(one.velocity_mps) < 0.2
    assert [r.id for r in tracked.yellow] == [1], "the same id of the other team is another robot"


def test_an_overtaken_frame_is_refused_and_a_quiet_camera_named():
    cameras = Cameras()
    assert cameras.add(decode_packet(detection(0, 1, 10.0)).frame)
    assert cameras.add(decode_packet(detection(1, 9, 10.5)).frame)
    assert not cameras.add(decode_packet(detection(1, 8, 10.4)).frame)
    assert cameras.silent(10.5) == [0], "camera 0 is 0.5 s behind"


def test_headings_survive_mirroring_across_the_wrap():
    f = decode_packet(detection(yellow=[(7, 0, 0, math.pi - 0.05, 1.0)])).frame
    assert mirrored(f).yellow[0].theta_rad == pytest.approx(-0.05, abs=1e-6)


def test_the_schedule_publishes_every_frame_at_the_cameras_pace_and_rate_hz_from_faster_cameras():
    from team_planner.world_model.vision import Schedule

    def published(times, rate_hz=60.0):
        schedule = Schedule(rate_hz)
        return sum(schedule.due(t) for t in times)

    rng = np.random.default_rng(28)
    assert published(np.arange(600) / 60.0) == 600  # rSim: a packet per 16.7 ms frame (its capture steps 16 ms)
    jittered = np.sort(np.arange(600) / 60.0 + rng.uniform(-0.004, 0.004, 600))
    assert published(jittered) >= 599
    cameras = [np.arange(750) / 75.0 + k * 0.003 + rng.uniform(-0.002, 0.002, 750) for k in range(4)]
    assert abs(published(np.sort(np.concatenate(cameras))) - 600) <= 10  # 4 cameras at 75 Hz, 10 s: --rate +- 1
    assert published(np.arange(600) / 60.0, rate_hz=30.0) == pytest.approx(300, abs=2)
    assert published([0.0] + [5.0] * 10) == 1 + Schedule.BURST  # after a gap, a burst of at most BURST


@given(st.lists(st.floats(0.0, 10.0), min_size=1, max_size=400), st.floats(10.0, 128.0))
def test_the_schedule_never_publishes_faster_than_its_rate_over_any_stretch(times, rate_hz):
    from team_planner.world_model.vision import Schedule

    times = sorted(times)
    schedule = Schedule(rate_hz)
    sent = np.array([t for t in times if schedule.due(t)])
    for k, start in enumerate(sent):  # any window [start, start + w] holds at most rate * w + burst + 1
        within = sent[k:] - start
        assert (np.arange(1, len(within) + 1) <= rate_hz * within + Schedule.BURST + 1 + 1e-9).all()
