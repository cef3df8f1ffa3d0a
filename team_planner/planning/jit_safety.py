"""The last check on a frame's command: can the robot still stop if it obeys it? (compiled)

The flow plans one frame at a time and refuses a step into a hard shape as if the robot could halt
on the spot; a real robot cannot, and one that turns towards a shape at speed (the reversing yaw
swings near a defense area's corner) finds the braking distance gone. :func:`safe_command` takes
the planner's forward speed and yaw rate for the next frame and keeps them only if the robot,
driving them for the frame and then braking in a straight line at ``decel``, touches no hard shape
it is not in already, leaves no field line and enters no defense area; and, for every team-mate of
higher priority (one the robot yields to), stays clear of where that team-mate goes if it brakes
too, moment by moment (its velocity held, braking at ``decel``), grazing no shape by more than
:data:`TOL_M`. Otherwise it tries the same turn down to half the planner's speed, then no turn and
full turns either way at those speeds, then all of them slower, down to the hardest braking the
frame allows, and takes the first that is safe; none is: a stop, straight on (the robot's own
controller brakes as hard as it can, harder than the planner ever plans), or a standing robot's
turn on the spot towards the planner's heading.

Written for numba; :func:`safe_command.py_func` is the same code run by Python, the reference
the tests compare the compiled kernel with. Units SI; positions complex (m), headings rad.
"""

from __future__ import annotations

import math

import numba
import numpy as np

JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
FRAME_SUBSTEPS = 4  # the frame's motion is followed in this many steps
BRAKE_SAMPLE_M = 0.01  # the braking path is checked this often: a 0.2 m circle hides at most 0.06 mm between
SPEED_LADDER = 4  # speeds tried between the planner's and the hardest braking
TOL_M = 0.002  # how far into a hard shape (2 cm beyond contact) a path may graze: a robot standing on one, its
# heading a hair inwards, could otherwise only stop, and stood there, stuck, while its planner led it along
SAFE, SLOWED, TURNED, TRAPPED = 0, 1, 2, 3  # what safe_command did
STILL_MPS = 0.02  # slower than this a robot stands
WAY_OUT_HEADINGS = 32  # headings tried for a way out of the shapes a robot stands in
WAY_OUT_STEP_M = 0.02  # each followed in steps this long
WAY_OUT_REACH_M = 1.5  # up to this far
WAY_OUT_MPS = 1.0  # and driven at this speed once the robot faces it (within WAY_OUT_FACING_RAD); the rules'
# 1.5 m/s of STOP with room, fast enough to leave a placement line's 0.6 m within the 2 s grace
WAY_OUT_FACING_RAD = 0.2


@numba.njit(**JIT)
def _level(z, hc, hf, row, m):
    """Hard ellipse ``m`` of ``row``'s implicit value at ``z`` (< 1 inside; ``hc`` (2, L, M)
    centre and turn, ``hf`` (2, L, M) semi-axes), as robust._implicit."""
    local = (z - hc[0, row, m]) * hc[1, row, m].conjugate()
    return (local.real / hf[0, row, m]) ** 2 + (local.imag / hf[1, row, m]) ** 2


@numba.njit(**JIT)
def _depth(z, rect):
    """How deep ``z`` is inside ``rect`` (x0, x1, y0, y1), m (< 0 outside)."""
    return min(z.real - rect[0], rect[1] - z.real, z.imag - rect[2], rect[3] - z.imag)


@numba.njit(**JIT)
def _blocked(z, start, hc, hf, row, skip, has_field, hx, hy, defense):
    """Whether point ``z`` breaks a hard limit (a hard shape by more than TOL_M), or goes deeper
    into one the start breaks already (``start``: :func:`_levels` of the start)."""
    m_count = hc.shape[2]
    for m in range(m_count):
        if m != skip and _level(z, hc, hf, row, m) < min(
            start[m], 1.0 - 2.0 * TOL_M / min(hf[0, row, m], hf[1, row, m])
        ):
            return True
    # the field and the areas are never grazed: 2 mm into one is inside it for robust._escape, whose way
    # out of an area may then lead across it (its near side blocked by the shape the robot is grazing)
    if has_field and max(abs(z.real) - hx, abs(z.imag) - hy) > max(start[m_count], 0.0):
        return True
    for k in range(defense.shape[0]):  # noqa: SIM110 (no generators in nopython mode)
        if _depth(z, defense[k]) > max(start[m_count + 1 + k], 0.0):
            return True
    return False


