"""One robot's planner agent: a world frame in, a :class:`RobotCommand` out. No I/O, no clock.

Each frame the agent takes its role and target from the team assignment (every agent computes
the same one), and plans in the frame's :class:`scene.Scene` — opponents as the world model's
shapes, teammates as circles, the field boundary and the defense areas (its own keeper excepted)
— the robust planner's interval to the next frame at the planner's own step, keeping its state
(speed, progress, detours) between frames. Agents hosted in one process share one scene per
frame. Opponents that move are swept for each robot they concern, until they have passed it,
and a robot one is coming over steps aside (:meth:`scene.Scene.moving_view`). Game states: HALT
stops at once; STOP caps the speed at 1.5 m/s and keeps 0.5 m from the ball. Frames that stop coming make the shell call
:meth:`Agent.stale`, which commands a stop and says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from team_planner.planning import coordination, jit_safety, moving, skills
from team_planner.planning.obstacles import Obstacles
from team_planner.planning.planner import step as paper_step
from team_planner.planning.planner import wrap_angle
from team_planner.planning.protocol import KICK_CAP_MPS, Goal, RobotCommand, WorldState
from team_planner.planning.robust import MODE_NAMES, RobotState, RobustParams, evolve, initial_state, reachable_target
from team_planner.planning.scene import DEFAULT_TRACKING_MARGIN_M, Scene, SceneCache

STOP_SPEED_MPS = 1.5  # SSL rules: in STOP robots drive at most 1.5 m/s (and keep 0.5 m from the ball: scene)
DEFAULT_FRAME_S = 1 / 60  # assumed frame interval until two frames have been seen
MAX_DELAY_S = 0.1  # longer delays are a stale world, not something to extrapolate over
PREDICTION_STEP_S = 1 / 240  # the step the pose is driven forward over the commands in flight
SLOT_SPEED_MPS = 8.0  # a slot's target moves at most this fast for its robot: a jump of 0.5 m takes 4 frames
GOAL_SPEED_MPS = 6.0  # the planner's goal moves at most this fast for its robot while it keeps its role
STILL_M = 0.01  # a target that moves less than this in a frame stands (0.6 m/s at 60 Hz)
HOLD_M = 0.6  # a free goal is held while the way to the new one is blocked and it is this close to it
# A command's yaw rate changes by at most this much per second from the last: at a band's edge the
# planner's wish alternated between +-12 rad/s from frame to frame (escaping, then not), 38.5 swings
# per robot and minute on play seeds 0-7; 720 (12 rad/s a frame at 60 Hz): 4.5, and no worse play.
YAW_ACCEL_RADPS2 = 720.0
OWN_VIEW_HOLD_S = 0.3  # a robot that moving opponents concerned keeps its own view of them this long
KICK_STILL_M = 0.05  # a ball that moved less than this since the kick was armed is the same kick's
SET_PIECE_MOVED_M = 0.03  # a set piece whose ball moved this much by the first frame in play was kicked
APPROACH_M = 0.2  # a goal with a heading is approached from this far behind it, along the heading
LINED_UP_RAD = 0.8  # a robot within this angle behind the goal (seen along the heading) is lined up:
# the turn on the spot left at arrival is at most this (0.07 s); 0.35 rad detoured more (bench goals seeds 0-1:
# time over the bang-bang bound 1.24 with 0.3 m and 0.35 rad, 1.22 with 0.3 m and 0.8, 1.16 with 0.2 m and 0.8;
# no approach at all 1.13 but 2 of 60 goals missed)
NEAR_GOAL_M = 0.1  # nearer than this to a goal with a heading a robot drives straight to it
MODES = ("robust", "paper", "none")  # none: answer every frame with a stop (measures the transport floor)


# The team's settings: RobustParams' defaults (`sim --scenario crossing` over Zenoh, 5 runs of
# 10 s: no robot-robot contact; docs/team.md, "Opponents that move").
TEAM_PARAMS = RobustParams()


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """What an agent is and how it plans.

    Attributes:
        robot_id: the robot this agent drives.
        mode: ``"robust"`` (default), the paper's ``"paper"`` flow, or ``"none"``: no planning, a
            stop for every frame (what the transport and decoding alone cost, for benchmarks).
        params: robust-mode settings (the paper mode uses ``params.flow``); default
            :data:`TEAM_PARAMS`.
        stale_timeout_s: no world frame for this long commands a stop.
        tracking_margin_m: added to the robot radius for planning: a robot executing a frame's
            command (with latency and its own acceleration limits) ends up a little off the planned
            arc, and the planner may use its margin band right up to the hard limit.
        skills: the built-in strategy plays the ball (:mod:`team_planner.planning.skills`: take it, shoot,
            pass, receive, clear) when no goal of a team's own strategy holds; False: the
            formation's slots alone.
    """

    robot_id: int
    mode: str = "robust"
    params: RobustParams = field(default_factory=lambda: TEAM_PARAMS)
    stale_timeout_s: float = 0.1
    tracking_margin_m: float = DEFAULT_TRACKING_MARGIN_M
    skills: bool = True

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if not np.isfinite(self.stale_timeout_s) or self.stale_timeout_s <= 0:
            raise ValueError(f"stale_timeout_s must be finite and > 0, got {self.stale_timeout_s!r}")
        if not np.isfinite(self.tracking_margin_m) or self.tracking_margin_m < 0:
            raise ValueError(f"tracking_margin_m must be finite and >= 0, got {self.tracking_margin_m!r}")


@dataclass(frozen=True, slots=True)
class Turn:
    """One agent's robust plan for a frame, ready for the planner (see :meth:`Agent.begin`)."""

    agent: Agent
    scene: Scene
    role: str
    target: complex
    keeper: bool
    params: RobustParams
    interval_s: float  # to the next frame, as the agent tracks the frame rate
    aim: complex = 0j  # where the planner drives: the target, or a dodge out of a moving opponent's way
    model: object = None  # the robot's own safety model when moving opponents concern it (Scene.moving_view)
    yields_to: tuple = ()  # ((z, velocity) of each moving team-mate of higher priority), complex m, m/s
    goal: Goal | None = None  # the strategy's order it follows (None: the formation's slot)
    goal_moved: bool = False  # the goal was moved to a legal point (off the ball, out of our area)
    dodge: bool = False  # ``aim`` steps out of a moving opponent's way (else it is the target or a held one)
    skill: bool = False  # ``goal`` is the built-in strategy's (team_planner.planning.skills), not a team's own


