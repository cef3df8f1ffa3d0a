"""The shapes the recorder draws, in the SSL field's frame (m): numpy, no Rerun.

The field's markings, the opponents' ellipses, a command's unicycle arc, target crosses, where
robots' labels go, each robot's clearance, and the planner's flow among the obstacles an agent
sees (:func:`flow_path`, :func:`flow_field`): drawn from the agent's own safety model
(:meth:`team_planner.planning.scene.Scene.safety_model`), so the picture is what the planner avoids.
"""

from __future__ import annotations

import math

import numpy as np

from team_planner.planning.coordination import KEEPER
from team_planner.planning.protocol import WorldState
from team_planner.planning.robust import RobustParams
from team_planner.planning.scene import DEFAULT_TRACKING_MARGIN_M, Scene, SceneCache
from team_planner.recorder.layout import (
    ELLIPSE_POINTS,
    FLOW_GRID,
    FLOW_SPAN_M,
    GOAL_DEPTH_M,
    LABEL_BOX_M,
    LABEL_GAP_M,
    PATH_LENGTH_M,
    PATH_STEP_M,
    STREAM_STEP_M,
    STREAM_STEPS,
    TARGET_CROSS_M,
)


def unicycle_arcs(rows: np.ndarray, horizon_s: float, points: int) -> np.ndarray:
    """The path of a unicycle holding (v, w) for ``horizon_s`` from each pose, (R, points, 2).

    ``rows``: (R, 5) of ``x, y, theta, forward speed v, yaw rate w``; closed form, straight where
    ``|w|`` is tiny.
    """
    x, y, th, v, w = (rows[:, i : i + 1] for i in range(5))
    t = np.linspace(0.0, horizon_s, points)[None, :]
    turning = np.abs(w) > 1e-9
    w_safe = np.where(turning, w, 1.0)
    heading = th + w * t
    dx = np.where(turning, v / w_safe * (np.sin(heading) - np.sin(th)), v * t * np.cos(th))
    dy = np.where(turning, -v / w_safe * (np.cos(heading) - np.cos(th)), v * t * np.sin(th))
    return np.stack([x + dx, y + dy], axis=-1)


def clearance(ours: np.ndarray, theirs: np.ndarray, radius_m: float) -> np.ndarray:
    """Per robot of ours, centre distance to the nearest other robot (either team) minus both radii."""
    others = np.concatenate([ours, theirs])
    if len(others) < 2 or not len(ours):
        return np.full(len(ours), np.inf)
    d = np.hypot(ours[:, None, 0] - others[None, :, 0], ours[:, None, 1] - others[None, :, 1])
    d[np.arange(len(ours)), np.arange(len(ours))] = np.inf
    return d.min(axis=1) - 2.0 * radius_m


def label_anchors(xy: np.ndarray, radius_m: float) -> np.ndarray:
    """Where each robot's one label goes, (N, 2) from centres ``xy`` (N, 2): the first of under,
    over, right of and left of its disc where the label covers neither a disc nor the label of a
    robot earlier in ``xy`` (touching robots' names would merge, ``B44``); under where none is free.

    Boxes of :data:`LABEL_BOX_M` (a label on a whole-field view), :data:`LABEL_GAP_M` off the disc;
    the field's y is up, and the viewer draws a label's text under its point, so a box's point is
    its top edge's middle.
    """
    w, h = LABEL_BOX_M
    gap = radius_m + LABEL_GAP_M
    offsets = np.array([[0.0, -gap - h / 2], [0.0, gap + h / 2], [gap + w / 2, 0.0], [-gap - w / 2, 0.0]])
    n = len(xy)
    placed, done = xy + offsets[0], np.zeros(n, dtype=bool)  # the boxes' centres
    earlier = np.tril(np.ones((n, n), dtype=bool), -1)
    for offset in offsets:
        cand = np.where(done[:, None], placed, xy + offset)
        d = np.abs(cand[:, None, :] - placed[None, :, :])
        on_label = ((d[..., 0] < w) & (d[..., 1] < h) & earlier).any(axis=1)
        d = np.abs(cand[:, None, :] - xy[None, :, :])
        on_disc = ((d[..., 0] < w / 2 + radius_m) & (d[..., 1] < h / 2 + radius_m) & ~np.eye(n, dtype=bool)).any(axis=1)
        free = ~done & ~on_label & ~on_disc
        placed, done = np.where(free[:, None], cand, placed), done | free
    return np.where(done[:, None], placed, xy + offsets[0]) + np.array([0.0, h / 2])


def crosses(xy: np.ndarray, half_m: float = TARGET_CROSS_M) -> np.ndarray:
    """Two strokes (an X) at each point of ``xy`` (R, 2): (2R, 2, 2), row ``i``'s strokes at ``2i, 2i + 1``."""
    d = half_m * np.sqrt(0.5) * np.array([[[-1.0, -1.0], [1.0, 1.0]], [[-1.0, 1.0], [1.0, -1.0]]])
    return (xy[:, None, None, :] + d[None]).reshape(-1, 2, 2)


