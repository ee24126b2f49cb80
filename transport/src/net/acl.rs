//! Who may say what on an authenticated session: the [`Role`] of a session, the certificate
//! common names of the roles (one per remote actor, `llpm-actor-<ID>`), and zenoh's
//! `access_control` table derived from them.
//!
//! Every kind of traffic is a [`Channel`]: producers put on a key, consumers subscribe to it
//! (and, for the weights, query it and the producer's queryable replies). A session allows,
//! towards each remote common name, exactly the messages its side of each channel needs, in
//! the direction they travel; everything else is denied (`default_permission: "deny"`). Each
//! remote actor's rollouts are a channel of their own, `llpm/*/rollouts/<ID>`, whose only
//! producer is `llpm-actor-<ID>`, so a certificate can put rollouts under its own id only. A
//! router forwards: it takes the producer's messages from producers and the consumer's from
//! consumers, and passes each on to the other side. Key patterns use `*` for the run
//! (`llpm/*/weights`) so that a router needs no run id.

use std::collections::BTreeMap;
use std::fmt;

use serde_json::{json, Value};

use super::session::{KEY_ROOT, ROLLOUTS_CHUNK, WEIGHTS_CHUNK};
use super::ActorIds;

/// Common name of the learner's certificate.
pub const LEARNER_CN: &str = "llpm-learner";
/// Prefix of a remote actor's common name: `llpm-actor-<ID>` (each actor its own).
pub const ACTOR_CN_PREFIX: &str = "llpm-actor-";
/// Common name of the router's certificate.
pub const ROUTER_CN: &str = "llpm-router";
/// Common name of the operator's certificate: who may push policies to the cars and send
/// them control words (`llpm push`, `car-control`, `llpm train --push-to`).
pub const OPERATOR_CN: &str = "llpm-operator";
/// Prefix of a car's common name: `llpm-car-<ID>`.
pub const CAR_CN_PREFIX: &str = "llpm-car-";

/// The role of an llpm process on the network: what its session may send and receive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// `llpm train`: publishes weights (and answers weights queries), takes rollouts.
    Learner,
    /// `llpm actor --zenoh --id ID`: takes weights, publishes rollouts on
    /// `llpm/<run>/rollouts/<ID>`.
    Actor(u32),
    /// `llpm router`: forwards between learners and actors.
    Router,
    /// Robot car `ID` (`llpm car`): takes `llpm/car/<ID>/{policy,control,sensors}`,
    /// publishes `llpm/car/<ID>/{status,telemetry,command}`. A vehicle bridge on the car holds
    /// the same certificate, for the sensors and commands.
    Car(u32),
    /// Whoever drives car `ID`'s policy and safety from outside (`llpm push`, `llpm train
    /// --push-to`, an e-stop button): the operator's certificate, only car `ID`'s keys.
    CarOperator(u32),
}

impl Role {
    /// The common name a certificate of this role carries (`llpm-learner`, `llpm-actor-7`,
    /// `llpm-car-3`, ...).
    pub fn common_name(self) -> String {
        match self {
            Role::Learner => LEARNER_CN.to_owned(),
            Role::Actor(id) => actor_cn(id),
            Role::Router => ROUTER_CN.to_owned(),
            Role::Car(id) => format!("{CAR_CN_PREFIX}{id}"),
            Role::CarOperator(_) => OPERATOR_CN.to_owned(),
        }
    }
}

/// `llpm-actor-<id>`.
pub fn actor_cn(id: u32) -> String {
    format!("{ACTOR_CN_PREFIX}{id}")
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Learner => f.write_str("learner"),
            Role::Actor(id) => write!(f, "actor {id}"),
            Role::Router => f.write_str("router"),
            Role::Car(id) => write!(f, "car {id}"),
            Role::CarOperator(id) => write!(f, "operator of car {id}"),
        }
    }
}

/// One kind of traffic: `producers` put on `key`, `consumers` subscribe to `subscribed` (the
/// key, or a wider pattern they declare their subscriber on); when `queried`, consumers also
/// query the key and the producers' queryable replies.
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    key: String,
    subscribed: String,
    producers: Vec<String>,
    consumers: Vec<String>,
    queried: bool,
}

