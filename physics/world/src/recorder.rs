//! Follows a run tick by tick and condenses it: the time series (one row every
//! `record_every` ticks) and the summary figures of the report. The same code serves the
//! in-process simulator and the physics process, so their outputs compare exactly.

use crate::commands::Applied;
use crate::dynamics::BodyState;
use crate::metrics::FormationGeometry;
use crate::pipeline::{FrameSink, OfferLog, Settled};
use crate::timeseries::TimeSeries;
use crate::timing::TickTiming;
use serde::{Deserialize, Serialize};
use swarm_model::bounds::Fit;
use swarm_model::geometry::{Dimension, Vec3, LOG10_DET_FLOOR};
use swarm_model::messages::{Command, Mode, QpStatus, MAX_NEIGHBOURS};
use swarm_model::plan::Plan;
use swarm_model::rigidity::{ConstructionOrder, RigidityMonitor};
use swarm_model::scenario::Scenario;
use swarm_model::sensing::RESERVED_MEAN_DEGREE;
use swarm_model::{InputLimit, SensingGraph, SensingRange};

mod safety;
use safety::SafetyTracker;
pub use safety::{Breach, SafetySummary};

/// An input within this relative distance of its limit's edge counts as at the limit.
const LIMIT_EDGE: f64 = 1e-6;

/// A reference link that left sensing range.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkBreak {
    pub follower: u32,
    pub reference: u32,
    pub t: f64,
}

/// QP activity, summed over followers and ticks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QpCounts {
    /// Ticks on which a QP was solved.
    pub solves: u64,
    /// Ticks on which the constraint or the bounds moved the input off the nominal one.
    pub active: u64,
    /// Ticks on which the constraint could not steer, be met in the bounds, or be solved.
    pub degenerate: u64,
    /// Solves that stopped without an optimum ([`QpStatus::NotConverged`]).
    #[serde(default)]
    pub not_converged: u64,
    /// Solves whose data the solver refused ([`QpStatus::DataRejected`]).
    #[serde(default)]
    pub data_rejected: u64,
    /// Ticks on which the bounds could not meet the constraint ([`QpStatus::InfeasibleInBounds`]).
    #[serde(default)]
    pub infeasible_in_bounds: u64,
}

impl QpCounts {
    fn add(&mut self, other: &QpCounts) {
        self.solves += other.solves;
        self.active += other.active;
        self.degenerate += other.degenerate;
        self.not_converged += other.not_converged;
        self.data_rejected += other.data_rejected;
        self.infeasible_in_bounds += other.infeasible_in_bounds;
    }
}

/// Per-follower counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowerCounts {
    pub id: u32,
    pub mode_switches: u64,
    pub rigidity_mode_ticks: u64,
    pub stale_reference_ticks: u64,
    pub target_fallback_ticks: u64,
    pub qp: QpCounts,
    /// Largest speed at which a reference link's length changed, `|d/dt ||p_j - p_i|||` over
    /// both references: how fast the link opens while a command is late (the margin check).
    #[serde(default)]
    pub max_reference_speed: f64,
}

/// The figures of a run's report.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub ticks: u64,
    pub final_time: f64,
    pub final_formation_error_mean: f64,
    pub final_bearing_error_mean: f64,
    /// Largest mean formation error over the run.
    pub max_formation_error: f64,
    /// Largest single follower's formation error over the run.
    pub max_agent_formation_error: f64,
    /// Smallest `log10|det B_ff|`, floored at [`LOG10_DET_FLOOR`].
    pub min_log10_det_bff: f64,
    /// Smallest `lambda_min(B_ff)`: the scale-free rigidity margin.
    #[serde(default)]
    pub min_lambda_min_bff: f64,
    /// `[t0, t1]` while `B_ff` was numerically singular.
    pub rigidity_lost_intervals: Vec<[f64; 2]>,
    pub reference_link_breaks: Vec<LinkBreak>,
    pub max_reference_distance: f64,
    /// Most neighbours any agent sensed at once.
    #[serde(default)]
    pub max_neighbours: u32,
    /// Agent-ticks with more neighbours in range than a measurement holds
    /// ([`MAX_NEIGHBOURS`]): the nearest were sent, the rest counted in the measurement's
    /// `neighbours_dropped`.
    #[serde(default)]
    pub crowded_agent_ticks: u64,
    pub followers: Vec<FollowerCounts>,
    pub qp: QpCounts,
    /// Agent-ticks whose applied input was on the edge of its input limit (a bound that
    /// binds: thrust or tilt for a quadrotor, the box or ball otherwise).
    #[serde(default)]
    pub inputs_at_limit: u64,
    /// Agent-ticks whose applied input was outside its limit: always 0 (physics admits no
    /// command outside, and its brake and recovery ramp stay inside), counted to prove it.
    #[serde(default)]
    pub inputs_outside_limit: u64,
    /// How close the robots came, and what their collision avoidance did.
    #[serde(default)]
    pub safety: SafetySummary,
}

