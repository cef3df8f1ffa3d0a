"""World-model processes: simulator and vision sources.

:mod:`team_planner.world_model.sim` is the built-in team simulator's pure core (our unicycles, scripted
opponents, the ball, contact events); :mod:`team_planner.world_model.scenarios` names its start positions and
builds runs with :func:`team_planner.world_model.scenarios.make_sim`. The processes that publish a world are
thin shells around them.
"""
