//! What a bridge can carry: any bytes. The decoders never panic on them; a measurement
//! message whose counts exceed its arrays is refused by `check`, a state message that
//! does not decode as this run's by `to_state` and `from_payload`.

use messages::AgentState;
use proptest::prelude::*;
use wire::{BOOT_TICK, MAX_NEIGHBOURS, Plain, SenseMsg, StateCodec, StateError, StateMsg};

fn sense_of(bytes: &[u8]) -> SenseMsg {
    SenseMsg::from_bytes(bytes).expect("the size is right")
}

#[test]
fn a_count_beyond_the_array_is_refused_and_decodes_without_a_panic() {
    let mut sense = sense_of(&vec![0u8; size_of::<SenseMsg>()]);
    sense.link_count = 1000;
    let error = sense.check().unwrap_err();
    assert_eq!(error.field, "link_count");
    assert!(error.to_string().contains("link_count = 1000"), "{error}");
    assert_eq!(sense.to_measurements().links.len(), MAX_NEIGHBOURS);
    sense.link_count = 3;
    sense.relative_count = u32::MAX;
    assert_eq!(sense.check().unwrap_err().field, "relative_count");
    let _ = sense.to_measurements();
}

#[test]
fn a_state_message_that_is_not_this_runs_is_refused_and_a_whole_one_comes_through() {
    let codec = StateCodec::ideal(6, 1000.0, 6.0);
    let mut state = AgentState::blank(4, 6);
    state.anchors[0] = Some((2, messages::Vec3::new(1.0, 2.0, 3.0)));
    let msg = StateMsg::from_state(&state, 77, &codec);
    let back = msg.to_state(&codec).unwrap();
    assert_eq!((back.id, back.tick), (4, 77));
    assert_eq!(back.anchors[0].unwrap().0, 2);
    // Through the bridge: the payload alone.
    let carried = StateMsg::from_payload(msg.compact_bytes(), &codec).unwrap();
    assert_eq!(carried, msg);
    let boot = StateMsg::from_state(&state, BOOT_TICK, &codec);
    assert_eq!(
        StateMsg::from_payload(boot.compact_bytes(), &codec)
            .unwrap()
            .tick,
        BOOT_TICK
    );

    // A header that disagrees with its payload.
    let mut lying = msg;
    lying.id = 3;
    assert!(matches!(
        lying.to_state(&codec),
        Err(StateError::Header {
            header: 3,
            payload: 4,
            ..
        })
    ));
    // More bytes than the capacity, a payload cut short, a team too small.
    let mut long = msg;
    long.len = 10_000;
    assert!(matches!(
        long.to_state(&codec),
        Err(StateError::TooLong { .. })
    ));
    let short = &msg.compact_bytes()[..msg.len as usize - 2];
    let error = StateMsg::from_payload(short, &codec).unwrap_err();
    assert!(error.to_string().contains("bytes, expected"), "{error}");
    let small = StateCodec::ideal(4, 1000.0, 6.0);
    let error = msg.to_state(&small).unwrap_err();
    assert!(
        error.to_string().contains("robot 4, outside the team of 4"),
        "{error}"
    );
    // Three anchors: the flags allow the count, the layout does not.
    let mut bytes = msg.compact_bytes().to_vec();
    bytes[1] |= 0b1100;
    assert!(StateMsg::from_payload(&bytes, &codec).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Random bytes: refused, or decoded; never a panic. A random message of the right
    /// size, and payloads of random length with the first bytes drawn plausible half of
    /// the time, so that whole messages come too.
    #[test]
    fn random_bytes_never_panic(
        sense_bytes in prop::collection::vec(any::<u8>(), size_of::<SenseMsg>()),
        state_bytes in prop::collection::vec(any::<u8>(), size_of::<StateMsg>()),
        payload in prop::collection::vec(any::<u8>(), 0..300),
        small in any::<bool>(),
    ) {
        let mut sense = sense_of(&sense_bytes);
        if small {
            sense.link_count %= 70;
            sense.relative_count %= 70;
        }
        let measurements = sense.to_measurements();
        if sense.check().is_ok() {
            prop_assert_eq!(measurements.links.len(), sense.link_count as usize);
            prop_assert_eq!(measurements.relative_positions.len(), sense.relative_count as usize);
        }
        let codec = StateCodec::ideal(6, 1000.0, 6.0);
        let state = StateMsg::from_bytes(&state_bytes).expect("the size is right");
        if let Ok(decoded) = state.to_state(&codec) {
            prop_assert_eq!(decoded.id, state.id as usize);
        }
        let mut payload = payload;
        if small && payload.len() > 4 {
            payload[0] %= 6;
            payload[1] = (payload[1] & 0b11) | (1 << 5);
            payload[2] %= 6;
            payload[3] %= 7;
        }
        if let Ok(msg) = StateMsg::from_payload(&payload, &codec) {
            prop_assert!((msg.id as usize) < 6);
            prop_assert!(msg.to_state(&codec).is_ok());
        }
    }
}
