"""ROS 2 outputs: a ``trajectory_msgs/JointTrajectory`` as YAML, and a rosbag2 MCAP file.

The trajectory has one point per control tick, with the angle, the
impact-masked velocity and acceleration of :mod:`drumc.render.channels`, and
``time_from_start`` as exact integers computed from the sample index; the
bag has one ``sensor_msgs/JointState`` per tick.  The joint is named after
the orchestra's controller block (``controller.name``, ``rdp`` by default).

The bag needs the optional ``ros`` extra (``rosbags``), imported only when
a bag is written.
"""

from __future__ import annotations

import json
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np

from ..errors import DrumcError
from ..outputs import atomic_path, open_binary
from ..stream import MotorStream
from . import register
from .channels import Channels, channel_blocks
from .controller import ACCEL_DECIMALS, ANGLE_DECIMALS, CHUNK_LINES, VELOCITY_DECIMALS
from .rosbag_bulk import BulkMessages
from .text import lines

INSTALL = "pip install 'drumc[ros]'"
NANO = 10**9
# The YAML of one point, around its five numbers (flow style: one line per point).
POINT_TEXT = [
    b"- {positions: [",
    b"], velocities: [",
    b"], accelerations: [",
    b"], effort: [], time_from_start: {sec: ",
    b", nanosec: ",
    b"}}\n",
]
JOINT_STATES_TOPIC = "/drumc/joint_states"
BAG_VERSION = 9  # rosbag2 metadata version (ROS 2 Jazzy); pinned so the bytes do not drift


