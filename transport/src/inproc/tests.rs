//! The in-process roles: order, history 1, and what an end sees when the other is gone.

use std::time::{Duration, Instant};

use super::*;
use crate::WeightsKind;

const LAYOUT: RolloutLayout = RolloutLayout {
    steps: 2,
    envs: 3,
    obs_dim: 2,
    act_dim: 1,
};

/// Sends batch `seq` of actor `actor`: every body value is `seq·1000 + index`.
fn send(writer: &mut InProcRolloutWriter, actor: u32, seq: u64) {
    writer
        .send_with(|body| {
            for (i, v) in body.iter_mut().enumerate() {
                *v = (seq * 1000) as f32 + i as f32;
            }
            let mut header = RolloutHeader::new(7, actor, 1, LAYOUT);
            header.batch_seq = seq;
            Ok::<_, std::convert::Infallible>(header)
        })
        .expect("send");
}

fn next_batch(source: &mut InProcRolloutSource) -> HeldBatch {
    match source.try_next().expect("try_next") {
        Some(Incoming::Batch(batch)) => batch,
        other => panic!("expected a batch, got {other:?}"),
    }
}

/// A weights message of `version` with a body that names it.
fn weights(version: u64) -> (WeightsHeader, Vec<u8>) {
    let config = format!("version = {version}\n").into_bytes();
    let parts: [&[u8]; 3] = [&config, &[1, 2], &[version as u8; 3]];
    let header = WeightsHeader::new(7, version, 0, WeightsKind::Weights, parts);
    (header, parts.concat())
}

fn publish(sink: &mut InProcWeightsSink, version: u64) {
    let (header, body) = weights(version);
    let cut = header.config_len as usize;
    let parts: [&[u8]; 3] = [&body[..cut], &body[cut..cut + 2], &body[cut + 2..]];
    sink.publish(&header, parts).expect("publish");
}

/// The versions of the messages waiting, checking each body against its header.
fn drained(source: &mut InProcWeightsSource) -> Vec<u64> {
    let mut versions = Vec::new();
    source
        .drain(&mut |msg| {
            let (header, body) = msg.expect("in-process messages always decode");
            assert_eq!(
                body,
                weights(header.version).1,
                "body of {}",
                header.version
            );
            versions.push(header.version);
        })
        .expect("drain");
    versions
}

#[test]
fn rollout_batches_arrive_in_order_from_every_writer() {
    let (mut writer, mut source) = rollout_channel(LAYOUT);
    let mut other = writer.clone();
    assert!(!source.remote());
    assert!(source.try_next().expect("empty").is_none());
    send(&mut writer, 1, 0);
    send(&mut other, 2, 0);
    send(&mut writer, 1, 1);
    for (actor, seq) in [(1, 0), (2, 0), (1, 1)] {
        let batch = next_batch(&mut source);
        let header = batch.header();
        assert_eq!((header.actor_id, header.batch_seq), (actor, seq));
        assert_eq!(batch.body().len(), LAYOUT.body_len());
        assert_eq!(batch.body()[5], (seq * 1000 + 5) as f32);
    }
    assert!(source.try_next().expect("empty again").is_none());
}

#[test]
fn a_failed_write_sends_nothing() {
    let (mut writer, mut source) = rollout_channel(LAYOUT);
    let err = writer
        .send_with(|body| {
            assert!(body.iter().all(|&v| v == 0.0), "a fresh body is zeroed");
            Err::<RolloutHeader, _>("env exploded")
        })
        .unwrap_err();
    assert!(matches!(err, SendError::Write("env exploded")), "{err:?}");
    assert!(source.try_next().expect("nothing sent").is_none());
}

#[test]
fn rollout_wait_sleeps_until_a_batch_comes_and_keeps_it() {
    let (mut writer, mut source) = rollout_channel(LAYOUT);
    let start = Instant::now();
    source.wait(Duration::from_millis(30)).expect("timeout");
    assert!(
        start.elapsed() >= Duration::from_millis(30),
        "waited the timeout"
    );
    let sender = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(20));
        send(&mut writer, 4, 0);
        writer
    });
    source.wait(Duration::from_secs(20)).expect("wait");
    assert_eq!(next_batch(&mut source).header().actor_id, 4);
    drop(sender.join().expect("sender thread"));
}

#[test]
fn each_rollout_end_sees_the_other_go_after_what_was_sent() {
    let (mut writer, mut source) = rollout_channel(LAYOUT);
    send(&mut writer, 1, 0);
    drop(writer);
    assert_eq!(next_batch(&mut source).header().batch_seq, 0);
    for _ in 0..2 {
        let err = source.try_next().unwrap_err();
        assert!(matches!(err, TransportError::Closed { .. }), "{err:?}");
    }
    let err = source.wait(Duration::from_secs(1)).unwrap_err();
    assert!(matches!(err, TransportError::Closed { .. }), "{err:?}");

    let (mut writer, source) = rollout_channel(LAYOUT);
    drop(source);
    let err = writer
        .send_with(|_| Ok::<_, std::convert::Infallible>(RolloutHeader::new(7, 1, 1, LAYOUT)))
        .unwrap_err();
    assert!(
        matches!(err, SendError::Transport(TransportError::Closed { .. })),
        "{err:?}"
    );
    assert!(err.to_string().contains("rollout source"), "{err}");
}

#[test]
fn a_weights_source_gets_the_last_message_before_it_and_every_later_one() {
    let mut sink = InProcWeightsSink::new();
    let mut early = sink.source();
    assert!(drained(&mut early).is_empty(), "nothing published yet");
    publish(&mut sink, 1);
    publish(&mut sink, 2);
    let mut late = sink.source();
    publish(&mut sink, 3);
    assert_eq!(drained(&mut early), [1, 2, 3]);
    assert_eq!(drained(&mut late), [2, 3], "history 1, then what followed");
    assert!(drained(&mut late).is_empty());
    // A dropped source does not stop the others.
    drop(early);
    publish(&mut sink, 4);
    late.wait(Duration::from_secs(20)).expect("wait");
    assert_eq!(drained(&mut late), [4]);
}

#[test]
fn a_weights_source_sees_the_sink_go_after_its_last_message() {
    let mut sink = InProcWeightsSink::new();
    let mut source = sink.source();
    publish(&mut sink, 1);
    drop(sink);
    source
        .wait(Duration::from_secs(20))
        .expect("a message is waiting");
    assert_eq!(drained(&mut source), [1]);
    let err = source.drain(&mut |_| {}).unwrap_err();
    assert!(matches!(err, TransportError::Closed { .. }), "{err:?}");
    let err = source.wait(Duration::from_secs(1)).unwrap_err();
    assert!(err.to_string().contains("weights sink"), "{err}");
}

#[test]
fn the_in_process_ends_can_move_to_actor_threads() {
    fn send<T: Send>() {}
    fn sync<T: Sync>() {}
    send::<InProcRolloutWriter>();
    send::<InProcRolloutSource>();
    send::<InProcWeightsSource>();
    send::<InProcWeightsSink>();
    sync::<InProcWeightsSink>();
}
