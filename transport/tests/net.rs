//! Zenoh layer over real sockets on loopback. Every test takes its own free ports and its own run
//! string, so tests running in parallel (threads or processes) never see each other.

mod util;

use std::net::TcpListener;
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

use llpm_transport::net::{NetError, NetSession, Role, Subscription, ZenohConfig};
use util::{config, endpoint, free_port, open, recv, run_id, wait_until, TIMEOUT};

const MIB: usize = 1 << 20;

/// `len` bytes of a pattern that depends on `seed` and on the position.
fn pattern(len: usize, seed: u32) -> Vec<u8> {
    let mut v: Vec<u8> = (0..len)
        .map(|i| (i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) as u8 ^ (i >> 16) as u8)
        .collect();
    if len >= 4 {
        v[..4].copy_from_slice(&seed.to_le_bytes());
    }
    v
}

/// What a rollout subscription received: the actor parsed from the key, and the bytes.
type Rollouts = Receiver<(Option<u32>, Vec<u8>)>;

/// A subscription to the run's rollouts and what it received.
fn rollout_inbox(learner: &NetSession) -> (Subscription, Rollouts) {
    let (tx, rx) = channel();
    let sub = learner
        .subscribe_rollouts(move |id, p| {
            let _ = tx.send((id, p.to_vec()));
        })
        .unwrap();
    (sub, rx)
}

/// A subscription to the run's weights and the messages it received.
fn weights_inbox(actor: &NetSession) -> (Subscription, Receiver<Vec<u8>>) {
    let (tx, rx) = channel();
    let sub = actor
        .subscribe_weights(move |p| {
            let _ = tx.send(p.to_vec());
        })
        .unwrap();
    (sub, rx)
}

/// First differing index, for readable failures on megabyte payloads.
fn assert_same(got: &[u8], want: &[u8], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    if let Some(i) = got.iter().zip(want).position(|(a, b)| a != b) {
        panic!("{what}: byte {i} differs: got {} want {}", got[i], want[i]);
    }
}

#[test]
fn net_peer_to_peer_weights_and_late_joiner() {
    let run = run_id("p2p");
    let port = free_port();
    let learner = open("peer", &[endpoint(port)], &[], &run);
    let actor = open("peer", &[], &[endpoint(port)], &run);
    wait_until("learner and actor connected", || {
        learner.connected_peers() >= 1 && actor.connected_peers() >= 1
    });
    assert_ne!(learner.zid(), actor.zid());
    assert_eq!(learner.weights_key(), format!("llpm/{run}/weights"));

    let weights = learner.weights_publisher().unwrap();
    assert_eq!(
        actor.fetch_weights(Duration::from_millis(200)).unwrap(),
        None,
        "no weights before the first put"
    );

    let (tx, rx) = channel();
    let _sub = actor
        .subscribe_weights(move |payload| {
            let mut buf = Vec::new();
            payload.copy_into(&mut buf);
            assert_eq!(buf.len(), payload.len());
            let _ = tx.send((buf, payload.slices().count()));
        })
        .unwrap();
    assert!(
        weights.wait_for_subscribers(TIMEOUT),
        "learner never saw the actor's weights subscriber"
    );

    let msg = pattern(MIB, 1);
    weights.put(&msg).unwrap();
    let (got, fragments) = recv(&rx, "1 MiB weights message");
    assert_same(&got, &msg, "weights via subscriber");
    eprintln!("1 MiB weights arrived in {fragments} slice(s)");

    // A second put replaces what the queryable answers.
    let msg2 = pattern(MIB, 2);
    weights.put(&msg2).unwrap();
    assert_same(&recv(&rx, "second weights message").0, &msg2, "second put");

    let late = open("peer", &[], &[endpoint(port)], &run);
    let fetched = late
        .fetch_weights(TIMEOUT)
        .unwrap()
        .expect("late joiner got no weights");
    assert_same(&fetched, &msg2, "weights via fetch_weights");
    assert_eq!(learner.connected_peers(), 2);
}

