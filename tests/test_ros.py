"""ROS 2 outputs read back by independent readers: PyYAML (trajectory) and rosbags (bag)."""

import importlib.util

import numpy as np
import pytest
import yaml

from drumc.controller import Controller
from drumc.render import channels as chm
from drumc.render import load_all, ros
from drumc.stream import Marker, MotorStream, Onset

HAVE_ROSBAGS = importlib.util.find_spec("rosbags") is not None
needs_rosbags = pytest.mark.skipif(
    not HAVE_ROSBAGS, reason="the 'ros' extra (rosbags) is not installed: pip install 'drumc[ros]'"
)


def _stream(n=1500, rate=1000, name="stick"):
    t = np.arange(n) / rate
    period = 0.4507
    # Bounces off the head (-0.26 rad) at 0.4507 s and 0.9014 s, values with many digits.
    angles = 0.25 * np.abs(np.sin(np.pi * t / period)) - 0.26 + 1e-4 * np.cos(7 * t)
    onsets = tuple(Onset(x * period, 1.7, 0, "single") for x in (1, 2))
    markers = (Marker(0.0, "single", "note", 0),)
    controller = Controller(rate=rate, name=name)
    return MotorStream("piece", angles, onsets, markers, controller)


def test_time_from_start_is_exact_integers():
    sec, nanosec = ros.time_from_start(np.array([0, 1, 999, 1000, 135485]), 1000)
    assert sec.tolist() == [0, 0, 0, 1, 135]
    assert nanosec.tolist() == [0, 1_000_000, 999_000_000, 0, 485_000_000]
    # 3 kHz does not divide 10⁹: sample 1 is 333333.33 ns → 333333, sample 2 → 666667.
    sec, nanosec = ros.time_from_start(np.array([1, 2, 3, 3001]), 3000)
    assert sec.tolist() == [0, 0, 0, 1]
    assert nanosec.tolist() == [333_333, 666_667, 1_000_000, 333_333]


