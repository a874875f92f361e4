use super::*;
use swarm_model::messages::MESSAGE_FORMAT_VERSION;

fn measurement(agent_id: u32, neighbours: u32) -> Measurement {
    let mut m = Measurement {
        agent_id,
        tick: 41,
        time: 0.041,
        release_ns: 1_000_123,
        published_ns: 1_000_456,
        own_velocity: [0.1, -0.2, 0.7],
        own_heading: 1.25,
        own_speed: -0.0,
        own_position: [f64::MIN_POSITIVE, 3.5, -2.0],
        has_own_position: 1,
        neighbour_count: neighbours,
        neighbours_dropped: 2,
        ..Measurement::default()
    };
    for k in 0..neighbours as usize {
        m.neighbours[k] = NeighbourMeasurement {
            id: 100 + k as u32,
            _reserved: 0,
            relative_position: [k as f64 * 0.5, -1.0 / 3.0, 1e-9],
            relative_velocity: [1e-300, f64::MAX, -0.0],
            last_input: [0.25, k as f64, -1.5],
        };
    }
    // Obstacles beside neighbours (two of them, when there are neighbours at all).
    m.obstacle_count = neighbours.min(2);
    for k in 0..m.obstacle_count as usize {
        m.obstacles[k] = [0.5 - k as f64, 1.0 / 7.0, -0.0];
    }
    m
}

fn command(agent_id: u32) -> Command {
    Command {
        format_version: MESSAGE_FORMAT_VERSION,
        agent_id,
        tick: 41,
        sequence: 7,
        input: [0.3, -0.7, 9.81],
        measurement_published_ns: 1_000_456,
        woke_ns: 1_001_000,
        sent_ns: 1_002_000,
        diagnostics: Diagnostics {
            target: [1.0, 2.0, 3.0],
            nominal_input: [0.1, 0.2, 0.3],
            barrier: -0.5,
            mode: Mode::Rigidity,
            cbf_phase: CbfPhase::Reached,
            qp_solved: 1,
            qp_active: 1,
            degenerate: 0,
            stale_references: 1,
            target_fallback: 0,
            qp_status: QpStatus::InfeasibleInBounds,
            safety_constraints: 5,
            reach_relaxed: 1,
            safety_braked: 0,
        },
    }
}

#[test]
fn a_measurement_batch_decodes_to_the_messages_that_were_encoded() {
    let batch = [measurement(3, 0), measurement(4, 5), measurement(5, 32)];
    let mut bytes = Vec::new();
    encode_measurements(&mut bytes, 2, batch.iter());
    assert_eq!(
        bytes.len(),
        HEADER_BYTES + 3 * MEASUREMENT_BYTES + 37 * NEIGHBOUR_BYTES + 4 * OBSTACLE_BYTES,
        "only the neighbours a measurement has are sent"
    );
    // Stale neighbours in the receiving buffer are cleared, so the decoded message is equal.
    let mut decoded = [measurement(9, 32), measurement(9, 32), measurement(9, 1)];
    decode_measurements(&bytes, 2, decoded.iter_mut()).unwrap();
    assert_eq!(decoded, batch);
    assert!(bytes.len() <= max_batch_bytes(3));
}

#[test]
fn a_command_batch_decodes_to_the_commands_that_were_encoded() {
    let batch = [command(3), command(4)];
    let mut bytes = Vec::new();
    encode_commands(&mut bytes, 1, batch.iter());
    assert_eq!(bytes.len(), HEADER_BYTES + 2 * COMMAND_BYTES);
    let mut decoded = [Command::default(); 2];
    decode_commands(&bytes, 1, decoded.iter_mut()).unwrap();
    assert_eq!(decoded, batch);
    assert_eq!(batch_host(&bytes, BatchKind::Commands), Ok(1));
}

#[test]
fn every_truncation_of_a_batch_is_an_error_and_none_panics() {
    let mut bytes = Vec::new();
    encode_measurements(&mut bytes, 0, [measurement(1, 3)].iter());
    for len in 0..bytes.len() {
        let mut into = [Measurement::default()];
        let got = decode_measurements(&bytes[..len], 0, into.iter_mut());
        assert!(
            matches!(got, Err(WireError::Truncated { .. })),
            "{len}: {got:?}"
        );
    }
    let mut longer = bytes.clone();
    longer.push(0);
    let mut into = [Measurement::default()];
    assert_eq!(
        decode_measurements(&longer, 0, into.iter_mut()),
        Err(WireError::Trailing { extra: 1 })
    );
}

#[test]
fn batches_of_another_link_version_kind_process_or_size_are_refused() {
    let mut bytes = Vec::new();
    encode_commands(&mut bytes, 4, [command(1)].iter());
    let mut one = [Command::default()];
    let mut two = [Command::default(); 2];
    assert_eq!(
        decode_commands(&bytes, 5, one.iter_mut()),
        Err(WireError::Host { got: 4, want: 5 })
    );
    assert_eq!(
        decode_commands(&bytes, 4, two.iter_mut()),
        Err(WireError::Count { got: 1, want: 2 })
    );
    let mut m = [Measurement::default()];
    assert_eq!(
        decode_measurements(&bytes, 4, m.iter_mut()),
        Err(WireError::Kind {
            got: 2,
            want: BatchKind::Measurements
        })
    );
    let mut other_version = bytes.clone();
    other_version[3] = WIRE_VERSION + 1;
    assert_eq!(
        decode_commands(&other_version, 4, one.iter_mut()),
        Err(WireError::Version {
            got: WIRE_VERSION + 1
        })
    );
    let mut not_ours = bytes.clone();
    not_ours[0] = b'X';
    assert_eq!(
        decode_commands(&not_ours, 4, one.iter_mut()),
        Err(WireError::Magic)
    );
    let mut bad_mode = bytes.clone();
    bad_mode[HEADER_BYTES + COMMAND_BYTES - 11] = 9;
    assert_eq!(
        decode_commands(&bad_mode, 4, one.iter_mut()),
        Err(WireError::Enum {
            field: "mode",
            value: 9
        })
    );
}

#[test]
fn a_measurement_claiming_more_neighbours_than_fit_is_refused() {
    let mut bytes = Vec::new();
    encode_measurements(&mut bytes, 0, [measurement(1, 0)].iter());
    // The neighbour count comes before the neighbours (none here) and the obstacle count.
    let count_at = HEADER_BYTES + MEASUREMENT_BYTES - 8;
    bytes[count_at..count_at + 4].copy_from_slice(&33u32.to_le_bytes());
    let mut into = [Measurement::default()];
    assert_eq!(
        decode_measurements(&bytes, 0, into.iter_mut()),
        Err(WireError::Neighbours { got: 33 })
    );
}