#[test]
fn net_remote_rollouts_all_arrive_in_order() {
    const N: u32 = 20;
    const LEN: usize = 1_400_000;
    let run = run_id("roll");
    let port = free_port();
    let learner = open("peer", &[endpoint(port)], &[], &run);
    let actor = open("peer", &[], &[endpoint(port)], &run);

    let (_sub, rx) = rollout_inbox(&learner);
    let publisher = actor.rollout_publisher(3).unwrap();
    assert_eq!(publisher.key(), format!("llpm/{run}/rollouts/3"));
    assert!(
        publisher.wait_for_subscribers(TIMEOUT),
        "actor never saw the learner's rollout subscriber"
    );

    let start = Instant::now();
    for i in 0..N {
        publisher.put(&pattern(LEN, i)).unwrap();
    }
    for i in 0..N {
        let (id, got) = recv(&rx, &format!("rollout message {i} of {N}"));
        assert_eq!(id, Some(3), "actor id parsed from the key");
        assert_same(&got, &pattern(LEN, i), &format!("rollout {i}"));
    }
    eprintln!("{N} x {LEN} B rollouts delivered in {:?}", start.elapsed());
    assert!(
        rx.recv_timeout(Duration::from_millis(200)).is_err(),
        "more messages than were sent"
    );
}

#[test]
fn net_through_a_router() {
    let run = run_id("rtr");
    let port = free_port();
    let router = open("router", &[endpoint(port)], &[], &run);
    let learner = open("client", &[], &[endpoint(port)], &run);
    let actor = open("client", &[], &[endpoint(port)], &run);
    assert_eq!(learner.connected_peers(), 1, "learner sees the router");
    assert_eq!(actor.connected_peers(), 1, "actor sees the router");

    // Weights: learner -> router -> actor.
    let weights = learner.weights_publisher().unwrap();
    let (_wsub, wrx) = weights_inbox(&actor);
    assert!(
        weights.wait_for_subscribers(TIMEOUT),
        "weights subscriber never matched through the router"
    );
    let msg = pattern(MIB, 7);
    weights.put(&msg).unwrap();
    assert_same(&recv(&wrx, "weights through the router"), &msg, "weights");
    let fetched = actor
        .fetch_weights(TIMEOUT)
        .unwrap()
        .expect("no weights through the router's query path");
    assert_same(&fetched, &msg, "fetched weights");

    // Rollouts: actor -> router -> learner.
    let (_rsub, rrx) = rollout_inbox(&learner);
    let rollouts = actor.rollout_publisher(9).unwrap();
    assert!(
        rollouts.wait_for_subscribers(TIMEOUT),
        "rollout subscriber never matched through the router"
    );
    for i in 0..5 {
        rollouts.put(&pattern(1_400_000, 100 + i)).unwrap();
    }
    for i in 0..5 {
        let (id, got) = recv(&rrx, &format!("rollout {i} through the router"));
        assert_eq!(id, Some(9));
        assert_same(&got, &pattern(1_400_000, 100 + i), "rollout via router");
    }
    drop(router);
}

#[test]
fn net_bad_endpoints_are_named() {
    let run = run_id("bad");
    for field in ["listen", "connect"] {
        let bad = vec!["tcp/not-an-endpoint".to_owned()];
        let c = if field == "listen" {
            config("peer", &bad, &[])
        } else {
            config("peer", &[], &bad)
        };
        let e = NetSession::open(&c, Role::Learner, &run).unwrap_err();
        assert!(matches!(e, NetError::Endpoint { .. }), "{e:?}");
        let text = e.to_string();
        assert!(
            text.contains("tcp/not-an-endpoint") && text.contains(field),
            "{text}"
        );
    }

    // A port already taken: zenoh's listen failure, naming the endpoint.
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let ep = endpoint(taken.local_addr().unwrap().port());
    let e = NetSession::open(
        &config("peer", std::slice::from_ref(&ep), &[]),
        Role::Learner,
        &run,
    )
    .unwrap_err();
    assert!(matches!(e, NetError::Listen { .. }), "{e:?}");
    assert!(
        e.to_string()
            .starts_with(&format!("zenoh: cannot listen on {ep}: ")),
        "{e}"
    );

    // A client with no router there: fails at open, naming the endpoint.
    let nobody = endpoint(free_port());
    let e = NetSession::open(
        &config("client", &[], std::slice::from_ref(&nobody)),
        Role::Learner,
        &run,
    )
    .unwrap_err();
    assert!(e.to_string().contains(&nobody), "{e}");

    let e = NetSession::open(&config("server", &[], &[]), Role::Learner, &run).unwrap_err();
    assert!(e.to_string().contains("transport.zenoh.mode"), "{e}");
    let e = NetSession::open(&ZenohConfig::default(), Role::Learner, "a/b").unwrap_err();
    assert!(matches!(e, NetError::KeyExpr { .. }), "{e:?}");
}

