//! Team steering's intent against the averages it is built from.

use super::*;
use crate::consensus::consensus_inputs;

fn config(steered: bool, steering: Steering) -> AgentConfig {
    let mut scenario = scenario::Scenario::from_toml_str(
        r#"
        [agents]
        positions = [[0,0,2],[4,0,2],[0,4,2],[0,0,6],[4,4,6]]
        [potential]
        lambda_min = 0.01
        [[operators]]
        agent = 0
        max_speed = 0.3
        [[operators]]
        agent = 1
        max_speed = 0.4
        "#,
        "test",
        &[],
    )
    .unwrap();
    scenario.controller.steering = steering;
    let mut cfg = AgentConfig::from_scenario(&scenario, if steered { 0 } else { 3 });
    assert_eq!(cfg.steered, steered);
    cfg.steered = steered;
    cfg
}

/// What a robot measures with `operator_input` and no obstacle near.
fn with_input(operator_input: Vec3) -> Measurements {
    Measurements {
        operator_input,
        ..Measurements::default()
    }
}

/// The team averages of the steering channels, as the consensus converges to them.
fn averages(inputs: &[(Vec3, bool)]) -> [f64; CHANNELS] {
    let mut z = [0.0; CHANNELS];
    for (steer, operated) in inputs {
        let u = consensus_inputs(
            &Vec3::zeros(),
            &Vec3::zeros(),
            0.0,
            0.0,
            &Vec3::zeros(),
            steer,
            *operated,
        );
        for c in 0..CHANNELS {
            z[c] += u[c] / inputs.len() as f64;
        }
    }
    z
}

/// Over 21 clearances from `inner` to `outer`, `faded(c)` of `down_east` keeps its
/// horizontal part whole and `keep(c)` of its downward part, more of it further out.
fn assert_downward_part_fades(
    inner: f64,
    outer: f64,
    down_east: Vec3,
    faded: impl Fn(f64) -> Vec3,
    keep: impl Fn(f64) -> f64,
) {
    let mut previous = 0.0;
    for k in 0..=20 {
        let clearance = inner + (outer - inner) * k as f64 / 20.0;
        let v = faded(clearance);
        assert!(
            (v.z - keep(clearance) * down_east.z).abs() < 1e-12,
            "{clearance}: {v}"
        );
        assert_eq!(v.x, down_east.x);
        assert!(
            v.z <= previous + 1e-15,
            "more of the intent kept further out"
        );
        previous = v.z;
    }
}

#[test]
fn a_follower_takes_the_operators_mean_input_and_an_operator_its_own() {
    let a = Vec3::new(0.3, 0.0, 0.0);
    let b = Vec3::new(0.1, 0.2, 0.0);
    let none = (Vec3::zeros(), false);
    let z = averages(&[(a, true), (b, true), none, none, none]);
    let follower = intent(
        &config(false, Steering::Team),
        &z,
        &with_input(Vec3::zeros()),
    );
    assert!((follower - (a + b) / 2.0).norm() < 1e-12, "{follower}");
    // An operated robot keeps its own operator's input.
    let own = intent(&config(true, Steering::Team), &z, &with_input(a));
    assert_eq!(own, a);
    // The paper's steering: a follower has no intent.
    let paper = intent(
        &config(false, Steering::Individual),
        &z,
        &with_input(Vec3::zeros()),
    );
    assert_eq!(paper, Vec3::zeros());
    // Opposite operators (a split) cancel out.
    let z = averages(&[(a, true), (-a, true), none, none, none]);
    let split = intent(
        &config(false, Steering::Team),
        &z,
        &with_input(Vec3::zeros()),
    );
    assert!(split.norm() < 1e-12);
}

#[test]
fn the_mean_input_is_bounded_and_waits_for_an_operator() {
    // A consensus transient that overshoots: bounded by the fastest operator (0.4).
    let mut z = [0.0; CHANNELS];
    z[OPERATED] = 0.4;
    z[STEER] = 2.0;
    let v = intent(
        &config(false, Steering::Team),
        &z,
        &with_input(Vec3::zeros()),
    );
    assert!((v.norm() - 0.4).abs() < 1e-12, "{v}");
    // Less than half an operator heard of (n = 5: avg(o) ≤ 0.1): nothing.
    z[OPERATED] = 0.09;
    assert_eq!(
        intent(
            &config(false, Steering::Team),
            &z,
            &with_input(Vec3::zeros())
        ),
        Vec3::zeros()
    );
}

#[test]
fn the_level_rate_is_shared_out_whole() {
    // Σ_i β_i / α_f = 1 in both modes: two operators of five robots.
    for steering in [Steering::Team, Steering::Individual] {
        let total = 2.0 * config(true, steering).level_share()
            + 3.0 * config(false, steering).level_share();
        assert!((total - 1.0).abs() < 1e-12, "{steering:?}: {total}");
    }
}

/// A follower's intent loses only its part into a near obstacle: as the square of the
/// clearance factor, whole above ℓ_safe, none at ℓ_min; what is along the obstacle or away
/// from it stays, and an operator's own input is never touched.
#[test]
fn a_followers_intent_does_not_press_it_into_an_obstacle() {
    let cfg = config(false, Steering::Team);
    let (min, safe) = (cfg.weights.min_clearance, cfg.weights.safe_clearance);
    // The floor below: the clearance grows upwards (a gradient of length 2, to check
    // that the normal's length does not matter).
    let up = Vec3::new(0.0, 0.0, 2.0);
    let down_east = Vec3::new(0.2, 0.0, -0.3);
    let near = |clearance: f64, v: Vec3| clear_of_obstacles(&cfg, v, Some((clearance, up)));
    assert_eq!(near(safe + 0.1, down_east), down_east);
    assert_eq!(near(safe, down_east), down_east);
    assert!((near(min, down_east) - Vec3::new(0.2, 0.0, 0.0)).norm() < 1e-15);
    assert!((near(min - 0.5, down_east) - Vec3::new(0.2, 0.0, 0.0)).norm() < 1e-15);
    assert_downward_part_fades(
        min,
        safe,
        down_east,
        |c| near(c, down_east),
        |c| cfg.weights.clearance_factor(c).0.powi(2),
    );
    // Away from the obstacle, or without one: as it was.
    let up_west = Vec3::new(-0.2, 0.1, 0.3);
    assert_eq!(near(min, up_west), up_west);
    assert_eq!(clear_of_obstacles(&cfg, down_east, None), down_east);
    // Through intent(): a follower near the floor, and an operator, who keeps its input.
    let none = (Vec3::zeros(), false);
    let z = averages(&[(down_east, true), (down_east, true), none, none, none]);
    let at_floor = |input: Vec3| Measurements {
        operator_input: input,
        obstacle_clearance: Some((min, up)),
        ..Measurements::default()
    };
    let follower = intent(&cfg, &z, &at_floor(Vec3::zeros()));
    assert!(
        (follower - Vec3::new(0.2, 0.0, 0.0)).norm() < 1e-12,
        "{follower}"
    );
    let operator = intent(&config(true, Steering::Team), &z, &at_floor(down_east));
    assert_eq!(operator, down_east);
}

/// The obstacle condition stops a robot driven at the floor at ℓ_stop, the middle of the
/// collision band, as it stops a pair: approaching at no more than `κ (o − ℓ_stop)`,
/// still at ℓ_stop, pushed out below it.
#[test]
fn a_robot_driven_at_the_floor_is_stopped_at_the_middle_of_the_band() {
    let cfg = config(true, Steering::Team);
    let stop = cfg.clearance_stop();
    let rate = cfg.controller.clearance_rate;
    let up = Vec3::z();
    let dive = Vec3::new(0.0, 0.0, -0.3);
    // The level far above λb: only the obstacle condition can bind.
    let level = cfg.barrier_level() + 100.0;
    let filtered = |clearance: f64, target: Vec3| {
        let m = Measurements {
            obstacle_clearance: Some((clearance, up)),
            ..Measurements::default()
        };
        crate::safety::filter(&cfg, target, level, &Vec3::zeros(), &[], &m)
    };
    assert_eq!(filtered(stop + 1.0, dive), dive, "far out: as asked");
    let near = filtered(stop + 0.1, dive);
    assert!((near.z + rate * 0.1).abs() < 1e-12, "{near}");
    assert!(filtered(stop, dive).z.abs() < 1e-12);
    let inside = filtered(stop - 0.1, Vec3::zeros());
    assert!((inside.z - rate * 0.1).abs() < 1e-12, "{inside}");
    // Between ℓ_min and ℓ_stop, where the weights fade steeply, no robot is let in.
    assert!(stop > cfg.weights.min_clearance);
}