class Agent:
    """The planner of one robot, carried from world frame to world frame."""

    def __init__(self, config: AgentConfig):
        self.config = config
        self._state: RobotState | None = None
        self._assignment: coordination.Assignment | None = None
        self._cache = SceneCache()  # region models and offsets, for scenes this agent builds itself
        self._last_capture_s: float | None = None
        self._frame_s = DEFAULT_FRAME_S
        self._stopped = False
        self._unguided_for: tuple[RobustParams, RobustParams] | None = None
        self._own_view_until_s = -math.inf  # keeps its own view of moving opponents until then (Scene.moving_view)
        self._slot: tuple[str, complex] | None = None  # (role, target) of the last frame, as steadied
        self._goal: tuple[str, complex, complex] | None = None  # (role, planner goal, target) last frame; None: dodged
        self._yaw = 0.0  # the last command's yaw rate, rad/s
        self._out_rad = math.nan  # the way out of shapes the safety check last drove the robot along
        self._lined_up: Goal | None = None  # the goal with a heading the robot is lined up behind
        self._set_piece_at: tuple | None = None  # our set piece's robot nearest the ball, and where the ball lay
        self._barred: int | None = None  # our set piece's kicker, off the ball till another robot touches it
        self._kick_at: complex | None = None  # where the ball was when the last frame's command armed a kick
        self._params_for: dict[tuple, RobustParams] = {}  # settings by (speed, heading at arrival)
        self._sent: list[tuple[float, float, float]] = []  # (takes effect, capture clock s; forward m/s; yaw rad/s)
        self._effect_s = 0.0  # when this frame's command takes effect (capture clock, s)
        self._speed_mps = 0.0  # the forward speed it will have then (signed, m/s): what the safety check starts from

    def on_world(
        self,
        world: WorldState,
        alive: set[int] | None = None,
        team_previous: coordination.Assignment | None = None,
        delay_s: float = 0.0,
        scene: Scene | None = None,
        goal: Goal | None = None,
    ) -> RobotCommand:
        """The command answering ``world``; ``alive``: ids whose agent is live (None: all).

        ``delay_s``: how long after the frame's capture the command will take effect (transport
        both ways and compute, as the shell measures it). The robot keeps moving meanwhile, so the
        agent plans from where it will be then, along the arc of the observed velocity and yaw
        rate (:func:`predicted_pose`); a late brake would otherwise cost ``V * delay`` of the margin.

        ``team_previous``: the assignment the team published last (see :attr:`publishes`). The
        role hysteresis starts from it rather than from this agent's own history, so agents that
        skipped different frames still agree.

        ``scene``: the frame's :class:`Scene` when the caller hosts several agents (built once for
        all of them); None builds this agent's own.

        ``goal``: the team's own strategy's order for this robot while it holds (the shell drops
        it once ``valid_s`` has passed); None: the formation's slot. Either way the same rules
        hold: the planner moves a target out of shapes, off the field lines and out of the areas.
        """
        turn = self.begin(world, alive, team_previous, delay_s, scene, goal)
        if not isinstance(turn, Turn):
            return turn
        return self.plan(turn)

    def begin(self, world: WorldState, alive=None, team_previous=None, delay_s: float = 0.0, scene=None, goal=None):
        """:meth:`on_world` up to the robust planner: the command when nothing is left to plan
        (no planner, not in the frame, HALT, the paper mode), else the :class:`Turn` to plan,
        alone (:meth:`on_world`) or with other agents' (:func:`answer_together`)."""
        if self.config.mode == "none":  # the transport floor: nothing but the answer
            return self._halt(world.frame, "STOPPED", "planner none")
        me = next((r for r in world.robots if r.id == self.config.robot_id), None)
        if me is None:
            return self._halt(world.frame, "STOPPED", f"robot {self.config.robot_id} is not in world frame")
        self._track_frame_rate(world.capture_time_s)
        previous = team_previous if team_previous is not None else self._assignment
        scene = self.scene(world, scene)
        self._assignment = scene.assignment(alive, previous)
        role, slot_target = _role_and_target(self._assignment, me.id, complex(me.x_m, me.y_m))
        target = self._steady_slot(role, slot_target)
        goal_moved = False
        skill = goal is None and self.config.skills
        if skill:  # the built-in strategy's goal, through the same door
            goal = self._skill(world, me.id, target)
            skill = goal is not None
        if goal is not None:
            target, goal_moved = _goal_point(goal, scene, role == coordination.KEEPER)
        if world.game_state == "HALT":
            self._state = None  # restart from rest, at the observed pose
            return self._halt(world.frame, "HALT", "game state HALT", role, target)
        delay = min(max(delay_s, 0.0), MAX_DELAY_S)
        self._effect_s = world.capture_time_s + delay
        z, theta, driven = driven_pose(me, delay, self._in_flight(world.capture_time_s, delay), self.config.params)
        self._state = self._observed(z, theta, self._effect_s)
        self._speed_mps = _slower(driven, self._state)
        if self.config.mode == "paper":
            return self._paper(scene, me, role, target)
        keeper = role == coordination.KEEPER
        params = self._params(world.game_state, goal, world.game_team)
        if goal is not None and goal.heading_rad is not None:
            target = self._approach(goal, target, z)
        velocity = complex(me.vx_mps, me.vy_mps)
        hold = world.capture_time_s < self._own_view_until_s
        off_theirs = goal is not None and goal.keep_off_their_area
        off_ball = goal is not None and goal.avoid_ball
        aim, model, guided = scene.moving_view(me.id, keeper, z, velocity, target, params.max_decel_mps2, hold,
                                               off_theirs, off_ball)  # fmt: skip
        if model is not None and not hold:
            self._own_view_until_s = world.capture_time_s + OWN_VIEW_HOLD_S
        if model is None and (off_theirs or off_ball):  # a model of its own: planned alone, checked against it
            model = scene.safety_model(me.id, keeper, off_theirs, off_ball)
        if not guided:
            params = self._unguided(params)
        dodge = aim != target
        plays_ball = goal is not None and (bool(goal.kick_mps) or goal.dribbler)  # exactly there: no slew
        if not dodge and not plays_ball:
            aim = self._slewed_aim(scene, me.id, keeper, model, role, target)
        yields = _yields_to(self._assignment, me.id, world.robots)
        return Turn(self, scene, role, target, keeper, params, self._frame_s, aim, model, yields, goal, goal_moved,
                    dodge, skill)  # fmt: skip

    def plan(self, turn: Turn) -> RobotCommand:
        """This agent's :class:`Turn` planned on its own, and its command."""
        until = float(self._state.t_s[0]) + turn.interval_s
        robot = self.config.robot_id
        planned = turn.scene.plan(robot, turn.keeper, self._state, turn.aim, turn.params, until, turn.model)
        return self.finish(turn, *planned)

    def finish(self, turn: Turn, state: RobotState, command) -> RobotCommand:
        """The :class:`RobotCommand` of a planned :class:`Turn`, once :func:`jit_safety.safe_command`
        has passed it (or slowed or turned it so the robot can still stop); ``state`` is carried on."""
        start, forward, yaw = self._state, float(command.forward_speed_mps[0]), float(command.yaw_rate_radps[0])
        planned, step = yaw, YAW_ACCEL_RADPS2 * turn.interval_s
        yaw = min(max(yaw, self._yaw - step), self._yaw + step)
        velocity, heading, reason = complex(command.velocity_mps[0]), float(command.heading_rad[0]), ""
        safe_forward, safe_yaw, done = self._safe(turn, forward, yaw)
        if done == jit_safety.SAFE:
            self._out_rad = math.nan
        elif done == jit_safety.TURNED and abs(safe_forward) == jit_safety.WAY_OUT_MPS and safe_yaw == 0.0:
            self._out_rad = float(start.theta_rad[0]) + (0.0 if safe_forward > 0 else math.pi)
        if done != jit_safety.SAFE or yaw != planned:
            heading = float(start.theta_rad[0]) + safe_yaw * turn.interval_s
            velocity = safe_forward * complex(math.cos(heading), math.sin(heading))
            reached = _reached_mps(self._speed_mps, safe_forward, turn)  # the robot's speed when the frame ends
            state = evolve(state, speed_mps=np.array([-reached if state.reversed[0] else reached]))
            forward, yaw = safe_forward, safe_yaw
            reason = _SAFETY_REASONS.get(done, "")  # a dodge says so before a slowing, not before a turn or stop
        self._state = state
        self._yaw = yaw
        self._sent.append((self._effect_s, forward, yaw))
        self._goal = None if turn.dodge else (turn.role, complex(command.goal[0]), turn.target)
        return _command(
            self.config.robot_id,
            turn.scene.world.frame,
            velocity,
            heading,
            forward,
            yaw,
            MODE_NAMES[int(command.mode[0])],
            _reason_of(turn, command, reason, done),
            turn.role,
            complex(command.goal[0]),
            kick_of(turn.goal),
        )

    def _skill(self, world: WorldState, robot_id: int, slot_target: complex) -> Goal | None:
        """The built-in strategy's goal (:func:`skills.goal_for`); the kicker of our set piece keeps
        off the ball once it is in play until another robot has touched it (no double touch), and
        another robot plays it: every agent tells the kicker alike, from the frames."""
        self._note_set_piece(world)
        if self._barred == robot_id:
            return skills.keep_off(world, robot_id, slot_target)
        ball = None if world.ball is None else complex(world.ball.x_m, world.ball.y_m)
        committed = ball is not None and self._kick_at is not None and abs(ball - self._kick_at) < KICK_STILL_M
        goal = skills.goal_for(world, self._assignment, robot_id, committed, self._barred)
        self._kick_at = ball if goal is not None and goal.kick_mps else None
        return goal

    def _note_set_piece(self, world: WorldState) -> None:
        """Who kicked our set piece: the robot of ours nearest the ball in its last frame, once
        the ball is in play having moved from where it lay (a force start of an untaken one bars
        nobody); barred until a robot other than it touches the ball, or a new stoppage."""
        ball = None if world.ball is None else complex(world.ball.x_m, world.ball.y_m)
        if skills.our_set_piece(world) and ball is not None and world.robots:
            nearest = min(world.robots, key=lambda r: abs(complex(r.x_m, r.y_m) - ball))
            start = ball if self._set_piece_at is None else self._set_piece_at[1]  # where it lay to be kicked
            self._set_piece_at, self._barred = (nearest.id, start), None
            return
        if world.game_state != "RUNNING" or ball is None:
            self._set_piece_at = self._barred = None  # a stoppage
            return
        if self._set_piece_at is not None:  # the first frame in play
            kicker, at = self._set_piece_at
            self._barred = kicker if abs(ball - at) > SET_PIECE_MOVED_M else None
            self._set_piece_at = None
        if self._barred is not None and skills.touched_by_another(world, self._barred):
            self._barred = None

    def _steady_slot(self, role: str, target: complex) -> complex:
        """The slot's target, moving at most SLOT_SPEED_MPS while the robot keeps its role: at the
        formation's switch points (the ball by a defense area or a field line) a slot jumps to the
        other side of the ball or the area, and the robot would turn on the spot."""
        last = self._slot
        self._slot = (role, target)
        if last is None or last[0] != role or not role:
            return target
        step = SLOT_SPEED_MPS * self._frame_s
        gap = target - last[1]
        if abs(gap) > step:
            target = last[1] + gap * (step / abs(gap))
            self._slot = (role, target)
        return target

    def _slewed_aim(self, scene: Scene, robot_id: int, keeper: bool, model, role: str, target: complex) -> complex:
        """``target``, or a goal that moves at most GOAL_SPEED_MPS a second towards where the
        planner would move ``target`` out of the shapes (:func:`robust.reachable_target`) while
        the robot keeps its role: the nearest point out of a shape jumps from side to side as
        shapes come and go round it (a team-mate's disc, our area's corner), and a goal held still
        until it had to move jumped 0.3-0.5 m, frame after frame, along a shape chasing the ball."""
        if self._goal is None or self._goal[0] != role:
            return target
        _, last, last_target = self._goal
        pushed = complex(scene.reachable(robot_id, keeper, np.array([target]), model)[0])
        gap, step = pushed - last, GOAL_SPEED_MPS * self._frame_s
        if abs(gap) <= step:
            return target
        # A step on the way, where the planner would put it, if it gets nearer or the target itself
        # moves: a shape sweeping over a standing target would drag the goal along with it (an
        # opponent crossing a defender's slot took its goal 1.7 m along our area). A step the
        # shapes push back to under half its length, the new goal still far, is stuck behind one:
        # an attacker's goal stood on the far side of their area for 6 s while the ball went round
        # it. Else, while near the new one, the last goal if it is still free; else the new one.
        way, held = scene.reachable(robot_id, keeper, np.array([last + gap * (step / abs(gap)), last]), model)
        moved, nearer = abs(way - last), abs(gap) - abs(pushed - way)
        stuck = moved < 0.5 * step and abs(gap) > 2 * HOLD_M  # pushed back, far from the new one
        if moved <= 2 * step and not stuck and (nearer > 0 or abs(target - last_target) > STILL_M):
            return complex(way)
        return last if abs(gap) <= HOLD_M and held == last else target

    def _safe(self, turn: Turn, forward: float, yaw: float) -> tuple[float, float, int]:
        """:func:`jit_safety.safe_command` of the planner's ``(forward, yaw)`` for ``turn``."""
        model, skip = turn.scene.own_model(self.config.robot_id, turn.keeper, turn.model)
        _, _, hc, hf, _, _ = model.static_sets.compiled
        has_field, hx, hy, defense, _ = model.compiled[1]
        p, start = turn.params, self._state
        field = turn.scene.world.field
        mates = turn.yields_to + _movers_near(turn.scene.world.opponents, complex(start.z[0]), field.robot_radius_m)
        mates_z = np.array([m[0] for m in mates], dtype=complex)
        mates_v = np.array([m[1] for m in mates], dtype=complex)
        clear = 2 * field.robot_radius_m + turn.scene.tracking_margin_m
        band_from = hc.shape[2] - turn.scene.placement_band()  # the band's discs are the frame's last shapes
        return jit_safety.safe_command(
            complex(start.z[0]), float(start.theta_rad[0]), self._speed_mps, forward, yaw, self._out_rad,
            turn.interval_s,
            p.max_decel_mps2, p.max_accel_mps2, p.max_yaw_rate_radps, hc, hf, 0, skip, band_from, has_field, hx, hy,
            defense, mates_z, mates_v, clear,
        )  # fmt: skip

    @property
    def assignment(self) -> coordination.Assignment | None:
        """The team assignment of the last frame."""
        return self._assignment

    def publishes(self, alive: set[int]) -> bool:
        """Whether this agent publishes the team's assignment: the live agent of lowest id does."""
        return self.config.robot_id == min(alive | {self.config.robot_id})

    def stale(self, frame: int, silence_s: float) -> RobotCommand:
        """A stop command when no world frame has come for ``silence_s`` (>= the timeout)."""
        self._state = None  # the robot brakes; resume from what the next frame shows
        role, target = _role_and_target(self._assignment, self.config.robot_id, 0j)
        return self._halt(frame, "STALE", f"no world frame for {silence_s * 1e3:.0f} ms", role, target)

    # -- planning ------------------------------------------------------------------------------

    def scene(self, world: WorldState, shared: Scene | None = None) -> Scene:
        """``shared`` when it was built with this agent's margins, else a scene of its own."""
        margins = (self.config.params.margin_m, self.config.tracking_margin_m)
        if shared is not None and shared.world is world and (shared.margin_m, shared.tracking_margin_m) == margins:
            return shared
        return Scene(world, *margins, self._cache)

    def _paper(self, scene: Scene, me, role: str, target: complex) -> RobotCommand:
        """The paper's flow as it stands: no margin, no braking, one Euler step per h."""
        world = scene.world
        flow = self._params(world.game_state, None, world.game_team).flow
        radius = world.field.robot_radius_m
        physical = scene.physical(self.config.robot_id).inflated(radius)
        obstacles = Obstacles.concat(physical, scene.region(role == coordination.KEEPER).plates)
        steps = max(1, round(self._frame_s / flow.step_s))
        z, theta, start = complex(me.x_m, me.y_m), me.theta_rad, me.theta_rad
        for _ in range(steps):
            s = paper_step(z, theta, target, obstacles, flow)
            z, theta = complex(s.z[0]), float(s.theta_rad[0])
        velocity = complex(s.velocity_mps[0])
        yaw = float(wrap_angle(theta - start)) / (steps * flow.step_s)
        return _command(self.config.robot_id, world.frame, velocity, theta, abs(velocity), yaw, "OK", "", role, target)

    def safety_model(self, world: WorldState, role: str):
        """What this robot's robust planner avoids in ``world`` when it plays ``role`` (the recorder
        draws the same): see :meth:`Scene.safety_model`."""
        return self.scene(world).safety_model(self.config.robot_id, role == coordination.KEEPER)

    def _unguided(self, params: RobustParams) -> RobustParams:
        """``params`` without the grid guide (a mover is near), made once per ``params``."""
        if not params.guide:
            return params
        if self._unguided_for is None or self._unguided_for[0] is not params:
            self._unguided_for = (params, replace(params, guide=False))
        return self._unguided_for[1]

    def _params(self, game_state: str, goal: Goal | None = None, game_team: str | None = None) -> RobustParams:
        """The planner's settings for the frame: the game state's speed limit, a goal's own limit
        and heading at arrival (forwards only then: a robot backing in arrives facing away)."""
        params = self.config.params
        speed = params.flow.V_mps
        ours_placing = game_state == "BALL_PLACEMENT" and game_team == "ours"  # the rules: no STOP speed
        if game_state in coordination.SLOW_STATES and not ours_placing:
            speed = min(speed, STOP_SPEED_MPS)
        heading = None
        if goal is not None:
            speed = min(speed, goal.max_speed_mps or speed)
            heading = goal.heading_rad
        if speed == params.flow.V_mps and heading is None:
            return params
        key = (speed, heading)
        cached = self._params_for.get(key)
        if cached is None:
            flow = replace(params.flow, V_mps=speed)
            extra = {} if heading is None else {"final_heading_rad": heading, "reverse": False}
            cached = self._params_for[key] = replace(params, flow=flow, **extra)
            if len(self._params_for) > 64:  # a strategy streaming headings: keep the newest few
                self._params_for.pop(next(iter(self._params_for)))
        return cached

    def _approach(self, goal: Goal, target: complex, z: complex) -> complex:
        """Where to drive for a goal with a heading: ``target`` (the goal, legal) once the robot
        is lined up behind it (within LINED_UP_RAD, seen along the heading) or within NEAR_GOAL_M,
        else APPROACH_M behind it (from in front or beside it, by a point as far to its side
        first), so the robot arrives driving along the heading and the turn on the spot at
        arrival is a small one. Lined up stays lined up for the same goal."""
        along = complex(math.cos(goal.heading_rad), math.sin(goal.heading_rad))
        local = (z - target) / along  # the robot seen from the goal, the heading along +x
        if self._lined_up == goal:
            return target
        behind = local.real < 0 and abs(math.atan2(local.imag, -local.real)) < LINED_UP_RAD
        if behind or abs(local) < NEAR_GOAL_M:
            self._lined_up = goal
            return target
        self._lined_up = None
        if local.real > -APPROACH_M / 2:  # beside or in front of it: round it on the robot's side first
            return target + APPROACH_M * along * complex(-1.0, math.copysign(1.0, local.imag))
        return target - APPROACH_M * along

    def _observed(self, z: complex, theta: float, t_s: float) -> RobotState:
        """The planner state at the observed pose: speed, progress and detours carry over."""
        if self._state is None:
            return initial_state(np.array([z]), np.array([theta]), 0.0, t_s)
        return evolve(self._state, z=np.array([z]), theta_rad=np.array([theta]), t_s=np.array([t_s]))

    def _track_frame_rate(self, capture_s: float) -> None:
        if self._last_capture_s is not None and capture_s > self._last_capture_s:
            # smoothed, so one late frame does not change the planned interval much
            self._frame_s = 0.8 * self._frame_s + 0.2 * min(capture_s - self._last_capture_s, 0.1)
        self._last_capture_s = capture_s

    def _in_flight(self, capture_s: float, delay_s: float) -> tuple:
        """This agent's commands that take effect after ``capture_s`` and within ``delay_s``:
        ``(after_s, forward_mps, yaw_radps)``, seconds after the capture, in order."""
        self._sent = [c for c in self._sent if c[0] > capture_s]  # the robot drove the others already
        return tuple((e - capture_s, f, y) for e, f, y in self._sent if e - capture_s < delay_s)

    def _halt(self, frame: int, status: str, reason: str, role: str = "", target: complex = 0j) -> RobotCommand:
        self._yaw = 0.0
        self._sent.clear()  # a stop: from the observed motion on, as after any unknown command
        return _command(self.config.robot_id, frame, 0j, 0.0, 0.0, 0.0, status, reason, role, target)


