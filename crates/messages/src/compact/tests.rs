use proptest::prelude::*;

use super::*;
use crate::{RAYLEIGH, boot_heard};

const SETS: [ChannelSet; 4] = [
    ChannelSet {
        team_steering: false,
        projected: false,
    },
    ChannelSet {
        team_steering: true,
        projected: false,
    },
    ChannelSet {
        team_steering: false,
        projected: true,
    },
    ChannelSet {
        team_steering: true,
        projected: true,
    },
];

fn codec(n: usize, channels: ChannelSet, beat_unit_ticks: u64) -> StateCodec {
    StateCodec {
        n,
        dt: 0.001,
        period_steps: 10,
        beat_unit_ticks,
        anchor_unit_m: StateCodec::anchor_unit_for(6.0),
        channels,
    }
}

/// A state with every field away from zero, `anchors` anchors.
fn state(id: usize, n: usize, anchors: usize) -> AgentState {
    let mut s = AgentState::blank(id, n);
    s.position = Vec3::new(13.25, -4.5, 2.125);
    s.eigenvector = Vec3::new(0.31, -0.02, 0.17);
    s.eigenvector8 = Vec3::new(-0.4, 0.11, 0.05);
    for c in 0..CHANNELS {
        s.estimates.consensus_z[c] = 0.37 * (c as f64 + 1.0) - 3.0;
        s.estimates.consensus_w[c] = -1.7 / (c as f64 + 0.5);
    }
    s.estimates.lambda7_hat = 8.79;
    s.estimates.lambda8_hat = 11.2;
    s.estimates.lambda7_bound = 0.013;
    s.estimates.collision_factor = 0.97;
    s.estimates.edge_energy = [2.5, 3.25];
    for (k, slot) in s.anchors.iter_mut().take(anchors).enumerate() {
        *slot = Some(((id + k + 1) % n, Vec3::new(1.5, -0.75, 0.3 * k as f64)));
    }
    s.joined = true;
    s.holding = id % 2 == 1;
    s
}

#[test]
fn every_message_fits_the_budget_at_every_team_size() {
    for set in SETS {
        for n in 3..=MAX_TEAM {
            for anchors in 0..=MAX_ANCHORS {
                let c = codec(n, set, 1);
                let bytes = c.message_bytes(anchors);
                assert!(bytes <= STATE_BYTES_BUDGET, "{set:?}, n {n}: {bytes} B");
                assert!(
                    c.heartbeats_per_message(anchors) >= MIN_HEARTBEATS.min(n),
                    "{set:?}, n {n}: too few heartbeats"
                );
                // What encode writes is what the size says.
                let mut out = [0; MAX_STATE_BYTES];
                let written = c.encode(&state(0, n, anchors), Some(1234), &mut out);
                assert_eq!(written, bytes, "{set:?}, n {n}, {anchors} anchors");
            }
        }
    }
    // The default scenario's (projected, individual, six robots, special agent): every
    // heartbeat fits.
    let c = codec(6, SETS[2], 1);
    assert_eq!(c.heartbeats_per_message(2), 6);
    assert_eq!(
        c.message_bytes(2),
        HEAD_BYTES + 2 * ANCHOR_BYTES + 22 * 4 + 9 * 8 + 1 + 6
    );
}