/// The channels a session of `role` takes part in, with `actors` the remote actor ids a
/// learner or router admits. Each actor's rollouts are a channel of their own,
/// `llpm/*/rollouts/<ID>` with the sole producer `llpm-actor-<ID>`: a certificate can put
/// only under its own id (the learner subscribes to `llpm/*/rollouts/*`). Car channels name
/// the car, so only the car and its operator know them: learners, actors and routers do not
/// carry car traffic.
fn channels(role: Role, actors: &ActorIds) -> Vec<Channel> {
    let weights = format!("{KEY_ROOT}/*/{WEIGHTS_CHUNK}");
    let rollouts = |id: &str| format!("{KEY_ROOT}/*/{ROLLOUTS_CHUNK}/{id}");
    let rollouts_of = |id: u32| Channel {
        key: rollouts(&id.to_string()),
        subscribed: rollouts("*"),
        producers: vec![actor_cn(id)],
        consumers: vec![LEARNER_CN.to_owned()],
        queried: false,
    };
    let car = match role {
        Role::Car(id) | Role::CarOperator(id) => id,
        Role::Actor(id) => {
            return vec![
                Channel {
                    key: weights.clone(),
                    subscribed: weights,
                    producers: vec![LEARNER_CN.to_owned()],
                    consumers: vec![actor_cn(id)],
                    queried: true,
                },
                rollouts_of(id),
            ]
        }
        Role::Learner | Role::Router => {
            let mut out = vec![Channel {
                key: weights.clone(),
                subscribed: weights,
                producers: vec![LEARNER_CN.to_owned()],
                consumers: actors.iter().map(actor_cn).collect(),
                queried: true,
            }];
            out.extend(actors.iter().map(rollouts_of));
            return out;
        }
    };
    let car_cn = Role::Car(car).common_name();
    let channel = |name: &str, producer: &str, consumer: &str| {
        let key = format!("{KEY_ROOT}/car/{car}/{name}");
        Channel {
            subscribed: key.clone(),
            key,
            producers: vec![producer.to_owned()],
            consumers: vec![consumer.to_owned()],
            queried: false,
        }
    };
    vec![
        channel("policy", OPERATOR_CN, &car_cn),
        channel("control", OPERATOR_CN, &car_cn),
        channel("status", &car_cn, OPERATOR_CN),
        channel("telemetry", &car_cn, OPERATOR_CN),
        // Between the car runtime and its vehicle bridge, both holding the car's certificate.
        channel("sensors", &car_cn, &car_cn),
        channel("command", &car_cn, &car_cn),
    ]
}

/// What one side of a channel sends (`egress`) and receives (`ingress`), each message on
/// the channel's key or, for a subscriber's declaration, on the pattern subscribed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Producer,
    Consumer,
}

/// (flow, message, key) triples of one side of `ch`.
fn messages(side: Side, ch: &Channel) -> Vec<(&'static str, &'static str, String)> {
    let (key, sub) = (ch.key.clone(), ch.subscribed.clone());
    let mut out = match side {
        Side::Producer => vec![
            ("egress", "put", key.clone()),
            ("ingress", "declare_subscriber", sub),
        ],
        Side::Consumer => vec![
            ("egress", "declare_subscriber", sub),
            ("ingress", "put", key.clone()),
        ],
    };
    if ch.queried {
        match side {
            Side::Producer => out.extend([
                ("egress", "declare_queryable", key.clone()),
                ("egress", "reply", key.clone()),
                ("ingress", "query", key),
            ]),
            Side::Consumer => out.extend([
                ("egress", "query", key.clone()),
                ("ingress", "declare_queryable", key.clone()),
                ("ingress", "reply", key),
            ]),
        }
    }
    out
}

/// Every allowed message of a session of `role`: (remote common name, flow, message, key).
/// A session plays its own side of each channel towards the other side (and a router in
/// between); a router plays both sides, each towards the other side's roles.
fn allowed(role: Role, actors: &ActorIds) -> Vec<(String, &'static str, &'static str, String)> {
    let me = role.common_name();
    let router = role == Role::Router;
    let mut out = Vec::new();
    for ch in channels(role, actors) {
        for (side, mine, theirs) in [
            (Side::Producer, &ch.producers, &ch.consumers),
            (Side::Consumer, &ch.consumers, &ch.producers),
        ] {
            if !(router || mine.contains(&me)) {
                continue;
            }
            let remotes = theirs.iter().cloned().chain([ROUTER_CN.to_owned()]);
            for remote in remotes {
                for (flow, message, key) in messages(side, &ch) {
                    out.push((remote.clone(), flow, message, key));
                }
            }
        }
    }
    out
}

