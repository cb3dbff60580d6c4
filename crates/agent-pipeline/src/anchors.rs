//! The special agent's choice of ι and κ (the two anchored neighbours, eq. 25).

use messages::{MAX_ANCHORS, Measurements, Vec3};

/// Switch to another anchor pair only when its |sin| beats the current one's by this
/// much, so that ι and κ do not chatter between near-equal choices.
const ANCHOR_HYSTERESIS: f64 = 0.1;

/// The anchor pair currently chosen, kept between steps for the hysteresis.
#[derive(Debug, Clone, Default)]
pub(crate) struct AnchorChoice {
    pair: Option<(usize, usize)>,
}

impl AnchorChoice {
    /// ι, κ: the pair of measured neighbours whose offsets are farthest from collinear
    /// (largest |sin| of their angle), with hysteresis; each with its measured offset.
    pub fn choose(&mut self, measurements: &Measurements) -> [Option<(usize, Vec3)>; MAX_ANCHORS] {
        let rel = &measurements.relative_positions;
        let sine = |a: &Vec3, b: &Vec3| a.cross(b).norm() / (a.norm() * b.norm()).max(1e-12);
        let find = |id: usize| rel.iter().find(|r| r.0 == id).map(|r| r.1);
        let current = self
            .pair
            .and_then(|(a, b)| Some((a, b, sine(&find(a)?, &find(b)?))));
        let mut best: Option<(usize, usize, f64)> = None;
        for (k, a) in rel.iter().enumerate() {
            for b in &rel[k + 1..] {
                let s = sine(&a.1, &b.1);
                if best.is_none_or(|x| s > x.2) {
                    best = Some((a.0, b.0, s));
                }
            }
        }
        let chosen = match (current, best) {
            (Some(c), Some(b)) if b.2 <= c.2 + ANCHOR_HYSTERESIS => Some(c),
            (_, b) => b,
        };
        self.pair = chosen.map(|(a, b, _)| (a, b));
        match chosen {
            Some((a, b, _)) => [
                Some((a, find(a).expect("measured"))),
                Some((b, find(b).expect("measured"))),
            ],
            None => [None; MAX_ANCHORS],
        }
    }
}
