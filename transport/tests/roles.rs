//! The roles over every medium through one exchange written once: the learner publishes
//! weights, an actor that joins late gets them (and the next version), then sends batches the
//! learner receives whole and in order. iceoryx2 and Zenoh (on loopback) use their own run key.

mod util;

use std::time::{Duration, Instant};

use llpm_transport::inproc::{rollout_channel, InProcWeightsSink};
use llpm_transport::net::{InboxCapacity, NetRolloutSource, NetRolloutWriter, NetWeightsSource};
use llpm_transport::roles::{
    HeldBatch, Incoming, RolloutSource, RolloutWriter, WeightsSink, WeightsSource,
};
use llpm_transport::shm::{
    RolloutReceiver, RolloutSender, ServiceSizes, ShmNode, WeightsReceiver, WeightsSender,
};
use llpm_transport::{
    RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout, WeightsHeader,
    WeightsKind, WeightsMsg, WireError,
};
use util::{learner_and_actor, run_id, TIMEOUT};

const RUN_ID: u64 = 0x5eed;
const LAYOUT: RolloutLayout = RolloutLayout {
    steps: 4,
    envs: 3,
    obs_dim: 2,
    act_dim: 1,
};
const EXPECT: RolloutExpect = RolloutExpect {
    run_id: RUN_ID,
    obs_dim: 2,
    act_dim: 1,
    steps: 4,
    envs: 3,
    discrete_actions: None,
    max_episode_steps: 1000,
};
const BATCHES: u64 = 3;
/// Each role's own wait, as the actor and learner loops use it.
const POLL: Duration = Duration::from_millis(50);

/// The three parts of weights version `version`.
fn parts(version: u64) -> [Vec<u8>; 3] {
    [
        format!("version = {version}\n").into_bytes(),
        vec![version as u8; 100],
        vec![7; 10],
    ]
}

fn publish(sink: &mut impl WeightsSink, version: u64) {
    let parts = parts(version);
    let parts = [&parts[0][..], &parts[1], &parts[2]];
    let header = WeightsHeader::new(RUN_ID, version, 0, WeightsKind::Weights, parts);
    sink.publish(&header, parts).expect("publish weights");
}

/// Waits as an actor does (the learner keeps connecting late subscribers meanwhile) until
/// weights `version` arrive; every message must be valid and none newer.
fn await_weights(sink: &impl WeightsSink, source: &mut impl WeightsSource, version: u64) {
    let start = Instant::now();
    loop {
        assert!(
            start.elapsed() < TIMEOUT,
            "no weights version {version} within {TIMEOUT:?}"
        );
        sink.update_connections();
        source.wait(POLL).expect("wait for weights");
        let mut got = false;
        source
            .drain(&mut |msg| {
                let (header, body) = msg.expect("a decodable weights message");
                let msg = WeightsMsg::parse(header, body, Some(RUN_ID)).expect("valid weights");
                assert!(msg.header.version <= version, "{:?}", msg.header);
                assert_eq!(msg.policy, &parts(msg.header.version)[1][..]);
                got |= msg.header.version == version;
            })
            .expect("drain weights");
        if got {
            return;
        }
    }
}

/// Observation `i` of batch `seq`.
fn obs(seq: u64, i: usize) -> f32 {
    (seq * 1000) as f32 + i as f32
}

/// Sends batch `seq`: observations [`obs`], everything else 0.
fn send(writer: &mut impl RolloutWriter, seq: u64) {
    writer
        .send_with(|body| {
            body.fill(0.0);
            let arrays = RolloutBatchMut::new(body, &LAYOUT);
            for (i, v) in arrays.obs.iter_mut().enumerate() {
                *v = obs(seq, i);
            }
            let mut header = RolloutHeader::new(RUN_ID, 3, 1, LAYOUT);
            header.batch_seq = seq;
            Ok::<_, std::convert::Infallible>(header)
        })
        .expect("send a batch");
}

/// Receives `n` messages as the learner does.
fn receive(source: &mut impl RolloutSource, n: usize) -> Vec<Incoming> {
    let start = Instant::now();
    let mut got = Vec::new();
    while got.len() < n {
        assert!(
            start.elapsed() < TIMEOUT,
            "{} of {n} messages within {TIMEOUT:?}",
            got.len()
        );
        match source.try_next().expect("try_next") {
            Some(incoming) => got.push(incoming),
            None => source.wait(POLL).expect("wait for batches"),
        }
    }
    got
}

