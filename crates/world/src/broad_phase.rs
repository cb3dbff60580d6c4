//! Which robot pairs can be near each other: a sweep along x over the robots kept sorted
//! from tick to tick, so that a tick computes the distances of the pairs within a cutoff
//! of each other along x instead of all n(n − 1)/2.

use rigidity::Vec3;

use crate::world::pair_index;

/// Robot pairs' distances for one set of positions, by [`pair_index`]. A pair whose x
/// coordinates differ by `cutoff` or more is not measured: its entry is `f64::INFINITY`
/// (its distance is at least `cutoff`).
#[derive(Debug, Clone, Default)]
pub struct PairDistances {
    /// Robot ids by increasing x at the last update: nearly sorted at the next one, which
    /// an insertion sort then fixes in about n steps.
    order: Vec<usize>,
    distances: Vec<f64>,
    nearest: f64,
}

impl PairDistances {
    /// The distances of `positions` within `cutoff` along x.
    pub fn update(&mut self, positions: &[Vec3], cutoff: f64) {
        let n = positions.len();
        if self.order.len() != n {
            self.order = (0..n).collect();
        }
        let x = |i: usize| positions[i].x;
        for i in 1..n {
            let mut j = i;
            while j > 0 && x(self.order[j - 1]) > x(self.order[j]) {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        self.distances.clear();
        self.distances
            .resize(n * n.saturating_sub(1) / 2, f64::INFINITY);
        self.nearest = f64::INFINITY;
        for (a, &first) in self.order.iter().enumerate() {
            for &second in &self.order[a + 1..] {
                if x(second) - x(first) >= cutoff {
                    break;
                }
                let (u, v) = (first.min(second), first.max(second));
                let distance = (positions[u] - positions[v]).norm();
                self.distances[pair_index(u, v, n)] = distance;
                self.nearest = self.nearest.min(distance);
            }
        }
    }

    /// Pair `k`'s distance ([`pair_index`] order); infinite when not measured.
    pub fn get(&self, k: usize) -> f64 {
        self.distances[k]
    }

    /// Every pair's entry, by [`pair_index`].
    pub fn as_slice(&self) -> &[f64] {
        &self.distances
    }

    /// The smallest distance measured; infinite when no pair is within the cutoff.
    pub fn nearest(&self) -> f64 {
        self.nearest
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn brute_force(positions: &[Vec3]) -> Vec<f64> {
        let n = positions.len();
        let mut out = Vec::new();
        for u in 0..n {
            for v in u + 1..n {
                out.push((positions[u] - positions[v]).norm());
            }
        }
        out
    }

    proptest! {
        /// Over a sequence of moves, as the world makes them: every pair is either measured
        /// exactly as all pairs would be, or left out with a distance at least the cutoff;
        /// every pair within the cutoff is measured.
        #[test]
        fn the_sweep_measures_every_pair_within_the_cutoff(
            start in prop::collection::vec(prop::array::uniform3(-20.0..20.0f64), 1..40),
            moves in prop::collection::vec(prop::array::uniform3(-3.0..3.0f64), 1..5),
            cutoff in 0.5..12.0f64,
        ) {
            let mut positions: Vec<Vec3> = start.iter().map(|p| Vec3::from(*p)).collect();
            let mut pairs = PairDistances::default();
            for (step, m) in moves.iter().enumerate() {
                for (i, p) in positions.iter_mut().enumerate() {
                    // Each robot its own move, some crossing others along x.
                    let s = ((i + step) % 7) as f64 / 3.0 - 1.0;
                    *p += s * Vec3::from(*m);
                }
                pairs.update(&positions, cutoff);
                let all = brute_force(&positions);
                prop_assert_eq!(pairs.as_slice().len(), all.len());
                for (k, (&got, &exact)) in pairs.as_slice().iter().zip(&all).enumerate() {
                    if got.is_finite() {
                        prop_assert_eq!(got.to_bits(), exact.to_bits(), "pair {}", k);
                    } else {
                        prop_assert!(exact >= cutoff, "pair {} at {} m left out", k, exact);
                    }
                }
                let nearest = all.iter().copied().fold(f64::INFINITY, f64::min);
                if nearest < cutoff {
                    prop_assert_eq!(pairs.nearest(), nearest);
                } else {
                    prop_assert!(pairs.nearest() >= cutoff);
                }
            }
        }
    }
}
