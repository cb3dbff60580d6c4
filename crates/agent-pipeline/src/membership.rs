//! Membership without a centre, and how a (re)started agent joins a team in flight.
//!
//! Every agent stamps its own heartbeat (the simulated time of its step) into
//! [`AgentState::heard`] and takes, per robot, the newest heartbeat any sensed neighbour
//! relays: a max-consensus that carries each robot's liveness across the team one hop per
//! tick. A robot heard of within [`messages::MEMBER_TIMEOUT_S`] counts alive; the team
//! size in every normalisation of the step is that count, so after a death the survivors
//! estimate and control the smaller team.
//!
//! A restarted agent knows nothing of the run (its process lost everything): on its first
//! measurements in a run already under way it boots its estimates from its neighbours'
//! broadcasts: its position by multilateration of the ranges it measures against their
//! position estimates, its consensus state as their mean, its eigenvector blocks as
//! theirs (a smooth extension: its links then add little to 𝓡̂v̂ until the iteration
//! corrects it). Until it has three such neighbours it does not join:
//! it commands hover and its broadcast says `joined = false`, so nobody uses it. With three
//! (or coplanar ones) the ranges leave a mirror image through their plane: it flies
//! [`PROBE_SPEED`] along the plane's normal for [`PROBE_TIME`] and keeps the candidate
//! that moved away from the plane (the image comes closer).

use messages::{AgentState, CHANNELS, MAX_TEAM, Measurements, Vec3};
use nalgebra::{Matrix3, SymmetricEigen};

/// Neighbours that fix a joining agent's position at once: four ranges to non-coplanar
/// estimates (three leave a mirror image, which a short probe flight resolves).
pub const MIN_BOOT_NEIGHBOURS: usize = 4;

/// Below this smallest spread (m, RMS distance from their best-fit plane) the neighbours'
/// estimates are coplanar for the purpose of booting.
const MIN_BOOT_SPREAD: f64 = 0.2;

/// Takes into `heard`, this agent's heartbeats, the newest of each robot among its
/// neighbours' too, and its own as `time`: in place, in the state it will broadcast (half
/// a kilobyte, not copied twice per step).
pub(crate) fn merge_heard_into<'a>(
    heard: &mut [f64; MAX_TEAM],
    (id, n): (usize, usize),
    time: f64,
    neighbours: impl Iterator<Item = &'a [f64; MAX_TEAM]>,
) {
    // Only the team's n entries: no one reads the others (and the merge is per
    // neighbour and step, 64 entries where a small team has a few).
    let n = n.min(MAX_TEAM);
    for theirs in neighbours {
        for (mine, &t) in heard[..n].iter_mut().zip(&theirs[..n]) {
            // Never from the future: a neighbour ahead of this agent's clock by a tick
            // (realtime) must not keep a dead robot alive longer. NaN (not carried)
            // fails the comparison and is passed over. A select then a maximum, not a
            // conditional store: the loop runs in vector lanes (n × neighbours per step).
            let newer = if t <= time { t } else { *mine };
            *mine = if newer > *mine { newer } else { *mine };
        }
    }
    if let Some(mine) = heard.get_mut(id) {
        *mine = time;
    }
}

/// A joining agent's estimates, booted from the broadcasts of the partners it senses.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Boot {
    pub position: Vec3,
    pub eigenvector: Vec3,
    pub eigenvector8: Vec3,
    pub consensus_z: [f64; CHANNELS],
    pub heard: [f64; MAX_TEAM],
}

/// What a joining agent does at a step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum JoinStep {
    /// Too few neighbours: hover.
    Wait,
    /// Three neighbours (or coplanar ones) leave a mirror image: fly this velocity a
    /// moment to tell the two apart.
    Probe(Vec3),
    Booted(Box<Boot>),
}

/// Speed (m/s) and duration (s) of the probe along the neighbours' plane normal: 0.3 m,
/// far above range noise, small against the team's spacing.
const PROBE_SPEED: f64 = 0.5;
const PROBE_TIME: f64 = 0.6;

/// A joining agent's progress: the probe under way, if any.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Joiner {
    probe: Option<Probe>,
}

#[derive(Debug, Clone, PartialEq)]
struct Probe {
    since: f64,
    partners: Vec<usize>,
    normal: Vec3,
    /// Distance of the two mirror candidates from the neighbours' plane at the start.
    height: f64,
}

