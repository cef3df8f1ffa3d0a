"""team-planner: one import root, its layers as subpackages (see docs/architecture.md).

``planning`` is the pure core; ``transport`` (Zenoh), ``world_model``, ``agents``, ``recorder``,
``team`` and ``benchmarks`` are the process shells above it; ``cli`` is the ``team-planner``
command over all of them; ``client`` is a team's own strategy's library. Nothing is imported here.
"""
