//! The neighbours an agent uses at one step: partners it senses whose broadcast it holds.

use messages::{AgentState, LinkMeasurement, MAX_TEAM, Measurements, Vec3};
use rigidity::weights::WeightParams;
use smallvec::SmallVec;

/// Per-neighbour quantities of one step.
pub(crate) struct Neighbour<'a> {
    pub link: &'a LinkMeasurement,
    pub state: &'a AgentState,
    /// `p̂_i − p̂_j` scaled to the measured range `ℓ_ij`.
    pub offset: Vec3,
    /// Unit vector of `offset`.
    pub unit: Vec3,
    /// `|‖p̂_i − p̂_j‖ − ℓ_ij|`: how far the position estimates are off along the edge.
    pub range_residual: f64,
    /// Collision factor term `s(ℓ_ij)` and its derivative.
    pub proximity: (f64, f64),
}

/// A step's neighbours: a robot senses a handful, kept off the heap.
pub(crate) type Neighbours<'a> = SmallVec<[Neighbour<'a>; 16]>;

/// Agent `id`'s sensed partners paired with their broadcasts (any list; a partner whose
/// broadcast is missing is left out, so are broadcasts of partners not sensed).
pub(crate) fn sensed_neighbours<'a>(
    id: usize,
    own: &AgentState,
    weights: &WeightParams,
    measurements: &'a Measurements,
    broadcasts: &[&'a AgentState],
) -> Neighbours<'a> {
    let mut neighbours = Neighbours::new();
    fill_sensed_neighbours(&mut neighbours, id, own, weights, measurements, broadcasts);
    neighbours
}

/// [`sensed_neighbours`] filled into `neighbours` (emptied first): the agent step's list,
/// a kilobyte, stays in its frame instead of being returned by copy.
pub(crate) fn fill_sensed_neighbours<'a>(
    neighbours: &mut Neighbours<'a>,
    id: usize,
    own: &AgentState,
    weights: &WeightParams,
    measurements: &'a Measurements,
    broadcasts: &[&'a AgentState],
) {
    neighbours.clear();
    // Each partner's broadcast by id, the first of a list that holds two: one pass over the
    // list instead of one search per link.
    let mut first: [Option<&'a AgentState>; MAX_TEAM] = [None; MAX_TEAM];
    for s in broadcasts {
        if s.id != id
            && let Some(slot) = first.get_mut(s.id)
            && slot.is_none()
        {
            *slot = Some(*s);
        }
    }
    neighbours.extend(measurements.links.iter().filter_map(|link| {
        let state = (*first.get(link.partner)?)?;
        let offset = own.position - state.position;
        let norm = offset.norm();
        let unit = if norm > 1e-9 {
            offset / norm
        } else {
            Vec3::zeros()
        };
        Some(Neighbour {
            link,
            state,
            // Direction from the estimates, length from the measured range: the
            // same at convergence, and 𝓡̂ (so the explicit step's stiffness) stays
            // bounded by the sensing range while the estimates are off.
            offset: unit * link.range,
            unit,
            range_residual: (norm - link.range).abs(),
            proximity: weights.clearance_factor(link.range),
        })
    }));
}