/// zenoh's `access_control` table for a session of `role` (`actors`: the remote actor ids a
/// learner or router admits): deny by default; one subject per remote common name, with a
/// rule per (flow, message) listing the keys allowed.
pub(super) fn access_control(role: Role, actors: &ActorIds) -> Value {
    // common name → (flow, message) → keys, all in a fixed order.
    let mut by_name: BTreeMap<String, BTreeMap<(&str, &str), Vec<String>>> = BTreeMap::new();
    for (name, flow, message, key) in allowed(role, actors) {
        let keys = by_name
            .entry(name)
            .or_default()
            .entry((flow, message))
            .or_default();
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let (mut rules, mut subjects, mut policies) = (Vec::new(), Vec::new(), Vec::new());
    for (s, (name, grants)) in by_name.into_iter().enumerate() {
        let subject = format!("s{s}");
        let mut ids = Vec::new();
        for (r, ((flow, message), keys)) in grants.into_iter().enumerate() {
            let id = format!("s{s}r{r}");
            rules.push(json!({
                "id": id,
                "messages": [message],
                "flows": [flow],
                "permission": "allow",
                "key_exprs": keys,
            }));
            ids.push(id);
        }
        subjects.push(json!({ "id": subject, "cert_common_names": [name] }));
        policies.push(json!({ "rules": ids, "subjects": [subject] }));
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

    type Allowed = Vec<(String, String, String, String)>;

    /// (remote common name, flow, message, key) of every message zenoh's table for `role`
    /// allows, read back from the JSON.
    fn from_json(role: Role, actors: &str) -> Allowed {
        let acl = access_control(role, &actors.parse().unwrap());
        let find = |list: &str, id: &Value| {
            acl[list]
                .as_array()
                .unwrap()
                .iter()
                .find(|x| &x["id"] == id)
                .unwrap()
                .clone()
        };
        let strings = |v: &Value| -> Vec<String> {
            v.as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().to_owned())
                .collect()
        };
        let mut out = Vec::new();
        for policy in acl["policies"].as_array().unwrap() {
            let subject = find("subjects", &policy["subjects"][0]);
            for rule_id in policy["rules"].as_array().unwrap() {
                let rule = find("rules", rule_id);
                for name in strings(&subject["cert_common_names"]) {
                    for m in strings(&rule["messages"]) {
                        for k in strings(&rule["key_exprs"]) {
                            let flow = rule["flows"][0].as_str().unwrap().to_owned();
                            out.push((name.clone(), flow, m.clone(), k));
                        }
                    }
                }
            }
        }
        out
    }

    fn has(list: &Allowed, cn: &str, flow: &str, m: &str, key: &str) -> bool {
        list.iter()
            .any(|(c, f, mm, k)| c == cn && f == flow && mm == m && k == key)
    }

    const W: &str = "llpm/*/weights";
    const ALL_ROLLOUTS: &str = "llpm/*/rollouts/*";

    fn rollouts(id: u32) -> String {
        format!("llpm/*/rollouts/{id}")
    }

    #[test]
    fn acl_learner_takes_each_actors_rollouts_only_from_its_certificate() {
        let a = from_json(Role::Learner, "0-15");
        for id in [0, 7, 15] {
            let cn = actor_cn(id);
            assert!(has(&a, &cn, "ingress", "put", &rollouts(id)));
            assert!(has(&a, &cn, "egress", "declare_subscriber", ALL_ROLLOUTS));
            assert!(has(&a, &cn, "egress", "put", W));
            assert!(has(&a, &cn, "ingress", "declare_subscriber", W));
            assert!(has(&a, &cn, "ingress", "query", W));
            assert!(has(&a, &cn, "egress", "reply", W));
            assert!(has(&a, &cn, "egress", "declare_queryable", W));
            // Not under another's id, nor under the wildcard.
            assert!(!has(&a, &cn, "ingress", "put", &rollouts(id + 1)));
            assert!(!has(&a, &cn, "ingress", "put", ALL_ROLLOUTS));
        }
        // A router's clients are bound by the router's own table.
        assert!(has(&a, ROUTER_CN, "ingress", "put", &rollouts(3)));
        assert!(has(&a, ROUTER_CN, "ingress", "query", W));
        // An id outside the set has no say at all, nor has anyone put weights into the
        // learner; cars, the operator and other learners have no say either.
        assert!(!a.iter().any(|(c, ..)| c == &actor_cn(16)));
        assert!(!a
            .iter()
            .any(|(_, f, m, k)| f == "ingress" && m == "put" && k == W));
        assert!(!a
            .iter()
            .any(|(c, ..)| c.starts_with(CAR_CN_PREFIX) || c == OPERATOR_CN || c == LEARNER_CN));
        // One subject per remote name: 16 actors and the router.
        let acl = access_control(Role::Learner, &"0-15".parse().unwrap());
        assert_eq!(acl["subjects"].as_array().unwrap().len(), 17);
    }

    #[test]
    fn acl_actor_puts_only_its_own_rollouts_and_takes_weights_only_from_the_learner() {
        let a = from_json(Role::Actor(7), "0-255");
        for cn in [LEARNER_CN, ROUTER_CN] {
            assert!(has(&a, cn, "ingress", "put", W));
            assert!(has(&a, cn, "ingress", "reply", W));
            assert!(has(&a, cn, "egress", "query", W));
            assert!(has(&a, cn, "egress", "put", &rollouts(7)));
            assert!(has(&a, cn, "ingress", "declare_subscriber", ALL_ROLLOUTS));
            assert!(!has(&a, cn, "egress", "put", &rollouts(8)));
        }
        assert!(!a.iter().any(|(c, ..)| c.starts_with(ACTOR_CN_PREFIX)));
        assert!(!a
            .iter()
            .any(|(_, f, m, k)| f == "ingress" && m == "put" && k.contains("rollouts")));
        assert_eq!(Role::Actor(7).common_name(), "llpm-actor-7");
    }

    #[test]
    fn acl_router_forwards_each_actors_rollouts_from_its_certificate_only() {
        let a = from_json(Role::Router, "0-3");
        assert!(has(&a, LEARNER_CN, "ingress", "put", W));
        assert!(has(&a, &actor_cn(2), "egress", "put", W));
        assert!(has(&a, &actor_cn(2), "ingress", "put", &rollouts(2)));
        assert!(!has(&a, &actor_cn(2), "ingress", "put", &rollouts(3)));
        assert!(has(&a, LEARNER_CN, "egress", "put", &rollouts(2)));
        // An actor cannot inject weights (nor a shutdown) through the router.
        assert!(!has(&a, &actor_cn(2), "ingress", "put", W));
        assert!(!has(&a, LEARNER_CN, "ingress", "put", &rollouts(2)));
        assert!(!a.iter().any(|(c, ..)| c == &actor_cn(4)));
    }

    #[test]
    fn acl_only_the_operator_drives_a_car() {
        let a = from_json(Role::Car(4), "0-255");
        let car = "llpm-car-4";
        assert!(has(&a, OPERATOR_CN, "ingress", "put", "llpm/car/4/policy"));
        assert!(has(&a, OPERATOR_CN, "ingress", "put", "llpm/car/4/control"));
        assert!(has(&a, OPERATOR_CN, "egress", "put", "llpm/car/4/status"));
        assert!(has(
            &a,
            OPERATOR_CN,
            "egress",
            "put",
            "llpm/car/4/telemetry"
        ));
        // The learner's certificate (a network-facing training host) has no say.
        assert!(!a.iter().any(|(c, ..)| c == LEARNER_CN));
        // Its bridge (the same certificate) sends sensors and takes commands.
        assert!(has(&a, car, "ingress", "put", "llpm/car/4/sensors"));
        assert!(has(&a, car, "egress", "put", "llpm/car/4/command"));
        // Nobody else may send sensors, and the operator cannot send commands.
        assert!(!has(
            &a,
            OPERATOR_CN,
            "ingress",
            "put",
            "llpm/car/4/sensors"
        ));
        assert!(!has(&a, car, "ingress", "put", "llpm/car/4/policy"));
        assert!(!a.iter().any(|(c, ..)| c.starts_with(ACTOR_CN_PREFIX)));
        let op = from_json(Role::CarOperator(4), "0-255");
        assert!(has(&op, car, "egress", "put", "llpm/car/4/policy"));
        assert!(has(&op, car, "ingress", "put", "llpm/car/4/status"));
        assert!(!has(&op, car, "egress", "put", "llpm/car/4/command"));
        assert!(!op
            .iter()
            .any(|(.., k)| k.contains("weights") || k.contains("car/5")));
        assert!(!a
            .iter()
            .any(|(_, _, _, k)| k.contains("car/") && !k.contains("car/4/")));
        assert_eq!(Role::Car(4).common_name(), "llpm-car-4");
        assert_eq!(Role::CarOperator(4).common_name(), "llpm-operator");
    }
}