#[test]
fn a_state_comes_back_at_the_precision_of_its_fields() {
    for set in SETS {
        let c = codec(12, set, 1);
        let s = state(3, 12, 2);
        let mut out = [0; MAX_STATE_BYTES];
        let len = c.encode(&s, Some(777), &mut out);
        let (back, tick) = c.decode(&out[..len]).unwrap();
        assert_eq!(tick, Some(777));
        assert_eq!(back.tick, 777);
        assert_eq!(
            (back.id, back.joined, back.holding),
            (s.id, s.joined, s.holding)
        );
        let close = |a: f64, b: f64, rel: f64| (a - b).abs() <= rel * b.abs().max(1e-3);
        for (a, b) in [
            (back.position, s.position),
            (back.eigenvector, s.eigenvector),
            (back.eigenvector8, s.eigenvector8),
        ] {
            for k in 0..3 {
                assert!(close(a[k], b[k], 1e-7), "{a} vs {b}");
            }
        }
        for (a, b) in back.anchors.iter().zip(&s.anchors) {
            let ((pa, oa), (pb, ob)) = (a.unwrap(), b.unwrap());
            assert_eq!(pa, pb);
            for k in 0..3 {
                assert!((oa[k] - ob[k]).abs() <= 0.5 * c.anchor_unit_m + 1e-12);
            }
        }
        let (e, f) = (&back.estimates, &s.estimates);
        assert!(close(e.lambda7_hat, f.lambda7_hat, 1e-7));
        for (a, b) in [
            (e.lambda8_hat, f.lambda8_hat),
            (e.lambda7_bound, f.lambda7_bound),
            (e.collision_factor, f.collision_factor),
            (e.edge_energy[0], f.edge_energy[0]),
            (e.edge_energy[1], f.edge_energy[1]),
        ] {
            assert!(close(a, b, 5e-4), "{a} vs {b}");
        }
        let carried: Vec<usize> = set.channels().collect();
        for ch in 0..CHANNELS {
            let (z, w) = (e.consensus_z[ch], e.consensus_w[ch]);
            if !carried.contains(&ch) {
                assert_eq!((z, w), (0.0, 0.0), "channel {ch} is not carried");
                continue;
            }
            let rel = if (POSITION..POSITION + 9).contains(&ch) {
                1e-7
            } else {
                5e-4
            };
            assert!(close(z, f.consensus_z[ch], rel), "z of channel {ch}");
            assert!(close(w, f.consensus_w[ch], rel), "w of channel {ch}");
        }
    }
}

#[test]
fn the_channel_sets_carry_what_each_estimator_reads() {
    let paper: Vec<usize> = SETS[0].channels().collect();
    assert_eq!(paper, (0..STEER).collect::<Vec<_>>());
    let team_paper: Vec<usize> = SETS[1].channels().collect();
    assert_eq!(team_paper, (0..crate::PAPER_CHANNELS).collect::<Vec<_>>());
    let projected: Vec<usize> = SETS[2].channels().collect();
    assert_eq!(projected.len(), CHANNELS - 4);
    assert!(projected.contains(&RAYLEIGH) && !projected.contains(&STEER));
    let all: Vec<usize> = SETS[3].channels().collect();
    assert_eq!(all, (0..CHANNELS).collect::<Vec<_>>());
}

#[test]
fn the_boot_state_says_so() {
    let c = codec(6, SETS[2], 1);
    let s = AgentState {
        heard: boot_heard(6),
        ..AgentState::blank(2, 6)
    };
    let mut out = [0; MAX_STATE_BYTES];
    let len = c.encode(&s, None, &mut out);
    let (back, tick) = c.decode(&out[..len]).unwrap();
    assert_eq!(tick, None);
    assert_eq!(back.tick, 0);
    assert_eq!(&back.heard[..6], &[0.0; 6]);
    assert!(back.heard[6..].iter().all(|&h| h == -1.0));
    assert!(
        back.estimates.lambda7_bound.is_nan(),
        "no certificate stays none"
    );
}

#[test]
fn heartbeats_in_whole_ticks_come_back_to_the_bit() {
    let c = codec(6, SETS[2], 1);
    let mut s = state(1, 6, 0);
    let tick = 52_345_u64;
    s.heard = [-1.0; MAX_TEAM];
    for (k, back) in [0_u64, 3, 17, 120, 200].into_iter().enumerate() {
        s.heard[k] = (tick - back) as f64 * c.dt;
    }
    s.heard[1] = tick as f64 * c.dt;
    let back = c.round_trip(&s, Some(tick));
    assert_eq!(back.heard, s.heard);
}

#[test]
fn coarse_heartbeat_ages_round_older_never_younger() {
    let unit = 7;
    let c = codec(6, SETS[2], unit);
    let tick = 90_000_u64;
    for back in 0..300_u64 {
        let mut s = state(0, 6, 0);
        s.heard[3] = (tick - back) as f64 * c.dt;
        let got = c.round_trip(&s, Some(tick)).heard[3];
        if back.div_ceil(unit) >= u64::from(UNHEARD) {
            assert_eq!(got, -1.0, "{back} ticks back is beyond the window of ages");
            continue;
        }
        assert!(got <= s.heard[3], "{back} ticks back came back younger");
        assert!(s.heard[3] - got < unit as f64 * c.dt + 1e-12);
    }
}

