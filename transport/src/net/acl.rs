//! Who may say what on an authenticated session: the [`Role`] of a session, the certificate
//! common names of the roles, and zenoh's `access_control` table derived from them.
//!
//! Every kind of traffic is a [`Channel`]: producers put on a key, consumers subscribe to it
//! (and, for the weights, query it and the producer's queryable replies). A session allows,
//! towards each remote common name, exactly the messages its side of each channel needs, in
//! the direction they travel; everything else is denied (`default_permission: "deny"`). A
//! router forwards: it takes the producer's messages from producers and the consumer's from
//! consumers, and passes each on to the other side. Key patterns use `*` for the run
//! (`llpm/*/weights`) so that a router needs no run id.

use std::fmt;

use serde_json::{json, Value};

use super::session::{KEY_ROOT, ROLLOUTS_CHUNK, WEIGHTS_CHUNK};

/// Common name of the learner's certificate.
pub const LEARNER_CN: &str = "llpm-learner";
/// Common name of the actors' certificate (all remote actors share it).
pub const ACTOR_CN: &str = "llpm-actor";
/// Common name of the router's certificate.
pub const ROUTER_CN: &str = "llpm-router";
/// Prefix of a car's common name: `llpm-car-<ID>`.
pub const CAR_CN_PREFIX: &str = "llpm-car-";

/// The role of an llpm process on the network: what its session may send and receive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// `llpm train`: publishes weights (and answers weights queries), takes rollouts.
    Learner,
    /// `llpm actor --zenoh`: takes weights, publishes rollouts.
    Actor,
    /// `llpm router`: forwards between learners and actors.
    Router,
    /// Robot car `ID` (`llpm car`): takes `llpm/car/<ID>/{policy,control,sensors}`,
    /// publishes `llpm/car/<ID>/{status,telemetry,command}`. A vehicle bridge on the car holds
    /// the same certificate, for the sensors and commands.
    Car(u32),
    /// Whoever drives car `ID`'s policy and safety from outside (`llpm push`, `llpm train
    /// --push-to`, an e-stop button): the learner's certificate, only car `ID`'s keys.
    CarOperator(u32),
}

impl Role {
    /// The common name a certificate of this role carries (`llpm-learner`, `llpm-car-3`, ...).
    pub fn common_name(self) -> String {
        match self {
            Role::Learner => LEARNER_CN.to_owned(),
            Role::Actor => ACTOR_CN.to_owned(),
            Role::Router => ROUTER_CN.to_owned(),
            Role::Car(id) => format!("{CAR_CN_PREFIX}{id}"),
            Role::CarOperator(_) => LEARNER_CN.to_owned(),
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Learner => f.write_str("learner"),
            Role::Actor => f.write_str("actor"),
            Role::Router => f.write_str("router"),
            Role::Car(id) => write!(f, "car {id}"),
            Role::CarOperator(id) => write!(f, "operator of car {id}"),
        }
    }
}

/// One kind of traffic: `producers` put on `key`, `consumers` subscribe to it; when `queried`,
/// consumers also query the key and the producers' queryable replies.
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    key: String,
    producers: Vec<String>,
    consumers: Vec<String>,
    queried: bool,
}

/// The channels a session of `role` takes part in. Car channels name the car, so only the car
/// and its operator know them: learners, actors and routers do not carry car traffic.
fn channels(role: Role) -> Vec<Channel> {
    let car = match role {
        Role::Car(id) | Role::CarOperator(id) => id,
        Role::Learner | Role::Actor | Role::Router => {
            return vec![
                Channel {
                    key: format!("{KEY_ROOT}/*/{WEIGHTS_CHUNK}"),
                    producers: vec![LEARNER_CN.to_owned()],
                    consumers: vec![ACTOR_CN.to_owned()],
                    queried: true,
                },
                Channel {
                    key: format!("{KEY_ROOT}/*/{ROLLOUTS_CHUNK}/*"),
                    producers: vec![ACTOR_CN.to_owned()],
                    consumers: vec![LEARNER_CN.to_owned()],
                    queried: false,
                },
            ]
        }
    };
    let car_cn = Role::Car(car).common_name();
    let channel = |name: &str, producer: &str, consumer: &str| Channel {
        key: format!("{KEY_ROOT}/car/{car}/{name}"),
        producers: vec![producer.to_owned()],
        consumers: vec![consumer.to_owned()],
        queried: false,
    };
    vec![
        channel("policy", LEARNER_CN, &car_cn),
        channel("control", LEARNER_CN, &car_cn),
        channel("status", &car_cn, LEARNER_CN),
        channel("telemetry", &car_cn, LEARNER_CN),
        // Between the car runtime and its vehicle bridge, both holding the car's certificate.
        channel("sensors", &car_cn, &car_cn),
        channel("command", &car_cn, &car_cn),
    ]
}

