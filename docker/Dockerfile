# The team-planner image: every process of the team (world model, agents, recorder, keys) runs
# from it as `team-planner COMMAND ...`. Build from the repository's root:
#   docker build -f docker/Dockerfile -t team-planner .
FROM python:3.11-slim

# numba and Rerun come as wheels (no compiler); the kernels compile on first use into this cache.
# The recorder turns Rerun's analytics off itself (team_planner.recorder.quiet_environment).
ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    NUMBA_CACHE_DIR=/var/cache/team-planner/numba \
    TELEMETRY_ENABLED=false

WORKDIR /src
COPY pyproject.toml README.md ./
COPY team_planner ./team_planner
RUN pip install . && mkdir -p "$NUMBA_CACHE_DIR" /keys /recordings

# not root: a planner needs no privileges
RUN useradd --create-home --uid 1000 planner && chown -R planner "$NUMBA_CACHE_DIR" /keys /recordings
USER planner
WORKDIR /home/planner
ENTRYPOINT ["team-planner"]
CMD ["--help"]
