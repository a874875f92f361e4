use super::*;
use crate::contract::misses::Charge;

const US: u64 = 1000;

/// A miss of agent 1 released at 0 with a 500 us deadline, answered late with these stamps.
fn late(published: u64, woke: u64, sent: u64) -> MissRecord {
    MissRecord {
        agent_id: 1,
        tick: 10,
        ticks: 1,
        answer: Answer::Late,
        release_ns: 1_000_000,
        published_ns: 1_000_000 + published,
        deadline_ns: 1_000_000 + 500 * US,
        answered_tick: 10,
        woke_ns: 1_000_000 + woke,
        process_woke_ns: 1_000_000 + woke,
        sent_ns: 1_000_000 + sent,
        received_ns: 1_000_000 + sent + 20 * US,
        busy_until_ns: 0,
        ipc_error: false,
    }
}

/// Physics on core 0, agent 1 on core 1.
fn classifier() -> MissClassifier {
    MissClassifier::new(RunCores {
        physics: Some(0),
        agents: [(1, Some(1))].into_iter().collect(),
        remote: Vec::new(),
    })
}

fn stall(from_us: u64, to_us: u64) -> Stall {
    Stall {
        start_ns: 1_000_000 + from_us * US,
        end_ns: 1_000_000 + to_us * US,
    }
}

#[test]
fn the_stage_with_the_largest_share_of_the_deadline_is_charged() {
    let c = classifier();
    assert_eq!(
        c.classify(&late(600 * US, 650 * US, 700 * US)),
        Cause::PhysicsLate
    );
    assert_eq!(
        c.classify(&late(20 * US, 450 * US, 520 * US)),
        Cause::AgentWokeLate
    );
    assert_eq!(
        c.classify(&late(20 * US, 60 * US, 900 * US)),
        Cause::ComputeOverBudget
    );
    assert_eq!(
        c.classify(&late(20 * US, 60 * US, 100 * US)),
        Cause::ReadLate
    );
}

#[test]
fn a_stall_on_the_stages_core_makes_it_the_platforms() {
    let mut c = classifier();
    // The agent's core stalled for most of its wake-up: platform.
    c.add_stalls(1, [stall(30, 300)]);
    assert_eq!(
        c.classify(&late(20 * US, 450 * US, 520 * US)),
        Cause::AgentStalled
    );
    // A stall of the agent's core over half of physics's read held it up only through the
    // machine: another core's stall, the platform's still.
    let mut c = classifier();
    c.add_stalls(1, [stall(250, 480)]);
    assert_eq!(
        c.classify(&late(20 * US, 60 * US, 100 * US)),
        Cause::OtherCoreStalled
    );
    assert_eq!(Cause::OtherCoreStalled.charge(), Charge::Platform);
    c.add_stalls(0, [stall(120, 480)]);
    assert_eq!(
        c.classify(&late(20 * US, 60 * US, 100 * US)),
        Cause::ReadStalled
    );
    // A stall too short for half the stage leaves it the runtime's.
    let mut c = classifier();
    c.add_stalls(1, [stall(30, 100)]);
    assert_eq!(
        c.classify(&late(20 * US, 450 * US, 520 * US)),
        Cause::AgentWokeLate
    );
}

#[test]
fn the_controllers_stepped_before_an_agent_in_its_process_are_compute_not_wake() {
    let c = classifier();
    // The process woke 40 us after the publish; its earlier controllers took 400 us.
    let mut r = late(20 * US, 460 * US, 470 * US);
    r.process_woke_ns = r.release_ns + 60 * US;
    assert_eq!(c.classify(&r), Cause::ComputeOverBudget);
    r.process_woke_ns = r.woke_ns;
    assert_eq!(
        c.classify(&r),
        Cause::AgentWokeLate,
        "one agent per process"
    );
}

#[test]
fn an_unpinned_stage_counts_the_worst_core() {
    let mut c = MissClassifier::new(RunCores::default());
    c.add_stalls(3, [stall(0, 400)]);
    assert_eq!(
        c.classify(&late(20 * US, 450 * US, 520 * US)),
        Cause::AgentStalled
    );
}

#[test]
fn skipped_measurements_are_charged_to_the_step_before_or_to_the_wake_up() {
    let c = classifier();
    let mut busy = late(20 * US, 1200 * US, 1300 * US);
    busy.answer = Answer::Skipped;
    busy.busy_until_ns = 1_000_000 + 700 * US;
    assert_eq!(c.classify(&busy), Cause::ComputeOverBudget);
    let mut asleep = busy;
    asleep.busy_until_ns = 1_000_000 - 100 * US;
    assert_eq!(c.classify(&asleep), Cause::AgentWokeLate);
}

#[test]
fn faults_ipc_errors_and_refusals_have_their_own_causes() {
    let c = classifier();
    let mut r = late(20 * US, 60 * US, 100 * US);
    r.answer = Answer::None;
    assert_eq!(c.classify(&r), Cause::NoAnswer);
    r.answer = Answer::Rejected;
    assert_eq!(c.classify(&r), Cause::RejectedCommand);
    r.ipc_error = true;
    assert_eq!(c.classify(&r), Cause::IpcError);
}

#[test]
fn the_split_counts_merged_runs_and_settles_against_the_books_count() {
    let dir = std::env::temp_dir().join(format!("misses-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let raw = dir.join("raw.csv");
    let mut none = late(0, 0, 0);
    none.answer = Answer::None;
    none.ticks = 5;
    let text = format!(
        "{}\n{}\n{}\n{}",
        physics::misses::MISSES_HEADER,
        late(20 * US, 450 * US, 520 * US).csv_line(),
        none.csv_line(),
        // A line still being written is left for the next read.
        &late(20 * US, 60 * US, 900 * US).csv_line()[..10]
    );
    std::fs::write(&raw, text).unwrap();
    let live = {
        let mut live = MissAccount::live(&raw, RunCores::default());
        live.update();
        live
    };
    assert_eq!((live.split.runtime, live.split.agent_down), (1, 5));
    assert!(
        live.explained.is_empty(),
        "a live account keeps the split only"
    );
    let account = MissAccount::of_run(&raw, RunCores::default(), &[], 8);
    assert_eq!(account.split.total, 8);
    assert_eq!(account.split.unexplained, 2);
    assert_eq!(account.split.by_cause["agent-woke-late"], 1);
    let out = dir.join("misses.csv");
    account.write_csv(&out).unwrap();
    let written = std::fs::read_to_string(&out).unwrap();
    assert!(written
        .lines()
        .nth(1)
        .unwrap()
        .ends_with(",agent-woke-late,runtime"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_remote_agents_late_wake_or_read_is_the_links_and_its_compute_its_controllers() {
    let c = MissClassifier::new(RunCores {
        physics: Some(0),
        agents: [(1, None)].into_iter().collect(),
        remote: vec![1],
    });
    // Measurement out at 10 us, the remote started at 400 us: the link took the deadline.
    let mut r = late(10 * US, 400 * US, 420 * US);
    assert_eq!(c.classify(&r), Cause::LinkSlow);
    assert_eq!(Cause::LinkSlow.charge(), Charge::Link);
    // Started at 20 us, sent at 480 us: its own compute.
    r = late(10 * US, 20 * US, 480 * US);
    assert_eq!(c.classify(&r), Cause::ComputeOverBudget);
    // Sent at 60 us, never read by the deadline: the way back.
    r = late(10 * US, 20 * US, 60 * US);
    assert_eq!(c.classify(&r), Cause::LinkSlow);
}
