"""`--ros2`: the run as ROS 2 topics over Zenoh, checked with implementations that are not
the runtime's: `eclipse-zenoh` receives, as a ROS 2 node running rmw_zenoh would, and
`rosbags` decodes the CDR with its own ROS 2 type store (Jazzy's and Humble's)."""

import csv
import os
import shutil
import socket
import subprocess
import threading
import time

import pytest

zenoh = pytest.importorskip("zenoh")
typesys = pytest.importorskip("rosbags.typesys")

from conftest import DEFAULT_CONFIG, ROOT  # noqa: E402

NS = "rigidswarm"
JAZZY_POSE_HASH = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
JAZZY_TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"

# The DDS type name in a key, and the ROS type rosbags decodes it as.
TYPES = {
    "geometry_msgs::msg::dds_::PoseStamped_": "geometry_msgs/msg/PoseStamped",
    "geometry_msgs::msg::dds_::TwistStamped_": "geometry_msgs/msg/TwistStamped",
    "std_msgs::msg::dds_::Float64_": "std_msgs/msg/Float64",
    "visualization_msgs::msg::dds_::MarkerArray_": "visualization_msgs/msg/MarkerArray",
    "tf2_msgs::msg::dds_::TFMessage_": "tf2_msgs/msg/TFMessage",
    "rosgraph_msgs::msg::dds_::Clock_": "rosgraph_msgs/msg/Clock",
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Listener:
    """A Zenoh peer listening where the run's session connects (in place of the router
    of a ROS 2 system), keeping every sample of domain 0."""

    def __init__(self, port: int):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("listen/endpoints", f'["tcp/127.0.0.1:{port}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        # The wheel's shared-memory transport probes with a segment in /dev/shm that can
        # outlive the session; over TCP to one peer it buys nothing.
        conf.insert_json5("transport/shared_memory/enabled", "false")
        self.session = zenoh.open(conf)
        self.lock = threading.Lock()
        self.samples = []

        def keep(sample):
            if "/operator_cmd_vel/" in str(sample.key_expr):
                return  # this session's own stick
            attachment = sample.attachment
            with self.lock:
                self.samples.append(
                    (
                        str(sample.key_expr),
                        bytes(sample.payload.to_bytes()),
                        None if attachment is None else bytes(attachment.to_bytes()),
                    )
                )

        self.subscriber = self.session.declare_subscriber("0/**", keep)
        self.tokens = set()

        def token(sample):
            if sample.kind == zenoh.SampleKind.PUT:
                with self.lock:
                    self.tokens.add(str(sample.key_expr))

        self.liveliness = self.session.liveliness().declare_subscriber(
            "@ros2_lv/0/**", token
        )

    def steer(self, robot: int, twist_cdr: bytes, stop: threading.Event):
        """Publishes `twist_cdr` on the robot's operator_cmd_vel at 20 Hz, as
        teleop_twist_joy does, from 3 s after the first pose until `stop`."""
        key = f"0/{NS}/robot_{robot}/operator_cmd_vel/geometry_msgs::msg::dds_::Twist_/{JAZZY_TWIST_HASH}"
        publisher = self.session.declare_publisher(key)

        def run():
            while not stop.is_set():
                with self.lock:
                    started = any("/pose/" in k for k, _, _ in self.samples)
                if started:
                    break
                time.sleep(0.05)
            stop.wait(3.0)
            while not stop.is_set():
                publisher.put(twist_cdr)
                time.sleep(0.05)

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        return thread

    def close(self):
        self.session.close()


def decode_all(samples, store):
    """(topic, ROS type, message) of every sample, decoded by rosbags."""
    out = []
    for key, payload, _ in samples:
        parts = key.split("/")
        dds, ros_type = parts[-2], TYPES[parts[-2]]
        topic = "/" + "/".join(parts[1:-2])
        out.append((topic, ros_type, store.deserialize_cdr(payload, ros_type), parts[-1]))
    return out


def truth_positions(run_dir):
    """{robot: [(x, y, z), …]} of truth.csv (columns `robot<i>_x_m`, …)."""
    with open(run_dir / "truth.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    robots = {}
    for row in rows:
        i = 0
        while f"robot{i}_x_m" in row:
            robots.setdefault(i, []).append(
                tuple(float(row[f"robot{i}_{c}_m"]) for c in "xyz")
            )
            i += 1
    return robots


def agent_column(run_dir, robot, quantity, t_from, t_to):
    with open(run_dir / "agents.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return [
        float(r[f"agent{robot}_{quantity}"])
        for r in rows
        if t_from <= float(r["t_s"]) <= t_to and r[f"agent{robot}_{quantity}"] != ""
    ]


def run(swarm, *args, timeout=180):
    done = subprocess.run(
        [str(swarm), *map(str, args)], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )
    assert done.returncode == 0, f"swarm {' '.join(map(str, args))}: {done.returncode}\n{done.stderr}"
    return done


def test_a_realtime_run_is_a_ros2_graph_whose_poses_are_the_truth(swarm, tmp_path):
    port = free_port()
    listener = Listener(port)
    jazzy = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    Twist, Vector3 = jazzy.types["geometry_msgs/msg/Twist"], jazzy.types["geometry_msgs/msg/Vector3"]
    # Operator 0 flies east by its script; the stick says west.
    west = Twist(linear=Vector3(x=-0.3, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0))
    west_cdr = bytes(jazzy.serialize_cdr(west, "geometry_msgs/msg/Twist"))
    stop = threading.Event()
    steering = [listener.steer(0, west_cdr, stop), listener.steer(3, west_cdr, stop)]
    try:
        out = tmp_path / "run"
        done = run(
            swarm, "launch", DEFAULT_CONFIG, "--mode", "realtime", "--duration", "10",
            "--out", out, "--ros2", "--ros2-router", f"tcp/127.0.0.1:{port}",
        )
        stop.set()
        for t in steering:
            t.join(timeout=5)
        time.sleep(0.5)
        with listener.lock:
            samples = list(listener.samples)
            tokens = set(listener.tokens)
    finally:
        listener.close()

    store = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    messages = decode_all(samples, store)
    topics = {t for t, _, _, _ in messages}
    expected = {f"/{NS}/robot_{i}/{leaf}" for i in range(6) for leaf in ("pose", "velocity_command", "lambda7_hat")}
    expected |= {f"/{NS}/lambda7", f"/{NS}/edges", "/tf"}
    assert expected <= topics, expected - topics
    assert "/clock" not in topics, "a realtime run is on the wall clock"

    # Every pose is a truth position of its robot, to 1e-9 m, stamped on the wall clock.
    truth = truth_positions(out)
    poses = [(t, m) for t, ty, m, _ in messages if ty == "geometry_msgs/msg/PoseStamped"]
    assert len(poses) >= 6 * 50, len(poses)
    for topic, m in poses:
        i = int(topic.split("/")[2].removeprefix("robot_"))
        p = m.pose.position
        best = min(max(abs(p.x - x), abs(p.y - y), abs(p.z - z)) for x, y, z in truth[i])
        assert best <= 1e-9, (topic, p, best)
        assert m.header.frame_id == "world"
        assert abs(m.header.stamp.sec - time.time()) < 600
    assert all(h == JAZZY_POSE_HASH for t, ty, _, h in messages if ty == "geometry_msgs/msg/PoseStamped")

    # The links as a line list, two points per link; tf names every robot's frame.
    edges = [m for t, _, m, _ in messages if t == f"/{NS}/edges"]
    assert edges and all(len(m.markers) == 2 for m in edges)
    lines = edges[-1].markers[0]
    assert lines.type == 5 and len(lines.points) % 2 == 0 and len(lines.points) >= 2 * 6
    tf = [m for t, _, m, _ in messages if t == "/tf"]
    assert {x.child_frame_id for x in tf[-1].transforms} == {f"{NS}/robot_{i}" for i in range(6)}

    # rmw_zenoh's attachment: sequence numbers counting up per publisher.
    seqs = {}
    for key, _, attachment in samples:
        assert attachment is not None and len(attachment) == 33 and attachment[16] == 16
        seqs.setdefault(key, []).append(int.from_bytes(attachment[:8], "little", signed=True))
    assert all(s == sorted(s) and s[0] >= 1 for s in seqs.values())

    # Operator 0 follows the stick: west, bounded by its max_speed (0.4 m/s), where its
    # script flies east; robot 3 has no operator, and its stick is refused.
    command_x = agent_column(out, 0, "cmd_x_mps", 7.0, 9.9)
    assert command_x and sum(command_x) / len(command_x) < -0.15, command_x[:5]
    assert max(agent_column(out, 0, "cmd_x_mps", 0.5, 2.5)) > 0.0
    assert "robot_3, which no operator steers: refused" in done.stderr, done.stderr[-2000:]

    # The graph: the node, and a publisher token for every topic.
    assert any(t.endswith(f"/NN/%/%{NS}/rigidswarm") for t in tokens), tokens
    published = {t.split("/")[9] for t in tokens if "/MP/" in t}
    assert {t.replace("/", "%") for t in expected} <= published
    subscribed = {t.split("/")[9] for t in tokens if "/MS/" in t}
    assert subscribed == {f"%{NS}%robot_{i}%operator_cmd_vel" for i in (0, 1)}, subscribed


def test_humble_layout_and_sim_time_in_a_lockstep_run(swarm, tmp_path):
    port = free_port()
    listener = Listener(port)
    try:
        run(
            swarm, "launch", DEFAULT_CONFIG, "--duration", "3", "--out", tmp_path / "run",
            "--ros2", "--ros2-distro", "humble", "--ros2-router", f"tcp/127.0.0.1:{port}",
        )
        time.sleep(0.5)
        with listener.lock:
            samples = list(listener.samples)
    finally:
        listener.close()
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    messages = decode_all(samples, store)
    assert all(h == "TypeHashNotSupported" for _, _, _, h in messages)
    kinds = {ty for _, ty, _, _ in messages}
    assert "visualization_msgs/msg/MarkerArray" in kinds and "rosgraph_msgs/msg/Clock" in kinds
    clocks = [m.clock.sec + 1e-9 * m.clock.nanosec for t, _, m, _ in messages if t == "/clock"]
    assert clocks == sorted(clocks) and 0.0 <= clocks[0] and clocks[-1] <= 3.0 + 1e-9


@pytest.mark.skipif(shutil.which("ros2") is None, reason="no ROS 2 installed (ros2 not on PATH)")
def test_ros2_topic_echo_reads_a_run(swarm, tmp_path):
    env = dict(os.environ, RMW_IMPLEMENTATION="rmw_zenoh_cpp")
    router = subprocess.Popen(["ros2", "run", "rmw_zenoh_cpp", "rmw_zenohd"], env=env)
    try:
        time.sleep(2)
        launch = subprocess.Popen(
            [str(swarm), "launch", str(DEFAULT_CONFIG), "--mode", "realtime", "--duration", "20",
             "--out", str(tmp_path / "run"), "--ros2"],
            cwd=ROOT,
        )
        try:
            echo = subprocess.run(
                ["ros2", "topic", "echo", "--once", f"/{NS}/lambda7", "std_msgs/msg/Float64"],
                env=env, capture_output=True, text=True, timeout=60,
            )
            assert echo.returncode == 0 and "data:" in echo.stdout, echo.stderr
        finally:
            launch.wait(timeout=120)
    finally:
        router.terminate()
        router.wait(timeout=10)