_SAFETY_REASONS = {
    jit_safety.SLOWED: "slowed to be able to stop in time",
    jit_safety.TURNED: "turned to be able to stop in time",
    jit_safety.TRAPPED: "braking hard: no command could stop in time",
}
MOVING_MPS = 0.05  # a team-mate slower than this stands: its disc is all there is to yield to
MOVER_MPS = moving.STILL_MPS  # every opponent the moving view sweeps (a world model publishes a still one at 0:
# frames.OPPONENT_STILL_MPS); at 0.2 m/s two strikers creeping at 0.16 m/s were swept, not kept clear of, and our
# robot escaping their sweep backwards drove into them at 1 m/s (bench game seed 20)
MOVER_REACH_M = 1.5  # the safety check looks at moving opponents this near (braking from 3 m/s at 3 m/s² takes 1.5 m)


def _slower(driven_mps: float, state: RobotState) -> float:
    """The forward speed the safety check starts from (signed): the slower of the robot's, driven
    over the commands in flight (:func:`driven_pose`), and the one the planner carried from its own
    plans. The carried one stayed up while a robot braked harder than the planner plans (6 m/s^2
    to its 3): for 18 frames the check had a standing robot still moving into an oncoming one. The
    driven one alone lost a robot its way out of a placement band (its speed the simulator's,
    frame by frame, the way out re-chosen from a crawl each frame)."""
    carried = -float(state.speed_mps[0]) if state.reversed[0] else float(state.speed_mps[0])
    return carried if abs(carried) < abs(driven_mps) else driven_mps