#[test]
fn the_heartbeat_window_covers_the_team_within_its_cycle() {
    for set in SETS {
        for n in [6, 12, 24, 48, 64] {
            let c = codec(n, set, 1);
            let cycle = c.heartbeat_cycle();
            for anchors in 0..=MAX_ANCHORS {
                let mut seen = vec![false; n];
                let start = 12_345 * c.period_steps;
                for slot in 0..cycle as u64 {
                    let tick = start + slot * c.period_steps;
                    let mut s = state(0, n, anchors);
                    s.heard = [-1.0; MAX_TEAM];
                    for h in s.heard.iter_mut().take(n) {
                        *h = tick as f64 * c.dt;
                    }
                    let back = c.round_trip(&s, Some(tick));
                    for (robot, seen) in seen.iter_mut().enumerate() {
                        let h = back.heard[robot];
                        // Carried (and heard), or not carried at all: never "unheard".
                        assert!(h >= 0.0 || h.is_nan(), "robot {robot}: {h}");
                        *seen |= h >= 0.0;
                    }
                    assert!(back.heard[n..].iter().all(|&h| h == -1.0));
                }
                assert!(
                    seen.iter().all(|&s| s),
                    "{set:?}, n {n}, {anchors} anchors: {seen:?}"
                );
            }
        }
    }
}

#[test]
fn an_anchor_offset_comes_back_to_its_unit_and_saturates_past_its_span() {
    let c = codec(6, SETS[2], 1);
    let unit = c.anchor_unit_m;
    assert!((unit - 1.25 * 6.0 / 32767.0).abs() < 1e-15);
    let mut s = state(0, 6, 2);
    let exact = Vec3::new(1.0, -2.0, 0.5).map(|x| (x / unit).round() * unit);
    s.anchors[0] = Some((1, exact));
    s.anchors[1] = Some((2, Vec3::new(20.0, -20.0, 7.5)));
    let back = c.round_trip(&s, Some(3));
    assert_eq!(
        back.anchors[0],
        Some((1, exact)),
        "whole units come back exact"
    );
    let (_, far) = back.anchors[1].unwrap();
    let span = 32767.0 * unit;
    assert_eq!((far.x, far.y), (span, -span));
    assert!((far.z - 7.5).abs() <= 0.5 * unit);
}

#[test]
fn an_out_of_range_number_saturates_instead_of_becoming_infinite() {
    let c = codec(6, SETS[2], 1);
    let mut s = state(0, 6, 0);
    s.estimates.consensus_z[crate::GRADIENT_SQ] = 1e9;
    s.estimates.consensus_w[crate::GRADIENT_SQ] = -1e9;
    let back = c.round_trip(&s, Some(5));
    assert_eq!(back.estimates.consensus_z[crate::GRADIENT_SQ], 65504.0);
    assert_eq!(back.estimates.consensus_w[crate::GRADIENT_SQ], -65504.0);
}

/// The last agent of `n` with `anchors` anchors, at `p`, its first 32 consensus channels
/// `z` (and `−z/2` for `w`).
fn loaded(n: usize, anchors: usize, p: [f64; 3], z: [f64; 32]) -> AgentState {
    let mut s = state(n - 1, n, anchors);
    s.position = Vec3::from(p);
    s.estimates.consensus_z[..32].copy_from_slice(&z);
    s.estimates.consensus_w[..32].copy_from_slice(&z.map(|x| -0.5 * x));
    s
}

/// `channel_as_sent` through `f16` itself, without the shortcut for values it carries
/// exactly.
fn as_sent_by_f16(x: f64) -> f64 {
    saturating_f16(x).to_f64()
}

#[test]
fn every_f16_value_is_known_as_one_and_nothing_next_to_it_is() {
    let narrow = crate::GRADIENT_SQ;
    for bits in 0..=u16::MAX {
        let h = f16::from_bits(bits);
        if !h.is_finite() {
            continue;
        }
        let x = h.to_f64();
        assert!(is_f16_value(x), "{x:e} (f16 bits {bits:#06x})");
        assert_eq!(channel_as_sent(narrow, x).to_bits(), x.to_bits());
        // The f64 values either side are no f16 value (zero's are f64 subnormals).
        for y in [x.next_up(), x.next_down()] {
            assert!(!is_f16_value(y), "{y:e} next to {x:e}");
            assert_eq!(
                channel_as_sent(narrow, y).to_bits(),
                as_sent_by_f16(y).to_bits()
            );
        }
    }
    for x in [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        65520.0,
        1e300,
        1e-300,
    ] {
        assert!(!is_f16_value(x), "{x:e}");
    }
}

