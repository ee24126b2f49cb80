//! Authenticated Zenoh on loopback: a learner listening on `tls/` with the certificates of
//! `llpm certs`, remote actors with the right certificate, with one of another CA, with a
//! valid certificate of the wrong role, and a plain-TCP peer. Every test has its own ports,
//! certificates and run id, so the tests can run side by side on 2 cores.

mod util;

use std::path::Path;
use std::time::{Duration, Instant};

use llpm_core::certs::{tls_in_dir, CertsOptions};
use llpm_transport::net::{refusals, NetSession, Role, TlsConfig, ZenohConfig};
use util::{free_port, read_csv, Sandbox, TIMEOUT};

/// Steps per iteration of the car config: 2 batches × 4 envs × 256 steps.
const STEPS_PER_ITER: usize = 2048;

/// How long a refused actor waits for weights before it gives up.
const REFUSED_WAIT_S: &str = "4";

/// Writes `llpm certs` files (with a certificate for car 1) into `sb/name` (the CA key into
/// `sb/name-ca`).
fn certs(sb: &Sandbox, name: &str) -> std::path::PathBuf {
    let dir = sb.join(name);
    llpm_core::certs::write(&CertsOptions {
        cars: vec![1],
        // Ours, and those of the SLURM recipe's actor tasks.
        actors: "0-15,100-101".parse().unwrap(),
        ..CertsOptions::new(&dir)
    })
    .unwrap_or_else(|e| panic!("llpm certs {dir:?}: {e:#}"));
    dir
}

/// `--set transport.zenoh={listen=["tls/..."], tls={...}}` for a learner with `dir`'s files.
fn tls_learner_set(endpoint: &str, dir: &Path) -> String {
    let tls = tls_in_dir(dir, Role::Learner);
    format!(
        "transport.zenoh={{listen=[\"{endpoint}\"], tls={{root_ca={:?}, certificate={:?}, key={:?}}}}}",
        tls.root_ca, tls.certificate, tls.key
    )
}

/// `llpm train` on the car with one local actor, so every iteration needs a second batch:
/// from the remote actor, or after `stall_timeout_s` from the local one again.
fn train_args<'a>(steps: &'a str, zenoh: &'a str, stall: &'a str) -> Vec<&'a str> {
    vec![
        "train",
        "--env",
        "car",
        "--seed",
        "5",
        "--run-dir",
        "run",
        "--steps",
        steps,
        "--set",
        "train.eval_episodes=3",
        "--set",
        "proxy.updates=200",
        "--set",
        "actors.local=1",
        // The synchronous fixed take (not the fleet's default, take = "all"): an iteration
        // waits for its second batch.
        "--set",
        "actors.take=\"fixed\"",
        "--set",
        "actors.max_lag=0",
        "--set",
        stall,
        "--set",
        zenoh,
    ]
}

/// The run id in a learner's log (`(run <16 hex digits>`).
fn learner_run_id(stderr: &str) -> &str {
    let at = stderr.find("(run ").expect("the learner logs its run id") + 5;
    &stderr[at..at + 16]
}

/// Records zenoh's failed links in this test process (`refusals::recent`), once.
fn record_refusals() {
    use tracing_subscriber::layer::SubscriberExt as _;
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let subscriber =
            tracing_subscriber::registry().with(refusals::RefusalLayer::new(false).filtered());
        tracing::subscriber::set_global_default(subscriber).expect("the first subscriber");
    });
}