def _reached_mps(start_mps: float, command_mps: float, turn: Turn) -> float:
    """The forward speed a robot at ``start_mps`` reaches by the end of the frame when sent
    ``command_mps``, changing at most as the planner's limits allow (a stop takes several frames)."""
    return _ramped_mps(start_mps, command_mps, turn.interval_s, turn.params)


def _ramped_mps(start_mps: float, command_mps: float, dt_s: float, params: RobustParams) -> float:
    """``start_mps`` moved towards ``command_mps`` for ``dt_s`` at ``params``' acceleration, or
    its deceleration while the speed comes down."""
    change = command_mps - start_mps
    rate = params.max_decel_mps2 if start_mps * change < 0 else params.max_accel_mps2
    return start_mps + math.copysign(min(abs(change), rate * dt_s), change)


def priority(assignment: coordination.Assignment | None, robot_id: int) -> int:
    """The rank every agent gives ``robot_id`` (lower goes first): a robot with no slot (its agent
    is gone: it cannot yield) -1, the keeper 0, then the field slots in their order of priority
    (attacker, central defender, ...: :data:`coordination.FIELD_SLOTS`)."""
    return _ranks(assignment).get(robot_id, -1)


def _ranks(assignment: coordination.Assignment | None) -> dict[int, int]:
    """:func:`priority` of every robot with a slot."""
    if assignment is None:
        return {}
    return {rid: _SLOT_RANK[slot.name] for rid, slot in zip(assignment.robot_ids, assignment.slots, strict=True)}


