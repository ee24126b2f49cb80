//! The distributed runtime with real processes: `llpm train` as the learner with `llpm actor`
//! children over iceoryx2, remote actors over Zenoh on loopback (peer to peer and through
//! `llpm router`), supervision after `kill -9`, corrupted messages, and the MCAP logs read by
//! the official Python reader. Every test has its own run id (hence its own iceoryx2
//! services) and its own ports, so the tests can run side by side on 2 cores.

mod util;

use std::path::Path;
use std::time::{Duration, Instant};

use llpm_sim::{AnyEnv, Env, EnvConfig};
use llpm_transport::net::{NetSession, Role, ZenohConfig};
use llpm_transport::shm::{RolloutSender, ShmNode, WeightsSender};
use llpm_transport::{RolloutHeader, RolloutLayout, WeightsHeader, WeightsKind};
use util::{free_port, mcap_check, mcap_check_with, read_csv, Sandbox, TIMEOUT};

/// Keeps runs short: a small proxy fit, a short evaluation.
const QUICK: [&str; 4] = [
    "--set",
    "train.eval_episodes=3",
    "--set",
    "proxy.updates=200",
];

/// The synchronous fixed take, which a run with remote actors no longer gets by default (its
/// defaults are `take = "all"`, `max_lag = 2`): the tests that count exactly 2 batches per
/// iteration ask for it.
const SYNC: [&str; 4] = [
    "--set",
    "actors.take=\"fixed\"",
    "--set",
    "actors.max_lag=0",
];

/// Steps per iteration of the car config: 2 batches × 4 envs × 256 steps.
const STEPS_PER_ITER: usize = 2048;

fn train_args<'a>(dir: &'a str, steps: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "train",
        "--env",
        "car",
        "--seed",
        "5",
        "--run-dir",
        dir,
        "--steps",
        steps,
    ];
    args.extend_from_slice(&QUICK);
    args.extend_from_slice(extra);
    args
}

