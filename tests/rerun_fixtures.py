"""Rerun files for the recorder tests: analytics off, ``rerun rrd verify``, rows counted, static
components read, ``review`` as a user runs it.

No viewer is spawned and nothing leaves loopback; Rerun's analytics and telemetry are off in every
process (the environment switches rerun 0.41 honours, set by ``recorder.quiet_environment``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from team_planner.recorder import quiet_environment


@pytest.fixture
def quiet(monkeypatch, tmp_path):
    """Rerun's analytics and telemetry off for this test and its children; its config dirs in tmp_path."""
    for name, value in quiet_environment({}).items():
        monkeypatch.setenv(name, value)
    monkeypatch.delenv("FORCE_RERUN_ANALYTICS", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    return tmp_path


def verify(path, footers: bool = True) -> subprocess.CompletedProcess:
    """``rerun rrd verify`` (the CLI shipped with rerun-sdk) on ``path``."""
    command = [sys.executable, "-m", "rerun", "rrd", "verify", "--check-footers", str(footers).lower(), str(path)]
    env = quiet_environment(dict(os.environ))
    return subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)


def review_json(path) -> dict:
    run = subprocess.run(
        [sys.executable, "-m", "team_planner", "review", str(path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode in (0, 1), run.stderr[-2000:]
    summary = json.loads(run.stdout.splitlines()[-1])
    assert run.returncode == (summary["verdict"] != "ok"), "exit code 1 exactly when the verdict fails"
    return summary


def rows(data: dict, entity: str, component: str) -> int:
    column = data.get(entity, {}).get(component)
    return 0 if column is None else len(column.frame)


def chunks(path) -> dict:
    """Every component of the recording in ``path`` as Python values: ``{entity: {component: [rows]}}``,
    static rows first (``static`` is its own key: ``{entity: {"static": {component: value}}}``)."""
    from team_planner.recorder import import_rerun

    rr = import_rerun()
    reader = rr.chunk.RrdReader(str(path))
    out: dict = {}
    for chunk in reader.stream(store=reader.recordings()[0]):
        batch = chunk.to_record_batch()
        entity = out.setdefault(chunk.entity_path, {"static": {}})
        for name in batch.schema.names:
            if ":" not in name:
                continue
            values = batch.column(name).to_pylist()
            if chunk.is_static:
                entity["static"][name] = values[-1]
            else:
                entity.setdefault(name, []).extend(values)
    return out
