"""The recorder: the team on a Rerun recording (``team-planner record``), and a summary read back from it (``review``).

The recorder subscribes to the team's world frames, commands, events and liveliness tokens like any
other process (bounded FIFO channels, drained in its own loop; nothing runs in a Zenoh callback)
and logs them to one Rerun recording (application id ``team-planner``): a ``.rrd`` file, and with
``--spawn`` or ``--viewer URL`` also a live viewer. This package is the only one that imports rerun,
and only when one of these two commands runs: the world model and the agents never load it.

- :mod:`team_planner.recorder.layout`: where everything goes in the recording (the entity layout), the default
  blueprint, the recording stream;
- :mod:`team_planner.recorder.recording`: decoded team messages in, Rerun rows and columns out (no Zenoh);
- :mod:`team_planner.recorder.geometry`: the shapes it draws (numpy, no Rerun), the planner's flow among them;
- :mod:`team_planner.recorder.process`: the process shell (subscriptions, the one loop, the summary);
- :mod:`team_planner.recorder.review`: a recording read back and summed up per robot.

Rerun's usage analytics are off in these processes: rerun 0.41 skips them when ``CI`` is set in the
environment (its documented user-level switch is ``rerun analytics disable``), and its trace
telemetry only runs with ``TELEMETRY_ENABLED=true``; both are set before rerun is imported (by
:func:`import_rerun`, the package's one way to it), and a viewer spawned from here inherits them.
"""

from __future__ import annotations

import os


def quiet_environment(env: dict | None = None) -> dict:
    """``env`` (default ``os.environ``, changed in place) with Rerun's analytics and telemetry off."""
    env = os.environ if env is None else env
    env["TELEMETRY_ENABLED"] = "false"  # rerun's OpenTelemetry tracing (off unless "true")
    env.setdefault("CI", "1")  # rerun 0.41's analytics pipeline does not start when CI is set
    env.pop("FORCE_RERUN_ANALYTICS", None)
    return env


def import_rerun():
    """``rerun``, imported with analytics and telemetry off (lazily: no other command pays for it)."""
    quiet_environment()
    import rerun

    return rerun