#[test]
fn net_runs_are_isolated() {
    let (run_a, run_b) = (run_id("runa"), run_id("runb"));
    let port = free_port();
    let learner_a = open("peer", &[endpoint(port)], &[], &run_a);
    let actor_a = open("peer", &[], &[endpoint(port)], &run_a);
    // Same zenoh sessions (same connection), other run.
    let learner_b = learner_a.for_run(&run_b).unwrap();
    let actor_b = actor_a.for_run(&run_b).unwrap();
    assert_eq!(learner_a.zid(), learner_b.zid());

    let weights_a = learner_a.weights_publisher().unwrap();
    let weights_b = learner_b.weights_publisher().unwrap();
    let (_sub_a, rx_a) = weights_inbox(&actor_a);
    let (_sub_b, rx_b) = weights_inbox(&actor_b);
    let (_rsub_a, rrx_a) = rollout_inbox(&learner_a);
    let (_rsub_b, rrx_b) = rollout_inbox(&learner_b);
    let rollouts_a = actor_a.rollout_publisher(1).unwrap();
    assert!(
        weights_a.wait_for_subscribers(TIMEOUT),
        "run a weights subscriber"
    );
    assert!(
        weights_b.wait_for_subscribers(TIMEOUT),
        "run b weights subscriber"
    );
    assert!(
        rollouts_a.wait_for_subscribers(TIMEOUT),
        "run a rollouts subscriber"
    );

    weights_a.put(b"weights of run a").unwrap();
    weights_b.put(b"weights of run b").unwrap();
    rollouts_a.put(b"rollout of run a").unwrap();
    assert_eq!(recv(&rx_a, "run a weights"), b"weights of run a");
    assert_eq!(recv(&rx_b, "run b weights"), b"weights of run b");
    assert_eq!(
        recv(&rrx_a, "run a rollout"),
        (Some(1), b"rollout of run a".to_vec())
    );
    assert_eq!(
        actor_b.fetch_weights(TIMEOUT).unwrap().as_deref(),
        Some(&b"weights of run b"[..])
    );
    assert_eq!(
        actor_a.fetch_weights(TIMEOUT).unwrap().as_deref(),
        Some(&b"weights of run a"[..])
    );
    // Both runs share one session each way, so one link carries everything in order: a marker
    // sent after the foreign messages arrives after them, had they been delivered.
    weights_a.put(b"end of run a").unwrap();
    weights_b.put(b"end of run b").unwrap();
    let rollouts_b = actor_b.rollout_publisher(1).unwrap();
    assert!(
        rollouts_b.wait_for_subscribers(TIMEOUT),
        "run b rollouts subscriber"
    );
    rollouts_b.put(b"end of run b rollouts").unwrap();
    assert_eq!(
        recv(&rx_a, "run a marker"),
        b"end of run a",
        "run a saw foreign weights"
    );
    assert_eq!(
        recv(&rx_b, "run b marker"),
        b"end of run b",
        "run b saw foreign weights"
    );
    assert_eq!(
        recv(&rrx_b, "run b rollout marker"),
        (Some(1), b"end of run b rollouts".to_vec()),
        "run b saw run a's rollout"
    );
}