/// What the recorders need of one tick, copied out of the world and the command book so that
/// recording can run on another thread than the one stepping the world. Allocated once, reused
/// every tick.
#[derive(Clone, Debug)]
pub struct Frame {
    pub tick: u64,
    pub time: f64,
    /// By agent index.
    pub positions: Vec<Vec3>,
    /// The sensing graph's edges at `positions`, `(i, j)`, `i < j`, in lexicographic order.
    pub edges: Vec<(usize, usize)>,
    /// The sensing graph's revision `edges` copy ([`SensingGraph::revision`]); `None` when
    /// they were set some other way. A frame reused while the graph stands skips the copy.
    pub edges_revision: Option<u64>,
    /// The whole true state, by agent index.
    pub bodies: Vec<BodyState>,
    /// The inputs applied on the tick before (what neighbours sense as `last_input`).
    pub last_inputs: Vec<Vec3>,
    /// The commands physics holds this tick, by agent index; meaningless when `is_final`.
    pub commands: Vec<Command>,
    /// The inputs applied this tick and which they were; meaningless when `is_final`.
    pub inputs: Vec<Vec3>,
    pub applied: Vec<Applied>,
    /// Every command received this tick (empty in a frame made [`Frame::for_recording`]
    /// without them).
    pub offers: OfferLog,
    keeps_offers: bool,
    /// The state after the last step: no commands, always a time-series row.
    pub is_final: bool,
    /// How the tick went in the real-time runtime (zero in the simulator).
    pub timing: TickTiming,
}

impl Frame {
    pub fn new(agents: usize) -> Frame {
        Frame::for_recording(agents, true)
    }

    /// A frame for recorders that read the offers (a flight recording logs them) or not: a
    /// tick's capture without them copies two commands' worth less per agent.
    pub fn for_recording(agents: usize, offers: bool) -> Frame {
        Frame {
            tick: 0,
            time: 0.0,
            positions: vec![Vec3::zeros(); agents],
            edges: Vec::with_capacity(agents * RESERVED_MEAN_DEGREE / 2),
            edges_revision: None,
            bodies: vec![
                BodyState::DoubleIntegrator {
                    position: Vec3::zeros(),
                    velocity: Vec3::zeros(),
                };
                agents
            ],
            last_inputs: vec![Vec3::zeros(); agents],
            commands: vec![Command::default(); agents],
            inputs: vec![Vec3::zeros(); agents],
            applied: vec![Applied::Fresh; agents],
            offers: OfferLog::for_swarm(if offers { agents } else { 0 }),
            keeps_offers: offers,
            is_final: false,
            timing: TickTiming::new(agents),
        }
    }

