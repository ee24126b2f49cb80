//! The iceoryx2 services of one run, in one process (the roles' exchange over them is in
//! roles.rs): what an actor without its learner, a second learner, and a full learner buffer
//! do, and that a batch is read where the actor wrote it.

mod util;

use std::time::{Duration, Instant};

use llpm_transport::shm::{RolloutReceiver, RolloutSender, ServiceSizes, ShmNode};
use llpm_transport::{RolloutHeader, RolloutLayout};
use util::{run_id, TIMEOUT};

const LAYOUT: RolloutLayout = RolloutLayout {
    steps: 2,
    envs: 2,
    obs_dim: 3,
    act_dim: 1,
};

fn node(role: &str, run: &str) -> ShmNode {
    ShmNode::create(&format!("llpm-test-{role}-{run}")).expect("node")
}

/// Sends a batch whose body is `seq` + its index.
fn send(sender: &RolloutSender, seq: u64) {
    sender
        .send_with(|body| {
            for (i, v) in body.iter_mut().enumerate() {
                *v = seq as f32 + i as f32;
            }
            let mut header = RolloutHeader::new(7, 3, 1, LAYOUT);
            header.batch_seq = seq;
            Ok::<_, std::convert::Infallible>(header)
        })
        .expect("send");
}

#[test]
fn an_actor_without_its_learner_and_a_second_learner_are_refused_naming_the_service() {
    let run = run_id("shmopen");
    let actor = node("actor", &run);
    let err = RolloutSender::open(&actor, &run, LAYOUT)
        .err()
        .expect("no learner yet");
    assert!(
        err.to_string().contains(&format!("llpm/{run}/rollouts")),
        "{err}"
    );
    let learner = node("learner", &run);
    let sizes = ServiceSizes::for_actors(1);
    let _first = RolloutReceiver::create(&learner, &run, sizes).expect("first learner");
    let err = RolloutReceiver::create(&node("learner2", &run), &run, sizes)
        .err()
        .expect("a second learner of the same run");
    assert!(
        err.to_string().contains(&format!("llpm/{run}/rollouts")),
        "{err}"
    );
    RolloutSender::open(&actor, &run, LAYOUT).expect("now the actor opens");
}

#[test]
fn a_batch_is_read_where_it_was_written_and_the_learner_wakes_on_it() {
    let run = run_id("shmsend");
    let (learner, actor) = (node("learner", &run), node("actor", &run));
    let receiver = RolloutReceiver::create(&learner, &run, ServiceSizes::for_actors(1)).unwrap();
    let sender = RolloutSender::open(&actor, &run, LAYOUT).unwrap();
    assert!(receiver.receive().unwrap().is_none());
    let (done_tx, done) = std::sync::mpsc::channel::<()>();
    let waiter = std::thread::spawn({
        let run = run.clone();
        move || {
            // Another node, so the wait below is woken by this send alone.
            let actor = node("actor2", &run);
            let sender = RolloutSender::open(&actor, &run, LAYOUT).unwrap();
            std::thread::sleep(Duration::from_millis(50));
            send(&sender, 40);
            // Samples live in the publisher's memory: it stays until the learner has read.
            done.recv_timeout(TIMEOUT).unwrap();
        }
    });
    let start = Instant::now();
    let mut woken = 0;
    while woken == 0 {
        assert!(start.elapsed() < TIMEOUT, "no wake-up within {TIMEOUT:?}");
        woken = receiver.wait(TIMEOUT).unwrap();
    }
    let sample = receiver.receive().unwrap().expect("the batch");
    assert_eq!(sample.user_header().batch_seq, 40);
    let body = sample.payload();
    assert_eq!(body.len(), LAYOUT.body_len());
    assert!(body.iter().enumerate().all(|(i, &v)| v == 40.0 + i as f32));
    drop(sample);
    done_tx.send(()).unwrap();
    waiter.join().unwrap();
    send(&sender, 41);
    let sample = receiver.receive().unwrap().expect("the next batch");
    assert_eq!(sample.user_header().batch_seq, 41);
    assert!(receiver.receive().unwrap().is_none());
}

/// What `RolloutSender::send_with` promises. iceoryx2 0.10 breaks it: the send past a full
/// buffer returns at once and its batch never arrives (the learner counts it lost, and its stall
/// re-request makes up for it). Run it with `--ignored` to see.
#[test]
#[ignore = "iceoryx2 0.10 drops a batch sent past a full buffer instead of blocking"]
fn a_full_learner_buffer_holds_the_actor_back_until_the_learner_reads() {
    let run = run_id("shmfull");
    let (learner, actor) = (node("learner", &run), node("actor", &run));
    let sizes = ServiceSizes::for_actors(1);
    let receiver = RolloutReceiver::create(&learner, &run, sizes).unwrap();
    let buffer = sizes.buffer as u64;
    let (sent_tx, sent) = std::sync::mpsc::channel();
    let (done_tx, done) = std::sync::mpsc::channel::<()>();
    let writer = std::thread::spawn({
        let run = run.clone();
        move || {
            let sender = RolloutSender::open(&actor, &run, LAYOUT).unwrap();
            for seq in 0..buffer + 1 {
                send(&sender, seq);
                sent_tx.send(seq).unwrap();
            }
            // Samples live in the publisher's memory: it stays until the learner has read.
            done.recv_timeout(TIMEOUT).unwrap();
        }
    });
    // The buffer takes `buffer` batches; the next send waits for room.
    for expected in 0..buffer {
        assert_eq!(sent.recv_timeout(TIMEOUT).unwrap(), expected);
    }
    let blocked = sent.recv_timeout(Duration::from_millis(300)).is_err();
    let mut got = Vec::new();
    while let Some(sample) = receiver.receive().unwrap() {
        got.push(sample.user_header().batch_seq);
    }
    if blocked {
        assert_eq!(sent.recv_timeout(TIMEOUT).unwrap(), buffer);
    }
    while let Some(sample) = receiver.receive().unwrap() {
        got.push(sample.user_header().batch_seq);
    }
    done_tx.send(()).unwrap();
    writer.join().unwrap();
    assert!(
        blocked,
        "the send past a full buffer returned at once; received {got:?}"
    );
    assert_eq!(got, (0..=buffer).collect::<Vec<_>>());
}
