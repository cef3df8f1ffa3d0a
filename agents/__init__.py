"""Planner agent processes, one per robot (built in a later issue)."""