#[test]
fn a_message_that_is_not_this_runs_is_refused_by_name() {
    let c = codec(6, SETS[2], 1);
    let mut out = [0; MAX_STATE_BYTES];
    let len = c.encode(&state(4, 6, 1), Some(9), &mut out);
    assert!(matches!(
        c.decode(&out[..len - 1]),
        Err(DecodeError::Length { .. })
    ));
    assert!(matches!(
        c.decode(&out[..3]),
        Err(DecodeError::Length { .. })
    ));
    let small = codec(4, SETS[2], 1);
    assert_eq!(
        small.decode(&out[..len]),
        Err(DecodeError::Sender { id: 4, n: 4 })
    );
    let paper = codec(6, SETS[0], 1);
    assert!(matches!(
        paper.decode(&out[..len]),
        Err(DecodeError::Channels { .. })
    ));
    // A flag claiming two anchors where one was sent: the length disagrees.
    let mut bad = out;
    bad[1] = (bad[1] & !0b1100) | (2 << 2);
    assert!(matches!(
        c.decode(&bad[..len]),
        Err(DecodeError::Length { .. })
    ));
    assert!(
        DecodeError::Sender { id: 4, n: 4 }
            .to_string()
            .contains("robot 4")
    );
}

proptest! {
    #[test]
    fn a_channel_as_sent_is_what_f16_makes_of_it(
        mantissa in -1.0f64..1.0,
        exponent in -30i32..20,
    ) {
        let x = mantissa * 2f64.powi(exponent);
        let got = channel_as_sent(crate::GRADIENT_SQ, x);
        prop_assert_eq!(got.to_bits(), as_sent_by_f16(x).to_bits(), "{:e}", x);
        // Sent twice, a value is what it was sent once.
        prop_assert_eq!(channel_as_sent(crate::GRADIENT_SQ, got).to_bits(), got.to_bits());
    }

    #[test]
    fn any_finite_state_round_trips_within_its_precision(
        p in prop::array::uniform3(-300.0f64..300.0),
        z in prop::array::uniform32(-1e3f64..1e3),
        tick in 0u64..4_000_000_000,
        n in 3usize..=48,
    ) {
        let c = codec(n, SETS[3], 3);
        let s = loaded(n, 2, p, z);
        let back = c.round_trip(&s, Some(tick));
        prop_assert!((back.position - s.position).norm() <= 1e-7 * s.position.norm() + 1e-9);
        for ch in 0..32 {
            let rel = if (POSITION..POSITION + 9).contains(&ch) { 1e-7 } else { 5e-4 };
            let (a, b) = (back.estimates.consensus_z[ch], s.estimates.consensus_z[ch]);
            prop_assert!((a - b).abs() <= rel * b.abs() + 1e-7, "channel {}: {} vs {}", ch, a, b);
        }
        prop_assert_eq!(back.tick, tick);
    }

    #[test]
    fn a_state_decoded_in_place_is_the_one_decoded_anew(
        p in prop::array::uniform3(-300.0f64..300.0),
        z in prop::array::uniform32(-1e3f64..1e3),
        tick in 0u64..4_000_000_000,
        n in 3usize..=48,
        anchors in 0usize..=2,
        set in 0usize..4,
    ) {
        let c = codec(n, SETS[set], 3);
        let mut s = loaded(n, anchors, p, z);
        s.tick = tick;
        // Whatever `out` held before (here another agent's state, with both anchors and
        // every channel set) is written over.
        let mut out = state(0, n, 2);
        out.estimates.consensus_z = [7.0; crate::CHANNELS];
        out.heard = [3.0; MAX_TEAM];
        c.sent_into(&s, &mut out);
        // Debug prints NaN (a heartbeat not carried) as itself, where == would not.
        prop_assert_eq!(format!("{out:?}"), format!("{:?}", c.sent(&s)));
    }
}