@numba.njit(**JIT)
def _levels(z, hc, hf, row, has_field, hx, hy, defense):
    """Where ``z`` stands against every hard limit: each ellipse's implicit value, how far off the
    field, how deep in each defense area ((M + 1 + K,), the order :func:`_blocked` reads)."""
    m_count = hc.shape[2]
    out = np.empty(m_count + 1 + defense.shape[0])
    for m in range(m_count):
        out[m] = _level(z, hc, hf, row, m)
    out[m_count] = max(abs(z.real) - hx, abs(z.imag) - hy) if has_field else -np.inf
    for k in range(defense.shape[0]):
        out[m_count + 1 + k] = _depth(z, defense[k])
    return out


@numba.njit(**JIT)
def _safe(z0, theta0, v0, v, w, frame_s, decel, accel, hc, hf, row, skip, has_field, hx, hy, defense, start,
          mates_z, mates_v, mates_gap, clear_m):  # fmt: skip
    """Whether driving ``(v, w)`` for ``frame_s``, then braking straight, is safe (see the module)."""
    z, theta, speed, t = z0, theta0, v0, 0.0
    dt = frame_s / FRAME_SUBSTEPS
    for _ in range(FRAME_SUBSTEPS):
        change = v - speed
        rate = decel if speed * change < 0 else accel
        reach_s = min(abs(change) / rate, dt)  # the speed changes at the limit until it is v
        after = speed + math.copysign(rate * reach_s, change)
        theta += w * dt
        travel = 0.5 * (speed + after) * reach_s + after * (dt - reach_s)
        z += travel * complex(math.cos(theta), math.sin(theta))
        speed, t = after, t + dt
        if _blocked(z, start, hc, hf, row, skip, has_field, hx, hy, defense):
            return False
        if _meets(z, t, mates_z, mates_v, mates_gap, decel, clear_m):
            return False
    ahead = complex(math.cos(theta), math.sin(theta)) * (1.0 if speed >= 0 else -1.0)
    speed = abs(speed)
    stop_m = speed * speed / (2.0 * decel)
    samples = math.ceil(stop_m / BRAKE_SAMPLE_M)
    for k in range(1, samples + 1):
        s = min(k * BRAKE_SAMPLE_M, stop_m)
        p = z + ahead * s
        if _blocked(p, start, hc, hf, row, skip, has_field, hx, hy, defense):
            return False
        after_s = (speed - math.sqrt(max(speed * speed - 2.0 * decel * s, 0.0))) / decel  # s = v t - a t^2 / 2
        if _meets(p, t + after_s, mates_z, mates_v, mates_gap, decel, clear_m):
            return False
    return True


@numba.njit(**JIT)
def _meets(p, t, mates_z, mates_v, mates_gap, decel, clear_m):
    """Whether ``p`` at time ``t`` is within ``clear_m`` of a team-mate braking along its velocity
    (nearer than ``mates_gap`` (J,), the distances at the start, where they are nearer already)."""
    for j in range(mates_z.shape[0]):
        speed = abs(mates_v[j])
        if speed > 0.0:
            s = min(t, speed / decel)
            q = mates_z[j] + mates_v[j] / speed * (speed * s - 0.5 * decel * s * s)
        else:
            q = mates_z[j]
        if abs(p - q) < min(clear_m - TOL_M, mates_gap[j]):
            return True
    return False