/// The exchange, over any medium: weights to a late actor, then batches back.
fn exchange<K: WeightsSink, S: RolloutSource, WS: WeightsSource, W: RolloutWriter>(
    sink: &mut K,
    rollouts: &mut S,
    join: impl FnOnce(&K) -> WS,
    writer: impl FnOnce() -> W,
    remote: bool,
) {
    publish(sink, 1);
    let mut weights = join(sink);
    await_weights(sink, &mut weights, 1);
    publish(sink, 2);
    await_weights(sink, &mut weights, 2);

    let mut writer = writer();
    for seq in 0..BATCHES {
        send(&mut writer, seq);
    }
    let held: Vec<HeldBatch> = receive(rollouts, BATCHES as usize)
        .into_iter()
        .map(|incoming| match incoming {
            Incoming::Batch(batch) => batch,
            // Zenoh's batches name their sender's key.
            Incoming::Keyed { key_actor, held } => {
                assert_eq!(
                    key_actor,
                    Some(held.header().actor_id),
                    "the key's actor id"
                );
                held
            }
            Incoming::Undecodable(err) => panic!("an undecodable batch: {err}"),
        })
        .collect();
    assert_eq!(rollouts.remote(), remote);
    for (seq, batch) in (0..BATCHES).zip(&held) {
        assert_eq!(batch.header().batch_seq, seq, "batches in order");
        let parsed = RolloutBatch::parse(batch.header(), batch.body(), &EXPECT).expect("valid");
        let want: Vec<f32> = (0..parsed.obs().len()).map(|i| obs(seq, i)).collect();
        assert_eq!(parsed.obs(), &want[..]);
    }
}

#[test]
fn roles_in_process() {
    let mut sink = InProcWeightsSink::new();
    let (writer, mut rollouts) = rollout_channel(LAYOUT);
    exchange(
        &mut sink,
        &mut rollouts,
        |sink| sink.source(),
        || writer,
        false,
    );
}

#[test]
fn roles_over_iceoryx2() {
    let run = run_id("roles");
    let learner = ShmNode::create(&format!("llpm-test-learner-{run}")).expect("learner node");
    let actor = ShmNode::create(&format!("llpm-test-actor-{run}")).expect("actor node");
    let sizes = ServiceSizes::for_actors(1);
    let mut rollouts = RolloutReceiver::create(&learner, &run, sizes).expect("rollout services");
    let mut sink = WeightsSender::create(&learner, &run, sizes, 1024).expect("weights services");
    exchange(
        &mut sink,
        &mut rollouts,
        |_| WeightsReceiver::open(&actor, &run, TIMEOUT).expect("join the weights"),
        || RolloutSender::open(&actor, &run, LAYOUT).expect("open the rollouts"),
        false,
    );
}

#[test]
fn roles_over_zenoh() {
    let run = run_id("roles");
    let (learner, actor) = learner_and_actor(&run);
    let mut rollouts = NetRolloutSource::open(&learner, InboxCapacity::Unbounded).expect("sub");
    let mut sink = learner.weights_publisher().expect("weights publisher");
    exchange(
        &mut sink,
        &mut rollouts,
        |_| NetWeightsSource::open(&actor, InboxCapacity::Unbounded).expect("join the weights"),
        || NetRolloutWriter::open(&actor, 3, LAYOUT, TIMEOUT).expect("the learner subscribed"),
        true,
    );

    // A message too short for a header is handed over as undecodable, not dropped.
    let raw = actor.rollout_publisher(4).expect("raw publisher");
    assert!(raw.wait_for_subscribers(TIMEOUT));
    raw.put(b"short").expect("put");
    match receive(&mut rollouts, 1).pop() {
        Some(Incoming::Undecodable(WireError::Size { got: 5, .. })) => {}
        other => panic!("expected a size error, got {other:?}"),
    }
}

