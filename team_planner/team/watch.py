"""What ``sim`` sees of the team, frame by frame, and the lines it prints about it.

The watcher stays cheap, so it never limits the team: world frames and events wait in Zenoh's
own queues (no Python on Zenoh's threads) and are read in its loop; only commands run a Python
callback, for their arrival time. Of a world frame it reads only the frame number and the
publication time, of a command the fields its summary shows (:func:`protocol.decode_world_head`,
:func:`protocol.decode_command_head`); the newest world frame is decoded in full only when a robot's distance to
its target is asked for. So it counts as rejected only samples whose type, version or those
fields are wrong.

Its memory stays bounded however long the team runs: it holds the newest :data:`OPEN_FRAMES`
frames one by one (their answers may still come; the progress line and the silent-robot check
read them), and folds each older frame into :class:`Settled`'s counts and a bounded
:class:`team_planner.planning.stats.Samples` of latencies. Keeping every frame's answers for the summary
grew it by ~12 MB every 300 s at 60 Hz.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from team_planner.planning.protocol import (
    CONTACT_KINDS,
    ProtocolError,
    caused_by_us,
    decode_command_head,
    decode_event,
    decode_world,
    decode_world_head,
    robot_label,
)
from team_planner.planning.stats import Samples

MIN_ANSWERED = 0.1  # of the last second's frames, per robot: fewer and the team has stopped hearing it
CONTACT_LOG_MAX = 20  # contacts named in the summary; the counts go on
CALL_LOG_MAX = 40  # the built-in referee's calls named in the summary
# frames held one by one: 34 s at 60 Hz, 8.5 s at 240 frames/s (--speed 4); an answer later than
# that answers nothing anyway, and the progress line and the last second's check read fewer
OPEN_FRAMES = 2048


@dataclass
class Settled:
    """Frames that left the watcher's window, summed up: all the summary needs of them."""

    frames: int = 0
    answered_by_all: int = 0  # frames every agent answered
    commands: int = 0  # first answers, all frames and robots together
    latency_ms: Samples = field(default_factory=Samples)  # publish to last command, of frames answered by all

    def add(self, published_s: float, answers: dict[int, float], robots: int) -> None:
        """One frame published at ``published_s`` and its first answer per robot (receive times)."""
        self.frames += 1
        self.commands += len(answers)
        if len(answers) >= robots:
            self.answered_by_all += 1
            self.latency_ms.append(1e3 * (max(answers.values()) - published_s))


@dataclass
class Watch:
    """What this process sees of the team, frame by frame."""

    robots: int
    team: str = "blue"  # ours: names robots B3 / Y4 in the lines it prints
    published: dict[int, float] = field(default_factory=dict)  # open frame -> publish wall time, oldest first
    answers: dict[int, dict[int, float]] = field(default_factory=dict)  # frame -> robot -> receive time
    settled: Settled = field(default_factory=Settled)  # the frames before the open ones
    last_world_payload: bytes | None = None  # decoded only when asked for (last_world)
    _last_world: tuple = (None, None)  # (payload, its WorldState): the last one decoded
    contacts: dict[str, int] = field(default_factory=dict)
    contact_log: list[str] = field(default_factory=list)  # "t=2.66 s: B4 ran into Y4 at ...", the first few
    fouls: int = 0  # events the verdict holds against the team (protocol.caused_by_us)
    foul_log: list[str] = field(default_factory=list)  # the first few, as contact_log
    role: dict[int, str] = field(default_factory=dict)  # robot -> its latest role
    role_changes: list[str] = field(default_factory=list)  # "B2 attacker" since the last progress line
    rejected: int = 0
    stale_stops: int = 0
    first_gap_m: dict[int, float] = field(default_factory=dict)  # robot -> distance to its first target
    target: dict[int, complex] = field(default_factory=dict)  # robot -> its latest target
    lost: dict[int, str] = field(default_factory=dict)  # robot -> why its agent is gone
    score: dict[str, int] | None = None  # {"ours": n, "theirs": m} in a game (sim --game), else None
    calls: list[str] = field(default_factory=list)  # the referee's calls, "t=12.30 s: goal ours", the first few
    rejoined: int = 0  # tokens that vanished and came back (a link that timed out on a starved machine)
    first_answer_s: float | None = None  # wall time of the first command for a world frame
    first_capture_s: float | None = None  # capture time of the first world frame: field time counts from it

    def gap_m(self, robot_id: int) -> float | None:
        """Distance from the robot (newest world frame) to its latest target, m."""
        world = self.last_world()
        me = next((r for r in world.robots if r.id == robot_id), None) if world is not None else None
        if me is None or robot_id not in self.target:
            return None
        return abs(complex(me.x_m, me.y_m) - self.target[robot_id])

    def last_world(self):
        """The newest world frame in full, or None (none yet, or it does not decode)."""
        payload = self.last_world_payload
        if payload is not None and self._last_world[0] is not payload:
            try:
                self._last_world = (payload, decode_world(payload))
            except ProtocolError:
                self._last_world = (payload, None)
        return self._last_world[1]

    def latencies_ms(self, frames) -> np.ndarray:
        """Publish-to-last-command latency of the open ``frames`` every agent answered, ms."""
        done = [f for f in frames if len(self.answers.get(f, ())) >= self.robots]
        return np.array([1e3 * (max(self.answers[f].values()) - self.published[f]) for f in done])

    def settle(self, keep: int = OPEN_FRAMES) -> None:
        """Fold all but the newest ``keep`` open frames into :attr:`settled`, with the answers
        to them and to any older frame this watcher never saw published."""
        while len(self.published) > keep:
            frame, published_s = next(iter(self.published.items()))  # frames come in order: the oldest
            del self.published[frame]
            self.settled.add(published_s, self.answers.pop(frame, {}), self.robots)
            while self.answers and next(iter(self.answers)) < frame:
                del self.answers[next(iter(self.answers))]
        while len(self.answers) > 2 * max(keep, OPEN_FRAMES):  # answers to frames that never came
            del self.answers[next(iter(self.answers))]

    def totals(self) -> Settled:
        """:attr:`settled` and the open frames together: the whole run so far."""
        whole = copy.deepcopy(self.settled)
        for frame, published_s in self.published.items():
            whole.add(published_s, self.answers.get(frame, {}), self.robots)
        return whole


