"""Planner agents: one robot's planner (:mod:`team_planner.agents.core`, no I/O) and its process on Zenoh
(:mod:`team_planner.agents.process`)."""