#[test]
fn a_zenoh_rollout_writer_needs_the_learner() {
    let run = run_id("nolearner");
    let (_learner, actor) = learner_and_actor(&run);
    let err = NetRolloutWriter::open(&actor, 1, LAYOUT, Duration::from_millis(300)).unwrap_err();
    assert!(
        err.to_string()
            .contains(&format!("no subscriber on llpm/{run}/rollouts/1")),
        "{err}"
    );
}

#[test]
fn a_zenoh_flood_is_held_to_the_bound_and_the_newest_weights_survive() {
    let run = run_id("flood");
    let (learner, actor) = learner_and_actor(&run);
    let capacity = InboxCapacity::Bounded {
        messages: 8,
        message_bytes: 1000,
    };
    let rollouts = NetRolloutSource::open(&learner, capacity).expect("sub");
    let raw = actor.rollout_publisher(9).expect("raw publisher");
    assert!(raw.wait_for_subscribers(TIMEOUT));
    // 100 small messages and 10 too long for the bound, while nobody reads.
    for i in 0..110usize {
        let len = if i % 11 == 10 { 5000 } else { 500 };
        raw.put(&vec![i as u8; len]).expect("put");
    }
    let mut rollouts = rollouts;
    let start = Instant::now();
    while rollouts.dropped() < 102 {
        assert!(
            start.elapsed() < TIMEOUT,
            "only {} of the 110 messages counted as dropped within {TIMEOUT:?}",
            rollouts.dropped()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // The first 8 small ones stayed (rollouts drop the newest); nothing else is queued.
    let kept = receive(&mut rollouts, 8);
    assert_eq!(kept.len(), 8);
    assert_eq!(rollouts.dropped(), 102);
    assert!(matches!(rollouts.try_next(), Ok(None)));

    // Weights drop the oldest: of 20 versions sent unread, the last 4 are kept.
    let mut weights = NetWeightsSource::open(
        &actor,
        InboxCapacity::Bounded {
            messages: 4,
            message_bytes: 1 << 20,
        },
    )
    .expect("join the weights");
    let mut sink = learner.weights_publisher().expect("weights publisher");
    // Ordered by zenoh's matching status, not by a pause: the actor's subscriber is known.
    assert!(
        sink.wait_for_subscribers(TIMEOUT),
        "the actor's weights subscriber was not matched within {TIMEOUT:?}"
    );
    for version in 1..=20 {
        publish(&mut sink, version);
    }
    let start = Instant::now();
    while weights.dropped() < 16 {
        assert!(
            start.elapsed() < TIMEOUT,
            "only {} of 16 old versions dropped within {TIMEOUT:?}",
            weights.dropped()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut versions = Vec::new();
    weights
        .drain(&mut |m| versions.push(m.expect("valid").0.version))
        .expect("drain");
    assert_eq!(versions, [17, 18, 19, 20]);
}

#[test]
fn zenoh_itself_drops_a_message_longer_than_the_sessions_bound() {
    let run = run_id("maxmsg");
    let port = util::free_port();
    let mut bounded = util::config("peer", &[util::endpoint(port)], &[]);
    bounded.max_message_bytes = Some(100_000);
    let learner =
        llpm_transport::net::NetSession::open(&bounded, llpm_transport::net::Role::Learner, &run)
            .expect("learner session");
    let actor = util::open("peer", &[], &[util::endpoint(port)], &run);
    let mut rollouts = NetRolloutSource::open(&learner, InboxCapacity::Unbounded).expect("sub");
    let raw = actor.rollout_publisher(2).expect("raw publisher");
    assert!(raw.wait_for_subscribers(TIMEOUT));
    // 1 MB, reassembled from fragments only up to the bound; then one of exactly the bound
    // (zenoh's framing comes on top of it).
    raw.put(&vec![1u8; 1_000_000]).expect("put");
    raw.put(&vec![2u8; 100_000]).expect("put");
    match receive(&mut rollouts, 1).pop() {
        // The 100 kB of 2s: not a rollout, but it arrived, and the 1 MB of 1s did not.
        Some(Incoming::Undecodable(WireError::Magic {
            got: 0x0202_0202, ..
        })) => {}
        other => panic!("expected the 100 kB message first, got {other:?}"),
    }
    std::thread::sleep(Duration::from_millis(200));
    assert!(
        matches!(rollouts.try_next(), Ok(None)),
        "the long message never arrived"
    );
}