def drain(watch: Watch, subs) -> None:
    """Take every sample that arrived."""
    for _, payload, w in _decoded(subs["world"], decode_world_head, watch):
        watch.published[w.frame] = w.publish_time_s
        watch.last_world_payload = payload
        if watch.first_capture_s is None and (world := watch.last_world()) is not None:
            watch.first_capture_s = world.capture_time_s  # a field's vision stamps the epoch, the simulator 0
    for arrival, _, c in _decoded(subs["commands"], decode_command_head, watch):
        if c.status == "STALE":
            # a stop for want of frames carries the last frame's number but answers nothing: counted
            # as an answer it would move that frame's latency to the stop's arrival (the last frame of
            # every run, ~0.7 s late, once the world model had gone)
            watch.stale_stops += c.frame > 0
            continue
        watch.answers.setdefault(c.frame, {}).setdefault(c.robot_id, arrival)  # the first answer counts
        if c.frame > 0 and watch.first_answer_s is None:
            watch.first_answer_s = arrival
        if c.frame > 0:
            watch.target[c.robot_id] = complex(c.target_x_m, c.target_y_m)
            if watch.role.setdefault(c.robot_id, c.role) != c.role:
                watch.role[c.robot_id] = c.role
                watch.role_changes.append(f"{robot_label(c.robot_id, watch.team)} {c.role}")
            if c.robot_id not in watch.first_gap_m and (gap := watch.gap_m(c.robot_id)) is not None:
                watch.first_gap_m[c.robot_id] = gap
    for _, _, e in _decoded(subs["events"], decode_event, watch):
        watch.contacts[e.kind] = watch.contacts.get(e.kind, 0) + 1
        if e.kind in CONTACT_KINDS and len(watch.contact_log) < CONTACT_LOG_MAX:
            watch.contact_log.append(f"t={e.time_s:.2f} s: {e.detail}")
        if e.kind in ("goal", "referee"):
            _referee_call(watch, e)
        if caused_by_us(e):
            watch.fouls += 1
            if len(watch.foul_log) < CONTACT_LOG_MAX:
                watch.foul_log.append(f"t={e.time_s:.2f} s: {e.detail}")
    watch.settle()


def _referee_call(watch: Watch, e) -> None:
    """A goal counts for the team its detail names first ("ours scored: ..."); every call is logged."""
    if e.kind == "goal":
        watch.score = {"ours": 0, "theirs": 0} if watch.score is None else watch.score
        scorer = e.detail.split()[0]
        if scorer in watch.score:
            watch.score[scorer] += 1
    if len(watch.calls) < CALL_LOG_MAX:
        watch.calls.append(f"t={e.time_s:.2f} s: {e.detail}")


def _decoded(inbox, decode, watch: Watch):
    """``(arrival_s, payload, message)`` of each good sample in ``inbox``; bad ones are counted."""
    for arrival, payload in inbox.drain():
        try:
            yield arrival, payload, decode(payload)
        except ProtocolError:
            watch.rejected += 1


