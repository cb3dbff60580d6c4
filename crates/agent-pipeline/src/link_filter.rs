//! What an agent does with its raw link measurements before the filters see them: a range
//! that jumps from the link's last accepted one by more than a gate is an outlier, and a
//! link missing for a tick (a dropout) is not a lost link. Both are bridged with the last
//! accepted measurement for a bounded time. A link whose weight had faded to ~0 is never
//! held: that is how a real loss (range, occlusion) ends, smoothly, so holding it would
//! only keep a zero weight alive. A link with no accepted measurement yet (new, or back
//! after a gap) is taken only once two consecutive ranges agree within the gate, so an
//! outlier is never the reference the next ranges are gated against.

use std::borrow::Cow;

use messages::{LinkMeasurement, MAX_TEAM, Measurements, Vec3};
use rigidity::weights::WeightParams;

/// Below this `γa·γb` a link that disappears was being lost, not dropped.
const HOLD_MIN_FACTOR: f64 = 1e-3;

/// Ages are sums of steps: compare them with a tolerance well under one step.
const AGE_SLACK: f64 = 1e-9;

#[derive(Debug, Clone, Copy)]
struct Held {
    link: LinkMeasurement,
    /// The special agent's measured relative position of this partner.
    relative: Option<Vec3>,
    /// Seconds since it was measured and accepted.
    age: f64,
}

/// What no sensor should give and no agent may act on: links to itself or to an id
/// outside the team, ranges that are not finite and positive, clearances or gradients
/// that are not finite, a non-finite operator input (taken as none). Left out here, so
/// garbage on the wire never reaches the filters.
pub(crate) fn sanitize(measured: &Measurements, id: usize, n: usize) -> Cow<'_, Measurements> {
    let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
    let link_ok = |l: &LinkMeasurement| {
        l.partner < n
            && l.partner != id
            && l.range.is_finite()
            && l.range > 0.0
            && l.los_clearance.is_none_or(f64::is_finite)
            && finite(&l.los_gradient)
    };
    let relative_ok = |(j, r): &(usize, Vec3)| *j < n && *j != id && finite(r);
    let clearance_ok = |m: &Measurements| {
        m.obstacle_clearance
            .is_none_or(|(c, g)| c.is_finite() && finite(&g))
    };
    // Almost every tick is clean: then the measurements are used as they came.
    if measured.links.iter().all(link_ok)
        && measured.relative_positions.iter().all(relative_ok)
        && clearance_ok(measured)
        && finite(&measured.operator_input)
    {
        return Cow::Borrowed(measured);
    }
    let mut m = measured.clone();
    m.links.retain(link_ok);
    m.relative_positions.retain(relative_ok);
    if !clearance_ok(&m) {
        m.obstacle_clearance = None;
    }
    if !finite(&m.operator_input) {
        m.operator_input = Vec3::zeros();
    }
    Cow::Owned(m)
}

/// Per-partner memory of the last accepted measurement.
#[derive(Debug, Clone, Default)]
pub(crate) struct LinkFilter {
    gate: f64,
    hold: f64,
    last: Vec<Option<Held>>,
    /// A new link's first range, waiting for a second one that agrees with it.
    pending: Vec<Option<f64>>,
    /// Ranges gated out and links bridged so far (for tests and logs).
    pub(crate) rejected: u64,
    pub(crate) bridged: u64,
    /// The last tick's output, refilled at each: its lists keep their allocations.
    out: Measurements,
}

impl LinkFilter {
    /// `gate`: metres (0: no gate); `hold`: seconds (0: never bridge).
    pub(crate) fn new(n: usize, gate: f64, hold: f64) -> Self {
        Self {
            gate,
            hold,
            last: vec![None; n],
            pending: vec![None; n],
            rejected: 0,
            bridged: 0,
            out: Measurements::default(),
        }
    }

    /// The measurements the filters use at this tick of `dt` seconds.
    pub(crate) fn apply(
        &mut self,
        measured: &Measurements,
        dt: f64,
        weights: &WeightParams,
    ) -> &Measurements {
        if self.gate == 0.0 && self.hold == 0.0 {
            self.out.clone_from(measured);
            return &self.out;
        }
        let mut out = std::mem::take(&mut self.out);
        out.tick = measured.tick;
        out.time = measured.time;
        out.links.clear();
        out.obstacle_clearance = measured.obstacle_clearance;
        out.relative_positions.clear();
        out.operator_input = measured.operator_input;
        let relative_of = |partner: usize| {
            measured
                .relative_positions
                .iter()
                .find(|(j, _)| *j == partner)
                .map(|(_, r)| *r)
        };
        let mut seen = [false; MAX_TEAM];
        for link in &measured.links {
            let Some(slot) = self.last.get_mut(link.partner) else {
                continue;
            };
            seen[link.partner] = true;
            if slot.is_none() && self.gate > 0.0 {
                let first = self.pending[link.partner].replace(link.range);
                if first.is_none_or(|r| (link.range - r).abs() > self.gate) {
                    continue;
                }
            }
            let relative = relative_of(link.partner);
            let outlier = match slot {
                Some(held) if self.gate > 0.0 && held.age + dt <= self.hold + AGE_SLACK => {
                    (link.range - held.link.range).abs() > self.gate
                }
                _ => false,
            };
            if outlier {
                let held = slot.as_mut().expect("matched Some");
                held.age += dt;
                self.rejected += 1;
                push(&mut out, held);
            } else {
                let held = Held {
                    link: *link,
                    relative,
                    age: 0.0,
                };
                *slot = Some(held);
                push(&mut out, &held);
            }
        }
        for (partner, slot) in self.last.iter_mut().enumerate() {
            if seen[partner] {
                continue;
            }
            self.pending[partner] = None;
            match slot {
                Some(held)
                    if held.age + dt <= self.hold + AGE_SLACK
                        && factor(weights, &held.link) >= HOLD_MIN_FACTOR =>
                {
                    held.age += dt;
                    self.bridged += 1;
                    push(&mut out, held);
                }
                _ => *slot = None,
            }
        }
        out.links.sort_by_key(|l| l.partner);
        out.relative_positions.sort_by_key(|r| r.0);
        self.out = out;
        &self.out
    }
}