@numba.njit(**JIT)
def safe_command(z0, theta0, v0, v, w, out_rad, frame_s, decel, accel, max_yaw, hc, hf, row, skip, band_from,
                 has_field, hx, hy, defense, mates_z, mates_v, clear_m):  # fmt: skip
    """The command ``(forward speed m/s, yaw rate rad/s, what was done)`` the robot at ``z0``,
    heading ``theta0`` and forward speed ``v0`` (signed) is sent for the next ``frame_s``, from the
    planner's ``(v, w)``; ``out_rad``: the way out of the shapes it stands in that the robot took
    last (the direction of travel; NaN: none), kept while it still leads out.

    ``hc``/``hf`` (2, L, M): the robot's hard shapes (centres and turns; semi-axes), row ``row``,
    column ``skip`` left out (its own; -1: none), columns ``band_from`` on the other team's ball
    placement line (a chain of discs; M: none); the region: field half extents
    ``hx, hy`` (when ``has_field``) and ``defense`` (K, 4) rectangles ``x0, x1, y0, y1`` for the
    centre; ``mates_z``, ``mates_v`` (J,): the team-mates it yields to, kept ``clear_m`` apart
    centre to centre. What was done: SAFE (the planner's), SLOWED, TURNED (another yaw rate, or the
    way out of the shapes it stands in, see :func:`_way_out`) or TRAPPED (nothing was safe: a stop,
    no turn).
    """
    start = _levels(z0, hc, hf, row, has_field, hx, hy, defense)
    mates_gap = np.empty(mates_z.shape[0])
    for j in range(mates_z.shape[0]):
        mates_gap[j] = abs(z0 - mates_z[j])
    args = (frame_s, decel, accel, hc, hf, row, skip, has_field, hx, hy, defense, start, mates_z, mates_v,
            mates_gap, clear_m)  # fmt: skip
    inside = _inside_any(start, skip, hc.shape[2])
    if inside and abs(v) < STILL_MPS:  # the planner will not move: every step of its way is refused
        out = _way_out(z0, theta0, v0, out_rad, max_yaw, frame_s, decel, accel, hc, hf, row, skip, band_from,
                       has_field, hx, hy, defense, start, mates_z, mates_v, mates_gap, clear_m)  # fmt: skip
        if out[2]:
            return out[0], out[1], TURNED
    if _safe(z0, theta0, v0, v, w, *args):
        return v, w, SAFE
    floor = math.copysign(max(abs(v0) - decel * frame_s, 0.0), v0)  # the hardest braking of one frame
    turns = (w, 0.0, max_yaw, -max_yaw)
    half = SPEED_LADDER // 2  # the planner's turn down to half its speed, then any turn, then slower still
    for low, high in ((0, half), (half + 1, SPEED_LADDER)):
        for k in range(len(turns)):
            for step in range(max(low, 1 if k == 0 else 0), high + 1):
                speed = v + (floor - v) * step / SPEED_LADDER
                if abs(speed) < STILL_MPS and abs(v) >= STILL_MPS and abs(v0) < STILL_MPS:
                    break  # nothing but standing is safe on the planner's way: look for another first
                if _safe(z0, theta0, v0, speed, turns[k], *args):
                    return speed, turns[k], SLOWED if k == 0 else TURNED
    if inside:  # the planner's way blocked: towards a way out
        out = _way_out(z0, theta0, v0, out_rad, max_yaw, frame_s, decel, accel, hc, hf, row, skip, band_from,
                       has_field, hx, hy, defense, start, mates_z, mates_v, mates_gap, clear_m)  # fmt: skip
        if out[2]:
            return out[0], out[1], TURNED
    if abs(v0) < STILL_MPS and w != 0.0:
        # standing, a turn on the spot goes nowhere: towards the planner's heading, so its next step may lead
        # out (a robot standing in an oncoming robot's lane, its dodge at right angles, stood facing along
        # the lane until the other's swept shape and a virtual line reached it)
        return 0.0, w, TURNED
    return 0.0, 0.0, TRAPPED


@numba.njit(**JIT)
def _inside_any(start, skip, m_count):
    """Whether the start (:func:`_levels`) is inside any hard shape but column ``skip``."""
    for m in range(m_count):  # noqa: SIM110 (no generators in nopython mode)
        if m != skip and start[m] < 1.0:
            return True
    return False


