//! What a bridge can carry: any bytes of a message's size. The decoders never panic on
//! them, and a message whose counts exceed its arrays is refused by `check`.

use proptest::prelude::*;
use wire::{MAX_NEIGHBOURS, Plain, SenseMsg, StateMsg};

fn sense_of(bytes: &[u8]) -> SenseMsg {
    SenseMsg::from_bytes(bytes).expect("the size is right")
}

fn state_of(bytes: &[u8]) -> StateMsg {
    StateMsg::from_bytes(bytes).expect("the size is right")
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

    let mut state = state_of(&vec![0u8; size_of::<StateMsg>()]);
    state.anchor_count = 7;
    assert_eq!(state.check().unwrap_err().field, "anchor_count");
    let _ = state.to_state();
    state.anchor_count = 0;
    state.id = 64;
    assert_eq!(state.check().unwrap_err().field, "id");
    state.id = 5;
    assert!(state.check().is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Random bytes of the right size: refused by `check`, or decoded; never a panic.
    /// The counts are drawn small half of the time, so that whole messages come too.
    #[test]
    fn random_bytes_of_the_right_size_never_panic(
        sense_bytes in prop::collection::vec(any::<u8>(), size_of::<SenseMsg>()),
        state_bytes in prop::collection::vec(any::<u8>(), size_of::<StateMsg>()),
        small in any::<bool>(),
    ) {
        let mut sense = sense_of(&sense_bytes);
        let mut state = state_of(&state_bytes);
        if small {
            sense.link_count %= 70;
            sense.relative_count %= 70;
            state.anchor_count %= 4;
            state.id %= 70;
        }
        let measurements = sense.to_measurements();
        if sense.check().is_ok() {
            prop_assert_eq!(measurements.links.len(), sense.link_count as usize);
            prop_assert_eq!(measurements.relative_positions.len(), sense.relative_count as usize);
        }
        let decoded = state.to_state();
        if state.check().is_ok() {
            prop_assert_eq!(decoded.id, state.id as usize);
        }
    }
}
