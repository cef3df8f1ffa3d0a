"""Recorded SSL games: the log format read and written, and ``world-model --source log`` replaying one."""

from __future__ import annotations

import json
import struct

import pytest
import zenoh

from team_planner.planning.protocol import Keys, decode_world
from team_planner.world_model import ssl_log
from team_planner.world_model.ssl_log import LogError, records, write
from tests.test_referee import referee
from tests.test_vision import detection, geometry
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()


def game(seconds: float = 1.0, rate_hz: float = 60.0) -> list[tuple[int, int, bytes]]:
    """Geometry, a STOP from the referee, then one camera seeing blue 0 move +x at 1 m/s."""
    t0 = 1_700_000_000_000_000_000
    items = [(t0, ssl_log.VISION, geometry(10400, 7400, 1000, 2000, 1000)), (t0, ssl_log.REFEREE, referee("STOP"))]
    for k in range(int(seconds * rate_hz)):
        t_ns = t0 + int(k * 1e9 / rate_hz)
        payload = detection(0, k, t_ns * 1e-9, blue=[(0, 1000 + 1000 * k / rate_hz, 0, 0.0, 0.9)])
        items.append((t_ns, ssl_log.VISION, payload))
    items.append((t0, ssl_log.TRACKER, b"\x00" * 8))  # a type the replay does not read: skipped
    return items


@pytest.mark.parametrize("gzipped", [False, True])
def test_records_round_trip(tmp_path, gzipped):
    path = tmp_path / ("game.log.gz" if gzipped else "game.log")
    items = game(0.2)
    write(path, items, gzipped)
    assert list(records(path)) == items


def test_a_truncated_tail_is_reported_with_its_offset_after_the_good_records(tmp_path):
    path = tmp_path / "cut.log"
    items = game(0.2)
    write(path, items)
    data = path.read_bytes()
    path.write_bytes(data[:-3])  # the last record's payload cut short
    got = []
    with pytest.raises(LogError, match=r"byte \d+: truncated record of type 5"):
        for record in records(path):
            got.append(record)
    assert got == items[:-1]
    offset = len(data) - 16 - 8
    with pytest.raises(LogError, match=f"byte {offset}:"):
        list(records(path))


@pytest.mark.parametrize(
    "data, why",
    [(b"NOT_A_LOG", "not an SSL log"), (b"SSL_LOG_FILE" + struct.pack(">i", 2), "version 2"),
     (b"SSL_LOG_FILE" + struct.pack(">i", 1) + struct.pack(">qii", 0, 4, 1 << 30), "claims"),
     (b"SSL_LOG_FILE" + struct.pack(">i", 1) + b"\x00\x01", "truncated record header")],
)  # fmt: skip
def test_a_broken_log_is_reported_with_why(tmp_path, data, why):
    path = tmp_path / "bad.log"
    path.write_bytes(data)
    with pytest.raises(LogError, match=why):
        list(records(path))


def test_a_cut_gzip_stream_is_a_log_error(tmp_path):
    path = tmp_path / "cut.log.gz"
    write(path, game(0.5), gzipped=True)
    path.write_bytes(path.read_bytes()[:-40])
    with pytest.raises(LogError, match="byte"):
        list(records(path))


def test_world_model_replays_a_gzipped_log_at_speed_and_reports_a_corrupt_tail(processes, tmp_path):
    path = tmp_path / "game.log.gz"
    items = [*game(1.0), (1_700_000_002_000_000_000, ssl_log.VISION, b"\x0a\x02\x08\x01")]  # no t_capture: rejected
    write(path, items, gzipped=True)
    raw = tmp_path / "raw.log"
    write(raw, items)
    cut = tmp_path / "cut.log"
    cut.write_bytes(raw.read_bytes()[:-2])
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
        world = processes.start("world-model", "--source", "log", "--log", str(path), "--speed", "2", "--json")
        assert collect(alive, 1, 60)
        frames = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 60, 20)]
        out, err = world.communicate(timeout=60)
    assert world.returncode == 0, err
    summary = json.loads(out.splitlines()[-1])
    assert summary["referee"] == 1 and summary["geometry"] == 1 and summary["skipped_records"] == 1
    assert summary["rejected"] == 1 and summary["log_error"] is None
    assert 0.4 <= summary["wall_time_s"] <= 3.0, "1 s of game at --speed 2"
    assert summary["frames"] >= 55 and frames[-1].frame == summary["frames"]
    assert len(frames) >= summary["frames"] - 3, "the first frame or two may beat the subscriber's route"
    assert frames[-1].game_state == "STOP" and frames[-1].field.length_m == pytest.approx(10.4)
    assert frames[-1].robots[0].x_m == pytest.approx(1.0 + 59 / 60, abs=0.02)
    broken = processes.start("world-model", "--source", "log", "--log", str(cut), "--speed", "50", "--json")
    out, err = broken.communicate(timeout=60)
    assert broken.returncode == 1 and "byte" in err and "truncated" in err
    assert json.loads(out.splitlines()[-1])["frames"] >= 55, "what came before the corrupt tail was played"


def test_a_missing_log_is_an_error_not_a_traceback(processes, tmp_path):
    child = processes.start("world-model", "--source", "log", "--log", str(tmp_path / "none.log"))
    _, err = child.communicate(timeout=60)
    assert child.returncode == 2 and "--log" in err and "Traceback" not in err


def test_a_log_replays_its_tracker_records_with_the_geometry_of_its_vision(processes, tmp_path):
    from tests.test_vision_source import tracked_packet

    t0 = 1_700_000_000_000_000_000
    items = [(t0, ssl_log.VISION, geometry(10400, 7400, 1000, 2000, 1000))]
    for k in range(30):
        t_ns = t0 + int(k * 1e9 / 60)
        items.append((t_ns, ssl_log.TRACKER, tracked_packet(k, t_ns * 1e-9, blue=[(3, 0.5 + k / 60, 0.25, 0.0, 1, 0)])))
        items.append((t_ns, ssl_log.VISION, detection(0, k, t_ns * 1e-9, blue=[(9, 0, 0, 0.0, 0.9)])))  # not used
    path = tmp_path / "tracked.log"
    write(path, items)
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
        world = processes.start("world-model", "--source", "log", "--log", str(path), "--log-objects", "tracker",
                                "--speed", "2", "--json")  # fmt: skip
        assert collect(alive, 1, 60)
        frames = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 30, 20)]
        out, err = world.communicate(timeout=60)
    assert world.returncode == 0, err
    last = frames[-1]
    assert [r.id for r in last.robots] == [3] and last.robots[0].vx_mps == pytest.approx(1.0)
    assert last.field.length_m == pytest.approx(10.4), "the field from the vision records' geometry"
    assert json.loads(out.splitlines()[-1])["skipped_records"] == 0