def progress_line(watch: Watch, frames: list[int], seconds: float) -> str:
    """One line a second: world time and the ball, the roles that changed since the last line,
    then how the team keeps up and the contacts so far (``fouls``: those held against us).
    Takes :attr:`Watch.role_changes`."""
    answered = sum(len(watch.answers.get(f, ())) for f in frames)
    lat = watch.latencies_ms(frames)
    p50, p99 = (np.percentile(lat, 50), np.percentile(lat, 99)) if len(lat) else (float("nan"),) * 2
    contacts = sum(v for k, v in watch.contacts.items() if k in CONTACT_KINDS)
    changes, watch.role_changes = watch.role_changes, []
    scene, roles = _scene(watch.last_world(), watch.first_capture_s), ", ".join(dict.fromkeys(changes))
    return (
        f"{scene}  roles: {roles or 'as before'}  |  "
        f"{len(frames) / seconds:5.1f} frames/s  {answered / max(len(frames), 1):4.1f} commands/frame  "
        f"latency p50 {p50:5.2f} ms p99 {p99:5.2f} ms  |  contacts {contacts}, fouls {watch.fouls}"
        + (_game(watch) if watch.score is not None else "")
    )


def _game(watch: Watch) -> str:
    """``  |  FREE_KICK theirs, score 1:0`` (ours first): the newest frame's game state and the score."""
    world = watch.last_world()
    state = "-" if world is None else " ".join(filter(None, (world.game_state, world.game_team)))
    return f"  |  {state}, score {watch.score['ours']}:{watch.score['theirs']}"


def _scene(world, first_capture_s: float | None) -> str:
    """Field time (since the first frame) and the ball of the newest frame:
    ``t=  4.0 s  ball (-1.23, +0.40) m 2.1 m/s``."""
    if world is None:
        return "t=    - s  no world yet"
    b = world.ball
    ball = "no ball" if b is None else f"ball ({b.x_m:+5.2f}, {b.y_m:+5.2f}) m {np.hypot(b.vx_mps, b.vy_mps):3.1f} m/s"
    return f"t={field_time_s(world, first_capture_s):5.1f} s  {ball}"


def field_time_s(world, first_capture_s: float | None) -> float:
    """Seconds of capture time from the first frame to ``world`` (0 before any)."""
    return 0.0 if first_capture_s is None else world.capture_time_s - first_capture_s


def silent_robots(watch: Watch, frames: list[int], robots: int) -> list[int]:
    """Robots that answered fewer than :data:`MIN_ANSWERED` of ``frames``: the team stopped hearing them.

    An agent short of CPU answers the newest frame it can and skips the others, so a share well
    below 1 is a slow machine, not a dead agent; a robot with (almost) no commands is one.
    """
    counts = [sum(robot in watch.answers.get(f, ()) for f in frames) for robot in range(robots)]
    return [robot for robot, n in enumerate(counts) if n < MIN_ANSWERED * len(frames)]


def summary_line(s: dict) -> str:
    lat = s["latency_ms"]
    contacts = ", ".join(f"{k} {v}" for k, v in s["contacts"].items())
    verdict = "ok" if s["ok"] else f"FAILED: {'; '.join(why_failed(s))}"
    processes = -(-s["robots"] // s["agents_per_process"])
    layout = f" in {processes} process{'es' * (processes != 1)}" if s["agents_per_process"] > 1 else ""
    start = s["startup_s"]
    first = f", first command {start['first_command_s']:.1f} s after start" if "first_command_s" in start else ""
    return (
        f"sim: {s['robots']} agents{layout}, {s['frames']} frames in {s['wall_time_s']:.1f} s{first}, "
        f"{100 * s['frames_answered_by_all']:.1f}% answered by every agent, "
        f"{s['commands_per_frame']:.2f} commands/frame, "
        f"latency p50 {lat['p50']} ms p99 {lat['p99']} ms max {lat['max']} ms; contacts: {contacts}; "
        + (f"score: ours {s['score']['ours']} : {s['score']['theirs']} theirs; " if "score" in s else "")
        + verdict
    )


def why_failed(s: dict) -> list[str]:
    """What made a run fail, most serious first, each with its evidence."""
    why = [f"died: {', '.join(s['died'])}"] if s["died"] else []
    why += [f"silent robots: {', '.join(map(str, s['silent']))}"] if s["silent"] else []
    if s["fouls"]:
        shown = "; ".join(s["foul_events"][:3]) + ("; ..." if s["fouls"] > 3 else "")
        what = "a contact one ran into, a field line or defense area"
        why.append(f"{s['fouls']} foul{'s' * (s['fouls'] != 1)} by our robots ({what}): {shown}")
    bad_exits = {name: code for name, code in s["exit_codes"].items() if code not in (0, None)}
    why += [f"exit codes {bad_exits}"] if bad_exits else []
    return why or ["no world frames"]


def short_of_cpu(s: dict) -> str | None:
    """A hint when the agents skipped many frames though none died: the machine is short of CPU."""
    share = s["recent_commands_per_frame"] / s["robots"]  # a slow start alone (a cold cache) is no shortage
    if s["died"] or s["silent"] or share >= 0.9:
        return None
    return (
        f"note: each agent answered {100 * share:.0f}% of the last 10 s of frames (it takes the newest and "
        f"skips the rest when it falls behind): this machine is short of CPU for {s['robots']} agents at "
        f"{s['rate_hz']:g} Hz; fewer robots or a lower --rate keep up (docs/benchmarks.md, The team)"
    )
