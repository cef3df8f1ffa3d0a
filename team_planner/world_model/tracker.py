"""A tracker for raw vision: position and velocity of every robot and of the ball from noisy,
intermittent detections (the functional core of the vision source).

Each object has a constant-velocity Kalman filter (state ``x, y, vx, vy``; white-noise
acceleration of ``accel_sigma_mps2``; detections of ``noise_m``). A detection whose innovation is
beyond the gate (squared Mahalanobis distance ``GATE``, 99.9% of a true one falls inside) is an
outlier and left out; an object seen only as outliers for ``JUMP_FRAMES`` frames in a row has
really moved (a robot put down elsewhere) and starts afresh there. Robots are told apart by team
and id; balls by nearness: a ball detection no track takes starts a tentative track, confirmed
after ``CONFIRM_HITS`` hits, so a ghost (a reflection, a shoe) seen once or twice never becomes
the ball. A track not seen for its timeout is dropped; the ball is kept through short
occlusions (predicted with a decaying velocity, as a rolling ball slows).

Times are capture times, s; positions complex ``x + 1j*y``, m; headings rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from team_planner.world_model.vision import BallSeen, Merged, RobotSeen

GATE = 13.8  # chi-square, 2 degrees of freedom, 99.9%
JUMP_FRAMES = 5  # outliers in a row after which an object restarts where it is now seen
CONFIRM_HITS = 3  # detections before a new ball track is the ball
ROBOT_NOISE_M = 0.005  # SSL-Vision's position noise, about
ROBOT_ACCEL_MPS2 = 6.0  # a robot's accelerations and collisions, as white noise
BALL_ACCEL_MPS2 = 15.0  # kicks and bounces
ROBOT_TIMEOUT_S = 1.0  # a robot not seen for this long has left the field (or vision lost it)
BALL_TIMEOUT_S = 1.0  # the ball is kept this long through occlusions
BALL_DECAY_PER_S = 0.5  # predicted ball speed falls by this share per second while unseen
HEADING_ALPHA, HEADING_BETA = 0.5, 0.1  # an alpha-beta filter on the heading and its yaw rate


@dataclass(frozen=True, slots=True)
class TrackedRobot:
    id: int
    z: complex  # m
    velocity_mps: complex
    theta_rad: float
    yaw_rate_radps: float


@dataclass(frozen=True, slots=True)
class TrackedBall:
    z: complex  # m
    velocity_mps: complex


@dataclass(frozen=True, slots=True)
class Tracked:
    """The tracker's estimate at ``t_s``: robots of each team (ids ascending) and the ball (or None)."""

    t_s: float
    blue: tuple[TrackedRobot, ...]
    yellow: tuple[TrackedRobot, ...]
    ball: TrackedBall | None


class _Filter:
    """A constant-velocity Kalman filter in the plane, in scalars.

    Both axes see the same time steps and the same noise, so they share one 2 x 2 covariance of
    (position, velocity), ``(pp, pv, vv)``: the 4 x 4 filter's two identical blocks, a tenth of
    the cost of numpy's small matrices.
    """

    def __init__(self, z: complex, t_s: float, noise_m: float, accel_mps2: float):
        self.z, self.v = z, 0j
        self.pp, self.pv, self.vv = noise_m**2, 0.0, 4.0  # the speed is unknown: a few m/s
        self.t_s, self.seen_s = t_s, t_s
        self.r, self.q = noise_m**2, accel_mps2**2
        self.misses, self.hits = 0, 1

    def _predicted(self, t_s: float) -> tuple[complex, complex, float, float, float]:
        """Position, velocity and covariance ``(pp, pv, vv)`` at ``t_s`` (not stored)."""
        dt = max(t_s - self.t_s, 0.0)
        q = self.q
        pp = self.pp + 2.0 * self.pv * dt + self.vv * dt * dt + q * dt**4 / 4.0
        pv = self.pv + self.vv * dt + q * dt**3 / 2.0
        return self.z + self.v * dt, self.v, pp, pv, self.vv + q * dt * dt

    def distance2(self, z: complex, t_s: float) -> float:
        """Squared Mahalanobis distance of a detection at ``z`` from the prediction."""
        predicted, _, pp, _, _ = self._predicted(t_s)
        d = z - predicted
        return (d.real * d.real + d.imag * d.imag) / (pp + self.r)

    def update(self, z: complex, t_s: float) -> None:
        predicted, v, pp, pv, vv = self._predicted(t_s)
        s = pp + self.r
        kp, kv = pp / s, pv / s
        innovation = z - predicted
        self.z, self.v = predicted + kp * innovation, v + kv * innovation
        self.pp, self.pv, self.vv = (1.0 - kp) * pp, (1.0 - kp) * pv, vv - kv * pv
        self.t_s = self.seen_s = t_s
        self.misses, self.hits = 0, self.hits + 1

    def position(self, t_s: float) -> tuple[complex, complex]:
        z, v, *_ = self._predicted(t_s)
        return z, v