/// metrics.csv as (header, rows of numbers).
fn metrics(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let (header, rows) = read_csv(&dir.join("metrics.csv"));
    let rows = rows
        .iter()
        .map(|r| r.iter().map(|c| c.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    rows.iter().map(|r| r[i]).collect()
}

/// The JSON messages of `topic` in an MCAP file, read with the mcap crate.
fn mcap_messages(path: &Path, topic: &str) -> Vec<serde_json::Value> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {path:?}: {e}"));
    mcap::MessageStream::new(&bytes)
        .unwrap_or_else(|e| panic!("{path:?} is not MCAP: {e}"))
        .map(|m| m.unwrap_or_else(|e| panic!("{path:?}: {e}")))
        .filter(|m| m.channel.topic == topic)
        .map(|m| serde_json::from_slice(&m.data).expect("a JSON message"))
        .collect()
}

/// Iterations, env steps, batch counts: what a finished run of `iterations` must show.
fn check_counts(
    dir: &Path,
    iterations: usize,
    batches_per_iter: usize,
) -> (Vec<String>, Vec<Vec<f64>>) {
    let (header, rows) = metrics(dir);
    assert_eq!(rows.len(), iterations, "one metrics row per iteration");
    let it = column(&header, &rows, "iteration");
    let steps = column(&header, &rows, "env_steps");
    let accepted = column(&header, &rows, "batches_accepted");
    for i in 0..iterations {
        assert_eq!(it[i], i as f64, "iterations are contiguous");
        assert_eq!(
            steps[i],
            ((i + 1) * STEPS_PER_ITER) as f64,
            "env steps add up"
        );
        assert_eq!(
            accepted[i],
            ((i + 1) * batches_per_iter) as f64,
            "exactly {batches_per_iter} batches per iteration, none counted twice"
        );
    }
    (header, rows)
}

/// Waits for `rows` metrics rows in `dir`, sends SIGINT and checks that the learner wrote its
/// checkpoint and exited with 130; returns how many rows it left.
fn interrupt_after_rows(dir: &Path, rows: usize, mut run: util::Background) -> (usize, util::Run) {
    wait_rows(dir, rows, &mut run);
    run.signal("INT");
    let out = run.finish(TIMEOUT);
    assert_eq!(
        out.code,
        Some(130),
        "exit code after SIGINT:\n{}",
        out.stderr
    );
    (metrics(dir).1.len(), out)
}

/// summary.json's transport counts, after checking that every batch received was counted
/// once (trained on, stale or rejected) and none as lost.
fn transport_counted_once(dir: &Path) -> serde_json::Value {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let t = summary["transport"].clone();
    let count = |key: &str| t[key].as_u64().unwrap();
    assert_eq!(count("lost"), 0, "{t}");
    assert_eq!(
        count("received"),
        count("accepted") + count("stale") + count("rejected"),
        "{t}"
    );
    t
}

#[test]
fn learner_and_two_actor_processes_train_as_threads_do_and_log_mcap() {
    let sb = Sandbox::new();
    let iterations = 10;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    sb.llpm(&train_args("procs", &steps, &["--actors", "2"]))
        .ok();
    sb.llpm(&train_args(
        "threads",
        &steps,
        &["--actors", "2", "--set", "actors.processes=false"],
    ))
    .ok();
    let dir = sb.join("procs");
    let (header, rows) = check_counts(&dir, iterations, 2);
    for name in ["batches_rejected", "batches_stale", "actor_restarts"] {
        assert_eq!(column(&header, &rows, name)[iterations - 1], 0.0, "{name}");
    }
    // The transport carries everything exactly: processes and threads train the same bits.
    assert_eq!(
        std::fs::read(dir.join("policy.safetensors")).unwrap(),
        std::fs::read(sb.join("threads/policy.safetensors")).unwrap(),
        "actor processes and actor threads trained different policies"
    );

    // MCAP: the learner's channels, one weights version per iteration counting up by one.
    let train = dir.join("train.mcap");
    mcap_check(
        &train,
        &[
            ("/train/metrics", iterations),
            ("/train/weights", iterations),
        ],
    );
    let versions: Vec<u64> = mcap_messages(&train, "/train/weights")
        .iter()
        .map(|m| m["version"].as_u64().expect("version"))
        .collect();
    assert_eq!(versions, (0..iterations as u64).collect::<Vec<_>>());
    let logged_steps: Vec<f64> = mcap_messages(&train, "/train/metrics")
        .iter()
        .map(|m| m["env_steps"].as_f64().expect("env_steps"))
        .collect();
    assert_eq!(logged_steps, column(&header, &rows, "env_steps"));
    // Each actor logged exactly the episodes the learner counted.
    let episodes: f64 = column(&header, &rows, "episodes").iter().sum();
    let mut logged = 0;
    for id in 0..2 {
        let file = dir.join(format!("actor-{id}.mcap"));
        let topic = format!("/actor/{id}/episodes");
        let counts = mcap_check(&file, &[]);
        logged += counts[&topic].as_u64().unwrap_or(0);
    }
    assert_eq!(
        logged as f64, episodes,
        "episodes in the actors' MCAP vs metrics.csv"
    );
    assert!(episodes > 0.0);
}

/// Waits until metrics.csv of `dir` has at least `rows` rows.
fn wait_rows(dir: &Path, rows: usize, run: &mut util::Background) {
    run.wait_for(&format!("{rows} metrics rows"), TIMEOUT, |_| {
        let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap_or_default();
        (text.lines().count() > rows).then_some(())
    });
}

#[test]
fn a_killed_actor_is_restarted_and_the_run_finishes_with_exact_counts() {
    let sb = Sandbox::new();
    let iterations = 80;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let dir = sb.join("run");
    let mut run = sb.spawn_llpm(&train_args("run", &steps, &["--actors", "2"]));
    wait_rows(&dir, 3, &mut run);
    let children = run.children();
    assert_eq!(children.len(), 2, "two actor processes: {children:?}");
    util::kill(children[0], "KILL");
    let out = run.finish(TIMEOUT);
    out.ok();
    assert!(
        out.stderr.contains("died (killed by signal 9)"),
        "the supervisor reports the death:\n{}",
        out.stderr
    );
    let (header, rows) = check_counts(&dir, iterations, 2);
    assert!(column(&header, &rows, "actor_restarts")[iterations - 1] >= 1.0);
    assert_eq!(
        column(&header, &rows, "batches_rejected")[iterations - 1],
        0.0
    );
}

#[test]
fn a_remote_actor_over_zenoh_contributes_batches_peer_to_peer() {
    let sb = Sandbox::new();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listen = format!("transport.zenoh.listen=[\"{endpoint}\"]");
    let iterations = 8;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    // Two batches per iteration, one local actor: the remote actor brings the other.
    let mut learner = sb.spawn_llpm(&train_args(
        "run",
        &steps,
        &[
            "--set",
            "actors.local=1",
            "--set",
            &listen,
            SYNC[0],
            SYNC[1],
            SYNC[2],
            SYNC[3],
        ],
    ));
    let run_id = learner.run_id();
    // The learner wrote the public key of the run's signing key, and the run key, before it
    // started: the actor reads the key from the file, as one started by a scheduler does.
    let key = sb.join("run/weights.pub");
    let key_file = sb.join("run/run.key");
    assert_eq!(std::fs::read_to_string(&key_file).unwrap().trim(), run_id);
    let from_file = format!("@{}", key_file.display());
    let actor = sb.spawn_llpm(&[
        "actor",
        "--run",
        &from_file,
        "--zenoh",
        &endpoint,
        "--id",
        "7",
        "--log-dir",
        "remote",
        "--wait-s",
        "10",
        "--trust-key",
        key.to_str().unwrap(),
    ]);
    learner.finish(TIMEOUT).ok();
    let actor_out = actor.finish(Duration::from_secs(30));
    actor_out.ok();
    assert!(
        !actor_out.stderr.contains("no --trust-key") && !actor_out.stderr.contains("dropped"),
        "the actor verified every message:\n{}",
        actor_out.stderr
    );
    let (header, rows) = check_counts(&sb.join("run"), iterations, 2);
    // One local actor for two batches per iteration, and a stall timeout (30 s) far beyond
    // the run: every iteration's second batch is the remote actor's.
    let remote = column(&header, &rows, "batches_remote")[iterations - 1];
    assert_eq!(remote, iterations as f64, "batches from the remote actor");
    let counts = mcap_check(&sb.join("remote/actor-7.mcap"), &[]);
    assert!(
        counts["/actor/7/episodes"].as_u64().unwrap_or(0) > 0,
        "{counts}"
    );
}

#[test]
fn a_remote_actor_takes_weights_signed_by_the_key_it_trusts_and_no_others() {
    let sb = Sandbox::new();
    // The learner signs with a key made by `llpm keygen`; actor 5 trusts its public half,
    // actor 6 trusts another key.
    for key in ["learner.key", "other.key"] {
        sb.llpm(&["keygen", key]).ok();
    }
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listen = format!("transport.zenoh.listen=[\"{endpoint}\"]");
    let signing = format!(
        "transport.signing_key={:?}",
        sb.join("learner.key").to_str().unwrap()
    );
    let iterations = 8;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let mut learner = sb.spawn_llpm(&train_args(
        "run",
        &steps,
        &[
            "--set",
            "actors.local=1",
            "--set",
            &listen,
            "--set",
            &signing,
            SYNC[0],
            SYNC[1],
            SYNC[2],
            SYNC[3],
        ],
    ));
    let run_id = learner.run_id();
    let actor = |id: &str, key: &str| {
        sb.spawn_llpm(&[
            "actor",
            "--run",
            &run_id,
            "--zenoh",
            &endpoint,
            "--id",
            id,
            "--log-dir",
            "remote",
            "--wait-s",
            "8",
            "--trust-key",
            key,
        ])
    };
    let trusting = actor("5", "learner.key.pub");
    let other = actor("6", "other.key.pub");
    let out = learner.finish(TIMEOUT);
    out.ok();
    let (trusting, other) = (trusting.finish(TIMEOUT), other.finish(TIMEOUT));
    trusting.ok();
    assert_eq!(
        std::fs::read_to_string(sb.join("run/weights.pub")).unwrap(),
        std::fs::read_to_string(sb.join("learner.key.pub")).unwrap(),
        "the run names the key it signs with"
    );
    assert!(
        other.stderr.contains("dropped a weights message")
            && other
                .stderr
                .contains("signature is not by the learner's key"),
        "actor 6 names the signature it refused:\n{}",
        other.stderr
    );
    assert!(
        other.stderr.contains("no weights from the learner"),
        "actor 6 never acted on the learner's weights:\n{}",
        other.stderr
    );
    assert!(
        !sb.join("remote/actor-6.mcap").exists() || {
            let counts = mcap_check(&sb.join("remote/actor-6.mcap"), &[]);
            counts["/actor/6/episodes"].as_u64().unwrap_or(0) == 0
        }
    );
    let (header, rows) = check_counts(&sb.join("run"), iterations, 2);
    let remote = column(&header, &rows, "batches_remote")[iterations - 1];
    assert!(
        remote >= 1.0,
        "actor 5 contributed no batch:\n{}",
        out.stderr
    );
}

#[test]
fn a_remote_actor_reaches_the_learner_through_an_llpm_router() {
    let sb = Sandbox::new();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut router = sb.spawn_llpm(&["router", "--listen", &endpoint]);
    router.wait_for("the router to start", TIMEOUT, |_| {
        std::net::TcpStream::connect(("127.0.0.1", port))
            .ok()
            .map(|_| ())
    });
    let client = format!("transport.zenoh={{mode=\"client\", connect=[\"{endpoint}\"]}}");
    let iterations = 6;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let mut learner = sb.spawn_llpm(&train_args(
        "run",
        &steps,
        &[
            "--set",
            "actors.local=1",
            "--set",
            &client,
            SYNC[0],
            SYNC[1],
            SYNC[2],
            SYNC[3],
        ],
    ));
    let run_id = learner.run_id();
    let actor = sb.spawn_llpm(&[
        "actor",
        "--run",
        &run_id,
        "--zenoh-client",
        "--zenoh",
        &endpoint,
        "--id",
        "3",
        "--log-dir",
        "remote",
        "--wait-s",
        "10",
    ]);
    learner.finish(TIMEOUT).ok();
    actor.finish(Duration::from_secs(30)).ok();
    let (header, rows) = check_counts(&sb.join("run"), iterations, 2);
    // As peer to peer: every iteration's second batch came through the router.
    assert_eq!(
        column(&header, &rows, "batches_remote")[iterations - 1],
        iterations as f64
    );
    drop(router);
}

/// Opens `run`'s services from this test process, retrying while the learner creates them.
fn open_until<T>(what: &str, mut open: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(x) = open() {
            return x;
        }
        assert!(
            start.elapsed() < TIMEOUT,
            "could not open {what} within {TIMEOUT:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn corrupted_rollouts_and_weights_are_rejected_counted_and_named() {
    let sb = Sandbox::new();
    let iterations = 40;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let mut learner = sb.spawn_llpm(&train_args("run", &steps, &["--actors", "2"]));
    let run = learner.run_id();
    let run_id = u64::from_str_radix(&run, 16).unwrap();
    let spec = AnyEnv::from_config(&EnvConfig::named("car").unwrap())
        .unwrap()
        .spec()
        .clone();
    let layout = RolloutLayout {
        steps: 256,
        envs: 4,
        obs_dim: spec.obs_dim(),
        act_dim: spec.action_dim(),
    };
    let short = RolloutLayout {
        steps: 100,
        ..layout
    };
    let node = ShmNode::create(&format!("llpm-test-injector-{run}")).unwrap();
    let full = open_until("the rollout service", || {
        RolloutSender::open(&node, &run, layout).ok()
    });
    let truncated = RolloutSender::open(&node, &run, short).unwrap();
    let good = RolloutHeader::new(run_id, 99, 0, layout);
    type Corrupt = (&'static str, fn(&mut RolloutHeader, &mut [f32]));
    let corruptions: [Corrupt; 5] = [
        ("bad magic", |h, _| h.magic = 0xdead_beef),
        ("run id", |h, _| h.run_id ^= 1),
        ("expected a finite value", |_, b| b[3] = f32::NAN),
        ("expected 0 or 1", |_, b| {
            // terminated[0]: after obs[T+1][E][d], act[T][E][a], logp, reward, task_reward.
            let te = 256 * 4;
            let at = 257 * 4 * 5 + te * 2 + 3 * te;
            b[at] = 0.5;
        }),
        ("is ahead of the learner", |h, _| {
            h.policy_version = 1_000_000
        }),
    ];
    for (seq, (_, corrupt)) in corruptions.iter().enumerate() {
        full.send_with(|body| {
            let mut h = good;
            h.batch_seq = seq as u64;
            corrupt(&mut h, body);
            Ok::<_, std::convert::Infallible>(h)
        })
        .unwrap();
    }
    // A body shorter than its header says (a truncated message).
    truncated
        .send_with(|_| {
            Ok::<_, std::convert::Infallible>(RolloutHeader {
                batch_seq: 50,
                ..good
            })
        })
        .unwrap();
    // A weights message whose body does not match its SHA-256.
    let weights = WeightsSender::open(&node, &run, 1024).unwrap();
    let parts: [&[u8]; 3] = [b"seed = 1\n", b"not a policy", b""];
    let mut header = WeightsHeader::new(run_id, 10_000, 0, WeightsKind::Weights, parts);
    header.sha256[0] ^= 1;
    weights.publish(&header, parts).unwrap();

    let out = learner.finish(TIMEOUT);
    out.ok();
    let (header, rows) = check_counts(&sb.join("run"), iterations, 2);
    assert_eq!(
        column(&header, &rows, "batches_rejected")[iterations - 1],
        6.0,
        "five corrupted and one truncated rollout:\n{}",
        out.stderr
    );
    for (reason, _) in corruptions {
        assert!(
            out.stderr.contains(reason),
            "no {reason:?} in the log:\n{}",
            out.stderr
        );
    }
    assert!(
        out.stderr.contains("body length"),
        "truncation:\n{}",
        out.stderr
    );
    // Anyone can compute a SHA-256, so the signature is what refuses the forgery.
    assert!(
        out.stderr.contains(
            "dropped a weights message: WeightsMsg: the signature is not by the learner's key"
        ),
        "the actors name the bad weights:\n{}",
        out.stderr
    );
}

#[test]
fn a_hostile_zenoh_peer_cannot_crash_stall_or_bloat_the_learner() {
    let sb = Sandbox::new();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listen = format!("transport.zenoh.listen=[\"{endpoint}\"]");
    let iterations = 30;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    // The same run without a peer first: the flood is judged against it.
    let base_port = free_port();
    let base_listen = format!("transport.zenoh.listen=[\"tcp/127.0.0.1:{base_port}\"]");
    let base = sb.llpm(&train_args(
        "base",
        &steps,
        &[
            "--actors",
            "2",
            "--set",
            &base_listen,
            SYNC[0],
            SYNC[1],
            SYNC[2],
            SYNC[3],
        ],
    ));
    base.ok();
    let base_rss = peak_rss_mb(&base.stderr);
    let base_iteration = median(&iteration_seconds(&sb.join("base")));
    let mut learner = sb.spawn_llpm(&train_args(
        "run",
        &steps,
        &[
            "--actors", "2", "--set", &listen, SYNC[0], SYNC[1], SYNC[2], SYNC[3],
        ],
    ));
    let run = learner.run_id();
    let run_id = u64::from_str_radix(&run, 16).unwrap();
    let peer = NetSession::open(
        &ZenohConfig {
            connect: vec![endpoint.clone()],
            ..ZenohConfig::default()
        },
        Role::Actor(66),
        &run,
    )
    .unwrap();
    let publisher = peer.rollout_publisher(66).unwrap();
    assert!(
        publisher.wait_for_subscribers(TIMEOUT),
        "the learner's subscriber"
    );
    let layout = RolloutLayout {
        steps: 256,
        envs: 4,
        obs_dim: 4,
        act_dim: 2,
    };
    let message = |layout: RolloutLayout, edit: &dyn Fn(&mut RolloutHeader, &mut [f32])| {
        let mut header = RolloutHeader::new(run_id, 66, 0, layout);
        let mut body = vec![0.0f32; layout.body_len()];
        edit(&mut header, &mut body);
        let mut bytes = Vec::new();
        llpm_transport::encode_rollout(&header, &body, &mut bytes);
        bytes
    };
    let valid = message(layout, &|_, _| {});
    let act_at = 257 * 4 * 4; // act[0][0][0], after obs[T+1][E][4]
    let bad: Vec<(&str, Vec<u8>)> = vec![
        ("message length", vec![7u8; 37]),
        (
            "body bytes is 36864, expected 73792",
            valid[..valid.len() / 2].to_vec(),
        ),
        (
            "steps is 128, expected 256",
            message(
                RolloutLayout {
                    steps: 128,
                    ..layout
                },
                &|_, _| {},
            ),
        ),
        (
            "expected a finite value",
            message(layout, &|_, b| b[5] = f32::NAN),
        ),
        ("expected a value in", message(layout, &|_, b| b[5] = 3e38)),
        // Within the transport's bounds, beyond the car's: V_t − v of 1000 m/s.
        ("`obs` entry 0 is 1e3", message(layout, &|_, b| b[0] = 1e3)),
        (
            "`act` entry 0",
            message(layout, &move |_, b| b[act_at] = 2e9),
        ),
        ("run id", message(layout, &|h, _| h.run_id ^= 1)),
    ];
    for (_, bytes) in &bad {
        publisher.put(bytes).unwrap();
    }
    // Longer than the run's batch, then a flood of 3000 batches (220 MB) while the learner
    // is busy: the bounded queue drops what it cannot hold.
    let mut oversized = valid.clone();
    oversized.resize(valid.len() + (8 << 20), 0);
    publisher.put(&oversized).unwrap();
    let flood = message(layout, &|h, _| h.policy_version = 1_000_000);
    for _ in 0..3000 {
        publisher.put(&flood).unwrap();
    }
    let out = learner.finish(TIMEOUT);
    out.ok();
    // The run trained on exactly its local actors' batches and named every bad one.
    let (header, rows) = check_counts(&sb.join("run"), iterations, 2);
    assert_eq!(
        column(&header, &rows, "batches_remote")[iterations - 1],
        0.0
    );
    let rejected = column(&header, &rows, "batches_rejected")[iterations - 1];
    assert!(
        rejected >= bad.len() as f64,
        "{rejected} rejected:\n{}",
        out.stderr
    );
    for (reason, _) in &bad {
        assert!(
            out.stderr.contains(reason),
            "no {reason:?} in the log:\n{}",
            out.stderr
        );
    }
    // The oversized message never reached the learner's decoder (zenoh's bound, or the
    // queue's, dropped it).
    assert!(
        !out.stderr.contains(&format!("{}", oversized.len() - 64)),
        "{}",
        out.stderr
    );
    // Against the run without a peer: the 220 MB flood may fill the bounded queue (64 batches
    // of 73 kB, under 5 MB) and zenoh's own buffers, nothing more; and no iteration stalls.
    let rss_mb = peak_rss_mb(&out.stderr);
    let slowest = iteration_seconds(&sb.join("run"))
        .into_iter()
        .fold(0.0, f64::max);
    println!(
        "learner peak RSS {rss_mb} MB under the flood, {base_rss} MB without ({rejected} rejected); \
         slowest iteration {slowest:.3} s, median {base_iteration:.3} s without"
    );
    assert!(
        rss_mb <= base_rss + 64.0,
        "the flood of 220 MB grew the learner to {rss_mb} MB, against {base_rss} MB without it"
    );
    assert!(
        slowest <= (20.0 * base_iteration).max(2.0),
        "an iteration took {slowest:.3} s under the flood, against a median of \
         {base_iteration:.3} s without it"
    );
}

/// Whether process `pid` runs (exists and is neither a zombie nor dead).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|stat| {
            stat.rsplit_once(") ")
                .and_then(|(_, rest)| rest.chars().next())
        })
        .is_some_and(|state| !matches!(state, 'Z' | 'X' | 'x'))
}