_SLOT_RANK = {coordination.KEEPER: 0} | {name: 1 + k for k, name in enumerate(coordination.FIELD_SLOTS)}


def _yields_to(assignment, robot_id: int, robots) -> tuple:
    """The moving team-mates ``robot_id`` yields to (higher :func:`priority`): ((z, velocity), ...)."""
    ranks = _ranks(assignment)
    mine = ranks.get(robot_id, -1)
    return tuple(
        (complex(r.x_m, r.y_m), complex(r.vx_mps, r.vy_mps))
        for r in robots
        if r.id != robot_id and ranks.get(r.id, -1) < mine and math.hypot(r.vx_mps, r.vy_mps) > MOVING_MPS
    )


def _movers_near(opponents, z: complex, radius_m: float) -> tuple:
    """The moving opponent robots within MOVER_REACH_M of ``z``, ((z, velocity), ...), that the
    safety check keeps clear of as it does team-mates (each braking along its velocity): inside an
    opponent's swept shape a robot may move anywhere that goes no deeper in it, and one squeezed
    between two movers drove into the real one (bench goals seed 1, at 0.48 m/s). Robot-sized
    shapes only (a world model's swept ellipse is no wider than a robot and its margins)."""
    return tuple(
        (complex(o.x_m, o.y_m), complex(o.vx_mps, o.vy_mps))
        for o in opponents
        if math.hypot(o.vx_mps, o.vy_mps) > MOVER_MPS
        and o.shape.b_m <= 2 * radius_m
        and abs(complex(o.x_m, o.y_m) - z) < MOVER_REACH_M
    )


