"""The SSL protocols' message classes, built at import from the project's own ``.proto`` files.

The ``.proto`` files beside this module are written from the league's public protocol
definitions (field numbers as on the wire). protoc, as bundled by grpcio-tools, compiles them in
this process into a ``FileDescriptorSet``, and Google's protobuf runtime makes the message
classes from it: nothing is generated on disk or committed, and no toolchain is downloaded.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from grpc_tools import protoc

PROTO_DIR = Path(__file__).parent
MAX_DATAGRAM_BYTES = 65_507  # a UDP datagram's payload
PROTO_FILES = (
    "ssl_vision_detection.proto",
    "ssl_vision_geometry.proto",
    "ssl_vision_wrapper.proto",
    "ssl_gc_referee.proto",
    "ssl_simulation_robot_control.proto",
    "grsim_packet.proto",
    "ssl_vision_tracked.proto",
)


def _descriptor_set(files: tuple[str, ...]) -> descriptor_pb2.FileDescriptorSet:
    """``files`` (in PROTO_DIR) compiled by protoc, with every file they import."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ssl.pb"
        argv = ["protoc", f"-I{PROTO_DIR}", f"--descriptor_set_out={out}", "--include_imports", *files]
        if protoc.main(argv) != 0:  # protoc has printed why on stderr
            raise RuntimeError(f"protoc could not compile {', '.join(files)} in {PROTO_DIR}")
        return descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes())


_POOL = descriptor_pool.DescriptorPool()  # our own, so no other protobuf user's names collide
for _file in _descriptor_set(PROTO_FILES).file:
    _POOL.Add(_file)


def _message(name: str):
    return message_factory.GetMessageClass(_POOL.FindMessageTypeByName(name))


WrapperPacket = _message("SSL_WrapperPacket")
DetectionFrame = _message("SSL_DetectionFrame")
DetectionBall = _message("SSL_DetectionBall")
DetectionRobot = _message("SSL_DetectionRobot")
GeometryData = _message("SSL_GeometryData")
GeometryFieldSize = _message("SSL_GeometryFieldSize")
Referee = _message("Referee")
RobotControl = _message("RobotControl")
GrSimPacket = _message("grSim_Packet")
TrackerWrapperPacket = _message("TrackerWrapperPacket")


def parse(message_class, payload: bytes, error: type[ValueError], what: str):
    """``payload`` as a ``message_class``, or ``error`` saying why not (``what``, e.g. "a Referee",
    names it): too large for a datagram, not that message, or parsed without a required field
    (protobuf parses such a message)."""
    if len(payload) > MAX_DATAGRAM_BYTES:
        raise error(f"datagram of {len(payload)} bytes, at most {MAX_DATAGRAM_BYTES}")
    try:
        message = message_class.FromString(bytes(payload))
    except DecodeError as exc:
        raise error(f"not {what} ({len(payload)} bytes): {exc}") from None
    if not message.IsInitialized():
        missing = ", ".join(message.FindInitializationErrors())
        raise error(f"not {what} ({len(payload)} bytes): missing {missing}")
    return message