/// What one side of a channel sends (`egress`) and receives (`ingress`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Producer,
    Consumer,
}

impl Side {
    /// (egress, ingress) zenoh ACL message names of this side.
    fn messages(self, queried: bool) -> (Vec<&'static str>, Vec<&'static str>) {
        let (mut egress, mut ingress) = match self {
            Side::Producer => (vec!["put"], vec!["declare_subscriber"]),
            Side::Consumer => (vec!["declare_subscriber"], vec!["put"]),
        };
        if queried {
            match self {
                Side::Producer => {
                    egress.extend(["declare_queryable", "reply"]);
                    ingress.push("query");
                }
                Side::Consumer => {
                    egress.push("query");
                    ingress.extend(["declare_queryable", "reply"]);
                }
            }
        }
        (egress, ingress)
    }
}

/// One permission: towards `remote` common names, `side`'s messages on `key`.
#[derive(Debug, Clone, PartialEq)]
struct Grant {
    remote: Vec<String>,
    side: Side,
    key: String,
    queried: bool,
}

/// The grants of a session of `role`: its own side of each channel towards the other side (or
/// a router in between); a router plays both sides, each towards the other side's roles.
fn grants(role: Role) -> Vec<Grant> {
    let me = role.common_name();
    let with_router = |names: &[String]| {
        let mut names = names.to_vec();
        names.push(ROUTER_CN.to_owned());
        names
    };
    let mut out = Vec::new();
    for ch in channels(role) {
        let mut grant = |remote: Vec<String>, side| {
            out.push(Grant {
                remote,
                side,
                key: ch.key.clone(),
                queried: ch.queried,
            })
        };
        let router = role == Role::Router;
        if router || ch.producers.contains(&me) {
            grant(with_router(&ch.consumers), Side::Producer);
        }
        if router || ch.consumers.contains(&me) {
            grant(with_router(&ch.producers), Side::Consumer);
        }
    }
    out
}