def _reason_of(turn: Turn, command, safety: str, done: int) -> str:
    """The command's reason: the safety check's turn or stop first (", dodging" if the robot was
    stepping out of a moving opponent's way), then a dodge, then the check's slowing, then a moved
    target; under a goal, ``goal`` before it (``goal moved``: its point was not legal), ``skill``
    (``skill moved``) under the built-in strategy's."""
    dodging = turn.dodge
    if safety and done != jit_safety.SLOWED:
        reason = safety + (DODGING if dodging else "")
    else:
        reason = safety if safety and not dodging else _reason(turn, command)
    if turn.goal is None:
        return reason
    moved = turn.goal_moved or bool(command.goal_adjusted[0])
    head = (SKILL if turn.skill else GOAL) + (" moved" if moved else "")
    return head + (": " + reason if reason else "")


GOAL, GOAL_MOVED = "goal", "goal moved"  # a command's reason under a goal begins so
SKILL = "skill"  # ... and under the built-in strategy's ("skill moved": its point was not legal)


DODGING = ", dodging"  # after a safety turn or stop while the robot steps out of a moving opponent's way


def _reason(turn: Turn, command) -> str:
    if turn.dodge:
        return "stepping out of a moving opponent's way"
    held = turn.aim != turn.target  # on the way to a target moved out of a shape (Agent._slewed_aim)
    return "target moved out of an obstacle" if command.goal_adjusted[0] or held else ""


