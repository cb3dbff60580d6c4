use super::*;
use crate::{LinkMeasurement, Vec3};

fn channel(period_steps: u64, loss: f64, burst: f64, delay: f64, jitter: f64) -> Channel {
    Channel {
        period_steps,
        loss,
        burst,
        delay,
        jitter,
        range: None,
        dt: 0.002,
        seed: 7,
    }
}

/// Agent 0 measuring the given partners at the given ranges.
fn sensing(partners: &[(usize, f64)], step: u64) -> Measurements {
    Measurements {
        tick: step,
        time: step as f64 * 0.002,
        links: partners
            .iter()
            .map(|&(partner, range)| LinkMeasurement {
                partner,
                range,
                los_clearance: None,
                los_gradient: Vec3::zeros(),
            })
            .collect(),
        ..Measurements::default()
    }
}

/// Sender `id`'s state computed at `tick`, its position telling it apart.
fn state(id: usize, tick: u64) -> AgentState {
    AgentState {
        tick,
        position: Vec3::new(tick as f64, 0.0, 0.0),
        ..AgentState::blank(id, 4)
    }
}

/// Runs agent 0's receiver over `steps` steps with agent 1 broadcasting every step, and
/// returns per step the tick of agent 1's state it holds (`None`: none fresh).
fn held_ticks(receiver: &mut Receiver, steps: u64) -> Vec<Option<u64>> {
    (0..steps)
        .map(|step| {
            let from = state(1, step.saturating_sub(1));
            let out = receiver.receive(step, &sensing(&[(1, 2.0)], step), &[from]);
            out.iter().find(|s| s.id == 1).map(|s| s.tick)
        })
        .collect()
}

#[test]
fn a_slower_broadcast_is_held_between_its_periods() {
    let mut rx = Receiver::new(channel(5, 0.0, 1.0, 0.0, 0.0), 0, 4, 1.0);
    let ticks = held_ticks(&mut rx, 21);
    // Broadcasts meant for steps 5, 10, 15, 20: the states computed at 4, 9, 14, 19.
    assert_eq!(ticks[0], Some(0), "the boot state passes");
    assert_eq!(&ticks[1..5], &[Some(0); 4]);
    assert_eq!(&ticks[5..10], &[Some(4); 5]);
    assert_eq!(&ticks[10..15], &[Some(9); 5]);
    assert_eq!(ticks[20], Some(19));
    assert_eq!(rx.stats().sent, 4);
}

#[test]
fn a_delayed_message_arrives_whole_steps_later() {
    // 20 ms at 2 ms steps: 10 steps.
    let mut rx = Receiver::new(channel(1, 0.0, 1.0, 0.02, 0.0), 0, 4, 1.0);
    let ticks = held_ticks(&mut rx, 40);
    for (step, held) in ticks.iter().enumerate().skip(11) {
        assert_eq!(*held, Some(step as u64 - 11), "step {step}");
    }
    // Until the first message arrives, the boot state.
    assert_eq!(&ticks[..11], &[Some(0); 11]);
}

#[test]
fn jitter_spreads_the_delay_and_an_overtaken_message_is_dropped() {
    let mut rx = Receiver::new(channel(1, 0.0, 1.0, 0.01, 0.02), 0, 4, 1.0);
    let ticks = held_ticks(&mut rx, 3000);
    let ages: Vec<u64> = ticks
        .iter()
        .enumerate()
        .skip(100)
        .map(|(step, t)| step as u64 - 1 - t.unwrap())
        .collect();
    // Delays of 5..=15 steps: the held state is never older than the largest, and never
    // newer than the smallest.
    assert!(ages.iter().all(|&a| (5..=15).contains(&a)), "{ages:?}");
    assert!(ages.iter().any(|&a| a >= 9) && ages.iter().any(|&a| a <= 6));
    // Held states only ever get newer.
    let held: Vec<u64> = ticks.iter().flatten().copied().collect();
    assert!(held.windows(2).all(|w| w[0] <= w[1]));
    assert!(rx.stats().overtaken > 100, "{:?}", rx.stats());
}