def test_trajectory_yaml_loads_with_pyyaml_and_round_trips(tmp_path):
    stream = _stream()
    path = tmp_path / "piece.trajectory.yaml"
    ros.write_trajectory(stream, path)
    data = yaml.safe_load(path.read_text())
    assert data["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert data["joint_names"] == ["stick"]
    points = data["points"]
    assert len(points) == len(stream.angles)
    ch = chm.channels(stream)
    positions = np.array([p["positions"] for p in points])[:, 0]
    velocities = np.array([p["velocities"] for p in points])[:, 0]
    accelerations = np.array([p["accelerations"] for p in points])[:, 0]
    np.testing.assert_allclose(positions, stream.angles, atol=5e-10)
    np.testing.assert_allclose(velocities, ch.velocity, atol=5e-7)
    np.testing.assert_allclose(accelerations, ch.accel, atol=5e-4)
    assert all(p["effort"] == [] for p in points)
    for i in (0, 1, 999, 1000, 1499):
        assert points[i]["time_from_start"] == {"sec": i // 1000, "nanosec": i % 1000 * 10**6}
    assert all(isinstance(p["positions"][0], float) for p in points)  # float64[], never ints
    # The impact-masked velocity, not a central difference across the impact.
    hit = int(chm.impact_samples([0.4507], len(stream.angles), 1000)[0])
    assert velocities[hit - 1] < -1.7 and velocities[hit] > 1.7


def test_trajectory_bytes_are_deterministic(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    ros.write_trajectory(_stream(), a)
    ros.write_trajectory(_stream(), b)
    assert a.read_bytes() == b.read_bytes() and a.read_bytes().endswith(b"}}\n")


def test_registered_outputs():
    renderers = load_all()
    assert (renderers["trajectory"].suffix, renderers["trajectory"].extra) == (
        ".trajectory.yaml",
        None,
    )
    assert (renderers["rosbag"].suffix, renderers["rosbag"].extra) == (".mcap", "ros")


@needs_rosbags
def test_rosbag_reads_back_with_rosbags(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    stream = _stream(n=1200)
    path = tmp_path / "piece.mcap"
    ros.write_rosbag(stream, path)
    store = get_typestore(Stores.ROS2_HUMBLE)
    ch = chm.channels(stream)
    with Reader(path) as bag:
        assert [(c.topic, c.msgtype) for c in bag.connections] == [
            ("/drumc/joint_states", "sensor_msgs/msg/JointState")
        ]
        assert bag.message_count == 1200 and bag.start_time == 0
        assert bag.end_time == 1199 * 10**6 + 1  # rosbags: the nanosecond after the last
        messages = [
            (stamp, store.deserialize_cdr(raw, connection.msgtype))
            for connection, stamp, raw in bag.messages()
        ]
    # One JointState per sample: bag time = header stamp = sample time, values exact.
    assert [stamp for stamp, _ in messages] == [i * 10**6 for i in range(1200)]
    for i, (stamp, message) in enumerate(messages):
        assert message.header.stamp.sec * 10**9 + message.header.stamp.nanosec == stamp
        assert message.header.frame_id == "" and message.name == ["stick"]
        assert message.position.tolist() == [stream.angles[i]]
        assert message.velocity.tolist() == [ch.velocity[i]]
        assert len(message.effort) == 0


def test_joint_states_match_rosbags_own_serializer():
    pytest.importorskip("rosbags", reason="the 'ros' extra (rosbags) is not installed")
    from rosbags.typesys import Stores, get_typestore

    # Every byte of the patched messages equals rosbags' serialization of the same message,
    # across more than one block of samples.
    store = get_typestore(Stores.ROS2_HUMBLE)
    stream = _stream(n=70000, name="a_longer_joint_name")
    whole = chm.channels(stream)
    template = ros.joint_state_template("a_longer_joint_name")
    types = store.types
    for start, stop in ((0, 5), (65534, 65540)):
        ch = chm.window_channels(stream, start, stop)
        messages, stamps = ros.joint_states(template, ch, 1000)
        for i, row in zip(range(start, stop), messages, strict=True):
            message = types["sensor_msgs/msg/JointState"](
                header=types["std_msgs/msg/Header"](
                    stamp=types["builtin_interfaces/msg/Time"](
                        sec=i // 1000, nanosec=i % 1000 * 10**6
                    ),
                    frame_id="",
                ),
                name=["a_longer_joint_name"],
                position=np.array([stream.angles[i]]),
                velocity=np.array([whole.velocity[i]]),
                effort=np.zeros(0),
            )
            assert row.tobytes() == bytes(store.serialize_cdr(message, message.__msgtype__))


@pytest.mark.parametrize("joint", ["rdp", "a_longer_joint_name", "", "bras_gauche_é"])
def test_the_joint_state_template_is_rosbags_serialization(joint):
    pytest.importorskip("rosbags", reason="the 'ros' extra (rosbags) is not installed")
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    probe = types[ros.JOINT_STATE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](
                sec=ros._PROBES["sec"], nanosec=ros._PROBES["nanosec"]
            ),
            frame_id="",
        ),
        name=[joint],
        position=np.array([ros._PROBES["position"]]),
        velocity=np.array([ros._PROBES["velocity"]]),
        effort=np.zeros(0),
    )
    assert ros.joint_state_template(joint) == bytes(store.serialize_cdr(probe, ros.JOINT_STATE))


def test_the_joint_state_definition_and_hash_are_the_type_stores():
    pytest.importorskip("rosbags", reason="the 'ros' extra (rosbags) is not installed")
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    assert store.generate_msgdef(ros.JOINT_STATE, ros_version=2)[0] == ros.JOINT_STATE_MSGDEF
    assert store.hash_rihs01(ros.JOINT_STATE) == ros.JOINT_STATE_RIHS01


@needs_rosbags
def test_rosbag_bytes_are_deterministic(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    ros.write_rosbag(_stream(n=300), a)
    ros.write_rosbag(_stream(n=300), b)
    assert a.read_bytes() == b.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap", "b.mcap"]  # no folders left


@needs_rosbags
def test_bulk_messages_write_the_bag_rosbags_writes_one_message_at_a_time(tmp_path, monkeypatch):
    from drumc.render import rosbag_bulk

    # 25,000 messages of over 100 bytes: two chunks closed at rosbags' 1 MiB limit and
    # a last one before the summary; blocks of 5,000 messages straddle the chunk edges.
    stream = _stream(n=25000, name="a_joint")
    monkeypatch.setattr(ros, "CHUNK_LINES", 5000)
    bulk, single = tmp_path / "bulk.mcap", tmp_path / "single.mcap"
    ros.write_rosbag(stream, bulk)
    monkeypatch.setattr(rosbag_bulk, "_mcap", lambda: None)  # rosbags' Writer.write per message
    ros.write_rosbag(stream, single)
    assert bulk.read_bytes() == single.read_bytes()
    assert len(bulk.read_bytes()) > 2 * rosbag_bulk.CHUNK_BYTES


@needs_rosbags
def test_an_empty_stream_writes_a_bag_without_messages(tmp_path):
    from rosbags.rosbag2 import Reader

    path = tmp_path / "empty.mcap"
    ros.write_rosbag(_stream(n=0), path)
    with Reader(path) as bag:
        assert bag.message_count == 0 and list(bag.messages()) == []


def test_missing_rosbags_is_one_clear_error(monkeypatch, tmp_path):
    import builtins

    real_import = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    from drumc.errors import DrumcError

    with pytest.raises(DrumcError, match=r"needs rosbags, which is not installed: pip install"):
        ros.write_rosbag(_stream(n=10), tmp_path / "piece.mcap")
    assert not list(tmp_path.iterdir())


def test_a_non_finite_angle_writes_no_trajectory(tmp_path):
    from drumc.errors import DrumcError

    stream = _stream(n=10)
    stream.angles[4] = np.nan
    with pytest.raises(DrumcError, match="non-finite angle at sample 4"):
        ros.write_trajectory(stream, tmp_path / "piece.trajectory.yaml")
    assert not list(tmp_path.iterdir())