    /// The bytes its buffers hold, as allocated (what a pool of frames costs).
    pub fn heap_bytes(&self) -> usize {
        let t = &self.timing;
        self.positions.capacity() * std::mem::size_of::<Vec3>()
            + self.edges.capacity() * std::mem::size_of::<(usize, usize)>()
            + self.bodies.capacity() * std::mem::size_of::<BodyState>()
            + self.last_inputs.capacity() * std::mem::size_of::<Vec3>()
            + self.commands.capacity() * std::mem::size_of::<Command>()
            + self.inputs.capacity() * std::mem::size_of::<Vec3>()
            + self.applied.capacity() * std::mem::size_of::<Applied>()
            + self.offers.heap_bytes()
            + (t.published_ns.capacity()
                + t.control_loop_ns.capacity()
                + t.accepted_ns.capacity()
                + t.late_ns.capacity())
                * std::mem::size_of::<u64>()
    }

    /// Copies a settled tick in. Allocation-free; the frame must be sized for the swarm.
    pub fn capture(&mut self, tick: &Settled<'_>) {
        let world = tick.world;
        self.tick = world.tick();
        self.time = world.time();
        self.bodies.copy_from_slice(world.bodies());
        for (p, b) in self.positions.iter_mut().zip(world.bodies()) {
            *p = b.position();
        }
        let graph = world.sensing();
        if self.edges_revision != Some(graph.revision()) {
            self.edges.clear();
            self.edges.extend_from_slice(graph.edges());
            self.edges_revision = Some(graph.revision());
        }
        self.last_inputs.copy_from_slice(world.last_inputs());
        self.is_final = tick.is_final;
        self.commands.copy_from_slice(tick.book.held());
        self.inputs.copy_from_slice(tick.book.inputs());
        self.applied.copy_from_slice(tick.book.applied());
        if self.keeps_offers {
            self.offers.copy_from(tick.offers);
        }
        self.timing.copy_from(tick.timing);
    }
}

pub struct Recorder {
    geometry: FormationGeometry,
    plan: Plan,
    ids: Vec<u32>,
    references: Vec<(usize, [usize; 2])>,
    record_every: u64,
    /// Ticks between the rigidity monitor's evaluations on rows (a multiple of `record_every`).
    rigidity_every: u64,
    /// Position components a row holds: 2 in the plane, 3 in space.
    components: usize,
    positions: Vec<Vec3>,
    velocities: Vec<Vec3>,
    /// Every agent's velocity at each row (its components), when asked for
    /// ([`Recorder::keeping_velocities`]): not a column of the time series.
    velocity_rows: Option<Vec<Vec<f64>>>,
    edges: Vec<(usize, usize)>,
    /// Neighbours of each agent this tick.
    degree: Vec<u32>,
    /// Each agent's input limit, if it has one.
    limits: Vec<Option<InputLimit<3>>>,
    /// The previous tick's edges, to see topology changes.
    previous_edges: Vec<(usize, usize)>,
    /// The sensing graph's revision `edges` are of, when the frames said.
    edges_revision: Option<u64>,
    /// In the current graph: agents with more neighbours than a measurement holds, and the
    /// most neighbours of any agent.
    crowded: u64,
    most_neighbours: u32,
    links_up: Vec<[bool; 2]>,
    modes: Vec<Mode>,
    monitor: RigidityMonitor,
    construction: ConstructionOrder,
    safety: SafetyTracker,
    /// With `[safety]`, each row holds each agent's nearest-neighbour distance.
    nearest_columns: bool,
    last_log10_det: f64,
    last_lambda_min: f64,
    lost_since: Option<f64>,
    /// Ticks observed so far.
    observed: u64,
    summary: RunSummary,
    series: TimeSeries,
}