/// Waits up to 20 s until a connection to `endpoint` failed with a reason containing `why`;
/// returns the reason.
fn wait_refusal(endpoint: &str, why: &str) -> String {
    let start = Instant::now();
    loop {
        let found = refusals::recent().into_iter().find(|r| {
            r.kind == refusals::RefusalKind::Connect
                && r.endpoint.as_deref() == Some(endpoint)
                && r.reason.contains(why)
        });
        if let Some(refusal) = found {
            return refusal.reason;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no connection to {endpoint} failed with {why:?} within 20 s: {:?}",
            refusals::recent()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The last row's value of `name` in `run/metrics.csv`, and the number of rows.
fn last(sb: &Sandbox, name: &str) -> (f64, usize) {
    let (header, rows) = read_csv(&sb.join("run/metrics.csv"));
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    let row = rows.last().expect("at least one metrics row");
    (row[i].parse().expect("a number"), rows.len())
}

/// A learner listening on TLS, and one `llpm actor` with `actor_tls` flags: returns the
/// learner's and the actor's results after both exit, and the endpoint. A refused actor
/// (`wait_s` = [`REFUSED_WAIT_S`]) starts once the learner's first iteration is done, so that
/// its weights are out and it keeps publishing for as long as the actor waits (its stall
/// timeout of 2 s makes every iteration without the remote actor's batch last 2 s at least).
fn learner_and_actor(
    sb: &Sandbox,
    learner_dir: &Path,
    iterations: usize,
    stall: &str,
    actor_tls: &[&str],
    wait_s: &str,
) -> (util::Run, util::Run, String) {
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let zenoh = tls_learner_set(&endpoint, learner_dir);
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let mut learner = sb.spawn_llpm(&train_args(&steps, &zenoh, stall));
    let run_id = learner.run_id();
    if wait_s == REFUSED_WAIT_S {
        let metrics = sb.join("run/metrics.csv");
        learner.wait_for("the first iteration", TIMEOUT, |_| {
            std::fs::read_to_string(&metrics)
                .is_ok_and(|t| t.lines().count() >= 2)
                .then_some(())
        });
    }
    let mut args = vec![
        "actor",
        "--run",
        &run_id,
        "--zenoh",
        &endpoint,
        "--id",
        "7",
        "--log-dir",
        "remote",
        "--wait-s",
        wait_s,
    ];
    args.extend_from_slice(actor_tls);
    let actor = sb.spawn_llpm(&args);
    let learner = learner.finish(TIMEOUT);
    let actor = actor.finish(Duration::from_secs(60));
    (learner, actor, endpoint)
}

#[test]
fn a_remote_actor_over_mutual_tls_contributes_batches() {
    let sb = Sandbox::new();
    let dir = certs(&sb, "certs");
    let tls_dir = dir.to_str().unwrap();
    let iterations = 6;
    // A long stall timeout: every second batch must come from the remote actor.
    let (learner, actor, _) = learner_and_actor(
        &sb,
        &dir,
        iterations,
        "transport.stall_timeout_s=60",
        &["--tls-dir", tls_dir],
        "10",
    );
    learner.ok();
    actor.ok();
    assert!(
        !learner.stderr.contains("unauthenticated"),
        "a TLS learner warns of plain TCP:\n{}",
        learner.stderr
    );
    let (remote, rows) = last(&sb, "batches_remote");
    assert_eq!(rows, iterations);
    assert_eq!(
        remote, iterations as f64,
        "every iteration's second batch is the TLS actor's:\n{}",
        actor.stderr
    );
    // The scheme the config asked for (the fleet's default scheme is checked by the SLURM
    // recipe's test, whose config sets none).
    check_scheme(&sb, &learner.stderr, "fixed", 0);
}

/// The run in `run/` said its collection scheme, `take` and `max_lag` with remote actors, in
/// its log (`stderr`) and in summary.json.
fn check_scheme(sb: &Sandbox, stderr: &str, take: &str, max_lag: u64) {
    assert!(
        stderr.contains(&format!(
            "collection scheme: take = \"{take}\", max_lag = {max_lag}"
        )),
        "{stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sb.join("run/summary.json")).unwrap())
            .unwrap();
    assert_eq!(
        summary["collection"],
        serde_json::json!({"take": take, "max_lag": max_lag, "remote_actors": true})
    );
}

#[test]
fn an_actor_with_a_certificate_of_another_ca_is_refused_and_the_run_goes_on() {
    let sb = Sandbox::new();
    let ours = certs(&sb, "ours");
    let theirs = certs(&sb, "theirs");
    // The CA certificate is public: the intruder trusts ours, but holds a certificate (with
    // the right common name) of its own CA.
    let ca = ours.join("ca.pem").to_str().unwrap().to_owned();
    let file = |name: &str| theirs.join(name).to_str().unwrap().to_owned();
    let (cert, key) = (file("actor-7.pem"), file("actor-7.key"));
    let iterations = 6;
    let (learner, actor, endpoint) = learner_and_actor(
        &sb,
        &ours,
        iterations,
        "transport.stall_timeout_s=2",
        &["--tls-ca", &ca, "--tls-cert", &cert, "--tls-key", &key],
        REFUSED_WAIT_S,
    );
    learner.ok();
    // The refusal itself, on both sides: the learner refused the certificate at the
    // handshake, and the actor was told so (it never had a peer).
    let err = actor.failed();
    assert!(
        err.contains(&format!(
            "no weights from the learner of run {} within {REFUSED_WAIT_S}s; no Zenoh peer connected; \
             the last attempt: could not connect to {endpoint}: received fatal alert",
            learner_run_id(&learner.stderr)
        )),
        "{err}"
    );
    assert!(
        learner
            .stderr
            .contains("WARN zenoh: refused an incoming connection: invalid peer certificate"),
        "{}",
        learner.stderr
    );
    let (remote, rows) = last(&sb, "batches_remote");
    assert_eq!(rows, iterations, "the learner's run is unaffected");
    assert_eq!(remote, 0.0, "a batch came from the foreign actor");
    assert_eq!(last(&sb, "batches_rejected").0, 0.0);
}

#[test]
fn a_valid_certificate_of_the_wrong_role_is_denied_by_the_access_control() {
    let sb = Sandbox::new();
    let dir = certs(&sb, "certs");
    let file = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    let (ca, cert, key) = (file("ca.pem"), file("car-1.pem"), file("car-1.key"));
    // The actor starts after the learner's first iteration, and the learner's 5 more
    // iterations of at least 2 s each outlast the actor's wait of 4 s.
    let iterations = 6;
    let (learner, actor, _) = learner_and_actor(
        &sb,
        &dir,
        iterations,
        "transport.stall_timeout_s=2",
        &["--tls-ca", &ca, "--tls-cert", &cert, "--tls-key", &key],
        REFUSED_WAIT_S,
    );
    learner.ok();
    // The refusal is the access control's: the TLS link was up when the actor gave up, and
    // nothing came through it.
    let err = actor.failed();
    assert!(
        err.contains(&format!(
            "no weights from the learner of run {} within {REFUSED_WAIT_S}s; connected to 1 Zenoh peer, which sent none",
            learner_run_id(&learner.stderr)
        )),
        "{err}"
    );
    assert!(
        !learner.stderr.contains("refused an incoming connection"),
        "the TLS handshake of a certificate of our CA failed:\n{}",
        learner.stderr
    );
    let (remote, rows) = last(&sb, "batches_remote");
    assert_eq!(rows, iterations);
    assert_eq!(remote, 0.0, "the learner took batches from llpm-car-1");
}

/// A session of `role` with `tls` (or plain TCP) connecting to `endpoint`.
fn connect(role: Role, endpoint: &str, tls: Option<TlsConfig>, run: &str) -> NetSession {
    let config = ZenohConfig {
        connect: vec![endpoint.to_owned()],
        tls,
        ..ZenohConfig::default()
    };
    NetSession::open(&config, role, run).unwrap_or_else(|e| panic!("open {config:?}: {e}"))
}

/// Waits up to `timeout` for `session` to have `peers` peers; returns the time it took.
fn wait_peers(session: &NetSession, peers: usize, timeout: Duration, what: &str) -> Duration {
    let start = Instant::now();
    while session.connected_peers() != peers {
        assert!(
            start.elapsed() < timeout,
            "{what}: {} peers after {timeout:?}, expected {peers}",
            session.connected_peers()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    start.elapsed()
}

#[test]
fn only_peers_with_a_certificate_of_the_same_ca_connect_to_a_tls_endpoint() {
    let sb = Sandbox::new();
    let ours = certs(&sb, "ours");
    let theirs = certs(&sb, "theirs");
    record_refusals();
    let run = format!("tls{:x}", std::process::id());
    let port = free_port();
    let learner = NetSession::open(
        &ZenohConfig {
            listen: vec![format!("tls/127.0.0.1:{port}")],
            tls: Some(tls_in_dir(&ours, Role::Learner)),
            ..ZenohConfig::default()
        },
        Role::Learner,
        &run,
    )
    .expect("the TLS learner session opens");

    let plain_endpoint = format!("tcp/127.0.0.1:{port}");
    let plain = connect(Role::Actor(7), &plain_endpoint, None, &run);
    let tls_endpoint = format!("tls/127.0.0.1:{port}");
    let foreign = connect(
        Role::Actor(7),
        &tls_endpoint,
        Some(tls_in_dir(&theirs, Role::Actor(7))),
        &run,
    );
    // Trusting our (public) CA certificate is not enough: the learner checks the client's.
    let intruder = connect(
        Role::Actor(7),
        &tls_endpoint,
        Some(TlsConfig {
            root_ca: ours.join("ca.pem"),
            ..tls_in_dir(&theirs, Role::Actor(7))
        }),
        &run,
    );
    // Each was refused at the link (peers retry in the background: these are their first
    // failed attempts, or later ones).
    wait_refusal(&plain_endpoint, "");
    // The foreign actor refused the learner's certificate, the learner the intruder's.
    wait_refusal(&tls_endpoint, "invalid peer certificate");
    wait_refusal(&tls_endpoint, "received fatal alert");
    assert_eq!(
        intruder.connected_peers(),
        0,
        "a client certificate of another CA was accepted"
    );
    assert_eq!(plain.connected_peers(), 0, "a plain TCP peer connected");
    assert_eq!(
        foreign.connected_peers(),
        0,
        "a peer of another CA connected"
    );
    assert_eq!(learner.connected_peers(), 0);

    let start = Instant::now();
    let actor = connect(
        Role::Actor(7),
        &tls_endpoint,
        Some(tls_in_dir(&ours, Role::Actor(7))),
        &run,
    );
    wait_peers(&actor, 1, Duration::from_secs(20), "the actor of our CA");
    eprintln!("TLS session open and connected in {:?}", start.elapsed());
    wait_peers(&learner, 1, Duration::from_secs(20), "the learner");
}

#[test]
fn learner_and_actor_meet_through_an_llpm_router_over_mutual_tls() {
    let sb = Sandbox::new();
    let dir = certs(&sb, "certs");
    let tls_dir = dir.to_str().unwrap();
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let mut router = sb.spawn_llpm(&["router", "--listen", &endpoint, "--tls-dir", tls_dir]);
    router.wait_for("the router to listen", TIMEOUT, |_| {
        std::net::TcpStream::connect(("127.0.0.1", port))
            .ok()
            .map(|_| ())
    });
    let tls = tls_in_dir(&dir, Role::Learner);
    let zenoh = format!(
        "transport.zenoh={{mode=\"client\", connect=[\"{endpoint}\"], tls={{root_ca={:?}, certificate={:?}, key={:?}}}}}",
        tls.root_ca, tls.certificate, tls.key
    );
    let iterations = 6;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    // The synchronous fixed take (a run with remote actors defaults to "all"): exactly one
    // batch per iteration from the router.
    let mut args = train_args(&steps, &zenoh, "transport.stall_timeout_s=60");
    args.extend([
        "--set",
        "actors.take=\"fixed\"",
        "--set",
        "actors.max_lag=0",
    ]);
    let mut learner = sb.spawn_llpm(&args);
    let run_id = learner.run_id();
    let actor = sb.spawn_llpm(&[
        "actor",
        "--run",
        &run_id,
        "--zenoh-client",
        "--zenoh",
        &endpoint,
        "--tls-dir",
        tls_dir,
        "--id",
        "4",
        "--log-dir",
        "remote",
        "--wait-s",
        "10",
        "--trust-key",
        "run/weights.pub",
    ]);
    let learner = learner.finish(TIMEOUT);
    let actor = actor.finish(Duration::from_secs(60));
    learner.ok();
    actor.ok();
    let (remote, rows) = last(&sb, "batches_remote");
    assert_eq!(rows, iterations);
    // A long stall timeout: every iteration's second batch came through the router.
    assert_eq!(
        remote, iterations as f64,
        "batches through the router:\n{}\n{}",
        learner.stderr, actor.stderr
    );
    drop(router);
}

/// Stand-ins for SLURM's `srun` (runs the step here: one process for a step on the head node,
/// as `exec` so that its pid is the command's; for the step on the other nodes, the one with
/// `--exclude`, `SHIM_TASKS` tasks with their `SLURM_PROCID`, as `--ntasks-per-node` would)
/// and `scontrol show hostnames` (this machine, twice).
const SRUN_SHIM: &str = r#"#!/usr/bin/env bash
tasks=1
while [ $# -gt 0 ]; do
  case "$1" in
    -w) shift 2 ;;
    --exclude=*) tasks=${SHIM_TASKS:-2}; shift ;;
    -*) shift ;;
    *) break ;;
  esac
done
if [ "$tasks" = 1 ]; then SLURM_PROCID=0 exec "$@"; fi
pids=()
for i in $(seq 0 $((tasks - 1))); do SLURM_PROCID=$i "$@" & pids+=($!); done
wait "${pids[@]}"
"#;
const SCONTROL_SHIM: &str = "#!/usr/bin/env bash\necho localhost; echo localhost\n";

#[test]
fn the_slurm_recipe_runs_on_one_machine_with_stand_ins_for_srun() {
    use std::os::unix::fs::PermissionsExt;
    let sb = Sandbox::new();
    certs(&sb, "certs");
    std::fs::create_dir_all(sb.join("bin")).unwrap();
    for (name, text) in [("srun", SRUN_SHIM), ("scontrol", SCONTROL_SHIM)] {
        let path = sb.write(&format!("bin/{name}"), text);
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let port = free_port();
    // The config of docs/fleet.md's learner, on the car, small.
    let car = std::fs::read_to_string(util::repo_root().join("configs/car.toml")).unwrap();
    // Each vectorised step of the learner's own actor waits 10 ms (an iteration about 5 s):
    // with take = "all" the run does not end before the actor tasks have joined.
    let car = car
        .replace(
            "total_steps = 300000",
            "total_steps = 12288\neval_episodes = 3",
        )
        .replacen("[env]\n", "[env]\nstep_wall_s = 0.01\n", 1);
    let config = format!(
        "{car}\n[proxy]\nupdates = 200\n\n[actors]\nlocal = 1\n\n[transport]\nstall_timeout_s = 60\n\n\
         [transport.zenoh]\nmode = \"client\"\nconnect = [\"tls/localhost:{port}\"]\n\
         tls = {{ root_ca = \"certs/ca.pem\", certificate = \"certs/learner.pem\", key = \"certs/learner.key\" }}\n"
    );
    sb.write("fleet.toml", &config);
    let path = format!(
        "{}:{}",
        sb.join("bin").display(),
        std::env::var("PATH").unwrap()
    );
    let port = port.to_string();
    let script = util::repo_root().join("tools/slurm_fleet.sh");
    let job = sb.spawn_program(
        Path::new("bash"),
        &[script.to_str().unwrap(), "fleet.toml", "run"],
        &[
            ("PATH", &path),
            ("LLPM", env!("CARGO_BIN_EXE_llpm")),
            ("LLPM_ROUTER_PORT", &port),
            ("LLPM_ACTOR_WAIT_S", "5"),
            ("SLURM_JOB_NODELIST", "node[0-1]"),
        ],
    );
    let out = job.finish(Duration::from_secs(240));
    out.ok();
    let (remote, rows) = last(&sb, "batches_remote");
    assert_eq!(rows, 6, "iterations:\n{}", out.stderr);
    // Remote actors may join and the config sets no scheme: the fleet's.
    check_scheme(&sb, &out.stderr, "all", 2);
    // One local actor, an iteration takes every batch of the fleet (take = "all"): the two
    // actor tasks' batches came through the router over mutual TLS (they join a few seconds
    // into the run, so they deliver a few of its batches, not a share of each iteration).
    assert!(
        remote >= 2.0,
        "{remote} batches from the actor tasks:\n{}",
        out.stderr
    );
    for id in ["100", "101"] {
        assert!(
            sb.join(&format!("run/actors/actor-{id}.mcap")).exists(),
            "actor {id} logged nothing:\n{}",
            out.stderr
        );
    }
}

/// Every command that opens a Zenoh session refuses a plain `tcp/` endpoint beyond loopback
/// when it reads its configuration, before any traffic, naming the endpoint and the way out.
/// `tcp/0.0.0.0` is the endpoint: listening there sends nothing, and a connection to it (were
/// the check gone) stays on this machine.
#[test]
fn plain_tcp_beyond_loopback_is_refused_by_every_command_before_any_traffic() {
    let sb = Sandbox::new();
    let port = free_port();
    let exposed = format!("tcp/0.0.0.0:{port}");
    let key = "00".repeat(32);
    sb.llpm(&["keygen", "op.key"]).ok();
    let car_config = util::repo_root().join("configs/car-hardware.toml");
    let car_config = car_config.to_str().unwrap();
    let commands: Vec<Vec<&str>> = vec![
        vec![
            "train",
            "--env",
            "car",
            "--steps",
            "2048",
            "--run-dir",
            "run",
            "--listen",
            &exposed,
        ],
        vec![
            "actor",
            "--run",
            "0123456789abcdef",
            "--id",
            "3",
            "--zenoh",
            &exposed,
        ],
        vec!["router", "--listen", &exposed],
        vec![
            "car-control",
            "--car",
            "1",
            "estop",
            "--key",
            "op.key",
            "--connect",
            &exposed,
        ],
        vec![
            "car",
            "--config",
            car_config,
            "--car",
            "1",
            "--trust-key",
            &key,
            "--state-dir",
            "car-state",
            "--listen",
            &exposed,
            "--max-cycles",
            "1",
        ],
    ];
    for args in commands {
        let out = sb.spawn_llpm(&args).finish(Duration::from_secs(60));
        let err = out.failed();
        assert!(
            err.contains(&format!("refusing the plain tcp/ endpoint \"{exposed}\""))
                && err.contains("--insecure")
                && err.contains("llpm certs"),
            "`llpm {}`:\n{err}",
            args[0]
        );
    }
    assert!(
        !sb.join("run/metrics.csv").exists() && !sb.join("run/proxy.safetensors").exists(),
        "the learner started training before it refused"
    );
    // --insecure is the way out: one loud warning, then the router runs.
    let mut router = sb.spawn_llpm(&["router", "--listen", &exposed, "--insecure"]);
    router.wait_for("the insecure warning", TIMEOUT, |err| {
        err.contains("INSECURE (--insecure)").then_some(())
    });
    assert_eq!(router.stderr().matches("INSECURE").count(), 1);
}

/// Actor 7, certified, tries to speak for actor 4: a process of it publishes as `--id 4` (on
/// actor 4's key: access control drops it), and a session of it publishes on its own key
/// batches whose header claims actor 4 with sequence numbers ahead of actor 4's (the learner
/// rejects them naming why). Neither is trained on, and actor 4's own batches are all taken:
/// none counted lost, none a duplicate.
#[test]
fn a_certified_actor_claiming_another_actors_id_gets_nothing_trained() {
    let sb = Sandbox::new();
    let dir = certs(&sb, "certs");
    let file = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let zenoh = tls_learner_set(&endpoint, &dir);
    let iterations = 6;
    let steps = (iterations * STEPS_PER_ITER).to_string();
    let mut learner = sb.spawn_llpm(&train_args(&steps, &zenoh, "transport.stall_timeout_s=60"));
    let run = learner.run_id();
    let run_id = u64::from_str_radix(&run, 16).unwrap();

    // Actor 7's own session, on its own key, claiming actor 4 with every second sequence
    // number from 0: were they admitted, actor 4's real batches 0, 2, 4, ... would be
    // duplicates and 1, 3, 5, ... counted lost.
    let forger = connect(
        Role::Actor(7),
        &endpoint,
        Some(tls_in_dir(&dir, Role::Actor(7))),
        &run,
    );
    let publisher = forger.rollout_publisher(7).unwrap();
    assert!(
        publisher.wait_for_subscribers(TIMEOUT),
        "the learner's rollout subscriber, seen by actor 7"
    );
    let layout = llpm_transport::RolloutLayout {
        steps: 256,
        envs: 4,
        obs_dim: 4,
        act_dim: 2,
    };
    let forged = 5;
    for k in 0..forged {
        let mut header = llpm_transport::RolloutHeader::new(run_id, 4, 0, layout);
        header.batch_seq = 2 * k;
        let body = vec![0.0f32; layout.body_len()];
        let mut bytes = Vec::new();
        llpm_transport::encode_rollout(&header, &body, &mut bytes);
        publisher.put(&bytes).unwrap();
    }
    // Actor 7's certificate in a process that says it is actor 4.
    let ca = file("ca.pem");
    let (cert7, key7) = (file("actor-7.pem"), file("actor-7.key"));
    let impostor = sb.spawn_llpm(&[
        "actor",
        "--run",
        &run,
        "--zenoh",
        &endpoint,
        "--id",
        "4",
        "--log-dir",
        "impostor",
        "--wait-s",
        "10",
        "--tls-ca",
        &ca,
        "--tls-cert",
        &cert7,
        "--tls-key",
        &key7,
    ]);
    let tls_dir = dir.to_str().unwrap();
    let victim = sb.spawn_llpm(&[
        "actor",
        "--run",
        &run,
        "--zenoh",
        &endpoint,
        "--id",
        "4",
        "--log-dir",
        "remote",
        "--wait-s",
        "10",
        "--tls-dir",
        tls_dir,
    ]);
    let learner = learner.finish(TIMEOUT);
    learner.ok();
    victim.finish(Duration::from_secs(60)).ok();
    let _ = impostor.finish(Duration::from_secs(60));
    assert_eq!(
        learner
            .stderr
            .matches("its header claims actor 4, but it came on the key of actor 7")
            .count(),
        forged as usize,
        "every forged batch is rejected with its reason:\n{}",
        learner.stderr
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sb.join("run/summary.json")).unwrap())
            .unwrap();
    let t = &summary["transport"];
    assert_eq!(t["rejected"], forged, "only the forged batches: {t}");
    assert_eq!(t["lost"], 0, "actor 4's sequence numbers are intact: {t}");
    let (remote, rows) = last(&sb, "batches_remote");
    assert_eq!(rows, iterations);
    // A long stall timeout: every iteration took a batch of actor 4, the only remote one.
    assert!(remote >= iterations as f64, "{remote}:\n{}", learner.stderr);
}

/// `llpm certs --days N` writes certificates valid from yesterday for N days, and a peer
/// refuses one that has expired: two sessions holding certificates of one CA that expired
/// a week ago never connect, where the same sessions with fresh certificates do.
#[test]
fn an_expired_certificate_is_refused_at_the_handshake() {
    let sb = Sandbox::new();
    let today = (std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs()
        / 86_400) as i64;
    let date = |days_ago: i64| {
        let out = std::process::Command::new("date")
            .args(["-u", "-d", &format!("{days_ago} days ago"), "+%F"])
            .output()
            .expect("date");
        String::from_utf8(out.stdout).unwrap().trim().to_owned()
    };
    // The command line: one day, until the midnight after tomorrow.
    let out = sb.llpm(&["certs", "fresh", "--days", "1", "--actors", "7"]);
    let printed = out.ok();
    assert!(
        printed.contains(&format!("valid until {} 00:00 UTC", date(-2))),
        "{printed}"
    );
    let expired = sb.join("expired");
    let report = llpm_core::certs::write(&CertsOptions {
        actors: "7".parse().unwrap(),
        valid_from_day: Some(today - 10),
        days: 3,
        ..CertsOptions::new(&expired)
    })
    .unwrap();
    assert_eq!(report.valid_until, date(5));
    record_refusals();
    let run = format!("exp{:x}", std::process::id());
    for (dir, should_connect) in [(&expired, false), (&sb.join("fresh"), true)] {
        let port = free_port();
        let learner = NetSession::open(
            &ZenohConfig {
                listen: vec![format!("tls/127.0.0.1:{port}")],
                tls: Some(tls_in_dir(dir, Role::Learner)),
                ..ZenohConfig::default()
            },
            Role::Learner,
            &run,
        )
        .expect("the learner session opens");
        let endpoint = format!("tls/127.0.0.1:{port}");
        let actor = connect(
            Role::Actor(7),
            &endpoint,
            Some(tls_in_dir(dir, Role::Actor(7))),
            &run,
        );
        if should_connect {
            wait_peers(&actor, 1, Duration::from_secs(20), "the fresh certificates");
        } else {
            // The actor refused the learner's certificate for its date.
            wait_refusal(&endpoint, "invalid peer certificate: certificate expired");
            assert_eq!(
                actor.connected_peers(),
                0,
                "an expired certificate connected"
            );
            assert_eq!(learner.connected_peers(), 0);
        }
    }
}
