//! The operators' sticks over ROS 2: `/<ns>/robot_<i>/operator_cmd_vel`
//! (`geometry_msgs/Twist`, what `teleop_twist_joy` sends) for every robot an operator
//! steers, in runs on the wall clock.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::Wait;

use crate::names::{Node, Qos};
use crate::publisher::{Ros2Error, Ros2Options, declare_error, declare_token};
use crate::types;

/// A linear velocity received, and when.
type Received = ([f64; 3], Instant);

/// The operators' inputs received over ROS 2, per robot.
pub struct OperatorTwists {
    latest: Mutex<Vec<Option<Received>>>,
}

impl OperatorTwists {
    /// A stick let go sends nothing: an input older than this is taken as zero.
    pub const MAX_AGE: Duration = Duration::from_millis(500);

    pub(crate) fn new(robots: usize) -> Self {
        Self {
            latest: Mutex::new(vec![None; robots]),
        }
    }

    /// Robot `agent`'s operator input: `None` until a message has come for it (the
    /// scenario's script steers until then), afterwards the latest linear velocity, zero
    /// once it is older than [`Self::MAX_AGE`].
    pub fn input(&self, agent: usize) -> Option<[f64; 3]> {
        let latest = self.latest.lock().ok()?;
        let (velocity, at) = (*latest.get(agent)?)?;
        Some(if at.elapsed() <= Self::MAX_AGE {
            velocity
        } else {
            [0.0; 3]
        })
    }

    pub(crate) fn set(&self, agent: usize, velocity: [f64; 3]) {
        if let Ok(mut latest) = self.latest.lock()
            && let Some(slot) = latest.get_mut(agent)
        {
            *slot = Some((velocity, Instant::now()));
        }
    }
}

/// The robot of `<domain>/<ns>/robot_<i>/operator_cmd_vel/…`.
fn robot_of_key(key: &str) -> Option<usize> {
    key.split('/').nth(2)?.strip_prefix("robot_")?.parse().ok()
}

/// Declares the subscription tokens of the operated robots' topics (entity ids from
/// `first_entity`) and one subscriber for every robot's topic, whatever the sender's type
/// hash (Humble has none), so that a message for a robot no operator steers is refused
/// out loud.
pub(crate) fn subscribe(
    session: &zenoh::Session,
    node: &Node,
    options: &Ros2Options,
    operated: &[usize],
    first_entity: u32,
    inputs: &Arc<OperatorTwists>,
    tokens: &mut Vec<zenoh::liveliness::LivelinessToken>,
) -> Result<zenoh::pubsub::Subscriber<()>, Ros2Error> {
    let ns = &options.namespace;
    for (k, &agent) in operated.iter().enumerate() {
        let topic = format!("/{ns}/robot_{agent}/operator_cmd_vel");
        let token =
            node.subscription_token(first_entity + k as u32, &topic, types::TWIST, Qos::DEFAULT);
        tokens.push(declare_token(session, token)?);
    }
    let key = format!(
        "{}/{ns}/*/operator_cmd_vel/{}/*",
        options.domain,
        types::TWIST.dds_name()
    );
    let inputs = inputs.clone();
    let operated = operated.to_vec();
    let warned = Mutex::new(Vec::<usize>::new());
    session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let Some(agent) = robot_of_key(sample.key_expr().as_str()) else {
                return;
            };
            if !operated.contains(&agent) {
                if let Ok(mut warned) = warned.lock()
                    && !warned.contains(&agent)
                {
                    warned.push(agent);
                    tracing::warn!(
                        "ros2: operator_cmd_vel for robot_{agent}, which no operator steers: refused"
                    );
                }
                return;
            }
            match types::from_cdr::<types::Twist>(&sample.payload().to_bytes()) {
                Some(t) => inputs.set(agent, [t.linear.x, t.linear.y, t.linear.z]),
                None => tracing::warn!(
                    "ros2: an operator_cmd_vel for robot_{agent} is not a CDR Twist: ignored"
                ),
            }
        })
        .wait()
        .map_err(|e| declare_error(&key, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_is_read_from_the_key() {
        let key = "0/team/robot_12/operator_cmd_vel/geometry_msgs::msg::dds_::Twist_/x";
        assert_eq!(robot_of_key(key), Some(12));
        assert_eq!(robot_of_key("0/team/lambda7/x/y"), None);
    }

    #[test]
    fn an_input_is_none_until_one_comes_and_zero_once_it_is_old() {
        let twists = OperatorTwists::new(2);
        assert_eq!(twists.input(0), None);
        twists.set(0, [0.1, 0.2, 0.3]);
        assert_eq!(twists.input(0), Some([0.1, 0.2, 0.3]));
        assert_eq!(twists.input(1), None);
        assert_eq!(twists.input(5), None);
        if let Ok(mut latest) = twists.latest.lock() {
            latest[0] = Some(([1.0; 3], Instant::now() - 2 * OperatorTwists::MAX_AGE));
        }
        assert_eq!(twists.input(0), Some([0.0; 3]));
    }
}
