use crate::scenario::{DynamicsKind, Scenario, ScenarioError, Violation};

const CASE_III: &str = include_str!("../../../../scenarios/paper-case-iii.toml");

fn violations(text: &str) -> Vec<Violation> {
    match Scenario::from_toml(text, "test") {
        Err(ScenarioError::Invalid { violations, .. }) => violations,
        other => panic!("expected violations, got {other:?}"),
    }
}

fn has(v: &[Violation], field: &str, rule_part: &str) -> bool {
    v.iter()
        .any(|x| x.field == field && x.rule.contains(rule_part))
}

#[test]
fn paper_scenario_loads_with_the_papers_references() {
    let s = Scenario::from_toml(CASE_III, "test").unwrap();
    assert_eq!(s.agents.len(), 8);
    let refs = |id: u32| s.agents[s.index_of(id).unwrap()].references.unwrap().ids;
    for id in 3..=6 {
        assert_eq!(refs(id), [1, 2]);
    }
    assert_eq!(refs(7), [3, 4]);
    assert_eq!(refs(8), [5, 6]);
    assert_eq!(s.steps(), 30_000);
    assert_eq!(s.record_every(), 10);
    assert_eq!(s.agents[3].dynamics, DynamicsKind::DifferentialDrive);
}

#[test]
fn gain_conditions_are_enforced() {
    let text = CASE_III
        .replace("kappa1 = 1.5", "kappa1 = 0.9")
        .replace("kappa2 = 2.5", "kappa2 = 1.2");
    let v = violations(&text);
    assert!(has(&v, "gains.kappa1", "> 1"));
    assert!(has(&v, "gains.kappa2", "1 + kappa1 / 2"));
    let bad = v.iter().find(|x| x.field == "gains.kappa1").unwrap();
    assert_eq!(bad.value, "0.9");
}

#[test]
fn eta_range_is_enforced() {
    let v = violations(&CASE_III.replace("eta = 1.45", "eta = 1.80"));
    assert!(has(&v, "sensing.eta", "R_crit"));
    let v = violations(&CASE_III.replace("eta = 1.45", "eta = 0.50"));
    assert!(has(&v, "sensing.eta", "half the desired distance"), "{v:?}");
}

#[test]
fn one_leader_is_not_enough() {
    let text = CASE_III.replacen("role = \"leader\"", "role = \"follower\"", 1);
    let v = violations(&text);
    assert!(has(&v, "agents", "at least 2 leaders"));
}

#[test]
fn differential_drive_at_rest_is_rejected() {
    let text = CASE_III.replacen(
        "dynamics = \"differential-drive\"\ndesired = [0.55, 0.80]\ninitial_offset = [0.10, -0.05]\ninitial_velocity = [0.25, 0.0]",
        "dynamics = \"differential-drive\"\ndesired = [0.55, 0.80]\ninitial_offset = [0.10, -0.05]\ninitial_velocity = [0.0, 0.0]",
        1,
    );
    let v = violations(&text);
    assert!(
        has(&v, "agents[3].initial_velocity", "initial speed"),
        "{v:?}"
    );
}

#[test]
fn duplicate_ids_and_missing_references_are_reported_together() {
    let text = CASE_III.replacen("id = 8", "id = 7", 1)
        + "\n[[disturbances]]\nagent = 42\nstart = 1.0\nend = 0.5\nvelocity = [0.0, 0.0]\n";
    let v = violations(&text);
    assert!(has(&v, "agents[7].id", "unique"));
    assert!(has(&v, "disturbances[2].agent", "no agent"));
    assert!(has(&v, "disturbances[2].end", "> start"));
}

#[test]
fn pinned_references_must_exist_and_differ() {
    let text = CASE_III.replacen("id = 7\n", "id = 7\nreferences = [3, 99]\n", 1);
    let v = violations(&text);
    assert!(
        has(&v, "agents[6].references", "agent 99 does not exist"),
        "{v:?}"
    );
}

