//! The run's router, opened by the orchestrator on the link endpoint: every gateway and every
//! remote host connects to it. It answers claims (which remote agent process a remote host
//! serves) and keeps who served what, for the run's report. It is not on the physics process's
//! path: it runs on Zenoh's threads inside the orchestrator, which only supervises.

use crate::access::access_rules;
use crate::credentials::Credentials;
use crate::link::{
    self, Assignment, ClaimReply, ClaimRequest, LinkError, LinkSecurity, Role, RunKeys, CLAIM_KEYS,
};
use crate::seal::ClaimSecret;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// A claim answered but not yet followed by the remote's liveliness token is held this long
/// before the agent process is given to another remote.
const CLAIM_HOLD: Duration = Duration::from_secs(5);

/// One remote agent process as the run saw it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RemoteSlot {
    pub process: usize,
    pub agents: Vec<u32>,
    /// Who claimed it last (the remote's host name and pid).
    pub served_by: Option<String>,
    pub claims: u32,
    pub connected: bool,
    pub connects: u32,
    pub disconnects: u32,
}

struct Book {
    slots: Vec<RemoteSlot>,
    claimed_at: Vec<Option<Instant>>,
    template: Assignment,
    secret: ClaimSecret,
}

impl Book {
    /// Answers a claim on agent process `process` (`None`: any not yet served).
    fn claim(&mut self, process: Option<usize>, request: &ClaimRequest) -> ClaimReply {
        let free = |k: usize, book: &Book| {
            !book.slots[k].connected
                && book.claimed_at[k].is_none_or(|at| at.elapsed() >= CLAIM_HOLD)
        };
        let pick = match process {
            Some(h) => match self.slots.iter().position(|s| s.process == h) {
                None => {
                    let remote: Vec<usize> = self.slots.iter().map(|s| s.process).collect();
                    return ClaimReply::Refused(format!(
                        "agent process {h} is not remote in this run (remote: {remote:?})"
                    ));
                }
                Some(k) if !free(k, self) => {
                    return ClaimReply::Refused(format!("agent process {h} is already served"))
                }
                Some(k) => k,
            },
            None => match (0..self.slots.len()).find(|&k| free(k, self)) {
                Some(k) => k,
                None => {
                    return ClaimReply::Refused(
                        "every remote agent process of the run is served".to_string(),
                    )
                }
            },
        };
        self.claimed_at[pick] = Some(Instant::now());
        let slot = &mut self.slots[pick];
        slot.claims += 1;
        slot.served_by = Some(request.name.clone());
        let key = self.secret.claim_key(slot.process as u32, slot.claims);
        ClaimReply::Assigned(Assignment {
            process: slot.process,
            agents: slot.agents.clone(),
            claim: key.claim,
            claim_key: key.to_hex(),
            ..self.template.clone()
        })
    }

    fn liveliness(&mut self, process: usize, kind: SampleKind) {
        let Some(k) = self.slots.iter().position(|s| s.process == process) else {
            return;
        };
        let slot = &mut self.slots[k];
        match kind {
            SampleKind::Put => {
                slot.connected = true;
                slot.connects += 1;
            }
            SampleKind::Delete => {
                slot.connected = false;
                slot.disconnects += 1;
                self.claimed_at[k] = None;
            }
        }
    }
}

/// The run's router and its claim book, alive while the run is.
pub struct RunRouter {
    session: zenoh::Session,
    keys: RunKeys,
    book: Arc<Mutex<Book>>,
    _claims: zenoh::query::Queryable<()>,
    _alive: zenoh::pubsub::Subscriber<()>,
}