def time_from_start(samples: np.ndarray, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """(sec, nanosec) of sample indices (n,) int64 at ``rate`` Hz, integer arithmetic only.

    nanosec is rounded to the nearest nanosecond (exact when ``rate`` divides 10⁹).
    """
    samples = np.asarray(samples, dtype=np.int64)
    sec, rest = np.divmod(samples, rate)
    nanosec = (2 * rest * NANO + rate) // (2 * rate)
    return sec, nanosec


def trajectory_header(joint: str, empty: bool = False) -> bytes:
    # json.dumps quotes the name as a YAML double-quoted scalar.
    return (
        "header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: ''\n"
        f"joint_names:\n- {json.dumps(joint)}\npoints:{' []' if empty else ''}\n"
    ).encode()


def write_trajectory(stream: MotorStream, target) -> None:
    """``NAME.trajectory.yaml``: the whole stream as one JointTrajectory message in YAML."""
    with open_binary(target) as handle:
        handle.write(trajectory_header(stream.controller.name, empty=stream.length == 0))
        for ch in channel_blocks(stream, CHUNK_LINES):
            handle.write(_points(ch, stream.rate))


def _points(ch: Channels, rate: int) -> bytes:
    """The YAML lines of the points of a block of channels, one per sample."""
    sec, nanosec = time_from_start(np.arange(ch.start, ch.start + len(ch.angle)), rate)
    columns = [ch.written, ch.velocity, ch.accel, sec, nanosec]
    decimals = [ANGLE_DECIMALS, VELOCITY_DECIMALS, ACCEL_DECIMALS, 0, 0]
    return lines(POINT_TEXT, columns, decimals)


@register(
    "trajectory",
    ".trajectory.yaml",
    "ROS 2 JointTrajectory: position, velocity, accel per tick (YAML)",
)
def _write_trajectory(stream: MotorStream, path, options: dict) -> None:
    write_trajectory(stream, path)


# ---------------------------------------------------------------- rosbag2


def _rosbags():
    """rosbags' Writer and StoragePlugin, or a DrumcError saying how to get them."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
    except ImportError as error:
        if (error.name or "").partition(".")[0] == "rosbags":
            raise DrumcError(
                f"a ROS 2 bag needs rosbags, which is not installed: {INSTALL}"
            ) from None
        raise DrumcError(f"rosbags is installed but cannot be imported: {error}") from None
    return Writer, StoragePlugin


# sensor_msgs/msg/JointState as the bag records it: its definition with its
# dependencies and its type hash, the same in every ROS 2 release since Humble.
# rosbags' ROS2_HUMBLE type store gives exactly these (tests/test_ros.py); they
# are spelled here because loading that store cost a tenth of a second.
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_STATE_MSGDEF = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
    "float64[] effort\n" + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\n"
    "string frame_id\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\n"
    "uint32 nanosec\n"
)
JOINT_STATE_RIHS01 = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"


def write_rosbag(stream: MotorStream, path) -> None:
    """``NAME.mcap``: a rosbag2 MCAP file, one sensor_msgs/msg/JointState per sample.

    Topic ``/drumc/joint_states``; each message's header stamp and bag time are
    the sample's time (bag time 0 = the first sample).  A time series is what the
    ROS tools read best (``ros2 bag play`` into robot_state_publisher and RViz,
    PlotJuggler, Foxglove, rqt_plot); one JointTrajectory message of a whole
    piece would be opaque to them and grow with the piece, and it is already
    the ``trajectory`` output.
    """
    writer_class, plugin = _rosbags()
    with atomic_path(path) as tmp, tempfile.TemporaryDirectory() as scratch:
        # rosbags writes a folder; its MCAP file (which embeds the bag's metadata) is
        # the output. A fixed folder name keeps the file name recorded inside fixed.
        folder = Path(scratch) / "drumc"
        with writer_class(folder, version=BAG_VERSION, storage_plugin=plugin.MCAP) as bag:
            topic = bag.add_connection(
                JOINT_STATES_TOPIC,
                JOINT_STATE,
                msgdef=JOINT_STATE_MSGDEF,
                rihs01=JOINT_STATE_RIHS01,
            )
            template = joint_state_template(stream.controller.name)
            bulk = BulkMessages(bag, topic)
            for ch in channel_blocks(stream, CHUNK_LINES):
                messages, stamps = joint_states(template, ch, stream.rate)
                bulk.write(stamps, messages)
            bulk.close()
        shutil.move(folder / "drumc.mcap", tmp)


# Probe values, each found exactly once in the serialized probe message.
_PROBES = {"sec": 0x5EC0_5EC0, "nanosec": 0x0A5E_C0DE, "position": 1.2345e-7, "velocity": -7.5e-9}
CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian


def joint_state_template(joint: str) -> bytes:
    """A JointState for one joint in CDR (little endian), holding the probe values.

    With one joint of a fixed name every message has the same layout, so the
    per-sample values are written into copies of it at the probes' offsets.
    The layout is CDR's: after the 4-byte encapsulation header, each number
    aligned to its size, a string as its length (with the NUL) and bytes, a
    sequence as its count and items (the bytes rosbags' serializer writes,
    ``tests/test_ros.py``).
    """
    body = bytearray(struct.pack("<iI", _PROBES["sec"], _PROBES["nanosec"]))  # header.stamp

    def count(n: int) -> None:
        body.extend(bytes(-len(body) % 4) + struct.pack("<I", n))

    def text(value: str) -> None:
        data = value.encode("utf-8") + b"\0"
        count(len(data))
        body.extend(data)

    def doubles(*values: float) -> None:
        count(len(values))
        if values:
            body.extend(bytes(-len(body) % 8) + struct.pack(f"<{len(values)}d", *values))

    text("")  # header.frame_id
    count(1)  # name: one joint
    text(joint)
    doubles(_PROBES["position"])
    doubles(_PROBES["velocity"])
    doubles()  # effort
    return CDR_LE + bytes(body)


def joint_states(template: bytes, ch: Channels, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """A block of channels as JointState CDR bytes (m, w) uint8, and their stamps (m,) ns."""
    m = len(ch.angle)
    sec, nanosec = time_from_start(np.arange(ch.start, ch.start + m), rate)
    fields = (  # (name, CDR type, values)
        ("sec", "<i4", sec),
        ("nanosec", "<u4", nanosec),
        ("position", "<f8", ch.angle),
        ("velocity", "<f8", ch.velocity),
    )
    messages = np.tile(np.frombuffer(template, dtype=np.uint8), (m, 1))
    for name, cdr, values in fields:
        probe = np.array([_PROBES[name]], dtype=cdr).tobytes()
        at, width = _offset(template, probe, name), len(probe)
        messages[:, at : at + width] = values.astype(cdr).view(np.uint8).reshape(-1, width)
    return messages, sec * NANO + nanosec


def _offset(template: bytes, probe: bytes, name: str) -> int:
    at = template.find(probe)
    if at < 0 or template.find(probe, at + 1) >= 0:
        raise DrumcError(f"internal error: cannot locate the JointState {name} field")
    return at


@register(
    "rosbag",
    ".mcap",
    "ROS 2 bag (MCAP): a sensor_msgs/JointState per tick",
    extra="ros",
)
def _write_rosbag(stream: MotorStream, path, options: dict) -> None:
    write_rosbag(stream, path)