/// The lost share and the mean length of a run of losses match `loss` and `burst`
/// (20 000 periods: the sampling error of each is a few per cent).
#[test]
fn losses_come_at_the_configured_rate_in_bursts_of_the_configured_length() {
    for (loss, burst) in [(0.1, 3.0), (0.3, 1.5), (0.05, 1.0)] {
        let mut rx = Receiver::new(channel(1, loss, burst, 0.0, 0.0), 0, 4, 1.0);
        let periods = 20_000u64;
        let lost: Vec<bool> = (1..=periods).map(|slot| rx.lost(1, slot)).collect();
        let share = lost.iter().filter(|&&l| l).count() as f64 / periods as f64;
        let runs = lost.windows(2).filter(|w| !w[0] && w[1]).count() as f64;
        let mean_run = lost.iter().filter(|&&l| l).count() as f64 / runs;
        assert!(
            (share - loss).abs() < 0.1 * loss + 0.005,
            "loss {loss}: {share}"
        );
        assert!(
            (mean_run - burst).abs() < 0.1 * burst,
            "burst {burst}: {mean_run}"
        );
    }
}

/// The chain of a link does not depend on when the receiver asks: stepping it through a
/// gap gives the losses of asking every period.
#[test]
fn a_link_loses_the_same_messages_however_often_it_is_asked() {
    let c = channel(1, 0.2, 2.0, 0.0, 0.0);
    let mut every = Receiver::new(c, 0, 4, 1.0);
    let mut sparse = Receiver::new(c, 0, 4, 1.0);
    let all: Vec<bool> = (1..=500).map(|slot| every.lost(2, slot)).collect();
    for slot in (7..=500).step_by(7) {
        assert_eq!(
            sparse.lost(2, slot),
            all[slot as usize - 1],
            "period {slot}"
        );
    }
    // Another link, another receiver: other draws.
    let mut other = Receiver::new(c, 3, 4, 1.0);
    let theirs: Vec<bool> = (1..=500).map(|slot| other.lost(2, slot)).collect();
    assert_ne!(all, theirs);
}

#[test]
fn a_state_too_old_is_left_out() {
    // Every message lost after the boot: the boot state, meant for step 1 as the first
    // step's are, ages out after 0.1 s (50 steps) from there.
    let mut rx = Receiver::new(channel(1, 0.5, 1e9, 0.0, 0.0), 0, 4, 0.1);
    rx.chain[1] = (0, true);
    let ticks = held_ticks(&mut rx, 60);
    assert_eq!(ticks[51], Some(0));
    assert_eq!(ticks[52], None);
}

#[test]
fn a_message_from_beyond_the_radio_range_does_not_arrive() {
    let mut c = channel(1, 0.0, 1.0, 0.0, 0.0);
    c.range = Some(3.0);
    let mut rx = Receiver::new(c, 0, 4, 1.0);
    let near = sensing(&[(1, 2.5), (2, 3.5)], 1);
    let out = rx.receive(1, &near, &[state(1, 0), state(2, 0)]).to_vec();
    // Agent 2's boot state is not held either: nothing passed at step 0.
    assert_eq!(out.iter().map(|s| s.id).collect::<Vec<_>>(), [1]);
    assert_eq!(rx.stats().out_of_range, 1);
}

/// Realtime: a neighbour that stepped on the same tick as this agent, or a newer one,
/// still gets through (its state arrives with the delay from the tick it was meant for).
#[test]
fn a_state_as_new_as_the_receivers_step_is_received() {
    let mut rx = Receiver::new(channel(1, 0.0, 1.0, 0.0, 0.0), 0, 4, 1.0);
    for step in 1..20u64 {
        let from = state(1, step + 1);
        let out = rx
            .receive(step, &sensing(&[(1, 2.0)], step), &[from])
            .to_vec();
        // Meant for step + 2: held from then on, the newer one only when it is due.
        let held = out.iter().find(|s| s.id == 1).map(|s| s.tick);
        if step >= 3 {
            assert_eq!(held, Some(step - 1), "step {step}");
        }
    }
}