#[test]
fn a_put_before_the_subscriber_matched_is_not_delivered_but_fetch_returns_it() {
    let run = run_id("early");
    let port = free_port();
    let learner = open("peer", &[endpoint(port)], &[], &run);
    let weights = learner.weights_publisher().unwrap();
    // Nobody connected yet: the put succeeds and goes nowhere...
    weights.put(b"early weights").unwrap();
    let actor = open("peer", &[], &[endpoint(port)], &run);
    wait_until("connection", || actor.connected_peers() >= 1);
    let (_sub, rx) = weights_inbox(&actor);
    assert!(weights.wait_for_subscribers(TIMEOUT), "weights subscriber");
    // ...but the learner's latest weights answer a fetch (a late joiner starts from them).
    assert_eq!(
        actor.fetch_weights(TIMEOUT).unwrap().as_deref(),
        Some(&b"early weights"[..])
    );
    // Messages on one link arrive in order: the first one delivered is the first one put after
    // the match, so the early one was not queued for the late subscriber.
    weights.put(b"after the match").unwrap();
    assert_eq!(recv(&rx, "weights after the match"), b"after the match");
}

#[test]
fn an_actor_started_first_connects_and_reconnects_after_a_learner_restart() {
    let run = run_id("restart");
    let port = free_port();
    // Peers retry connecting in the background: opening with nobody listening succeeds.
    let actor = open("peer", &[], &[endpoint(port)], &run);
    assert_eq!(actor.connected_peers(), 0);
    let (_sub, rx) = weights_inbox(&actor);
    for life in 0..2u8 {
        let learner = open("peer", &[endpoint(port)], &[], &run);
        wait_until("the actor to connect", || actor.connected_peers() >= 1);
        let weights = learner.weights_publisher().unwrap();
        assert!(
            weights.wait_for_subscribers(TIMEOUT),
            "life {life}: subscriber"
        );
        let message = [b'w', life];
        weights.put(&message).unwrap();
        assert_eq!(recv(&rx, "weights of this learner"), message);
        drop(weights);
        drop(learner);
        wait_until("the learner to be gone", || actor.connected_peers() == 0);
    }
}

#[test]
fn net_close_and_drop() {
    let run = run_id("close");
    let port = free_port();
    let learner = open("peer", &[endpoint(port)], &[], &run);
    let actor = open("peer", &[], &[endpoint(port)], &run);
    wait_until("connection", || actor.connected_peers() == 1);

    // Handles keep the zenoh session open after the NetSession is dropped...
    let weights = learner.weights_publisher().unwrap();
    drop(learner);
    weights.put(b"still open").unwrap();
    assert_eq!(
        actor.fetch_weights(TIMEOUT).unwrap().as_deref(),
        Some(&b"still open"[..])
    );
    // ...and dropping the last one closes it: the actor sees the peer go away.
    drop(weights);
    wait_until("actor to see the learner leave", || {
        actor.connected_peers() == 0
    });

    // An explicit close stops the handles made from the session.
    let publisher = actor.rollout_publisher(0).unwrap();
    actor.close().unwrap();
    let e = publisher.put(b"after close").unwrap_err();
    assert!(matches!(e, NetError::Put { .. }), "{e:?}");
    assert!(
        e.to_string().contains(&format!("llpm/{run}/rollouts/0")),
        "{e}"
    );
}