def ellipse(s, n: int = ELLIPSE_POINTS) -> np.ndarray:
    u = np.linspace(0.0, 2.0 * np.pi, n + 1)
    px, py = s.a_m * np.cos(u), s.b_m * np.sin(u)
    c, sn = math.cos(s.angle_rad), math.sin(s.angle_rad)
    return np.stack([s.cx_m + c * px - sn * py, s.cy_m + sn * px + c * py], axis=1)


def rect(x0, x1, y0, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]


def circle(cx, cy, r, n: int = 48):
    u = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.stack([cx + r * np.cos(u), cy + r * np.sin(u)], axis=1)


def goal(x, side, half_w):
    back = x + side * GOAL_DEPTH_M
    return [(x, -half_w), (back, -half_w), (back, half_w), (x, half_w)]


def plate_segments(plates) -> list:
    """Each plate (b = 0 ellipse) of an obstacle set as its two end points."""
    ends = np.stack([plates.center - plates.a_m * plates.turn, plates.center + plates.a_m * plates.turn], axis=-1)
    return [[(p.real, p.imag) for p in seg] for seg in ends.reshape(-1, 2)]


def flow_sets(w: WorldState, robot_id: int, role, cache: SceneCache):
    """The robust planner's obstacle sets for ``robot_id`` in frame ``w``, and its params: what
    an agent with the default settings plans in (:meth:`team_planner.planning.scene.Scene.safety_model`);
    ``cache`` is kept between frames."""
    params = RobustParams()
    scene = Scene(w, params.margin_m, DEFAULT_TRACKING_MARGIN_M, cache)
    return scene.safety_model(robot_id, role == KEEPER).static_sets, params


def flow_path(w: WorldState, robot_id: int, pose, target: complex, role, cache: SceneCache):
    """Points (K, 2) of the path the flow leads the robot along from ``pose``: steps of
    :data:`PATH_STEP_M` in the flow's direction (following source included) for up to
    :data:`PATH_LENGTH_M` or to the target. The flow alone: the robust mode's braking, escapes
    and detours are not in it.
    """
    from team_planner.planning.kernel import flow

    sets, params = flow_sets(w, robot_id, role, cache)
    z, heading = complex(pose[0], pose[1]), complex(math.cos(pose[2]), math.sin(pose[2]))
    points = [z]
    with np.errstate(all="ignore"):  # a singular point ends the path
        for _ in range(int(PATH_LENGTH_M / PATH_STEP_M)):
            if abs(target - z) <= PATH_STEP_M:
                points.append(target)
                break
            v = flow(np.array([z]), np.array([heading]), np.array([target]), sets.prepared, params.flow,
                     params.nearest_k)[0][0]  # fmt: skip
            if not np.isfinite(v) or abs(v) < 1e-12:
                break
            heading = v / abs(v)
            z += PATH_STEP_M * heading
            points.append(z)
    return np.array([(p.real, p.imag) for p in points])


def flow_field(w: WorldState, robot_id: int, pose, target: complex, role, cache: SceneCache) -> np.ndarray:
    """Streamlines of the flow on a grid of seeds around ``pose``: (K, STREAM_STEPS + 1, 2).

    Each starts at a seed of a :data:`FLOW_GRID` x :data:`FLOW_GRID` grid over :data:`FLOW_SPAN_M`
    and takes :data:`STREAM_STEPS` steps of :data:`STREAM_STEP_M` along the flow, its heading the
    flow's direction so far (from the robot's at the seed), as :func:`flow_path` does; a line that
    meets a singular point stays there. Obstacles as :func:`flow_sets`; seeds inside a soft shape
    are dropped.
    """
    from team_planner.planning.kernel import flow

    sets, params = flow_sets(w, robot_id, role, cache)
    half = FLOW_SPAN_M / 2
    g = np.linspace(-half, half, FLOW_GRID)
    z = (pose[0] + g[None, :] + 1j * (pose[1] + g[:, None])).ravel()
    heading = np.full(z.shape, complex(math.cos(pose[2]), math.sin(pose[2])))
    goal = np.full(z.shape, target)
    lines, keep = [z], np.ones(z.shape, dtype=bool)
    with np.errstate(all="ignore"):  # singular points (a seed on the target) come out inf/nan
        for step in range(STREAM_STEPS):
            velocity, _, distance = flow(z, heading, goal, sets.prepared, params.flow, params.nearest_k)
            if step == 0 and sets.n_soft:
                keep = distance[:, : sets.n_soft].min(axis=1) > 0
            speed = np.abs(velocity)
            moving = np.isfinite(speed) & (speed > 1e-12)
            heading = np.where(moving, velocity / np.where(moving, speed, 1.0), heading)
            z = np.where(moving, z + STREAM_STEP_M * heading, z)
            lines.append(z)
    lines = np.stack(lines, axis=1)[keep]
    return np.stack([lines.real, lines.imag], axis=-1)