fn push(out: &mut Measurements, held: &Held) {
    out.links.push(held.link);
    if let Some(r) = held.relative {
        out.relative_positions.push((held.link.partner, r));
    }
}

/// `γa·γb` of a measured link (of the held one, when it goes missing: only then is it
/// needed).
fn factor(weights: &WeightParams, link: &LinkMeasurement) -> f64 {
    let los = link.los_clearance.map_or(1.0, |c| weights.los_factor(c).0);
    weights.gamma_range(link.range).0 * los
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(partner: usize, range: f64) -> LinkMeasurement {
        LinkMeasurement {
            partner,
            range,
            los_clearance: None,
            los_gradient: Vec3::zeros(),
        }
    }

    fn tick(links: Vec<LinkMeasurement>) -> Measurements {
        Measurements {
            links,
            ..Measurements::default()
        }
    }

    const DT: f64 = 0.001;

    #[test]
    fn an_outlier_is_replaced_by_the_last_accepted_range() {
        let weights = WeightParams::default();
        let mut filter = LinkFilter::new(3, 0.3, 0.05);
        // New links: taken once two ranges agree.
        let first = filter.apply(&tick(vec![link(1, 4.0), link(2, 3.0)]), DT, &weights);
        assert!(first.links.is_empty());
        filter.apply(&tick(vec![link(1, 4.0), link(2, 3.0)]), DT, &weights);
        let out = filter.apply(&tick(vec![link(1, 5.0), link(2, 3.001)]), DT, &weights);
        assert_eq!(out.links[0].range, 4.0, "the +1 m outlier is gated out");
        assert_eq!(out.links[1].range, 3.001, "a normal change passes");
        let out = filter.apply(&tick(vec![link(1, 4.002), link(2, 3.002)]), DT, &weights);
        assert_eq!(out.links[0].range, 4.002);
        assert_eq!(filter.rejected, 1);
    }

    #[test]
    fn a_new_link_whose_first_range_is_an_outlier_waits_for_two_that_agree() {
        let weights = WeightParams::default();
        let mut filter = LinkFilter::new(2, 0.3, 0.05);
        let ranges: Vec<Option<f64>> = [5.0, 4.0, 4.001, 4.002]
            .iter()
            .map(|&r| {
                let out = filter.apply(&tick(vec![link(1, r)]), DT, &weights);
                out.links.first().map(|l| l.range)
            })
            .collect();
        assert_eq!(ranges, [None, None, Some(4.001), Some(4.002)]);
    }

    #[test]
    fn a_dropout_is_bridged_for_the_hold_time_then_the_link_goes() {
        let weights = WeightParams::default();
        let mut filter = LinkFilter::new(2, 0.3, 0.005);
        filter.apply(&tick(vec![link(1, 4.0)]), DT, &weights);
        filter.apply(&tick(vec![link(1, 4.0)]), DT, &weights);
        for k in 0..5 {
            let out = filter.apply(&tick(vec![]), DT, &weights);
            assert_eq!(out.links.len(), 1, "tick {k} bridged");
            assert_eq!(out.links[0].range, 4.0);
        }
        assert!(filter.apply(&tick(vec![]), DT, &weights).links.is_empty());
        // A link that comes back is new: no stale reference to gate against, taken once
        // two ranges agree.
        assert!(
            filter
                .apply(&tick(vec![link(1, 4.5)]), DT, &weights)
                .links
                .is_empty()
        );
        let out = filter.apply(&tick(vec![link(1, 4.5)]), DT, &weights);
        assert_eq!(out.links[0].range, 4.5);
    }

    #[test]
    fn a_link_lost_at_the_edge_of_range_is_not_held() {
        let weights = WeightParams::default();
        let mut filter = LinkFilter::new(2, 0.3, 0.05);
        // γa(5.9995 m) ≈ 1e-9: the link was fading out.
        let fading = tick(vec![link(1, weights.sensing_range - 5e-4)]);
        filter.apply(&fading, DT, &weights);
        assert_eq!(filter.apply(&fading, DT, &weights).links.len(), 1);
        assert!(filter.apply(&tick(vec![]), DT, &weights).links.is_empty());
    }

    #[test]
    fn a_gated_range_that_persists_beyond_the_hold_is_accepted() {
        let weights = WeightParams::default();
        let mut filter = LinkFilter::new(2, 0.3, 0.003);
        filter.apply(&tick(vec![link(1, 4.0)]), DT, &weights);
        filter.apply(&tick(vec![link(1, 4.0)]), DT, &weights);
        let ranges: Vec<f64> = (0..6)
            .map(|_| filter.apply(&tick(vec![link(1, 5.0)]), DT, &weights).links[0].range)
            .collect();
        assert_eq!(&ranges[..3], [4.0, 4.0, 4.0]);
        assert_eq!(ranges[5], 5.0);
    }

    #[test]
    fn without_gate_and_hold_the_measurements_pass_unchanged() {
        let weights = WeightParams::default();
        let mut filter = LinkFilter::new(2, 0.0, 0.0);
        let m = tick(vec![link(1, 4.0)]);
        filter.apply(&m, DT, &weights);
        assert_eq!(*filter.apply(&tick(vec![]), DT, &weights), tick(vec![]));
        assert_eq!(*filter.apply(&m, DT, &weights), m);
    }
}