@numba.njit(**JIT)
def _way_out(z0, theta0, v0, out_rad, max_yaw, frame_s, decel, accel, hc, hf, row, skip, band_from, has_field, hx, hy,
             defense, start, mates_z, mates_v, mates_gap, clear_m):  # fmt: skip
    """``(forward speed, yaw rate, found)`` that take a robot out of the hard shapes it stands in:
    the straight line, either way round, that leaves them soonest (:func:`_exit_m`); a full turn
    towards it or WAY_OUT_MPS along it once the robot faces it, either if it is safe with a
    placement line's discs free to cross when it stands in one (they are one band it is leaving;
    every other limit, the ball's disc too, as :func:`_safe` keeps it).
    The planner, its every step refused, stood a robot on a ball placement's line (a chain of
    discs, each step of its way deeper in one) for good; a way out judged over 5 cm led a defender
    along our area's front, 1.1 m to go, where crossing the line took 0.7."""
    m_count = hc.shape[2]
    free = start.copy()
    in_band = False
    for m in range(max(band_from, 0), m_count):  # in it, not grazing it (a graze may go no deeper)
        in_band = in_band or (m != skip and start[m] < 1.0 - 2.0 * TOL_M / min(hf[0, row, m], hf[1, row, m]))
    for m in range(max(band_from, 0), m_count):  # inside one disc, the band is one shape to leave
        if in_band and m != skip:
            free[m] = -np.inf
    best, best_m = -1.0, np.inf
    travel = out_rad  # on the way it took while that leads out: the nearest way out changes as the robot
    if abs(v0) >= STILL_MPS:  # moves, and re-chosen every frame it went back and forth across a line
        travel = theta0 if v0 > 0 else theta0 + math.pi
    along = complex(math.cos(travel), math.sin(travel)) if travel == travel else 0j
    if travel == travel and _exit_m(z0, along, start, free, hc, hf, row, skip, has_field, hx, hy, defense) < np.inf:
        best, best_m = travel % (2.0 * math.pi), 0.0
    for k in range(WAY_OUT_HEADINGS if best < 0 else 0):
        heading = 2.0 * math.pi * k / WAY_OUT_HEADINGS
        exit_m = _exit_m(z0, complex(math.cos(heading), math.sin(heading)), start, free, hc, hf, row, skip,
                         has_field, hx, hy, defense)  # fmt: skip
        if exit_m < best_m - 1e-9:
            best, best_m = heading, exit_m
    if best < 0:
        return 0.0, 0.0, False
    ahead = math.atan2(math.sin(best - theta0), math.cos(best - theta0))  # from the orientation
    back = math.atan2(math.sin(best - theta0 - math.pi), math.cos(best - theta0 - math.pi))
    turn, way = (ahead, 1.0) if abs(ahead) <= abs(back) else (back, -1.0)  # forwards or backwards, the nearer
    if abs(turn) > WAY_OUT_FACING_RAD:  # turning while it brakes goes nowhere it must not
        speed, yaw = math.copysign(max(abs(v0) - decel * frame_s, 0.0), v0), math.copysign(max_yaw, turn)
    else:
        speed, yaw = way * WAY_OUT_MPS, 0.0
    # the band is one shape to leave, turning or driving: a robot that had to turn to a new way out
    # (driving along a placement line, a disc of it came in) was held to every disc's depth while it
    # braked, found nothing safe, stopped, turned, drove 0.2 s, and stood in the band after the grace
    ok = _safe(z0, theta0, v0, speed, yaw, frame_s, decel, accel, hc, hf, row, skip, has_field, hx, hy, defense,
               free, mates_z, mates_v, mates_gap, clear_m)  # fmt: skip
    return speed, yaw, ok


@numba.njit(**JIT)
def _exit_m(z0, ahead, start, free, hc, hf, row, skip, has_field, hx, hy, defense):
    """How far the robot at ``z0`` must drive along ``ahead`` (a unit complex) to stand in none of
    the hard shapes it starts in (:func:`_levels` ``start``) nor any it may cross (``free``:
    ``start`` with those at -inf), m; inf when the line breaks a limit first or leads out no
    nearer than WAY_OUT_REACH_M."""
    m_count = hc.shape[2]
    steps = math.ceil(WAY_OUT_REACH_M / WAY_OUT_STEP_M)
    for k in range(1, steps + 1):
        p = z0 + ahead * (k * WAY_OUT_STEP_M)
        if _blocked(p, free, hc, hf, row, skip, has_field, hx, hy, defense):
            return np.inf
        out = True
        for m in range(m_count):
            if m != skip and (start[m] < 1.0 or free[m] == -np.inf) and _level(p, hc, hf, row, m) < 1.0:
                out = False
                break
        if out:
            return k * WAY_OUT_STEP_M
    return np.inf


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`safe_command` for the types the agents pass."""
    hc = np.zeros((2, 1, 1), dtype=complex)
    hc[1] = 1.0
    hf = np.full((2, 1, 1), 0.1)
    safe_command(0j, 0.0, 1.0, 1.0, 0.0, np.nan, 1 / 60, 3.0, 4.0, 12.0, hc, hf, 0, -1, 1, True, 5.9, 4.4,
                 np.zeros((1, 4)), np.array([1j]), np.array([0j]), 0.2)  # fmt: skip
