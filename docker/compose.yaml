# A whole team on one host, security on: `docker compose -f docker/compose.yaml up --build`
# (from the repository's root). The images were not built where this file was written (no Docker
# engine there); tests/test_docker.py checks every service's command with the CLI's own parser.
#
# `keys` writes the team's CA and one Zenoh config per process into the `keys` volume once
# (--keep: a second `up` reuses them); the router (Zenoh's own image) enforces mutual TLS and the
# access-control list; each process is a client of it with its own credential. Recordings land
# in the `recordings` volume. On a real field, drop `world-model`'s simulator for
# `--source ssl-vision` and run each agent on its robot's computer (README: Deploying on a field).

x-team-planner: &team-planner
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: team-planner:latest
  volumes:
    - keys:/keys:ro
  depends_on:
    keys:
      condition: service_completed_successfully
    router:
      condition: service_started
  restart: on-failure

services:
  keys:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: team-planner:latest
    command: ["keys", "--out", "/keys", "--keep", "--robots", "6", "--endpoint", "tls/router:7447",
              "--listen", "tls/0.0.0.0:7447", "--host", "router", "--host", "localhost"]
    volumes:
      - keys:/keys

  router:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/keys/router.json5"]
    volumes:
      - keys:/keys:ro
    ports:
      - "7447:7447"  # robots on the field network reach the team here (tls/<this host>:7447)
    depends_on:
      keys:
        condition: service_completed_successfully
    restart: unless-stopped

  world-model:
    <<: *team-planner
    command: ["world-model", "--zenoh-config", "/keys/world-model.json5", "--robots", "6", "--opponents", "6",
              "--wait-agents", "6", "--wait-recorder"]

  agent-0:
    <<: *team-planner
    command: ["agent", "--robot", "0", "--zenoh-config", "/keys/agent-0.json5"]
  agent-1:
    <<: *team-planner
    command: ["agent", "--robot", "1", "--zenoh-config", "/keys/agent-1.json5"]
  agent-2:
    <<: *team-planner
    command: ["agent", "--robot", "2", "--zenoh-config", "/keys/agent-2.json5"]
  agent-3:
    <<: *team-planner
    command: ["agent", "--robot", "3", "--zenoh-config", "/keys/agent-3.json5"]
  agent-4:
    <<: *team-planner
    command: ["agent", "--robot", "4", "--zenoh-config", "/keys/agent-4.json5"]
  agent-5:
    <<: *team-planner
    command: ["agent", "--robot", "5", "--zenoh-config", "/keys/agent-5.json5"]

  recorder:
    <<: *team-planner
    command: ["record", "--out", "/recordings/match.rrd", "--zenoh-config", "/keys/recorder.json5"]
    volumes:
      - keys:/keys:ro
      - recordings:/recordings

volumes:
  keys:
  recordings:
