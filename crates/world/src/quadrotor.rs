use rigidity::Vec3;
use scenario::Quadrotor;

const GRAVITY: f64 = 9.81;

/// Translational state of one quadrotor: position, velocity, and the thrust acceleration
/// vector (thrust per unit mass along the body z axis, world frame), which follows the
/// commanded one with a first-order attitude response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorState {
    pub position: Vec3,
    pub velocity: Vec3,
    pub thrust: Vec3,
}

/// At rest, hovering at `position`.
pub fn hover_state(position: Vec3) -> QuadrotorState {
    QuadrotorState {
        position,
        velocity: Vec3::zeros(),
        thrust: Vec3::new(0.0, 0.0, GRAVITY),
    }
}

/// The velocity-tracking controller: PD on the reference point with velocity
/// feed-forward and drag compensation, limited in tilt and thrust.
fn commanded_thrust(
    (model, max_tilt_tan): (&Quadrotor, f64),
    state: &QuadrotorState,
    reference: &Vec3,
    reference_velocity: &Vec3,
) -> Vec3 {
    let acceleration = model.kp * (reference - state.position)
        + model.kd * (reference_velocity - state.velocity)
        + model.drag * state.velocity;
    let mut thrust = acceleration + Vec3::new(0.0, 0.0, GRAVITY);
    thrust.z = thrust.z.max(0.1 * GRAVITY);
    let horizontal = thrust.xy().norm();
    let max_horizontal = thrust.z * max_tilt_tan;
    if horizontal > max_horizontal {
        let scale = max_horizontal / horizontal;
        thrust.x *= scale;
        thrust.y *= scale;
    }
    let magnitude = thrust.norm();
    if magnitude > model.max_thrust {
        thrust *= model.max_thrust / magnitude;
    }
    thrust
}

fn derivative(
    (model, max_tilt_tan): (&Quadrotor, f64),
    s: &QuadrotorState,
    reference: &Vec3,
    reference_velocity: &Vec3,
) -> QuadrotorState {
    let command = commanded_thrust((model, max_tilt_tan), s, reference, reference_velocity);
    QuadrotorState {
        position: s.velocity,
        velocity: s.thrust + Vec3::new(0.0, 0.0, -GRAVITY) - model.drag * s.velocity,
        thrust: (command - s.thrust) / model.attitude_time_constant,
    }
}

fn axpy(s: &QuadrotorState, h: f64, d: &QuadrotorState) -> QuadrotorState {
    QuadrotorState {
        position: s.position + h * d.position,
        velocity: s.velocity + h * d.velocity,
        thrust: s.thrust + h * d.thrust,
    }
}

/// One RK4 step of length `dt` of the closed loop, the reference moving as
/// `reference + t·reference_velocity` over the step.
pub fn rk4_step(
    model: &Quadrotor,
    state: &QuadrotorState,
    reference: &Vec3,
    reference_velocity: &Vec3,
    dt: f64,
) -> QuadrotorState {
    rk4_step_with_tilt(
        (model, max_tilt_tan(model)),
        state,
        reference,
        reference_velocity,
        dt,
    )
}

/// `tan` of the model's tilt limit, which [`rk4_step_with_tilt`] takes precomputed.
pub fn max_tilt_tan(model: &Quadrotor) -> f64 {
    model.max_tilt_deg.to_radians().tan()
}

/// [`rk4_step`] with the tilt limit's tangent known (a world steps every robot at every
/// tick with the same model).
pub fn rk4_step_with_tilt(
    model: (&Quadrotor, f64),
    state: &QuadrotorState,
    reference: &Vec3,
    reference_velocity: &Vec3,
    dt: f64,
) -> QuadrotorState {
    let at = |t: f64| reference + t * reference_velocity;
    let k1 = derivative(model, state, &at(0.0), reference_velocity);
    let k2 = derivative(
        model,
        &axpy(state, 0.5 * dt, &k1),
        &at(0.5 * dt),
        reference_velocity,
    );
    let k3 = derivative(
        model,
        &axpy(state, 0.5 * dt, &k2),
        &at(0.5 * dt),
        reference_velocity,
    );
    let k4 = derivative(model, &axpy(state, dt, &k3), &at(dt), reference_velocity);
    QuadrotorState {
        position: state.position
            + dt / 6.0 * (k1.position + 2.0 * k2.position + 2.0 * k3.position + k4.position),
        velocity: state.velocity
            + dt / 6.0 * (k1.velocity + 2.0 * k2.velocity + 2.0 * k3.velocity + k4.velocity),
        thrust: state.thrust
            + dt / 6.0 * (k1.thrust + 2.0 * k2.thrust + 2.0 * k3.thrust + k4.thrust),
    }
}