impl RunRouter {
    /// Opens the router on `endpoint`, to serve the remote agent processes `remote`
    /// (`(agent process, its agent ids)`) with `template`'s run and scenario. With
    /// `credentials` (the router's) the link is TLS and each party is held to its own keys;
    /// without, it is plain TCP on loopback. Claims are keyed from `secret`.
    pub fn open(
        endpoint: &str,
        template: Assignment,
        remote: Vec<(usize, Vec<u32>)>,
        credentials: Option<&Credentials>,
        secret: ClaimSecret,
    ) -> Result<RunRouter, LinkError> {
        let keys = RunKeys::new(&template.run_id);
        let processes: Vec<usize> = remote.iter().map(|(p, _)| *p).collect();
        let security = match credentials {
            Some(c) => LinkSecurity::Tls {
                credentials: Box::new(c.clone()),
                access: Some(access_rules(&keys, &processes)),
            },
            None => LinkSecurity::Insecure,
        };
        let session = link::open(Role::Router, endpoint, Duration::ZERO, &security)?;
        let n = remote.len();
        let book = Arc::new(Mutex::new(Book {
            slots: remote
                .into_iter()
                .map(|(process, agents)| RemoteSlot {
                    process,
                    agents,
                    ..RemoteSlot::default()
                })
                .collect(),
            claimed_at: vec![None; n],
            template,
            secret,
        }));
        let claims = {
            let book = book.clone();
            session
                .declare_queryable(CLAIM_KEYS)
                .callback(move |query| {
                    let key = query.key_expr().as_str().to_string();
                    let process = key.rsplit('/').next().and_then(|p| p.parse().ok());
                    let reply = match query
                        .payload()
                        .map(|p| serde_json::from_slice::<ClaimRequest>(&p.to_bytes()))
                    {
                        Some(Ok(request)) => book
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .claim(process, &request),
                        Some(Err(e)) => ClaimReply::Refused(format!("not a claim: {e}")),
                        None => ClaimReply::Refused("a claim carries a request".to_string()),
                    };
                    let bytes = serde_json::to_vec(&reply).expect("a reply serializes");
                    let _ = query.reply(key, bytes).wait();
                })
                .wait()
                .map_err(|source| LinkError::Declare {
                    what: "claim queryable".to_string(),
                    source,
                })?
        };
        let alive = {
            let book = book.clone();
            session
                .liveliness()
                .declare_subscriber(keys.remote_alive_any())
                .callback(move |sample| {
                    let process = sample
                        .key_expr()
                        .as_str()
                        .rsplit('/')
                        .next()
                        .and_then(|h| h.parse().ok());
                    if let Some(h) = process {
                        book.lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .liveliness(h, sample.kind());
                    }
                })
                .wait()
                .map_err(|source| LinkError::Declare {
                    what: "liveliness subscriber".to_string(),
                    source,
                })?
        };
        Ok(RunRouter {
            session,
            keys,
            book,
            _claims: claims,
            _alive: alive,
        })
    }

    /// The remote agent processes as they stand now.
    pub fn slots(&self) -> Vec<RemoteSlot> {
        self.book
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .slots
            .clone()
    }

    /// Tells every remote host the run is over, waits a moment for the word to leave, and
    /// closes the router. Returns the slots as they ended.
    pub fn finish(self) -> Vec<RemoteSlot> {
        let _ = self.session.put(self.keys.finished(), "finished").wait();
        std::thread::sleep(Duration::from_millis(100));
        let slots = self.slots();
        let _ = self.session.close().wait();
        slots
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn book() -> Book {
        Book {
            slots: vec![
                RemoteSlot {
                    process: 2,
                    agents: vec![3],
                    ..RemoteSlot::default()
                },
                RemoteSlot {
                    process: 5,
                    agents: vec![6],
                    ..RemoteSlot::default()
                },
            ],
            claimed_at: vec![None; 2],
            template: Assignment {
                run_id: "r".into(),
                process: 0,
                agents: vec![],
                agents_per_process: 1,
                scenario_toml: String::new(),
                null_controller: false,
                message_format_version: 3,
                wire_version: 1,
                claim: 0,
                claim_key: String::new(),
            },
            secret: ClaimSecret::generate(),
        }
    }

    fn ask() -> ClaimRequest {
        ClaimRequest {
            name: "robot".into(),
        }
    }

    #[test]
    fn claims_give_out_each_remote_agent_process_once_until_its_remote_is_gone() {
        let mut b = book();
        let ClaimReply::Assigned(first) = b.claim(None, &ask()) else {
            panic!()
        };
        assert_eq!((first.process, first.agents.clone()), (2, vec![3]));
        let ClaimReply::Assigned(second) = b.claim(None, &ask()) else {
            panic!()
        };
        assert_eq!(second.process, 5);
        assert!(matches!(b.claim(None, &ask()), ClaimReply::Refused(_)));
        b.liveliness(2, SampleKind::Put);
        b.liveliness(2, SampleKind::Delete);
        let ClaimReply::Assigned(again) = b.claim(Some(2), &ask()) else {
            panic!()
        };
        assert_eq!(
            again.process, 2,
            "a lost remote's process is given out again"
        );
        assert_eq!(b.slots[0].claims, 2);
        assert_eq!(again.claim, 2, "each claim has its own number and key");
        assert_ne!(again.claim_key, first.claim_key);
        assert_eq!((b.slots[0].connects, b.slots[0].disconnects), (1, 1));
    }

    #[test]
    fn a_claim_for_a_local_or_served_process_is_refused_with_the_reason() {
        let mut b = book();
        let ClaimReply::Refused(why) = b.claim(Some(0), &ask()) else {
            panic!()
        };
        assert!(
            why.contains("not remote") && why.contains("[2, 5]"),
            "{why}"
        );
        b.liveliness(5, SampleKind::Put);
        let ClaimReply::Refused(why) = b.claim(Some(5), &ask()) else {
            panic!()
        };
        assert!(why.contains("already served"), "{why}");
    }
}
