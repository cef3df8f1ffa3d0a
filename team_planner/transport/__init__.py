"""The team's transport: everything that touches Zenoh, and the loop a process runs around it.

Every process reaches Zenoh through this package only (no other module imports ``zenoh``): the
sessions and their configuration (:mod:`team_planner.transport.session`), the ways to receive
(:mod:`team_planner.transport.inbox`), the clock, log and stop signal of a process's loop
(:mod:`team_planner.transport.loop`), and the checked number types of every process's options
(:mod:`team_planner.transport.options`). It knows the wire only through :mod:`team_planner.planning.protocol`'s key
expressions; what the payloads mean is the processes' business.
"""

from team_planner.transport.inbox import AliveTracker, CallbackLatest, Latest, Queued, Stamped, Tokens
from team_planner.transport.loop import RateLimitedLog, Ticker, decoded, rejecter, stop_event
from team_planner.transport.session import (
    DEFAULT_ENDPOINT,
    RUNTIME_ENV,
    SMALL_PROCESS_RUNTIME,
    NetworkError,
    add_arguments,
    config_from_args,
    free_loopback_endpoint,
    free_udp_port,
    keys_from_args,
    make_config,
    open_router,
    open_session,
    publisher,
    require_connection,
    session_from_args,
    token,
)

__all__ = [
    "DEFAULT_ENDPOINT",
    "RUNTIME_ENV",
    "SMALL_PROCESS_RUNTIME",
    "AliveTracker",
    "CallbackLatest",
    "Latest",
    "NetworkError",
    "Queued",
    "RateLimitedLog",
    "Stamped",
    "Ticker",
    "Tokens",
    "add_arguments",
    "config_from_args",
    "decoded",
    "free_loopback_endpoint",
    "free_udp_port",
    "keys_from_args",
    "make_config",
    "open_router",
    "open_session",
    "publisher",
    "rejecter",
    "require_connection",
    "session_from_args",
    "stop_event",
    "token",
]