impl Recorder {
    pub fn new(scenario: &Scenario) -> Self {
        let followers = scenario.follower_indices();
        let mut columns: Vec<String> = [
            "t",
            "formation_error_mean",
            "bearing_error_mean",
            "log10_det_bff",
            "lambda_min_bff",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for a in &scenario.agents {
            columns.push(format!("x_{}", a.id));
            columns.push(format!("y_{}", a.id));
            if scenario.dimension == Dimension::Space {
                columns.push(format!("z_{}", a.id));
            }
        }
        for &f in &followers {
            columns.push(format!("mode_{}", scenario.agents[f].id));
        }
        let nearest_columns = scenario.safety.is_some();
        if nearest_columns {
            columns.extend(scenario.agents.iter().map(|a| format!("nearest_{}", a.id)));
        }
        let n = scenario.agents.len();
        let radius = scenario.safety.map(|s| s.agent_radius);
        Recorder {
            geometry: FormationGeometry::new(scenario),
            plan: scenario.plan,
            ids: scenario.ids(),
            // Validation gives every follower its references.
            references: followers
                .iter()
                .filter_map(|&f| Some((f, scenario.agents[f].references?.indices)))
                .collect(),
            record_every: scenario.record_every(),
            rigidity_every: scenario.rigidity_every(),
            components: scenario.dimension.components(),
            positions: vec![Vec3::zeros(); n],
            velocities: vec![Vec3::zeros(); n],
            velocity_rows: None,
            edges: Vec::new(),
            degree: vec![0; n],
            limits: scenario.input_limits(),
            previous_edges: Vec::new(),
            edges_revision: None,
            crowded: 0,
            most_neighbours: 0,
            links_up: vec![[true; 2]; followers.len()],
            modes: vec![Mode::Bearing; followers.len()],
            monitor: RigidityMonitor::new(n, &followers, scenario.dimension)
                .anticipating(SensingRange::new(scenario.sensing.lambda)),
            construction: ConstructionOrder::new(
                &scenario
                    .agents
                    .iter()
                    .map(|a| a.references.map(|r| r.level))
                    .collect::<Vec<_>>(),
            ),
            safety: SafetyTracker::new(n, &scenario.obstacles, scenario.sensing.lambda, radius),
            nearest_columns,
            last_log10_det: 0.0,
            last_lambda_min: 0.0,
            lost_since: None,
            observed: 0,
            summary: RunSummary {
                min_log10_det_bff: f64::INFINITY,
                min_lambda_min_bff: f64::INFINITY,
                followers: followers
                    .iter()
                    .map(|&f| FollowerCounts {
                        id: scenario.agents[f].id,
                        ..Default::default()
                    })
                    .collect(),
                ..Default::default()
            },
            series: TimeSeries {
                columns,
                rows: Vec::new(),
            },
        }
    }

    /// Observes one tick (see [`crate::World::capture`]).
    pub fn observe(&mut self, frame: &Frame) {
        let t = frame.time;
        self.positions.copy_from_slice(&frame.positions);
        let commands = (!frame.is_final).then_some(frame.commands.as_slice());
        let (topology_changed, edge_lost) = self.update_edges(&frame.edges, frame.edges_revision);
        let topology_changed = topology_changed || self.observed == 0;
        if topology_changed {
            self.count_neighbours();
        }
        if !frame.is_final {
            let s = &mut self.summary;
            s.crowded_agent_ticks += self.crowded;
            s.max_neighbours = s.max_neighbours.max(self.most_neighbours);
            self.count_limits(&frame.inputs);
        }
        let (fe_mean, fe_max) = self
            .geometry
            .formation_error(&self.positions, self.plan.sample(t).offset);
        let s = &mut self.summary;
        s.max_formation_error = s.max_formation_error.max(fe_mean);
        s.max_agent_formation_error = s.max_agent_formation_error.max(fe_max);
        // Once per body: a differential drive's velocity costs a sine and a cosine.
        for (v, b) in self.velocities.iter_mut().zip(&frame.bodies) {
            *v = b.velocity();
        }
        self.track_links(t);
        if let Some(cmds) = commands {
            self.count_commands(cmds);
            self.safety.count_commands(cmds);
        }
        let state = (self.positions.as_slice(), self.velocities.as_slice());
        self.safety.observe(t, &self.ids, state, &self.edges);
        let is_row = commands.is_none() || frame.tick.is_multiple_of(self.record_every);
        let is_evaluation_row =
            commands.is_none() || frame.tick.is_multiple_of(self.rigidity_every);
        // Between evaluation rows, the graph is re-evaluated when its topology changes in a way
        // that can take rigidity away, or while rigidity is lost (it may come back). Adding
        // edges adds positive semi-definite terms to B_ff: lambda_min and det can only rise. A
        // graph that loses edges but still contains a Henneberg construction of the followers
        // (every follower senses two agents before it in the reference order, as its
        // references are: `ConstructionOrder`) keeps B_ff non-singular, so only a loss that
        // breaks every such construction is evaluated at once. A configuration that
        // degenerates continuously (two bearings turning parallel) is seen at the next
        // evaluation row, as any motion is.
        let may_change = (edge_lost && !self.construction.certifies(&self.edges))
            || self.lost_since.is_some()
            || self.observed == 0;
        if is_evaluation_row || (topology_changed && may_change) {
            self.evaluate_rigidity(t);
        }
        // The final observation is always a row, so its bearing error is computed here.
        let mut bearing_error = 0.0;
        if is_row {
            let be = self.geometry.bearing_error(&self.positions, &self.edges);
            bearing_error = be;
            let mut row = Vec::with_capacity(self.series.columns.len());
            row.extend([t, fe_mean, be, self.last_log10_det, self.last_lambda_min]);
            for p in &self.positions {
                row.extend_from_slice(&p.as_slice()[..self.components]);
            }
            row.extend(self.modes.iter().map(|&m| f64::from(m as u8)));
            if self.nearest_columns {
                row.extend_from_slice(&self.safety.nearest);
            }
            self.series.rows.push(row);
            if let Some(rows) = self.velocity_rows.as_mut() {
                let mut row = Vec::with_capacity(self.velocities.len() * self.components);
                for v in &self.velocities {
                    row.extend_from_slice(&v.as_slice()[..self.components]);
                }
                rows.push(row);
            }
        }
        if commands.is_none() {
            let s = &mut self.summary;
            s.final_formation_error_mean = fe_mean;
            s.final_bearing_error_mean = bearing_error;
            s.final_time = t;
            s.ticks = frame.tick;
        }
        self.observed += 1;
    }

    fn count_neighbours(&mut self) {
        self.degree.fill(0);
        for &(i, j) in &self.edges {
            self.degree[i] += 1;
            self.degree[j] += 1;
        }
        self.crowded = 0;
        self.most_neighbours = 0;
        for &d in &self.degree {
            self.most_neighbours = self.most_neighbours.max(d);
            self.crowded += u64::from(d as usize > MAX_NEIGHBOURS);
        }
    }

    /// Takes this tick's sensed edges, of the graph's `revision` if known: whether the edge set
    /// changed, and whether an edge of the previous tick is gone.
    fn update_edges(&mut self, edges: &[(usize, usize)], revision: Option<u64>) -> (bool, bool) {
        if revision.is_some() && revision == self.edges_revision {
            return (false, false);
        }
        self.edges_revision = revision;
        std::mem::swap(&mut self.edges, &mut self.previous_edges);
        self.edges.clear();
        self.edges.extend_from_slice(edges);
        if self.edges == self.previous_edges {
            return (false, false);
        }
        // Both lists are sorted: walk them together.
        let (mut k, mut lost) = (0, false);
        for e in &self.previous_edges {
            while k < self.edges.len() && self.edges[k] < *e {
                k += 1;
            }
            if self.edges.get(k) != Some(e) {
                lost = true;
                break;
            }
        }
        (true, lost)
    }

    fn evaluate_rigidity(&mut self, t: f64) {
        let r = self.monitor.evaluate(&self.positions, &self.edges);
        self.last_log10_det = r.log10_det.max(LOG10_DET_FLOOR);
        self.last_lambda_min = r.min_eigenvalue;
        let s = &mut self.summary;
        s.min_log10_det_bff = s.min_log10_det_bff.min(self.last_log10_det);
        s.min_lambda_min_bff = s.min_lambda_min_bff.min(r.min_eigenvalue);
        match (r.lost, self.lost_since) {
            (true, None) => self.lost_since = Some(t),
            (false, Some(t0)) => {
                s.rigidity_lost_intervals.push([t0, t]);
                self.lost_since = None;
            }
            _ => {}
        }
    }

    fn track_links(&mut self, t: f64) {
        let range = self.geometry.range();
        for (k, &(f, refs)) in self.references.iter().enumerate() {
            for (r, &j) in refs.iter().enumerate() {
                let offset = self.positions[j] - self.positions[f];
                let d = offset.norm();
                if d > 0.0 {
                    // The link's length changes at the relative velocity along it.
                    let rate = (self.velocities[j] - self.velocities[f]).dot(&offset) / d;
                    let c = &mut self.summary.followers[k];
                    c.max_reference_speed = c.max_reference_speed.max(rate.abs());
                }
                self.summary.max_reference_distance = self.summary.max_reference_distance.max(d);
                let up = range.reaches(d);
                if self.links_up[k][r] && !up {
                    self.summary.reference_link_breaks.push(LinkBreak {
                        follower: self.ids[f],
                        reference: self.ids[j],
                        t,
                    });
                }
                self.links_up[k][r] = up;
            }
        }
    }

    fn count_limits(&mut self, inputs: &[Vec3]) {
        let s = &mut self.summary;
        for (limit, &u) in self.limits.iter().zip(inputs) {
            let Some(limit) = limit else { continue };
            match limit.fit(u, LIMIT_EDGE) {
                Fit::Inside => {}
                Fit::Edge => s.inputs_at_limit += 1,
                Fit::Outside => s.inputs_outside_limit += 1,
            }
        }
    }

    fn count_commands(&mut self, commands: &[Command]) {
        for (k, &(f, _)) in self.references.iter().enumerate() {
            let d = &commands[f].diagnostics;
            let c = &mut self.summary.followers[k];
            if d.mode != self.modes[k] && self.observed > 0 {
                c.mode_switches += 1;
            }
            self.modes[k] = d.mode;
            c.rigidity_mode_ticks += u64::from(d.mode == Mode::Rigidity);
            c.stale_reference_ticks += u64::from(d.stale_references != 0);
            c.target_fallback_ticks += u64::from(d.target_fallback != 0);
            c.qp.solves += u64::from(d.qp_solved);
            c.qp.active += u64::from(d.qp_active);
            c.qp.degenerate += u64::from(d.degenerate);
            match d.qp_status {
                QpStatus::NotConverged => c.qp.not_converged += 1,
                QpStatus::DataRejected => c.qp.data_rejected += 1,
                QpStatus::InfeasibleInBounds => c.qp.infeasible_in_bounds += 1,
                QpStatus::NotRun | QpStatus::Optimal => {}
            }
        }
    }

    /// The latest `log10|det B_ff|` evaluated (the rigidity margin) and the smallest so far.
    pub fn rigidity_margin(&self) -> (f64, f64) {
        (self.last_log10_det, self.summary.min_log10_det_bff)
    }

    /// Also keeps every agent's velocity at each row, for [`Recorder::take_velocity_rows`].
    pub fn keeping_velocities(mut self) -> Recorder {
        self.velocity_rows = Some(Vec::new());
        self
    }

    /// The velocities kept at each row so far (agent after agent, each in the scenario's
    /// components); empty unless [`Recorder::keeping_velocities`].
    pub fn take_velocity_rows(&mut self) -> Vec<Vec<f64>> {
        self.velocity_rows
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Hands over the rows recorded so far, so a long run can stream them to disk instead of
    /// keeping them in memory.
    pub fn take_rows(&mut self) -> Vec<Vec<f64>> {
        std::mem::take(&mut self.series.rows)
    }

    pub fn columns(&self) -> &[String] {
        &self.series.columns
    }

    /// The sensed edges of the last tick observed, `(i, j)`, `i < j`, in lexicographic order.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// Where the radius was broken this tick after holding on the last.
    pub fn safety_breaches(&self) -> &[Option<Breach>; 2] {
        &self.safety.breaches
    }

    /// Whether `B_ff` is numerically singular now.
    pub fn rigidity_lost(&self) -> bool {
        self.lost_since.is_some()
    }

    /// Closes open intervals and hands over the summary and the time series.
    pub fn finish(mut self) -> (RunSummary, TimeSeries) {
        if let Some(t0) = self.lost_since.take() {
            let t1 = self.summary.final_time;
            self.summary.rigidity_lost_intervals.push([t0, t1]);
        }
        if !self.summary.min_log10_det_bff.is_finite() {
            self.summary.min_log10_det_bff = LOG10_DET_FLOOR;
        }
        if !self.summary.min_lambda_min_bff.is_finite() {
            self.summary.min_lambda_min_bff = 0.0;
        }
        let mut qp = QpCounts::default();
        for f in &self.summary.followers {
            qp.add(&f.qp);
        }
        self.summary.qp = qp;
        self.summary.safety = self.safety.summary;
        (self.summary, self.series)
    }
}

/// The summary of a run rebuilt from its time series alone: what is left of a run whose
/// physics process died. Everything is at the rows' resolution (the record period): link breaks
/// and rigidity are seen at the rows, time in rigidity mode counts whole periods, and what the
/// series does not hold (QP activity, stale references, target fallbacks) stays 0.
pub fn summary_from_series(scenario: &Scenario, series: &TimeSeries) -> RunSummary {
    let n = scenario.agents.len();
    let mut recorder = Recorder::new(scenario);
    let every = recorder.record_every;
    let index = series.index();
    let column = |name: String| index.get(&name);
    let xyz: Vec<[Option<usize>; 3]> = scenario
        .agents
        .iter()
        .map(|a| ["x", "y", "z"].map(|axis| column(format!("{axis}_{}", a.id))))
        .collect();
    let modes: Vec<Option<usize>> = scenario
        .agents
        .iter()
        .map(|a| column(format!("mode_{}", a.id)))
        .collect();
    let t = index.get("t");
    let mut frame = Frame::new(n);
    let range = SensingRange::new(scenario.sensing.lambda);
    let mut graph = SensingGraph::with_capacity(range, n, scenario.dimension);
    for (k, row) in series.rows.iter().enumerate() {
        frame.tick = k as u64 * every;
        frame.time = t.map_or(0.0, |c| row[c]);
        frame.is_final = k + 1 == series.rows.len();
        for (i, columns) in xyz.iter().enumerate() {
            if let [Some(x), Some(y), z] = *columns {
                frame.positions[i] = Vec3::new(row[x], row[y], z.map_or(0.0, |z| row[z]));
            }
            frame.commands[i].diagnostics.mode = match modes[i].map(|c| row[c]) {
                Some(1.0) => Mode::Rigidity,
                Some(_) => Mode::Bearing,
                None => Mode::Leader,
            };
        }
        graph.rebuild(&frame.positions);
        frame.edges.clear();
        frame.edges.extend_from_slice(graph.edges());
        recorder.observe(&frame);
    }
    let (mut summary, _) = recorder.finish();
    for f in &mut summary.followers {
        f.rigidity_mode_ticks *= every;
    }
    summary
}

/// The recorder run on the stepping thread itself, as the in-process simulator does.
pub struct InlineRecording {
    recorder: Recorder,
    frame: Frame,
}

impl InlineRecording {
    pub fn new(scenario: &Scenario) -> InlineRecording {
        InlineRecording {
            recorder: Recorder::new(scenario),
            frame: Frame::new(scenario.agents.len()),
        }
    }

    /// The run's summary and time series.
    pub fn finish(self) -> (RunSummary, TimeSeries) {
        self.recorder.finish()
    }

    /// The rows recorded since the last call (see [`Recorder::take_rows`]).
    pub fn take_rows(&mut self) -> Vec<Vec<f64>> {
        self.recorder.take_rows()
    }

    /// The last tick as recorded, and the recorder that saw it.
    pub fn last(&self) -> (&Frame, &Recorder) {
        (&self.frame, &self.recorder)
    }
}

impl FrameSink for InlineRecording {
    fn record(&mut self, tick: &Settled<'_>) {
        self.frame.capture(tick);
        self.recorder.observe(&self.frame);
    }
}
