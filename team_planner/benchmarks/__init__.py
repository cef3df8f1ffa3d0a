"""The benchmarks and analyses behind ``team-planner bench WHAT``: each prints the figures it measured.

Every module here is a benchmark (or, :mod:`team_planner.benchmarks.curvature`, an analysis of the planner)
over the packages below it; :mod:`team_planner.benchmarks.measure` holds what they share (timing loops, the
machine's description, CPU steal, the report's layout). Their options live in
:mod:`team_planner.cli.bench`; nothing below imports from here.
"""
