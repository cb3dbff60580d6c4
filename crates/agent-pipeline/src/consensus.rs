use rigidity::Vec3;

/// Consensus channels, each tracking the team average of one local quantity:
/// `0..6` `T_iᵀ v̂_i` (the six null-space coordinates), `6..9` `v̂_i ∘ v̂_i`,
/// `9..12` `p̂_i`, `12..18` the second moments `p̂x², p̂y², p̂z², p̂x p̂y, p̂x p̂z, p̂y p̂z`.
/// The paper's estimator needs the first nine; the projected one all eighteen, the last
/// nine giving the Gram matrix `TᵀT/n`.
pub const CHANNELS: usize = 18;
pub const PAPER_CHANNELS: usize = 9;

/// The local inputs `u_i` of the consensus filters for position estimate `q = p̂_i` and
/// eigenvector estimate `v = v̂_i`. Channels 3..6 equal the paper's `z^xy`, `z^xz` and
/// `−z^yz` (the sign matches column 6 of `T`).
pub fn consensus_inputs(q: &Vec3, v: &Vec3) -> [f64; CHANNELS] {
    [
        v.x,
        v.y,
        v.z,
        q.y * v.x - q.x * v.y,
        q.z * v.x - q.x * v.z,
        q.z * v.y - q.y * v.z,
        v.x * v.x,
        v.y * v.y,
        v.z * v.z,
        q.x,
        q.y,
        q.z,
        q.x * q.x,
        q.y * q.y,
        q.z * q.z,
        q.x * q.y,
        q.x * q.z,
        q.y * q.z,
    ]
}

/// PI average consensus (Freeman et al. 2006), channel by channel, for the first
/// `channels` channels:
/// `ż_i = γ(u_i − z_i) − K_P Σ_j (z_i − z_j) + K_I Σ_j (w_i − w_j)`,
/// `ẇ_i = −K_I Σ_j (z_i − z_j)`.
/// `neighbours` yields each neighbour's `(z_j, w_j)`. Returns `(ż_i, ẇ_i)`.
#[allow(clippy::too_many_arguments)]
pub fn pi_consensus_derivative<'a>(
    gamma: f64,
    k_p: f64,
    k_i: f64,
    channels: usize,
    u: &[f64; CHANNELS],
    z: &[f64; CHANNELS],
    w: &[f64; CHANNELS],
    neighbours: impl Iterator<Item = (&'a [f64; CHANNELS], &'a [f64; CHANNELS])>,
) -> ([f64; CHANNELS], [f64; CHANNELS]) {
    let mut z_diff = [0.0; CHANNELS];
    let mut w_diff = [0.0; CHANNELS];
    for (zj, wj) in neighbours {
        for c in 0..channels {
            z_diff[c] += z[c] - zj[c];
            w_diff[c] += w[c] - wj[c];
        }
    }
    let mut dz = [0.0; CHANNELS];
    let mut dw = [0.0; CHANNELS];
    for c in 0..channels {
        dz[c] = gamma * (u[c] - z[c]) - k_p * z_diff[c] + k_i * w_diff[c];
        dw[c] = -k_i * z_diff[c];
    }
    (dz, dw)
}
