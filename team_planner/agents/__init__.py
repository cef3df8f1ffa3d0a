"""Planner agents: one robot's planner (:mod:`agents.core`, no I/O) and its process on Zenoh (:mod:`agents.process`)."""