/// zenoh's `access_control` table for a session of `role`: deny by default, allow the grants.
pub(super) fn access_control(role: Role) -> Value {
    let (mut rules, mut subjects, mut policies) = (Vec::new(), Vec::new(), Vec::new());
    for (i, g) in grants(role).iter().enumerate() {
        let (egress, ingress) = g.side.messages(g.queried);
        let subject = format!("s{i}");
        let mut ids = Vec::new();
        for (flow, messages) in [("egress", egress), ("ingress", ingress)] {
            let id = format!("r{i}-{flow}");
            rules.push(json!({
                "id": id,
                "messages": messages,
                "flows": [flow],
                "permission": "allow",
                "key_exprs": [g.key],
            }));
            ids.push(id);
        }
        subjects.push(json!({ "id": subject, "cert_common_names": g.remote }));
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

    /// (remote common names, flow, message, key) of every allowed message of `role`.
    fn allowed(role: Role) -> Vec<(String, String, String, String)> {
        let acl = access_control(role);
        let mut out = Vec::new();
        for policy in acl["policies"].as_array().unwrap() {
            let subject = &policy["subjects"][0];
            let names = acl["subjects"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| &s["id"] == subject)
                .unwrap()["cert_common_names"]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap().to_owned())
                .collect::<Vec<_>>();
            for rule_id in policy["rules"].as_array().unwrap() {
                let rule = acl["rules"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|r| &r["id"] == rule_id)
                    .unwrap();
                for m in rule["messages"].as_array().unwrap() {
                    for name in &names {
                        out.push((
                            name.clone(),
                            rule["flows"][0].as_str().unwrap().to_owned(),
                            m.as_str().unwrap().to_owned(),
                            rule["key_exprs"][0].as_str().unwrap().to_owned(),
                        ));
                    }
                }
            }
        }
        out
    }

    fn has(
        list: &[(String, String, String, String)],
        cn: &str,
        flow: &str,
        m: &str,
        key: &str,
    ) -> bool {
        list.iter()
            .any(|(c, f, mm, k)| c == cn && f == flow && mm == m && k == key)
    }

    #[test]
    fn acl_learner_takes_rollouts_from_actors_and_serves_them_weights() {
        let a = allowed(Role::Learner);
        let (w, r) = ("llpm/*/weights", "llpm/*/rollouts/*");
        for cn in [ACTOR_CN, ROUTER_CN] {
            assert!(has(&a, cn, "ingress", "put", r));
            assert!(has(&a, cn, "egress", "declare_subscriber", r));
            assert!(has(&a, cn, "egress", "put", w));
            assert!(has(&a, cn, "ingress", "declare_subscriber", w));
            assert!(has(&a, cn, "ingress", "query", w));
            assert!(has(&a, cn, "egress", "reply", w));
            assert!(has(&a, cn, "egress", "declare_queryable", w));
        }
        // Nobody may put weights into the learner, and cars have no say at all.
        assert!(!a
            .iter()
            .any(|(_, f, m, k)| f == "ingress" && m == "put" && k == w));
        assert!(!a.iter().any(|(c, ..)| c.starts_with(CAR_CN_PREFIX)));
        assert!(!a.iter().any(|(c, ..)| c == LEARNER_CN));
    }

    #[test]
    fn acl_actor_takes_weights_only_from_the_learner_or_a_router() {
        let a = allowed(Role::Actor);
        let (w, r) = ("llpm/*/weights", "llpm/*/rollouts/*");
        for cn in [LEARNER_CN, ROUTER_CN] {
            assert!(has(&a, cn, "ingress", "put", w));
            assert!(has(&a, cn, "ingress", "reply", w));
            assert!(has(&a, cn, "egress", "query", w));
            assert!(has(&a, cn, "egress", "put", r));
        }
        assert!(!has(&a, ACTOR_CN, "ingress", "put", w));
        assert!(!a
            .iter()
            .any(|(_, f, m, k)| f == "ingress" && m == "put" && k == r));
    }

    #[test]
    fn acl_router_forwards_each_channel_one_way() {
        let a = allowed(Role::Router);
        let (w, r) = ("llpm/*/weights", "llpm/*/rollouts/*");
        assert!(has(&a, LEARNER_CN, "ingress", "put", w));
        assert!(has(&a, ACTOR_CN, "egress", "put", w));
        assert!(has(&a, ACTOR_CN, "ingress", "put", r));
        assert!(has(&a, LEARNER_CN, "egress", "put", r));
        // An actor cannot inject weights (nor a shutdown) through the router.
        assert!(!has(&a, ACTOR_CN, "ingress", "put", w));
        assert!(!has(&a, LEARNER_CN, "ingress", "put", r));
    }

    #[test]
    fn acl_car_sees_only_its_own_keys() {
        let a = allowed(Role::Car(4));
        let car = "llpm-car-4";
        assert!(has(&a, LEARNER_CN, "ingress", "put", "llpm/car/4/policy"));
        assert!(has(&a, LEARNER_CN, "ingress", "put", "llpm/car/4/control"));
        assert!(has(&a, LEARNER_CN, "egress", "put", "llpm/car/4/status"));
        assert!(has(&a, LEARNER_CN, "egress", "put", "llpm/car/4/telemetry"));
        // Its bridge (the same certificate) sends sensors and takes commands.
        assert!(has(&a, car, "ingress", "put", "llpm/car/4/sensors"));
        assert!(has(&a, car, "egress", "put", "llpm/car/4/command"));
        // Nobody else may send sensors, and the operator cannot send commands.
        assert!(!has(&a, LEARNER_CN, "ingress", "put", "llpm/car/4/sensors"));
        assert!(!has(&a, car, "ingress", "put", "llpm/car/4/policy"));
        assert!(!a.iter().any(|(c, ..)| c == ACTOR_CN));
        let op = allowed(Role::CarOperator(4));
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
    }
}
