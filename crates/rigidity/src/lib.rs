//! Weighted rigidity of 3-D frameworks, after Zelazo, Franchi, Bülthoff and Robuffo
//! Giordano, "Decentralized rigidity maintenance control with range measurements", with
//! the corrections of `docs/design/math.md`.
//!
//! Conventions: agents are `0..n`; a 3n-vector is stored interleaved
//! `(x0, y0, z0, x1, …)`; the symmetric rigidity matrix is `R(p)ᵀ W R(p)` with one weight
//! per edge (not squared), so that `λ7 = Σ W_ij ((p_i − p_j)·(v_i − v_j))²` holds exactly.
//!
//! This crate is pure: no I/O, no clocks, no randomness.

pub mod analysis;
mod error;
mod framework;
mod gradient;
mod nullspace;
mod potential;
mod smooth;
mod spectrum;
pub mod weights;

pub use error::RigidityError;
pub use framework::{Edge, Framework, complete_graph, min_pair_distance};
pub use gradient::{lambda7_gradient_fixed, lambda7_gradient_weighted};
pub use nullspace::{null_space_basis, null_space_block, null_space_projector};
pub use potential::{PotentialParams, PotentialShape};
pub use smooth::smoothstep;
pub use spectrum::{Spectrum, from_blocks, to_blocks};

pub use nalgebra::{DMatrix, DVector, Vector3};

/// A position or a per-agent 3-vector, world-aligned, SI units.
pub type Vec3 = Vector3<f64>;
