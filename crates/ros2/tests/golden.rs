//! Golden values: the type hashes ROS 2 Jazzy publishes for every message type the run
//! sends, and the keys and liveliness tokens of every topic as rmw_zenoh writes them.
//! The hashes are Jazzy's own (as `ros2 topic info -v` and rmw_zenoh's keys show them);
//! the keys and tokens are written out by hand from rmw_zenoh's format, for a fixed
//! session id.

use ros2::names::{Distro, Node};
use ros2::publisher::topics;
use ros2::types::{self, RosType};

#[test]
fn type_hashes_are_jazzys() {
    let golden: [(RosType, &str); 15] = [
        (
            types::TIME,
            "b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
        ),
        (
            types::HEADER,
            "f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        ),
        (
            types::POINT,
            "6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
        ),
        (
            types::QUATERNION,
            "8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684",
        ),
        (
            types::VECTOR3,
            "cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d",
        ),
        (
            types::POSE,
            "d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa",
        ),
        (
            types::POSE_STAMPED,
            "10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        ),
        (
            types::TWIST,
            "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
        ),
        (
            types::TWIST_STAMPED,
            "5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
        ),
        (
            types::FLOAT64,
            "705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
        ),
        (
            types::TRANSFORM,
            "beb83fbe698636351461f6f35d1abb20010c43d55374d81bd041f1ba2581fddc",
        ),
        (
            types::TRANSFORM_STAMPED,
            "0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
        ),
        (
            types::TF_MESSAGE,
            "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        ),
        (
            types::CLOCK,
            "692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
        ),
        (
            types::MARKER_ARRAY,
            "86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
        ),
    ];
    for (ty, hash) in golden {
        assert_eq!(ty.rihs01(), format!("RIHS01_{hash}"), "{}", ty.ros_name());
    }
}

fn node(distro: Distro) -> Node {
    Node {
        distro,
        domain: 7,
        session: "a1b2c3".to_owned(),
        id: 0,
        namespace: "/team".to_owned(),
        name: "rigidswarm".to_owned(),
    }
}

const POSE: &str = "geometry_msgs::msg::dds_::PoseStamped_";
const TWIST: &str = "geometry_msgs::msg::dds_::TwistStamped_";
const FLOAT: &str = "std_msgs::msg::dds_::Float64_";
const MARKERS: &str = "visualization_msgs::msg::dds_::MarkerArray_";
const TF: &str = "tf2_msgs::msg::dds_::TFMessage_";
const CLOCK: &str = "rosgraph_msgs::msg::dds_::Clock_";

/// (topic, DDS type, Jazzy hash, QoS text) of a one-robot team in namespace `team`.
const ONE_ROBOT: [(&str, &str, &str, &str); 7] = [
    (
        "team/robot_0/pose",
        POSE,
        "10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        ":2:,10:,:,:,,",
    ),
    (
        "team/robot_0/velocity_command",
        TWIST,
        "5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
        ":2:,10:,:,:,,",
    ),
    (
        "team/robot_0/lambda7_hat",
        FLOAT,
        "705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
        ":2:,10:,:,:,,",
    ),
    (
        "team/lambda7",
        FLOAT,
        "705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
        ":2:,10:,:,:,,",
    ),
    (
        "team/edges",
        MARKERS,
        "86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
        ":2:,10:,:,:,,",
    ),
    (
        "tf",
        TF,
        "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        ":2:,100:,:,:,,",
    ),
    (
        "clock",
        CLOCK,
        "692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
        "2:2:,1:,:,:,,",
    ),
];

#[test]
fn keys_and_tokens_follow_rmw_zenoh() {
    for distro in Distro::ALL {
        let node = node(distro);
        assert_eq!(
            node.node_token(),
            "@ros2_lv/7/a1b2c3/0/0/NN/%/%team/rigidswarm"
        );
        let plan = topics("team", 1, true);
        assert_eq!(plan.len(), ONE_ROBOT.len());
        for (k, (p, (topic, dds, hash, qos))) in plan.iter().zip(ONE_ROBOT).enumerate() {
            let hash = match distro {
                Distro::Jazzy => format!("RIHS01_{hash}"),
                Distro::Humble => "TypeHashNotSupported".to_owned(),
            };
            assert_eq!(p.topic, format!("/{topic}"));
            assert_eq!(
                node.topic_key(&p.topic, p.ty),
                format!("7/{topic}/{dds}/{hash}")
            );
            let mangled = topic.replace('/', "%");
            assert_eq!(
                node.publisher_token(k as u32 + 1, &p.topic, p.ty, p.qos),
                format!(
                    "@ros2_lv/7/a1b2c3/0/{}/MP/%/%team/rigidswarm/%{mangled}/{dds}/{hash}/{qos}",
                    k + 1
                )
            );
        }
    }
}

#[test]
fn the_clock_is_published_only_on_simulated_time() {
    let wall = topics("team", 3, false);
    let sim = topics("team", 3, true);
    assert_eq!(wall.len() + 1, sim.len());
    assert!(wall.iter().all(|p| p.topic != "/clock"));
    assert_eq!(sim.last().map(|p| p.topic.as_str()), Some("/clock"));
    assert_eq!(wall.len(), 3 * 3 + 3);
}

#[test]
fn an_operators_subscription_token_follows_rmw_zenoh() {
    for distro in Distro::ALL {
        let hash = match distro {
            Distro::Jazzy => {
                "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
            }
            Distro::Humble => "TypeHashNotSupported",
        };
        assert_eq!(
            node(distro).subscription_token(
                20,
                "/team/robot_1/operator_cmd_vel",
                types::TWIST,
                ros2::Qos::DEFAULT
            ),
            format!(
                "@ros2_lv/7/a1b2c3/0/20/MS/%/%team/rigidswarm/%team%robot_1%operator_cmd_vel/geometry_msgs::msg::dds_::Twist_/{hash}/:2:,10:,:,:,,"
            )
        );
    }
}