def answer_together(agents: list[Agent], world: WorldState, alive, team_previous, delays_s, scene: Scene,
                    goals: dict | None = None):  # fmt: skip
    """:meth:`Agent.on_world` of every agent a process hosts, in order: the robust field players
    that share the frame's scene, parameters and frame interval are planned in one kernel call
    per set of equal parameters (:meth:`Scene.plan_together`: each its own obstacles, the same
    answers), the rest one by one.
    ``goals``: robot id -> the :class:`Goal` that holds for it."""
    goals = goals or {}
    if len(agents) > 1:
        scene.share()
    turns = [a.begin(world, alive, team_previous, d, scene, goals.get(a.config.robot_id))
             for a, d in zip(agents, delays_s, strict=True)]  # fmt: skip
    done = {}
    for group in _alike([t for t in turns if isinstance(t, Turn) and not t.keeper and t.scene is scene
                         and t.model is None]):  # fmt: skip
        if len(group) > 1:
            states = [t.agent._state for t in group]
            until = max(float(s.t_s[0]) for s in states) + group[0].interval_s
            ids = [t.agent.config.robot_id for t in group]
            planned = scene.plan_together(ids, states, [t.aim for t in group], group[0].params, until)
            done |= {id(t): t.agent.finish(t, *result) for t, result in zip(group, planned, strict=True)}
    commands = []
    for agent, turn in zip(agents, turns, strict=True):
        if not isinstance(turn, Turn):
            commands.append(turn)
        elif id(turn) in done:
            commands.append(done[id(turn)])
        else:
            commands.append(agent.plan(turn))
    return commands


def _alike(turns: list[Turn]) -> list[list[Turn]]:
    """``turns`` in groups of equal parameters and frame interval, in order (one kernel call
    each: a robot near a moving team-mate plans without the grid guide, and half the field
    players were planned one by one for it)."""
    groups: list[list[Turn]] = []
    for t in turns:
        group = next((g for g in groups if g[0].params == t.params and g[0].interval_s == t.interval_s), None)
        if group is None:
            groups.append([t])
        else:
            group.append(t)
    return groups


NO_KICK = (0.0, False, False)


def kick_of(goal: Goal | None) -> tuple[float, bool, bool]:
    """What a command arms for ``goal``: ``(kick_mps, chip, dribbler)``, the kick capped at
    KICK_CAP_MPS; none without a goal (the formation never kicks)."""
    if goal is None:
        return NO_KICK
    return (min(goal.kick_mps or 0.0, KICK_CAP_MPS), goal.chip and bool(goal.kick_mps), goal.dribbler)


def _goal_point(goal: Goal, scene: Scene, keeper: bool) -> tuple[complex, bool]:
    """Where the robot drives for ``goal`` and whether that moved it: the rules' limits first
    (:func:`legal_goal`), then out of the field lines and areas as the planner keeps its own
    targets (:func:`robust.reachable_target` in the robot's region); the shapes, which move
    from frame to frame, the planner's own target rule takes care of."""
    point, moved = legal_goal(goal, scene.world, keeper)
    inside, pushed = reachable_target(point, scene.region(keeper, goal.keep_off_their_area))
    return complex(inside[0]), moved or bool(pushed[0])