/// An operator pressing its robot into the floor: the team hears of the part into the
/// floor only as far as the robot itself can go (whole above ℓ_safe, none from ℓ_stop
/// on, where the safety filter stops it) and of the rest as asked; with individual
/// steering the channel carries the input as it is.
#[test]
fn an_operators_push_into_the_floor_is_not_passed_on_to_the_team() {
    let cfg = config(true, Steering::Team);
    let (stop, safe) = (cfg.clearance_stop(), cfg.weights.safe_clearance);
    assert!(cfg.weights.min_clearance < stop && stop < safe);
    let up = Vec3::new(0.0, 0.0, 2.0);
    let down_east = Vec3::new(0.2, 0.0, -0.3);
    let east = Vec3::new(0.2, 0.0, 0.0);
    let at = |clearance: f64, input: Vec3| Measurements {
        operator_input: input,
        obstacle_clearance: Some((clearance, up)),
        ..Measurements::default()
    };
    let told = |clearance: f64, input: Vec3| broadcast_intent(&cfg, &at(clearance, input));
    assert_eq!(told(safe + 0.1, down_east), down_east);
    assert_eq!(told(safe, down_east), down_east);
    assert!((told(stop, down_east) - east).norm() < 1e-15);
    assert!((told(stop - 0.2, down_east) - east).norm() < 1e-15);
    assert_downward_part_fades(
        stop,
        safe,
        down_east,
        |c| told(c, down_east),
        |c| rigidity::smoothstep((c - stop) / (safe - stop)).0,
    );
    // Away from the floor, or without an obstacle near: as asked.
    let up_west = Vec3::new(-0.2, 0.1, 0.3);
    assert_eq!(told(stop, up_west), up_west);
    assert_eq!(broadcast_intent(&cfg, &with_input(down_east)), down_east);
    // The paper's steering: the input as it is.
    let individual = config(true, Steering::Individual);
    assert_eq!(
        broadcast_intent(&individual, &at(stop, down_east)),
        down_east
    );
    // What the followers then take: the operators at ℓ_stop, pressing down and east, move
    // a follower far above the floor east only.
    let none = (Vec3::zeros(), false);
    let told_at_stop = told(stop, down_east);
    let z = averages(&[(told_at_stop, true), (told_at_stop, true), none, none, none]);
    let follower = intent(
        &config(false, Steering::Team),
        &z,
        &with_input(Vec3::zeros()),
    );
    assert!((follower - east).norm() < 1e-12, "{follower}");
    // A clearance_stop set beyond ℓ_safe fades over the collision band's width instead.
    let mut wide = config(true, Steering::Team);
    wide.controller.clearance_stop = safe + 0.5;
    let band = safe - wide.weights.min_clearance;
    let wide_told = |clearance: f64| broadcast_intent(&wide, &at(clearance, down_east));
    assert!((wide_told(safe + 0.5) - east).norm() < 1e-15);
    assert_eq!(wide_told(safe + 0.5 + band), down_east);
    assert!(wide_told(safe + 0.5 + 0.5 * band).z.is_finite());
}

/// A follower whose links' sight lines pass a lamp: the team's intent loses, link by link,
/// the part that would close each line on the obstacle, by `s²` of the link's
/// line-of-sight factor; the rest stays, and so does all of it away from the band. An
/// operated robot keeps its operator's input.
#[test]
fn a_followers_intent_does_not_carry_its_sight_lines_into_an_obstacle() {
    let cfg = config(false, Steering::Team);
    let (min, safe) = (cfg.weights.los_min(), cfg.weights.los_safe());
    // Robot i's share of the clearance gradient: (1 − t) of the unit normal, here t = 0.6
    // and the normal pointing up, away from a lamp under the sight line.
    let up_share = Vec3::new(0.0, 0.0, 0.4);
    let link = |partner: usize, clearance: Option<f64>, gradient: Vec3| LinkMeasurement {
        partner,
        range: 3.0,
        los_clearance: clearance,
        los_gradient: gradient,
    };
    let down_east = Vec3::new(0.2, 0.0, -0.3);
    let east = Vec3::new(0.2, 0.0, 0.0);
    let clear = |links: &[LinkMeasurement]| clear_of_sight_lines(&cfg, down_east, links);
    assert_eq!(clear(&[]), down_east);
    assert_eq!(clear(&[link(1, None, Vec3::zeros())]), down_east);
    assert_eq!(clear(&[link(1, Some(safe), up_share)]), down_east);
    assert!((clear(&[link(1, Some(min), up_share)]) - east).norm() < 1e-15);
    assert_downward_part_fades(
        min,
        safe,
        down_east,
        |c| clear(&[link(1, Some(c), up_share)]),
        |c| cfg.weights.los_factor(c).0.powi(2),
    );
    // Away from the lamp: as it was; a robot at the line's far end (t = 1) has no share
    // of the gradient and leaves the fade to its partner.
    let up_west = Vec3::new(-0.2, 0.1, 0.3);
    assert_eq!(
        clear_of_sight_lines(&cfg, up_west, &[link(1, Some(min), up_share)]),
        up_west
    );
    assert_eq!(clear(&[link(1, Some(min), Vec3::zeros())]), down_east);
    // Two lines, one with a lamp below and one with a lamp to the south (+y away from it):
    // both inward parts go, the eastward part stays.
    let south_lamp = Vec3::new(0.0, 0.7, 0.0);
    let down_south_east = Vec3::new(0.2, -0.1, -0.3);
    let both = clear_of_sight_lines(
        &cfg,
        down_south_east,
        &[link(1, Some(min), up_share), link(2, Some(min), south_lamp)],
    );
    assert!((both - east).norm() < 1e-15, "{both}");
    // Through intent(): the follower near a lamp takes the operators' mean less that part;
    // an operated robot keeps its operator's input.
    let none = (Vec3::zeros(), false);
    let z = averages(&[(down_east, true), (down_east, true), none, none, none]);
    let by_lamp = |input: Vec3| Measurements {
        operator_input: input,
        links: vec![link(1, Some(min), up_share)],
        ..Measurements::default()
    };
    let follower = intent(&cfg, &z, &by_lamp(Vec3::zeros()));
    assert!((follower - east).norm() < 1e-12, "{follower}");
    let operator = intent(&config(true, Steering::Team), &z, &by_lamp(down_east));
    assert_eq!(operator, down_east);
}