impl Joiner {
    /// Agent `id`'s join step on the joined, sensed partners in `broadcasts`.
    pub(crate) fn step(
        &mut self,
        id: usize,
        measurements: &Measurements,
        broadcasts: &[&AgentState],
    ) -> JoinStep {
        let pairs: Vec<(&AgentState, f64)> = measurements
            .links
            .iter()
            .filter_map(|link| {
                let state = *broadcasts
                    .iter()
                    .find(|s| s.id == link.partner && s.id != id && s.joined)?;
                Some((state, link.range))
            })
            .collect();
        if pairs.len() < 3 {
            self.probe = None;
            return JoinStep::Wait;
        }
        let anchors: Vec<(Vec3, f64)> = pairs.iter().map(|(s, r)| (s.position, *r)).collect();
        let Some(fit) = mirror_fit(&anchors) else {
            self.probe = None;
            return JoinStep::Wait;
        };
        let position = match fit {
            Fit::Unique(p) => p,
            Fit::Mirror {
                plus,
                minus,
                normal,
                height,
            } => {
                let partners: Vec<usize> = pairs.iter().map(|(s, _)| s.id).collect();
                let time = measurements.time;
                match &self.probe {
                    Some(probe) if probe.partners == partners => {
                        if time - probe.since < PROBE_TIME {
                            return JoinStep::Probe(PROBE_SPEED * probe.normal);
                        }
                        // The robot flew along `probe.normal`: from the side it is on, that
                        // takes it away from the plane; the mirror image comes closer.
                        let aligned = normal.dot(&probe.normal) >= 0.0;
                        let (away, toward) = if aligned {
                            (plus, minus)
                        } else {
                            (minus, plus)
                        };
                        if height > probe.height { away } else { toward }
                    }
                    _ => {
                        self.probe = Some(Probe {
                            since: time,
                            partners,
                            normal,
                            height,
                        });
                        return JoinStep::Probe(PROBE_SPEED * normal);
                    }
                }
            }
        };
        self.probe = None;
        let count = pairs.len() as f64;
        let mean = |pick: fn(&AgentState) -> Vec3| {
            pairs.iter().map(|(s, _)| pick(s)).sum::<Vec3>() / count
        };
        let mut consensus_z = [0.0; CHANNELS];
        for (s, _) in &pairs {
            for (z, zj) in consensus_z.iter_mut().zip(&s.estimates.consensus_z) {
                *z += zj / count;
            }
        }
        let mut heard = [-1.0; MAX_TEAM];
        for (s, _) in &pairs {
            for (h, &t) in heard.iter_mut().zip(&s.heard) {
                *h = f64::max(*h, t);
            }
        }
        JoinStep::Booted(Box::new(Boot {
            position,
            eigenvector: mean(|s| s.eigenvector),
            eigenvector8: mean(|s| s.eigenvector8),
            consensus_z,
            heard,
        }))
    }
}

/// Where ranges to `anchors` put a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Fit {
    /// Four or more anchors off one plane: one point.
    Unique(Vec3),
    /// Anchors on a plane (three always are): a point on each side, `height` from it
    /// along `normal` (plus) and against it (minus).
    Mirror {
        plus: Vec3,
        minus: Vec3,
        normal: Vec3,
        height: f64,
    },
}

/// The least-squares point(s) whose distances to `anchors` match their ranges
/// (Gauss–Newton from both sides of the anchors' best-fit plane); `None` when fewer than
/// three anchors, anchors on a line, or no convergence.
pub(crate) fn mirror_fit(anchors: &[(Vec3, f64)]) -> Option<Fit> {
    if anchors.len() < 3 {
        return None;
    }
    let count = anchors.len() as f64;
    let centroid = anchors.iter().map(|(p, _)| *p).sum::<Vec3>() / count;
    let scatter: Matrix3<f64> = anchors
        .iter()
        .map(|(p, _)| (p - centroid) * (p - centroid).transpose())
        .sum::<Matrix3<f64>>()
        / count;
    let eigen = SymmetricEigen::new(scatter);
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    let spread = |k: usize| eigen.eigenvalues[order[k]].max(0.0).sqrt();
    if spread(1) < MIN_BOOT_SPREAD {
        return None;
    }
    let normal: Vec3 = eigen.eigenvectors.column(order[0]).into_owned();
    let mean_range = anchors.iter().map(|(_, r)| r).sum::<f64>() / count;
    let solve = |side: f64| {
        gauss_newton(anchors, centroid + side * mean_range * normal)
            .filter(|p| p.iter().all(|x| x.is_finite()))
    };
    if anchors.len() >= MIN_BOOT_NEIGHBOURS && spread(0) >= MIN_BOOT_SPREAD {
        let best = [solve(1.0), solve(-1.0)]
            .into_iter()
            .flatten()
            .min_by(|a, b| residual(anchors, a).total_cmp(&residual(anchors, b)))?;
        return Some(Fit::Unique(best));
    }
    let (plus, minus) = (solve(1.0)?, solve(-1.0)?);
    let height = ((plus - centroid).dot(&normal) - (minus - centroid).dot(&normal)) / 2.0;
    Some(Fit::Mirror {
        plus,
        minus,
        normal,
        height: height.abs(),
    })
}

