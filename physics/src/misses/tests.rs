use super::*;
use swarm_model::messages::MESSAGE_FORMAT_VERSION;

fn command(tick: u64, woke_ns: u64, sent_ns: u64) -> Command {
    Command {
        format_version: MESSAGE_FORMAT_VERSION,
        agent_id: 7,
        tick,
        sequence: tick + 1,
        woke_ns,
        sent_ns,
        ..Command::default()
    }
}

fn tracker() -> (MissTracker, Receiver<MissRecord>) {
    let (tx, rx) = bounded(64);
    (MissTracker::new(&[7, 8], Some(tx)), rx)
}

#[test]
fn a_late_answer_resolves_its_miss_with_its_own_stamps() {
    let (mut t, rx) = tracker();
    t.on_command(0, &command(4, 10, 20), Ok(()), 25, 10);
    t.on_miss(0, 5, 1000, 1010, 1500, false);
    assert!(rx.try_recv().is_err(), "open until the answer comes");
    t.on_command(
        0,
        &command(5, 1100, 1700),
        Err(Rejection::Stale),
        1800,
        1050,
    );
    let r = rx.try_recv().unwrap();
    assert_eq!(
        (r.agent_id, r.tick, r.answer, r.answered_tick),
        (7, 5, Answer::Late, 5)
    );
    assert_eq!((r.woke_ns, r.sent_ns, r.received_ns), (1100, 1700, 1800));
    assert_eq!(
        r.process_woke_ns, 1050,
        "its process started on the batch before it"
    );
    assert_eq!(
        (r.release_ns, r.published_ns, r.deadline_ns),
        (1000, 1010, 1500)
    );
    assert_eq!(r.busy_until_ns, 20, "the answer before it");
}

#[test]
fn answering_a_later_tick_first_resolves_the_earlier_misses_as_skipped() {
    let (mut t, rx) = tracker();
    t.on_miss(1, 3, 0, 1, 2, false);
    t.on_miss(1, 4, 0, 1, 2, true);
    t.on_command(1, &command(5, 900, 950), Ok(()), 960, 900);
    let got: Vec<_> = rx.try_iter().collect();
    assert_eq!(got.len(), 2);
    assert!(got
        .iter()
        .all(|r| r.answer == Answer::Skipped && r.answered_tick == 5 && r.woke_ns == 900));
    assert!(got[1].ipc_error && !got[0].ipc_error);
    assert_eq!(got[0].agent_id, 8);
}

#[test]
fn a_refused_command_makes_its_miss_rejected_and_duplicates_change_nothing() {
    let (mut t, rx) = tracker();
    t.on_command(0, &command(6, 1, 2), Err(Rejection::NotFinite), 3, 1);
    t.on_miss(0, 6, 0, 1, 2, false);
    assert_eq!(rx.try_recv().unwrap().answer, Answer::Rejected);
    t.on_miss(0, 7, 0, 1, 2, false);
    t.on_command(0, &command(7, 1, 2), Err(Rejection::Duplicate), 3, 1);
    assert!(rx.try_recv().is_err(), "a duplicate is no answer");
}

#[test]
fn a_long_silence_is_one_run_resolved_by_the_next_command_or_the_end() {
    let (mut t, rx) = tracker();
    let silence = OPEN_PER_AGENT as u64 + 4;
    for tick in 0..silence {
        t.on_miss(0, tick, 0, 0, 0, false);
    }
    assert!(
        rx.try_recv().is_err(),
        "nothing is given up while it may still answer"
    );
    t.finish();
    let rest: Vec<_> = rx.try_iter().collect();
    assert_eq!(rest.len(), OPEN_PER_AGENT + 1);
    assert_eq!(
        (rest[0].tick, rest[0].ticks),
        (0, 4),
        "the oldest, as one run"
    );
    assert!(rest.iter().all(|r| r.answer == Answer::None));
}

#[test]
fn a_slow_agent_skips_and_a_restarted_one_never_answered() {
    let (mut t, rx) = tracker();
    let answer = |t: &mut MissTracker, tick: u64, sequence: u64| {
        let mut c = command(tick, 100, 200);
        c.sequence = sequence;
        t.on_command(0, &c, Ok(()), 300, 100);
    };
    answer(&mut t, 0, 1);
    for tick in 1..21 {
        t.on_miss(0, tick, 0, 0, 0, false);
    }
    answer(&mut t, 21, 2);
    let slow: Vec<_> = rx.try_iter().collect();
    assert_eq!(slow.iter().map(|r| r.ticks).sum::<u64>(), 20);
    assert!(slow.iter().all(|r| r.answer == Answer::Skipped));
    for tick in 22..30 {
        t.on_miss(0, tick, 0, 0, 0, false);
    }
    answer(&mut t, 30, 1);
    let restarted: Vec<_> = rx.try_iter().collect();
    assert_eq!(restarted.len(), 8);
    assert!(restarted.iter().all(|r| r.answer == Answer::None));
}

#[test]
fn the_writer_merges_unanswered_runs_and_its_lines_read_back() {
    let (tx, rx) = bounded(64);
    let mut t = MissTracker::new(&[7], Some(tx));
    for tick in 0..3 {
        t.on_miss(0, tick, 0, 0, 0, false);
    }
    t.on_miss(0, 9, 0, 0, 0, false);
    t.finish();
    drop(t);
    let mut bytes = Vec::new();
    assert_eq!(write_misses(&mut bytes, &rx).unwrap(), 2);
    let text = String::from_utf8(bytes).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(MISSES_HEADER));
    let records: Vec<_> = lines
        .map(|l| MissRecord::parse_csv_line(l).unwrap())
        .collect();
    assert_eq!((records[0].tick, records[0].ticks), (0, 3));
    assert_eq!((records[1].tick, records[1].ticks), (9, 1));
    assert_eq!(
        MissRecord::parse_csv_line(&records[1].csv_line()),
        Some(records[1])
    );
    assert_eq!(MissRecord::parse_csv_line("1,2,3"), None);
}