class _RobotTrack:
    def __init__(self, seen: RobotSeen, t_s: float):
        self.filter = _Filter(seen.z, t_s, ROBOT_NOISE_M, ROBOT_ACCEL_MPS2)
        self.theta, self.yaw_rate, self.theta_t = seen.theta_rad, 0.0, t_s

    def take(self, seen: RobotSeen, t_s: float) -> None:
        f = self.filter
        if f.distance2(seen.z, t_s) > GATE:
            f.misses += 1
            if f.misses < JUMP_FRAMES:
                return  # an outlier
            self.__init__(seen, t_s)  # it really is there now
            return
        f.update(seen.z, t_s)
        dt = t_s - self.theta_t
        if dt > 0:
            predicted = self.theta + self.yaw_rate * dt
            error = math.remainder(seen.theta_rad - predicted, 2 * math.pi)
            self.theta = math.remainder(predicted + HEADING_ALPHA * error, 2 * math.pi)
            self.yaw_rate += HEADING_BETA * error / dt
            self.theta_t = t_s

    def estimate(self, robot_id: int, t_s: float) -> TrackedRobot:
        z, v = self.filter.position(t_s)
        theta = math.remainder(self.theta + self.yaw_rate * (t_s - self.theta_t), 2 * math.pi)
        return TrackedRobot(robot_id, z, v, theta, self.yaw_rate)


class Tracker:
    """Tracks of every robot and ball, fed with merged camera frames (:meth:`update`)."""

    def __init__(self):
        self._robots: dict[tuple[str, int], _RobotTrack] = {}
        self._balls: list[_Filter] = []
        self._ball: _Filter | None = None  # the confirmed track published as the ball

    def update(self, merged: Merged) -> Tracked:
        """Take one merged frame; the estimate at its capture time."""
        t = merged.t_capture_s
        for team, robots in (("blue", merged.blue), ("yellow", merged.yellow)):
            for seen in robots:
                track = self._robots.get((team, seen.id))
                if track is None:
                    self._robots[(team, seen.id)] = _RobotTrack(seen, t)
                else:
                    track.take(seen, t)
        self._take_balls(merged.balls, t)
        return self.estimate(t)

    def estimate(self, t_s: float) -> Tracked:
        """Every live track at ``t_s``; tracks past their timeout are dropped."""
        self._robots = {k: r for k, r in self._robots.items() if t_s - r.filter.seen_s <= ROBOT_TIMEOUT_S}
        self._balls = [b for b in self._balls if t_s - b.seen_s <= BALL_TIMEOUT_S]
        if self._ball is not None and self._ball not in self._balls:
            self._ball = None
        teams = {
            team: tuple(r.estimate(i, t_s) for (c, i), r in sorted(self._robots.items()) if c == team)
            for team in ("blue", "yellow")
        }
        return Tracked(t_s, teams["blue"], teams["yellow"], self._ball_estimate(t_s))

    def _take_balls(self, balls: tuple[BallSeen, ...], t_s: float) -> None:
        """Each detection to the nearest track inside the gate (the published ball first), else a new track."""
        taken: set[int] = set()
        order = sorted(self._balls, key=lambda b: b is not self._ball)
        for seen in sorted(balls, key=lambda b: -b.confidence):
            free = [(b.distance2(seen.z, t_s), k, b) for k, b in enumerate(order) if k not in taken]
            inside = [c for c in free if c[0] <= GATE]
            if inside:
                _, k, track = min(inside, key=lambda c: c[0])
                track.update(seen.z, t_s)
                taken.add(k)
            else:
                self._balls.append(_Filter(seen.z, t_s, ROBOT_NOISE_M, BALL_ACCEL_MPS2))
        confirmed = [b for b in self._balls if b.hits >= CONFIRM_HITS]
        if self._ball is None or self._ball.hits < CONFIRM_HITS or t_s - self._ball.seen_s > 0.1:
            # the most seen confirmed track, recently updated, becomes (or stays) the ball
            recent = [b for b in confirmed if b.seen_s == t_s] or confirmed
            if recent:
                self._ball = max(recent, key=lambda b: b.hits)

    def _ball_estimate(self, t_s: float) -> TrackedBall | None:
        if self._ball is None:
            return None
        unseen = max(t_s - self._ball.seen_s, 0.0)
        z_seen, v = self._ball.position(self._ball.seen_s)
        if unseen == 0:
            return TrackedBall(z_seen, v)
        # a rolling ball slows: integrate v * exp(-k t) instead of running on at full speed
        k = -math.log(1.0 - BALL_DECAY_PER_S)
        return TrackedBall(z_seen + v * (1.0 - math.exp(-k * unseen)) / k, v * math.exp(-k * unseen))
