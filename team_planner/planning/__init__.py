"""The planning core: the flow-field planner, its robust mode and compiled kernels, the scene of one
world frame, the team's coordination and ball skills, and the wire protocol's messages and codec.

Pure: numpy, numba, scipy and the standard library's maths; no I/O, no clock, and no import of
any layer above it (``tests/test_purity.py`` and ``tests/test_architecture.py`` keep it so).
Every other subpackage of :mod:`team_planner` is a shell around it.
"""