#[test]
fn a_follower_out_of_everyones_range_is_rejected() {
    let text = CASE_III.replace("desired = [0.00, 2.30]", "desired = [0.00, 4.30]");
    let v = violations(&text);
    assert!(
        v.iter()
            .any(|x| x.field == "agents[6]" && x.rule.contains("Lemma 2")),
        "{v:?}"
    );
    assert!(v.iter().any(|x| x.rule.contains("det B_ff(0)")), "{v:?}");
}

#[test]
fn starting_out_of_range_of_a_reference_is_rejected() {
    let text = CASE_III.replace(
        "initial_offset = [0.10, -0.10]",
        "initial_offset = [0.10, 0.60]",
    );
    let v = violations(&text);
    assert!(
        has(&v, "agents[6].initial_offset", "within lambda"),
        "{v:?}"
    );
}

#[test]
fn parse_errors_carry_line_and_column_and_unknown_fields_are_rejected() {
    let text = CASE_III.replace("kappa1 = 1.5", "kappa1 = 1.5\nkappa3 = 2.0");
    match Scenario::from_toml(&text, "test") {
        Err(ScenarioError::Parse { message, .. }) => {
            assert!(message.contains("kappa3"), "{message}");
            assert!(message.contains("line 20"), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    let text = CASE_III.replace("kind = \"constant-velocity\"", "kind = \"spiral\"");
    assert!(matches!(
        Scenario::from_toml(&text, "t"),
        Err(ScenarioError::Parse { .. })
    ));
    let text = CASE_III.replace(
        "velocity = [0.2, 0.0]",
        "velocity = [0.2, 0.0]\nspeed = 1.0",
    );
    assert!(matches!(
        Scenario::from_toml(&text, "t"),
        Err(ScenarioError::Parse { .. })
    ));
}

#[test]
fn messages_name_field_value_and_rule() {
    let err =
        Scenario::from_toml(&CASE_III.replace("tau = 1.0", "tau = -2.0"), "x.toml").unwrap_err();
    let text = err.to_string();
    assert!(text.contains("x.toml"), "{text}");
    assert!(
        text.contains("reach_cbf.tau = -2.0: must be a finite number > 0"),
        "{text}"
    );
}

#[test]
fn a_name_that_would_leave_the_output_folder_is_refused() {
    for bad in ["../../x", "/tmp/x", "a/b", ".hidden", "", "white space"] {
        let text = CASE_III.replacen("name = \"paper-case-iii\"", &format!("name = {bad:?}"), 1);
        assert!(
            has(&violations(&text), "name", "plain file name"),
            "{bad:?} was accepted"
        );
    }
    let ok = CASE_III.replacen("name = \"paper-case-iii\"", "name = \"case-3_v1.2\"", 1);
    assert!(Scenario::from_toml(&ok, "t").is_ok());
}

#[test]
fn a_validated_file_read_again_is_the_same_scenario() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios");
    let mut read = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let full = Scenario::from_toml(&text, "full").unwrap();
        let again = Scenario::from_validated_toml(&text, "full").unwrap();
        // Debug prints every float exactly (shortest round-trip form).
        assert_eq!(
            format!("{full:?}"),
            format!("{again:?}"),
            "{}",
            path.display()
        );
        read += 1;
    }
    assert!(read >= 8, "the shipped scenarios");
}

#[test]
fn the_rigidity_period_is_a_whole_number_of_rows() {
    let with = |period: &str| {
        CASE_III.replace(
            "record_period = 0.01",
            &format!("record_period = 0.01\nrigidity_period = {period}"),
        )
    };
    for bad in ["0.015", "0.005", "-0.1", "inf", "nan"] {
        let v = violations(&with(bad));
        assert!(
            has(
                &v,
                "simulation.rigidity_period",
                "whole multiple of the record period (0.01 s)"
            ),
            "{bad}: {v:?}"
        );
    }
    let s = Scenario::from_toml(&with("0.1"), "test").unwrap();
    assert_eq!((s.record_every(), s.rigidity_every()), (10, 100));
    let s = Scenario::from_toml(CASE_III, "test").unwrap();
    assert_eq!(s.rigidity_every(), s.record_every());
}