/// The learner's peak RSS in MB, from its log's last line about the transport.
fn peak_rss_mb(stderr: &str) -> f64 {
    stderr
        .split("learner peak RSS ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no peak RSS in the log:\n{stderr}"))
}

/// Each iteration's wall time (s), from metrics.csv's cumulative `wall_s`.
fn iteration_seconds(dir: &Path) -> Vec<f64> {
    let (header, rows) = metrics(dir);
    let wall = column(&header, &rows, "wall_s");
    wall.windows(2).map(|w| w[1] - w[0]).collect()
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// 300 made-up actor ids, one valid batch each of version 0, flood a learner whose two local
/// actors need 2 batches per iteration (`take = "all"`, `max_lag = 2`, so the flood stays
/// admissible for three iterations and each could take up to 64): senders never trained on
/// before are taken after the known ones and at most half an iteration's need (1) in all.
#[test]
fn a_flood_of_fake_sender_ids_takes_at_most_the_newcomers_share_of_an_iteration() {
    let sb = Sandbox::new();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listen = format!("transport.zenoh.listen=[\"{endpoint}\"]");
    let iterations = 5;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let mut learner = sb.spawn_llpm(&train_args(
        "run",
        &steps,
        &[
            "--actors",
            "2",
            "--set",
            &listen,
            "--set",
            "actors.take=\"all\"",
            "--set",
            "actors.max_lag=2",
        ],
    ));
    let run = learner.run_id();
    let run_id = u64::from_str_radix(&run, 16).unwrap();
    let peer = NetSession::open(
        &ZenohConfig {
            connect: vec![endpoint.clone()],
            ..ZenohConfig::default()
        },
        Role::Actor(0),
        &run,
    )
    .unwrap();
    let layout = RolloutLayout {
        steps: 256,
        envs: 4,
        obs_dim: 4,
        act_dim: 2,
    };
    let fakes = 300;
    let publishers: Vec<_> = (1000..1000 + fakes)
        .map(|id| peer.rollout_publisher(id).unwrap())
        .collect();
    assert!(
        publishers[0].wait_for_subscribers(TIMEOUT),
        "the learner's subscriber"
    );
    for (id, publisher) in (1000..).zip(&publishers) {
        let header = RolloutHeader::new(run_id, id, 0, layout);
        let body = vec![0.0f32; layout.body_len()];
        let mut bytes = Vec::new();
        llpm_transport::encode_rollout(&header, &body, &mut bytes);
        publisher.put(&bytes).unwrap();
    }
    let out = learner.finish(TIMEOUT);
    out.ok();
    let (header, rows) = metrics(&sb.join("run"));
    assert_eq!(rows.len(), iterations);
    let remote = column(&header, &rows, "batches_remote");
    let mut before = 0.0;
    for (i, &r) in remote.iter().enumerate() {
        assert!(
            r - before <= 1.0,
            "iteration {i} took {} batches of the flood (cap 1):\n{}",
            r - before,
            out.stderr
        );
        before = r;
    }
    assert!(
        before >= 1.0,
        "the flood reached no iteration (a test of nothing):\n{}",
        out.stderr
    );
}

#[test]
fn sigint_then_kill_9_of_the_learner_both_resume_from_the_checkpoint() {
    let sb = Sandbox::new();
    let iterations = 80;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let dir = sb.join("run");
    // 1. SIGINT: the learner writes its checkpoint, stops its actors and exits with 130.
    let run = sb.spawn_llpm(&train_args("run", &steps, &["--actors", "2"]));
    let (first_stop, out) = interrupt_after_rows(&dir, 10, run);
    assert!(out.stderr.contains("--resume"), "{}", out.stderr);
    assert!(
        first_stop < iterations,
        "SIGINT came too late to test anything"
    );

    // 2. Resume, then kill -9 the learner: its actors notice and exit by themselves.
    let mut run = sb.spawn_llpm(&["train", "--resume", "run"]);
    wait_rows(&dir, first_stop + 10, &mut run);
    let children = run.children();
    run.signal("KILL");
    let out = run.finish(TIMEOUT);
    assert_eq!(out.code, None, "killed by a signal");
    let killed_rows = metrics(&dir).1.len() - first_stop;
    assert!(
        out.stderr
            .contains(&format!("resuming \"run\" after iteration {first_stop}")),
        "{}",
        out.stderr
    );
    let start = Instant::now();
    while children
        .iter()
        .any(|pid| Path::new(&format!("/proc/{pid}")).exists())
    {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "actors {children:?} outlived their learner"
        );
        std::thread::sleep(Duration::from_millis(50));
    }

    // 3. Resume again: the run ends with every count exact, as if never stopped.
    let out = sb.llpm(&["train", "--resume", "run"]);
    out.ok();
    check_counts(&dir, iterations, 2);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["env_steps"], iterations * STEPS_PER_ITER);
    // The first learner's MCAP was finished cleanly on SIGINT; the killed one's is readable
    // up to its last flushed chunk.
    let counts = mcap_check(&dir.join("train.mcap"), &[("/train/metrics", first_stop)]);
    let weights = counts["/train/weights"].as_u64().unwrap() as usize;
    assert!(
        weights == first_stop || weights == first_stop + 1,
        "{weights} weights versions for {first_stop} iterations (one more if SIGINT came mid-iteration)"
    );
    // The killed learner's log has no summary, but every iteration it finished is in a
    // complete chunk: as many metrics messages as metrics rows it wrote (one either way for an
    // iteration cut between the two writes).
    let killed_log = dir.join(format!("train-resumed-{first_stop}.mcap"));
    let killed = mcap_check_with(&killed_log, &[], true);
    let logged = killed["/train/metrics"].as_u64().unwrap_or(0) as usize;
    assert!(
        killed_rows >= 10 && logged + 1 >= killed_rows && logged <= killed_rows + 1,
        "{logged} /train/metrics messages in the killed learner's MCAP for {killed_rows} rows"
    );
}

