"""The vision tracker on synthetic noisy tracks with dropouts, outliers and ghosts (seeded)."""

from __future__ import annotations

import math

import numpy as np

from team_planner.world_model.tracker import Tracker
from team_planner.world_model.vision import BallSeen, Merged, RobotSeen

RATE_HZ = 60.0


def circle(t: float) -> tuple[complex, complex, float]:
    """A robot on a 1.5 m circle at 2 m/s: position, velocity, heading along the path."""
    w = 2.0 / 1.5
    z = 1.5 * complex(math.cos(w * t), math.sin(w * t))
    v = 2.0 * complex(-math.sin(w * t), math.cos(w * t))
    return z, v, math.atan2(v.imag, v.real)


def run(seconds: float, seed: int, dropout: float, outlier: float, ghosts: float):
    """Robot 3 (blue) on the circle and a ball rolling at 1.5 m/s, seen with 3 mm noise; returns
    (t, true robot, estimated robot, true ball, estimated ball) per frame."""
    rng = np.random.default_rng(seed)
    tracker, out = Tracker(), []
    for k in range(int(seconds * RATE_HZ)):
        t = 1000.0 + k / RATE_HZ
        z, v, theta = circle(t - 1000.0)
        ball = complex(-3.0, -2.0) + 1.5 * (t - 1000.0) * complex(0.8, 0.6)
        noise = 0.003 * complex(*rng.normal(size=2))
        robots, balls = [], []
        if rng.random() > dropout:
            seen = z + noise + (complex(*rng.uniform(-0.6, 0.6, 2)) if rng.random() < outlier else 0)
            robots.append(RobotSeen(3, seen, theta + 0.01 * rng.normal(), 0.9))
        if rng.random() > dropout:
            balls.append(BallSeen(ball + 0.003 * complex(*rng.normal(size=2)), 0.9))
        if rng.random() < ghosts:  # a reflection somewhere, never twice in the same place
            balls.append(BallSeen(complex(*rng.uniform(-4, 4, 2)), 0.95))
        tracked = tracker.update(Merged(t, tuple(balls), tuple(robots), (), (0,)))
        out.append((t, (z, v, theta), tracked.blue, ball, tracked.ball))
    return out


def test_position_and_velocity_errors_stay_small_with_dropouts_outliers_and_ghosts():
    frames = run(6.0, seed=1, dropout=0.1, outlier=0.03, ghosts=0.05)[60:]  # after a second to settle
    pos = [abs(est[0].z - true[0]) for _, true, est, _, _ in frames]
    vel = [abs(est[0].velocity_mps - true[1]) for _, true, est, _, _ in frames]
    head = [abs(math.remainder(est[0].theta_rad - true[2], 2 * math.pi)) for _, true, est, _, _ in frames]
    ball = [abs(b.z - true_b) for _, _, _, true_b, b in frames]
    ball_v = [abs(b.velocity_mps - 1.5 * complex(0.8, 0.6)) for *_, b in frames]
    rms = {name: float(np.sqrt(np.mean(np.square(e)))) for name, e in (("pos", pos), ("vel", vel), ("ball", ball),
                                                                        ("ball_v", ball_v))}  # fmt: skip
    print(f"robot position rms {1e3 * rms['pos']:.1f} mm, max {1e3 * max(pos):.1f} mm; velocity rms "
          f"{rms['vel']:.3f} m/s; heading max {max(head):.3f} rad; ball rms {1e3 * rms['ball']:.1f} mm, "
          f"velocity rms {rms['ball_v']:.3f} m/s")  # fmt: skip
    assert rms["pos"] < 0.01 and max(pos) < 0.04
    assert rms["vel"] < 0.25
    assert max(head) < 0.1
    assert max(ball) < 0.03 and rms["ball_v"] < 0.25, "the ghosts never become the ball"


def test_the_ball_is_kept_through_a_short_occlusion_and_dropped_after_the_timeout():
    tracker = Tracker()
    v = complex(1.0, 0.0)
    for k in range(30):
        t = k / RATE_HZ
        tracker.update(Merged(t, (BallSeen(v * t, 1.0),), (), (), (0,)))
    hidden = tracker.estimate(29 / RATE_HZ + 0.3)
    assert hidden.ball is not None and 29 / RATE_HZ < hidden.ball.z.real < 29 / RATE_HZ + 0.3
    assert abs(hidden.ball.velocity_mps) < 1.0, "slowing while unseen"
    assert tracker.estimate(29 / RATE_HZ + 1.5).ball is None


def test_a_ghost_seen_twice_never_becomes_the_ball():
    tracker = Tracker()
    for k in range(2):
        tracked = tracker.update(Merged(k / RATE_HZ, (BallSeen(1 + 1j, 1.0),), (), (), (0,)))
    assert tracked.ball is None
    tracked = tracker.update(Merged(2 / RATE_HZ, (BallSeen(1 + 1j, 1.0),), (), (), (0,)))
    assert tracked.ball is not None and abs(tracked.ball.z - (1 + 1j)) < 1e-3


def test_a_robot_put_down_elsewhere_restarts_there_and_a_lost_one_is_dropped():
    tracker = Tracker()
    for k in range(20):
        tracker.update(Merged(k / RATE_HZ, (), (RobotSeen(1, 0j, 0.0, 1.0),), (), (0,)))
    for k in range(20, 20 + 4):  # a few frames far away: outliers, the track stays
        tracked = tracker.update(Merged(k / RATE_HZ, (), (RobotSeen(1, 2 + 0j, 0.0, 1.0),), (), (0,)))
    assert abs(tracked.blue[0].z) < 0.01
    for k in range(24, 30):  # still there: it was moved
        tracked = tracker.update(Merged(k / RATE_HZ, (), (RobotSeen(1, 2 + 0j, 0.0, 1.0),), (), (0,)))
    assert abs(tracked.blue[0].z - 2) < 0.01
    assert tracker.estimate(30 / RATE_HZ + 1.2).blue == ()


def test_teams_and_ids_are_kept_apart():
    tracker = Tracker()
    seen = (RobotSeen(2, 1 + 0j, 0.0, 1.0), RobotSeen(1, -1 + 0j, 0.5, 1.0))
    tracked = tracker.update(Merged(0.0, (), seen, (RobotSeen(1, 3j, 1.0, 1.0),), (0,)))
    assert [r.id for r in tracked.blue] == [1, 2] and [r.id for r in tracked.yellow] == [1]
    assert tracked.yellow[0].z == 3j and tracked.blue[0].theta_rad == 0.5