def legal_goal(goal: Goal, world: WorldState, keeper: bool) -> tuple[complex, bool]:
    """``goal``'s point, and whether it had to move, before the planner moves it out of shapes,
    field lines and areas (:func:`robust.reachable_target`): out of our defense area for the
    keeper unless ``goal.keeper_in_area``, and 0.5 m plus the radius off the ball if the goal
    asks to keep off it (a little more: the planner's soft outline)."""
    point, moved = complex(goal.x_m, goal.y_m), False
    f = world.field
    margin = f.robot_radius_m + DEFAULT_TRACKING_MARGIN_M + TEAM_PARAMS.margin_m
    if keeper and not goal.keeper_in_area:
        half = f.length_m / 2
        front, side = -half + f.defense_depth_m + margin, f.defense_width_m / 2 + margin
        if point.real < front and abs(point.imag) < side:  # out by the nearer of the front and the side
            if front - point.real <= side - abs(point.imag):
                point = complex(front, point.imag)
            else:
                point = complex(point.real, math.copysign(side, point.imag))
            moved = True
    if goal.avoid_ball and world.ball is not None:
        ball = complex(world.ball.x_m, world.ball.y_m)
        clear = coordination.STOP_DISTANCE_M + margin
        if abs(point - ball) < clear:
            away = point - ball if point != ball else complex(-1.0, 0.0)  # from the ball towards our goal
            point, moved = ball + clear * away / abs(away), True
    return point, moved


def predicted_pose(robot, delay_s: float) -> tuple[complex, float]:
    """Where ``robot`` (a wire :class:`Robot`) will be ``delay_s`` after its capture: position (m,
    complex) and heading (rad).

    It drives our commands, a forward speed and a yaw rate held between frames, so it follows the
    arc of its observed velocity and yaw rate: the chord is ``v t sinc(w t / 2)`` turned by half
    the turn. A straight line would miss a robot turning at 3 rad/s at 1.5 m/s by 2 cm after 0.1 s.
    """
    half = 0.5 * robot.yaw_rate_radps * delay_s
    chord = (math.sin(half) / half if half else 1.0) * delay_s
    velocity = complex(robot.vx_mps, robot.vy_mps)
    z = complex(robot.x_m, robot.y_m) + velocity * chord * complex(math.cos(half), math.sin(half))
    return z, robot.theta_rad + 2.0 * half


def driven_pose(robot, delay_s: float, in_flight: tuple, params: RobustParams) -> tuple[complex, float, float]:
    """Where ``robot`` (a wire :class:`Robot`) will be ``delay_s`` after its capture, driving the
    commands ``in_flight``: ``(after_s, forward_mps, yaw_radps)`` that take effect within that
    time, seconds after the capture, in order. Position (m, complex), heading (rad) and forward
    speed (m/s, signed along the heading; see :func:`_slower`).

    Up to the first of them it keeps its observed forward speed and yaw rate; from each on, it
    turns at that command's yaw rate and changes its forward speed towards the command's at
    ``params``' acceleration or deceleration, as the robots (and the simulator) drive. With none
    in flight, :func:`predicted_pose`. Holding the observed motion over 60 ms of latency, a robot
    swung its heading back and forth at full yaw rate (each frame undoing turns still on their
    way) and ran into a standing robot at 0.29 m/s.
    """
    z, theta = complex(robot.x_m, robot.y_m), robot.theta_rad
    speed = (complex(robot.vx_mps, robot.vy_mps) * complex(math.cos(theta), -math.sin(theta))).real  # signed
    if not in_flight:
        return (*predicted_pose(robot, delay_s), speed)
    command, yaw, t = speed, robot.yaw_rate_radps, 0.0
    for after_s, forward, turn in (*in_flight, (delay_s, command, 0.0)):
        end = min(after_s, delay_s)
        while t < end - 1e-9:
            dt = min(PREDICTION_STEP_S, end - t)
            after = _ramped_mps(speed, command, dt, params)
            mid = theta + 0.5 * yaw * dt  # the step's chord, close enough to the arc at 1/240 s
            z += 0.5 * (speed + after) * dt * complex(math.cos(mid), math.sin(mid))
            theta, speed, t = theta + yaw * dt, after, t + dt
        command, yaw = forward, turn
    return z, theta, speed


def _role_and_target(assignment, robot_id: int, fallback: complex) -> tuple[str, complex]:
    slot = None if assignment is None else assignment.slot_of(robot_id)
    return ("", fallback) if slot is None else (slot.role, slot.target)


def _command(robot_id, frame, velocity, heading, forward, yaw, status, reason, role, target,
             kick=NO_KICK) -> RobotCommand:  # fmt: skip
    """A :class:`RobotCommand` (compute and publish times, source and seq 0: the shell stamps
    them), built through its slots' own setters: the frozen ``__init__`` costs three times as
    much, every frame. ``kick``: ``(kick_mps, chip, dribbler)``."""
    command = object.__new__(RobotCommand)
    values = (robot_id, frame, velocity.real, velocity.imag, heading, forward, yaw, 0.0, status, reason[:64], role,
              target.real, target.imag, 0.0, 0, 0, *kick)  # fmt: skip
    for set_field, value in zip(_COMMAND_SETTERS, values, strict=True):
        set_field(command, value)
    return command


_COMMAND_SETTERS = tuple(getattr(RobotCommand, f.name).__set__ for f in fields(RobotCommand))