#[test]
fn the_shared_memory_of_a_killed_process_is_removed_by_the_next_one() {
    let sb = Sandbox::new();
    let run = format!("{:016x}", std::process::id() as u64 * 7919 + 1);
    // An actor of a run that does not exist waits for its learner: its node is alive.
    let actor = sb.spawn_llpm(&["actor", "--run", &run, "--id", "4", "--wait-s", "60"]);
    let pid = actor.pid();
    let name = format!("llpm-actor-4-{run}");
    let start = Instant::now();
    while !llpm_transport::shm::list_nodes()
        .iter()
        .any(|(n, p, alive)| *n == name && *p == pid && *alive)
    {
        assert!(
            start.elapsed() < TIMEOUT,
            "the actor's node {name} never appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    actor.signal("KILL");
    let _ = actor.finish(TIMEOUT);
    let listed = |alive_wanted: bool| {
        llpm_transport::shm::list_nodes()
            .iter()
            .any(|(n, _, alive)| *n == name && *alive == alive_wanted)
    };
    assert!(!listed(true), "a killed process's node is not alive");
    // The learner's cleanup at start (another test's learner may have done it first).
    let node = ShmNode::create(&format!("llpm-test-cleaner-{run}")).unwrap();
    llpm_transport::shm::cleanup_dead_nodes(node.config());
    assert!(
        !listed(false),
        "the dead node {name} is still listed after the cleanup"
    );
}

#[test]
fn with_max_lag_actors_collect_ahead_and_lagged_batches_are_used() {
    let sb = Sandbox::new();
    let iterations = 20;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    // Actors that wait 0.5 ms per step (128 ms a batch, far longer than an update): done with
    // a batch before the next version is out, each collects a second one with the same
    // weights, which reaches the learner after it has moved on. So every iteration after the
    // first trains on batches one version old, and none goes stale, whatever the load.
    let args = train_args(
        "run",
        &steps,
        &[
            "--actors",
            "2",
            "--set",
            "actors.max_lag=1",
            "--set",
            "env.step_wall_s=0.0005",
        ],
    );
    sb.llpm(&args).ok();
    let dir = sb.join("run");
    let (header, rows) = check_counts(&dir, iterations, 2);
    assert_eq!(
        column(&header, &rows, "batches_rejected")[iterations - 1],
        0.0
    );
    // Every batch received is counted once: trained on, stale (those still waiting at the
    // end too) or rejected; none lost (a learner that judged an actor's newer batch before
    // its older one counted a gap).
    let t = transport_counted_once(&dir);
    let count = |key: &str| t[key].as_u64().unwrap();
    // 38 of 40 by design. The learner that read only until an iteration was full served
    // iceoryx2's first publisher first and let the other actor's batches go stale (CI runs
    // saw 3 to 19 lagged, with a slow update instead of slow actors).
    assert!(
        count("accepted_lagged") >= 2 * (iterations as u64 - 1) - 2,
        "actors collecting while the learner updates should deliver batches one version old: {t}"
    );
    assert!(count("stale") <= 4, "{t}");

    // With fast actors and a slow update (100 ms more, fault injection), each actor collects
    // one batch ahead while the learner updates, and one per version after that: no surplus.
    // Actors that collected `max_lag + 1` per version sent twice what the learner trained
    // on, half of it went stale, and on 2 cores that collection took CPU from the update.
    let args = train_args(
        "ahead",
        &steps,
        &["--actors", "2", "--set", "actors.max_lag=1"],
    );
    let run = sb.spawn_llpm_with_env(&args, &[("LLPM_FAULT_SLOW_UPDATE_MS", "100")]);
    run.finish(Duration::from_secs(120)).ok();
    check_counts(&sb.join("ahead"), iterations, 2);
    let t = transport_counted_once(&sb.join("ahead"));
    let count = |key: &str| t[key].as_u64().unwrap();
    // Each actor's batch collected ahead for an iteration that never came, and when one
    // actor's process came up late and the other gave both batches of the first iteration,
    // the one more each was asked for: a few, where `max_lag + 1` per version made 20.
    assert!(count("stale") <= 6, "no surplus: {t}");
    assert!(
        count("accepted_lagged") >= 2 * (iterations as u64 - 1),
        "the batch collected during an update is trained on next: {t}"
    );
}

#[test]
fn with_max_lag_a_slow_actor_does_not_hold_up_the_iterations() {
    let sb = Sandbox::new();
    let iterations = 30;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    // Actor 1 pauses 300 ms after each batch (fault injection). An iteration short of its
    // batch asks again once actor 0 is idle, so actor 0 delivers most of the batches; a
    // learner that waited for both would take one of each per iteration.
    let args = train_args(
        "run",
        &steps,
        &["--actors", "2", "--set", "actors.max_lag=1"],
    );
    let run = sb.spawn_llpm_with_env(&args, &[("LLPM_FAULT_SLOW_ACTOR", "1:300")]);
    run.finish(Duration::from_secs(120)).ok();
    let dir = sb.join("run");
    check_counts(&dir, iterations, 2);
    let t = transport_counted_once(&dir);
    assert!(t["requests"].as_u64().unwrap() > 0, "{t}");
    let episodes = |id: u32| {
        let counts = mcap_check(&dir.join(format!("actor-{id}.mcap")), &[]);
        counts[&format!("/actor/{id}/episodes")]
            .as_u64()
            .unwrap_or(0)
    };
    let (fast, slow) = (episodes(0), episodes(1));
    assert!(
        fast >= 3 * slow,
        "episodes of the fast actor {fast}, of the slow one {slow}: {t}"
    );
}

#[test]
fn a_lagged_run_stopped_by_sigint_and_resumed_counts_every_batch_once() {
    let sb = Sandbox::new();
    let iterations = 60;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let dir = sb.join("lag");
    // A slow update and max_lag = 1: there are always batches waiting, untrained on, when a
    // checkpoint is written; the resumed run never sees them.
    let slow = [("LLPM_FAULT_SLOW_UPDATE_MS", "30")];
    let args = train_args(
        "lag",
        &steps,
        &["--actors", "2", "--set", "actors.max_lag=1"],
    );
    let run = sb.spawn_llpm_with_env(&args, &slow);
    let (stopped_at, _) = interrupt_after_rows(&dir, 10, run);
    assert!(
        stopped_at < iterations,
        "SIGINT came too late to test anything"
    );
    let run = sb.spawn_llpm_with_env(&["train", "--resume", "lag"], &slow);
    let out = run.finish(TIMEOUT);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    check_counts(&dir, iterations, 2);
    // The batches waiting at the checkpoint are counted as stale.
    let t = transport_counted_once(&dir);
    assert!(t["stale"].as_u64().unwrap() > 0, "a surplus: {t}");
}

#[test]
fn an_actor_that_keeps_dying_fails_the_run_with_a_clear_error() {
    let sb = Sandbox::new();
    // Actor 0 exits at once every time (fault injection): it never delivers a batch. Its six
    // deaths and the backoffs between them take about 4 s; the run takes at least 100 ×
    // 256 ms (2 batches of 256 steps waiting 0.5 ms each, from one actor), so it cannot end
    // first, however fast this machine or the code gets.
    let iterations = 100;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let run = sb.spawn_llpm_with_env(
        &train_args(
            "run",
            &steps,
            &[
                "--actors",
                "2",
                "--set",
                "actors.on_failure=\"fail\"",
                "--set",
                "env.step_wall_s=0.0005",
            ],
        ),
        &[("LLPM_FAULT_ACTOR_EXIT", "0")],
    );
    let out = run.finish(TIMEOUT);
    let err = out.failed();
    assert!(
        err.contains("actor 0 died 6 times in a row without delivering a batch")
            && err.contains("giving up"),
        "{err}"
    );
}

#[test]
fn a_slot_that_keeps_dying_is_retired_and_the_living_actor_makes_up_its_batches() {
    let sb = Sandbox::new();
    // Actor 0 exits at once every time (fault injection); slot 1 works. The restarts and
    // their backoffs take about 4 s; the run at least 80 × 256 ms (slot 1's two batches of
    // 256 steps waiting 0.5 ms each), so every restart happens before it ends, by construction.
    let iterations = 80;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let dir = sb.join("run");
    let run = sb.spawn_llpm_with_env(
        &train_args(
            "run",
            &steps,
            &["--actors", "2", "--set", "env.step_wall_s=0.0005"],
        ),
        &[("LLPM_FAULT_ACTOR_EXIT", "0")],
    );
    let out = run.finish(TIMEOUT);
    out.ok();
    assert!(out.stderr.contains("retiring it"), "{}", out.stderr);
    assert!(
        out.stderr.contains("restarting it in 250ms") && out.stderr.contains("restarting it in 2s"),
        "restarts back off:\n{}",
        out.stderr
    );
    // Every iteration still trained on its 2 batches, all from slot 1.
    let (header, rows) = check_counts(&dir, iterations, 2);
    assert_eq!(
        column(&header, &rows, "actor_restarts")[iterations - 1],
        5.0
    );
    assert_eq!(
        column(&header, &rows, "actor_slots_retired")[iterations - 1],
        1.0
    );
}

#[test]
fn twenty_kill_9_of_random_actors_at_random_moments_and_every_batch_is_counted_once() {
    let sb = Sandbox::new();
    let iterations = 400;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let dir = sb.join("run");
    // Each update pauses 60 ms, so the run (at least 24 s) outlives the kills (about 10 s)
    // however fast the machine trains, and every killed actor is restarted before it ends.
    let mut run = sb.spawn_llpm_with_env(
        &train_args("run", &steps, &["--actors", "2"]),
        &[("LLPM_FAULT_SLOW_UPDATE_MS", "60")],
    );
    wait_rows(&dir, 2, &mut run);
    // A seeded generator, so that a failure can be replayed: gaps of 0.1 to 0.9 s, and about
    // every fourth round a burst that kills every actor process at once.
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize
    };
    let mut kills = 0;
    let start = Instant::now();
    while kills < 20 {
        assert!(
            run.is_running() && start.elapsed() < Duration::from_secs(90),
            "the run ended or stalled after {kills} kills:\n{}",
            run.stderr()
        );
        let children = run.children();
        if children.is_empty() {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        }
        let burst = next() % 4 == 0;
        let one = next() % children.len();
        for (i, pid) in children.iter().enumerate() {
            // Only a living actor counts: one that already exited (a zombie the supervisor has
            // not reaped yet) needs no restart for this kill.
            if (burst || i == one) && alive(*pid) {
                util::kill(*pid, "KILL");
                kills += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(100 + (next() % 800) as u64));
    }
    let out = run.finish(TIMEOUT);
    out.ok();
    // Every iteration trained on exactly its 2 batches, and no batch was taken twice.
    let (header, rows) = check_counts(&dir, iterations, 2);
    let restarts = column(&header, &rows, "actor_restarts")[iterations - 1];
    assert!(restarts >= 20.0, "{restarts} restarts after {kills} kills");
    assert_eq!(
        column(&header, &rows, "batches_rejected")[iterations - 1],
        0.0
    );
}

#[test]
fn a_finished_gaifo_run_resumes_to_a_larger_budget_with_its_discriminator() {
    let sb = Sandbox::new();
    let dir = sb.join("run");
    let short = (4 * STEPS_PER_ITER).to_string();
    sb.llpm(&train_args("run", &short, &["--method", "gaifo"]))
        .ok();
    let before = std::fs::read(dir.join("policy.safetensors")).unwrap();
    // The checkpoint written at the end continues the run (learner, discriminator, counters).
    let longer = format!("train.total_steps={}", 8 * STEPS_PER_ITER);
    let out = sb.llpm(&["train", "--resume", "run", "--set", &longer]);
    out.ok();
    assert!(out.stderr.contains("after iteration 4"), "{}", out.stderr);
    let (header, rows) = check_counts(&dir, 8, 2);
    let disc = column(&header, &rows, "disc_loss");
    assert!(
        disc.iter().all(|v| v.is_finite()),
        "the discriminator trains on: {disc:?}"
    );
    // It goes on from where it was: a fresh discriminator's loss starts near its first
    // iteration's (seed 5: 1.16 at iteration 1, 0.79 at iteration 4, and 0.77 at iteration
    // 5 continued; about 1.1 with a new one), so the first resumed iteration's loss lies below
    // the midpoint of the first run's first and last, and the expert's mean D does not fall
    // back to its first iteration's.
    let d_expert = column(&header, &rows, "disc_d_expert");
    assert!(
        disc[4] < (disc[0] + disc[3]) / 2.0 && d_expert[4] > (d_expert[0] + d_expert[3]) / 2.0,
        "the resumed run's discriminator starts over: loss {disc:?}, mean D on the expert {d_expert:?}"
    );
    // Bit identity with an uninterrupted run cannot be asked of a resume: the actors' episodes
    // in progress are not checkpointed (the resumed actors start new ones), and the larger
    // budget changes the learning-rate schedule; learner/src/checkpoint/tests/resume.rs
    // checks that the discriminator's state comes back bit for bit.
    assert_ne!(
        std::fs::read(dir.join("policy.safetensors")).unwrap(),
        before
    );
}

#[test]
fn with_take_all_every_actor_of_a_fleet_trains_and_its_batches_are_not_wasted() {
    take_all_with_remote_actors("actors.max_lag=0");
}

#[test]
fn with_take_all_and_a_lag_the_versions_wait_for_the_fleet_and_its_batches_are_used() {
    // A lag window of 2, as docs/fleet.md advises: with 1 the batches of an actor starved of
    // CPU by the tests beside it fall 2 versions behind and go stale (llpm bench fleet).
    take_all_with_remote_actors("actors.max_lag=2");
}

/// One local and two remote actors, `take = "all"`, with `lag` set.
fn take_all_with_remote_actors(lag: &str) {
    let sb = Sandbox::new();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listen = format!("transport.zenoh.listen=[\"{endpoint}\"]");
    let iterations = 16;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    // One local actor and two remote ones for an iteration of 2 batches. Each vectorised step
    // waits 0.5 ms (a slow simulator): a batch takes at least 128 ms, so that collection, not
    // this machine's two cores, bounds the run.
    let mut learner = sb.spawn_llpm(&train_args(
        "run",
        &steps,
        &[
            "--set",
            "actors.local=1",
            "--set",
            &listen,
            "--set",
            "actors.take=\"all\"",
            "--set",
            "env.step_wall_s=0.0005",
            "--set",
            lag,
        ],
    ));
    let run_id = learner.run_id();
    let key = sb.join("run/weights.pub");
    let remote = |id: &str| {
        sb.spawn_llpm(&[
            "actor",
            "--run",
            &run_id,
            "--zenoh",
            &endpoint,
            "--id",
            id,
            "--log-dir",
            "remote",
            "--wait-s",
            "10",
            "--trust-key",
            key.to_str().unwrap(),
        ])
    };
    let actors = [remote("7"), remote("8")];
    let out = learner.finish(Duration::from_secs(120));
    let stdout = out.ok().to_owned();
    for actor in actors {
        actor.finish(Duration::from_secs(30)).ok();
    }
    let (header, rows) = metrics(&sb.join("run"));
    assert_eq!(rows.len(), iterations);
    let accepted = column(&header, &rows, "batches_accepted");
    let env_steps = column(&header, &rows, "env_steps");
    for i in 0..iterations {
        // Every batch of 4 envs × 256 steps is counted in the env steps.
        assert_eq!(env_steps[i], accepted[i] * 1024.0, "row {i}");
    }
    // The fixed scheme takes 2 batches an iteration; here the third actor's are trained on as
    // well, from the iterations after it joined.
    let total = accepted[iterations - 1];
    assert!(
        total >= (3 * iterations - 4) as f64,
        "{total} batches in {iterations} iterations"
    );
    let stale = column(&header, &rows, "batches_stale")[iterations - 1];
    assert!(stale <= 2.0, "{stale} stale batches");
    let used = column(&header, &rows, "steps_used_fraction")[iterations - 1];
    eprintln!("take = all, {lag}: {total} batches trained on in {iterations} iterations, {stale} stale, {used} used");
    assert!(used >= 0.9, "used {used}");
    assert!(stdout.contains("trained on"), "{stdout}");
}

#[test]
fn bench_fleet_prints_a_row_per_fleet_size_and_scheme() {
    let sb = Sandbox::new();
    // 2 schemes × 2 lags × 2 sizes, then 2 fan-out measurements: a router port each.
    let port = util::free_ports(10).to_string();
    let args = [
        "bench",
        "fleet",
        "--actors",
        "1,2",
        "--iterations",
        "3",
        "--step-wall-ms",
        "0.2",
        "--max-lag",
        "0,1",
        "--port",
        &port,
    ];
    let out = sb.llpm(&args).ok().to_owned();
    let rows: Vec<Vec<&str>> = out
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|cells| cells.len() == 9 && cells[0].parse::<usize>().is_ok())
        .collect();
    let keys: Vec<(&str, &str, &str)> = rows.iter().map(|r| (r[0], r[1], r[2])).collect();
    let mut want = Vec::new();
    for take in ["fixed", "all"] {
        for lag in ["0", "1"] {
            want.extend([("1", take, lag), ("2", take, lag)]);
        }
    }
    assert_eq!(keys, want, "{out}");
    // One actor: every batch is used whatever the scheme.
    assert_eq!(rows[0][5], "100.0%", "{out}");
    // The fan-out of the run's weights message to 1 and 2 subscribers through a router.
    let fanout: Vec<Vec<f64>> = out
        .lines()
        .skip_while(|l| !l.starts_with("weights fan-out"))
        .filter_map(|l| {
            let cells: Option<Vec<f64>> = l.split_whitespace().map(|c| c.parse().ok()).collect();
            cells.filter(|c| c.len() == 3)
        })
        .collect();
    assert_eq!(fanout.len(), 2, "{out}");
    for (row, n) in fanout.iter().zip([1.0, 2.0]) {
        assert_eq!(row[0], n, "{out}");
        assert!(
            row[1] > 0.0 && row[1] <= row[2] && row[2] < 10_000.0,
            "{out}"
        );
    }
    let bytes: usize = out
        .split("a message of ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|b| b.parse().ok())
        .unwrap_or_else(|| panic!("no message size:\n{out}"));
    assert!(bytes > 10_000, "the car's weights message is {bytes} bytes");
    let err = sb
        .llpm(&["bench", "fleet", "--take", "some"])
        .failed()
        .to_owned();
    assert!(err.contains("expected fixed or all"), "{err}");
}
