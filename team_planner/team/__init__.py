"""The whole team at once: in one process, frame by frame (:mod:`team_planner.team.local`), or as separate
processes over Zenoh (:mod:`team_planner.team.processes`, what ``team-planner sim`` runs, watched by
:mod:`team_planner.team.watch`).

It stands above the agents and the world model: the lockstep run drives the simulator and one
:class:`team_planner.agents.core.Agent` per robot directly; the process run starts each as its own
``team-planner`` command and watches it like any other subscriber.
"""
