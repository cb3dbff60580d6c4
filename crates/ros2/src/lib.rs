//! A run's robots as ROS 2 topics (`--ros2` on `swarm sim`, `world-sim` and
//! `swarm launch`): what the recorder writes is also published over Zenoh in the format of
//! rmw_zenoh, ROS 2's Zenoh middleware, so that any ROS 2 node running with
//! `RMW_IMPLEMENTATION=rmw_zenoh_cpp` sees the run's topics and node — and nothing of ROS
//! is needed to build or run this.
//!
//! - [`names`]: topic keys, liveliness tokens, QoS text, attachments;
//! - [`types`]: the messages, their type hashes and CDR;
//! - [`publisher`]: the recorder's sink that publishes them;
//! - [`operators`]: the operators' sticks it listens to.

pub mod names;
pub mod operators;
pub mod publisher;
pub mod types;

pub use names::{Distro, Node, Qos};
pub use operators::OperatorTwists;
pub use publisher::{Ros2Error, Ros2Options, Ros2Publisher, TopicPlan};
pub use types::RosType;

use std::sync::Arc;

/// `--ros2 …` of `program`: `None` without the flag, else the started publisher, what it
/// publishes to printed on stderr. `sim_clock`: the run's clock is simulated (stamps and
/// `/clock` follow it); otherwise the robots of `operated` listen for their operators on
/// ROS 2.
pub fn serve(
    args: &cli_args::Ros2Args,
    robots: usize,
    operated: &[usize],
    sim_clock: bool,
    program: &str,
) -> Result<Option<Arc<Ros2Publisher>>, Ros2Error> {
    if !args.ros2 {
        return Ok(None);
    }
    let options = Ros2Options {
        distro: Distro::parse(&args.ros2_distro)
            .ok_or_else(|| Ros2Error::Distro(args.ros2_distro.clone()))?,
        domain: args.ros2_domain,
        namespace: args.ros2_namespace.clone(),
        router: args.ros2_router.clone(),
    };
    let publisher = Ros2Publisher::start(&options, robots, operated, sim_clock)?;
    let connected = publisher.wait_for_a_peer(std::time::Duration::from_secs(3));
    let listens = if sim_clock || operated.is_empty() {
        String::new()
    } else {
        let robots: Vec<String> = operated.iter().map(|i| format!("robot_{i}")).collect();
        format!(
            "; operators' input from /{}/{{{}}}/operator_cmd_vel",
            options.namespace,
            robots.join(",")
        )
    };
    eprintln!(
        "{program}: ROS 2 ({}, domain {}) topics /{}/…, /tf{}{listens} via {}{}",
        options.distro.as_str(),
        options.domain,
        options.namespace,
        if sim_clock { ", /clock" } else { "" },
        options.router,
        if connected {
            ""
        } else {
            " (nothing answers there yet: publishing anyway, ROS 2 nodes see the run once a router is up)"
        }
    );
    Ok(Some(Arc::new(publisher)))
}
