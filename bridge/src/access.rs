//! The router's access control: everything is denied but what each party of the run needs,
//! matched on the common name of the certificate it connected with. A remote may claim, read
//! and command only its own agent process, and a gateway only carry that process's batches, so
//! holding one party's keys opens nothing else; a stranger without the run's certificates
//! cannot connect at all.

use crate::credentials::Party;
use crate::link::{claim_key, RunKeys};
use serde_json::{json, Value};

/// Zenoh's name for each kind of message a rule allows.
#[derive(Clone, Copy)]
enum Message {
    Put,
    DeclareSubscriber,
    Query,
    Reply,
    LivelinessToken,
    DeclareLivelinessSubscriber,
    LivelinessQuery,
}

impl Message {
    fn name(self) -> &'static str {
        match self {
            Message::Put => "put",
            Message::DeclareSubscriber => "declare_subscriber",
            Message::Query => "query",
            Message::Reply => "reply",
            Message::LivelinessToken => "liveliness_token",
            Message::DeclareLivelinessSubscriber => "declare_liveliness_subscriber",
            Message::LivelinessQuery => "liveliness_query",
        }
    }
}

/// Into the router from the party (`ingress`), or out of it to the party (`egress`).
#[derive(Clone, Copy)]
enum Flow {
    Ingress,
    Egress,
}

struct Grant {
    flow: Flow,
    messages: &'static [Message],
    key: String,
}

fn grant(flow: Flow, messages: &'static [Message], key: String) -> Grant {
    Grant {
        flow,
        messages,
        key,
    }
}

/// What the party may send and receive.
fn grants(party: Party, keys: &RunKeys) -> Vec<Grant> {
    use Flow::{Egress, Ingress};
    use Message::*;
    match party {
        Party::Remote(p) => vec![
            grant(Ingress, &[Query], claim_key(Some(p))),
            grant(Egress, &[Reply], claim_key(Some(p))),
            grant(Ingress, &[DeclareSubscriber], keys.measurements(p)),
            grant(Egress, &[Put], keys.measurements(p)),
            grant(Ingress, &[DeclareSubscriber], keys.finished()),
            grant(Egress, &[Put], keys.finished()),
            grant(Ingress, &[Put], keys.commands(p)),
            grant(Egress, &[DeclareSubscriber], keys.commands(p)),
            grant(Ingress, &[LivelinessToken], keys.remote_alive(p)),
        ],
        Party::Gateway(p) => vec![
            grant(Ingress, &[Put], keys.measurements(p)),
            grant(Egress, &[DeclareSubscriber], keys.measurements(p)),
            grant(Ingress, &[DeclareSubscriber], keys.commands(p)),
            grant(Egress, &[Put], keys.commands(p)),
            grant(
                Ingress,
                &[DeclareLivelinessSubscriber, LivelinessQuery],
                keys.remote_alive(p),
            ),
            grant(Egress, &[LivelinessToken, Reply], keys.remote_alive(p)),
        ],
        Party::Router => Vec::new(),
    }
}

/// Zenoh's `access_control` section for a run with the remote agent processes `processes`.
pub fn access_rules(keys: &RunKeys, processes: &[usize]) -> Value {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let parties = processes
        .iter()
        .flat_map(|&p| [Party::Remote(p), Party::Gateway(p)]);
    for party in parties {
        let name = party.common_name();
        let mut ids = Vec::new();
        for (k, g) in grants(party, keys).into_iter().enumerate() {
            let id = format!("{name}-{k}");
            rules.push(json!({
                "id": id,
                "messages": g.messages.iter().map(|m| m.name()).collect::<Vec<_>>(),
                "flows": [match g.flow { Flow::Ingress => "ingress", Flow::Egress => "egress" }],
                "permission": "allow",
                "key_exprs": [g.key],
            }));
            ids.push(id);
        }
        subjects.push(json!({ "id": name, "cert_common_names": [name] }));
        policies.push(json!({ "rules": ids, "subjects": [name] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_party_is_granted_its_own_process_keys_only() {
        let keys = RunKeys::new("run1");
        let acl = access_rules(&keys, &[3, 6]);
        assert_eq!(acl["default_permission"], "deny");
        let rules = acl["rules"].as_array().unwrap();
        let of = |name: &str| -> Vec<String> {
            rules
                .iter()
                .filter(|r| r["id"].as_str().unwrap().starts_with(&format!("{name}-")))
                .map(|r| r["key_exprs"][0].as_str().unwrap().to_string())
                .collect()
        };
        let remote3 = of("remote-3");
        assert!(remote3.contains(&"swarm/run1/process/3/commands".to_string()));
        assert!(remote3.contains(&"swarm/claim/3".to_string()));
        assert!(
            remote3
                .iter()
                .all(|k| !k.contains("/6/") && !k.ends_with("/6")),
            "{remote3:?}"
        );
        assert!(of("gateway-6")
            .iter()
            .all(|k| k.contains("/6/") || k.ends_with("/6")));
        assert_eq!(acl["subjects"].as_array().unwrap().len(), 4);
    }
}