fn residual(anchors: &[(Vec3, f64)], p: &Vec3) -> f64 {
    anchors
        .iter()
        .map(|(a, r)| ((p - a).norm() - r).powi(2))
        .sum()
}

fn gauss_newton(anchors: &[(Vec3, f64)], start: Vec3) -> Option<Vec3> {
    let mut p = start;
    for _ in 0..50 {
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vec3::zeros();
        for (a, r) in anchors {
            let d = p - a;
            let norm = d.norm().max(1e-9);
            let row = d / norm;
            jtj += row * row.transpose();
            jtr += row * (norm - r);
        }
        let step = jtj.try_inverse()? * jtr;
        p -= step;
        if step.norm() < 1e-10 {
            break;
        }
    }
    Some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Heartbeats travel one hop per merge and never come from the future.
    #[test]
    fn heartbeats_spread_by_max_consensus() {
        let mut a = [-1.0; MAX_TEAM];
        a[0] = 1.0;
        let mut b = [-1.0; MAX_TEAM];
        b[1] = 2.9;
        b[2] = 5.0; // ahead of this agent's clock
        b[3] = 0.5;
        let mut merged = a;
        merge_heard_into(&mut merged, (0, 4), 3.0, [&b].into_iter());
        assert_eq!(merged[0], 3.0, "own heartbeat is now");
        assert_eq!(merged[1], 2.9);
        assert_eq!(merged[2], -1.0, "a heartbeat from the future is not taken");
        assert_eq!(merged[3], 0.5);
        let state = |heard| AgentState {
            heard,
            ..AgentState::blank(0, 4)
        };
        // At t = 3: robots 0 and 1 within the timeout (0.15 s), 3 (2.5 s ago) gone.
        let s = state(merged);
        assert_eq!(
            s.alive(3.0, 4, messages::MEMBER_TIMEOUT_S)
                .collect::<Vec<_>>(),
            [0, 1]
        );
        assert_eq!(s.live_count(3.0, 4, messages::MEMBER_TIMEOUT_S), 2);
    }

    /// Against the exact point: four or more non-coplanar anchors give it back from noisy
    /// starting sides; coplanar anchors are refused.
    #[test]
    fn multilateration_finds_the_point_and_refuses_coplanar_anchors() {
        let truth = Vec3::new(1.3, -0.7, 2.2);
        let anchors: Vec<(Vec3, f64)> = [
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(0.0, 4.0, 0.5),
            Vec3::new(-3.0, -2.0, 1.0),
            Vec3::new(0.5, 0.5, 5.0),
        ]
        .into_iter()
        .map(|a| (a, (truth - a).norm()))
        .collect();
        let Some(Fit::Unique(p)) = mirror_fit(&anchors) else {
            panic!("four non-coplanar anchors fix one point");
        };
        assert!((p - truth).norm() < 1e-8, "{p} vs {truth}");
        let flat: Vec<(Vec3, f64)> = anchors
            .iter()
            .map(|(a, _)| {
                let a = Vec3::new(a.x, a.y, 0.0);
                (a, (truth - a).norm())
            })
            .collect();
        let Some(Fit::Mirror { plus, minus, .. }) = mirror_fit(&flat) else {
            panic!("coplanar anchors leave a mirror image");
        };
        let mirrored = Vec3::new(truth.x, truth.y, -truth.z);
        assert!((plus - truth).norm() < 1e-8 || (minus - truth).norm() < 1e-8);
        assert!((plus - mirrored).norm() < 1e-8 || (minus - mirrored).norm() < 1e-8);
        assert_eq!(mirror_fit(&flat[..2]), None, "two anchors fix no point");
    }
}