/// Timings on loopback: connection setup, a put before the peer is there, 1 MiB put -> receive.
/// `cargo test --release -p llpm-transport --test net -- --ignored --nocapture`
#[test]
#[ignore]
fn net_measure_loopback() {
    let run = run_id("meas");
    let port = free_port();
    let t = Instant::now();
    let learner = open("peer", &[endpoint(port)], &[], &run);
    let weights = learner.weights_publisher().unwrap();
    eprintln!("learner open + publisher: {:?}", t.elapsed());

    // Nobody connected yet: the put succeeds and the message goes nowhere.
    let early = pattern(MIB, 99);
    let t = Instant::now();
    weights.put(&early).unwrap();
    eprintln!("put with no peer: Ok in {:?}", t.elapsed());

    let t = Instant::now();
    let actor = open("peer", &[], &[endpoint(port)], &run);
    let opened = t.elapsed();
    wait_until("connection", || actor.connected_peers() >= 1);
    let connected = t.elapsed();
    let (tx, rx) = channel();
    let buf = std::sync::Mutex::new(Vec::with_capacity(MIB));
    let _sub = actor
        .subscribe_weights(move |p| {
            let mut buf = buf.lock().unwrap();
            p.copy_into(&mut buf);
            let _ = tx.send((Instant::now(), buf.len(), p.slices().count()));
        })
        .unwrap();
    assert!(weights.wait_for_subscribers(TIMEOUT));
    eprintln!(
        "actor open: {opened:?}, connected after {connected:?}, subscriber matched after {:?}",
        t.elapsed()
    );
    // The early put was not queued for the late subscriber.
    let early_seen = rx.recv_timeout(Duration::from_millis(300)).is_ok();
    eprintln!("early put delivered to the late subscriber: {early_seen}");
    eprintln!(
        "...but fetch_weights returns it: {}",
        actor.fetch_weights(TIMEOUT).unwrap().as_deref() == Some(&early[..])
    );

    let msg = pattern(MIB, 5);
    let mut times = Vec::new();
    let mut fragments = 0;
    for _ in 0..50 {
        let t = Instant::now();
        weights.put(&msg).unwrap();
        let put_returned = t.elapsed();
        let (arrived, len, slices) = recv(&rx, "measured weights");
        assert_eq!(len, MIB);
        fragments = slices;
        times.push((arrived - t, put_returned));
    }
    times.sort();
    let lat: Vec<Duration> = times.iter().map(|x| x.0).collect();
    eprintln!(
        "1 MiB put -> received+copied ({fragments} slices), 50 runs: min {:?} median {:?} p90 {:?} max {:?}; put() itself returns in ~{:?}",
        lat[0],
        lat[25],
        lat[45],
        lat[49],
        times[25].1
    );
    let t = Instant::now();
    let fetched = actor.fetch_weights(TIMEOUT).unwrap().unwrap();
    assert_eq!(fetched.len(), MIB);
    eprintln!("fetch_weights of 1 MiB: {:?}", t.elapsed());

    // An actor started before its learner: peers retry connecting in the background.
    let port2 = free_port();
    let t = Instant::now();
    let early_actor = open("peer", &[], &[endpoint(port2)], &run);
    eprintln!(
        "peer open with nobody listening: Ok after {:?}",
        t.elapsed()
    );
    std::thread::sleep(Duration::from_millis(500));
    let t = Instant::now();
    let late_learner = open("peer", &[endpoint(port2)], &[], &run);
    wait_until("background reconnect", || {
        early_actor.connected_peers() >= 1
    });
    eprintln!(
        "learner up -> early actor connected after {:?}",
        t.elapsed()
    );
    drop(late_learner);
    wait_until("learner gone", || early_actor.connected_peers() == 0);
    let t = Instant::now();
    let _restarted = open("peer", &[endpoint(port2)], &[], &run);
    wait_until("reconnect after a learner restart", || {
        early_actor.connected_peers() >= 1
    });
    eprintln!(
        "learner restarted -> actor reconnected after {:?}",
        t.elapsed()
    );

    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let ep = endpoint(taken.local_addr().unwrap().port());
    let e = NetSession::open(
        &config("peer", std::slice::from_ref(&ep), &[]),
        Role::Learner,
        &run,
    )
    .unwrap_err();
    eprintln!("listen on a taken port: {e}");
    let t = Instant::now();
    let e = NetSession::open(
        &config("client", &[], &[endpoint(free_port())]),
        Role::Learner,
        &run,
    )
    .unwrap_err();
    eprintln!("client, no router ({:?}): {e}", t.elapsed());
}
