//! The robot-car runtime as real processes: `llpm car` (simulated vehicle, or the Python bridge
//! over Zenoh), `llpm push`, and an operator session in the test that sends hostile policies,
//! e-stops and resumes and reads the car's status and telemetry over loopback Zenoh.

#[path = "util/foxglove_client.rs"]
mod foxglove_client;
mod util;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use llpm_deploy::{encode_policy_update, CarDescriptor, Control, ControlMsg, VehicleParams};
use llpm_nn::TensorFile;
use llpm_sim::car::CarParams;
use llpm_transport::net::{NetSession, Role, Subscription, TlsConfig, ZenohConfig};
use llpm_transport::signing::WeightsSigner;
use serde_json::Value;
use util::{free_port, json, python3, repo_root, Background, Sandbox};

const WAIT: Duration = Duration::from_secs(30);

/// A car policy trained in the sandbox (car-hardware-ii, ~5 s), and a signing key pair.
fn trained(sb: &Sandbox) -> PathBuf {
    let config = repo_root().join("configs/car-hardware-ii.toml");
    sb.llpm(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--seed",
        "0",
        "--run-dir",
        "run",
    ])
    .ok();
    sb.llpm(&["keygen", "key"]).ok();
    sb.join("run/policy.safetensors")
}

/// The test's operator session: listens on `port`, records the car's status and telemetry.
struct Operator {
    session: NetSession,
    status: Arc<Mutex<Vec<Value>>>,
    telemetry: Arc<Mutex<Vec<Value>>>,
    _subs: Vec<Subscription>,
    car: u32,
}

impl Operator {
    fn listen(car: u32, port: u16) -> Self {
        Self::listen_on(car, &format!("tcp/127.0.0.1:{port}"), None)
    }

    /// Listens on `endpoint`, with mutual TLS when `tls` is given (the learner's certificate).
    fn listen_on(car: u32, endpoint: &str, tls: Option<TlsConfig>) -> Self {
        let config = ZenohConfig {
            listen: vec![endpoint.to_owned()],
            tls,
            ..ZenohConfig::default()
        };
        let session = NetSession::open(&config, Role::CarOperator(car), "car").unwrap();
        let record = |rest: &str| {
            let list = Arc::new(Mutex::new(Vec::new()));
            let into = Arc::clone(&list);
            let sub = session
                .subscribe_to(&format!("{car}/{rest}"), move |p| {
                    into.lock()
                        .unwrap()
                        .push(serde_json::from_slice(&p.to_vec()).unwrap());
                })
                .unwrap();
            (list, sub)
        };
        let (status, s1) = record("status");
        let (telemetry, s2) = record("telemetry");
        Self {
            session,
            status,
            telemetry,
            _subs: vec![s1, s2],
            car,
        }
    }

    /// Puts raw bytes on `llpm/car/<id>/<rest>` once the car subscribes.
    fn put(&self, rest: &str, bytes: &[u8]) {
        let publisher = self
            .session
            .publisher(&format!("{}/{rest}", self.car))
            .unwrap();
        assert!(
            publisher.wait_for_subscribers(WAIT),
            "the car never subscribed to {rest}"
        );
        publisher.put(bytes).unwrap();
    }

    /// Waits for a status event that `pred` accepts, returning it.
    fn status_where(&self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        wait_in(&self.status, what, pred)
    }

    /// Waits for a telemetry record that `pred` accepts.
    fn telemetry_where(&self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        wait_in(&self.telemetry, what, pred)
    }

    fn cycle_now(&self) -> u64 {
        let t = self.telemetry.lock().unwrap();
        t.last().map_or(0, |v| v["cycle"].as_u64().unwrap())
    }
}

fn wait_in(list: &Mutex<Vec<Value>>, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        if let Some(v) = list.lock().unwrap().iter().find(|v| pred(v)) {
            return v.clone();
        }
        assert!(
            start.elapsed() < WAIT,
            "no {what} within {WAIT:?}; got {:?}",
            list.lock()
                .unwrap()
                .iter()
                .rev()
                .take(5)
                .collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts `llpm car` connecting to the operator on `port` and listening on its own port
/// (for `llpm push` and the bridge), which it returns.
fn spawn_car(sb: &Sandbox, car: u32, port: u16, extra: &[&str]) -> (Background, u16) {
    spawn_car_over(sb, car, port, "tcp", extra, &[])
}

/// [`spawn_car`] with the endpoints' `scheme` (`tcp` or `tls`).
fn spawn_car_over(
    sb: &Sandbox,
    car: u32,
    port: u16,
    scheme: &str,
    extra: &[&str],
    envs: &[(&str, &str)],
) -> (Background, u16) {
    let own = free_port();
    let config = repo_root().join("configs/car-hardware-ii.toml");
    let mut args: Vec<String> = [
        "car",
        "--config",
        config.to_str().unwrap(),
        "--period",
        "0.05",
        "--trust-key",
        "key.pub",
        "--state-dir",
        "state",
        "--log-dir",
        "logs",
    ]
    .map(String::from)
    .into();
    args.extend(["--car".into(), car.to_string()]);
    args.extend(["--connect".into(), format!("{scheme}/127.0.0.1:{port}")]);
    args.extend(["--listen".into(), format!("{scheme}/127.0.0.1:{own}")]);
    args.extend(extra.iter().map(|s| s.to_string()));
    (sb.spawn_llpm_with_env(&args, envs), own)
}

/// `llpm push --car CAR run/policy.safetensors --key key --connect ENDPOINT` plus `extra`.
fn push(sb: &Sandbox, car: u32, endpoint: &str, extra: &[&str]) -> util::Run {
    let car = car.to_string();
    let mut args = vec![
        "push",
        "--car",
        &car,
        "run/policy.safetensors",
        "--key",
        "key",
    ];
    args.extend(["--connect", endpoint]);
    args.extend_from_slice(extra);
    sb.llpm(&args)
}

fn hardware() -> VehicleParams {
    VehicleParams::of(&CarParams::hardware())
}

/// The sandbox's signing key (as `llpm keygen` wrote it).
fn signer(sb: &Sandbox) -> WeightsSigner {
    let text = std::fs::read_to_string(sb.join("key")).unwrap();
    let hex = text.lines().nth(1).unwrap();
    WeightsSigner::from_seed(llpm_transport::signing::parse_hex32(hex, "seed").unwrap())
}

/// A control record for `car`, signed with the sandbox's key.
fn control(sb: &Sandbox, car: u32, word: Control, counter: u64) -> Vec<u8> {
    ControlMsg { car, word, counter }.sign(&signer(sb)).to_vec()
}

/// `policy` with one network parameter replaced, as safetensors bytes.
fn poisoned(policy: &Path, value: f32) -> Vec<u8> {
    let (mut p, _) = llpm_nn::Policy::load(policy).unwrap();
    p.net.params_mut()[0] = value;
    let mut file = TensorFile::new();
    p.write_to(&mut file).unwrap();
    file.to_bytes().unwrap()
}

#[test]
fn car_swaps_a_pushed_policy_rejects_bad_ones_stops_and_resumes_its_stored_policy() {
    let sb = Sandbox::new();
    let policy = trained(&sb);
    let port = free_port();
    let op = Operator::listen(3, port);
    let (car, car_port) = spawn_car(&sb, 3, port, &[]);
    // Without a verified policy the car sends only stops.
    op.status_where("start", |v| {
        v["event"] == "started" && v["policy_version"].is_null()
    });
    op.telemetry_where("a few cycles", |v| v["cycle"].as_u64() >= Some(5));
    assert!(op
        .telemetry
        .lock()
        .unwrap()
        .iter()
        .all(|t| t["command"]["stop"] == true && t["stopped"] == "no_policy"));

    // A training's policy, pushed mid-drive: taken at the next cycle and acknowledged.
    let pushed = push(
        &sb,
        3,
        &format!("tcp/127.0.0.1:{car_port}"),
        &["--version", "10"],
    );
    let ack = json(pushed.ok());
    assert_eq!(
        (ack["accepted"].as_bool(), ack["version"].as_u64()),
        (Some(true), Some(10))
    );
    let swap = ack["cycle"].as_u64().unwrap();
    let first = op.telemetry_where("the swap cycle", |v| v["cycle"].as_u64() == Some(swap));
    assert_eq!(first["policy_version"], 10, "{first}");
    assert_eq!(first["command"]["stop"], false, "{first}");
    let before = op.telemetry_where("the cycle before", |v| {
        v["cycle"].as_u64() == Some(swap - 1)
    });
    assert!(before["policy_version"].is_null(), "{before}");

    // Hostile or wrong policies: each rejected with its reason, the old one keeps driving.
    let bytes = std::fs::read(&policy).unwrap();
    let d = CarDescriptor::new(hardware(), "test");
    let good = |version| encode_policy_update(&signer(&sb), 3, version, None, &d, &bytes);
    let intruder = WeightsSigner::from_seed([9; 32]);
    let mut unsigned = good(20);
    unsigned[96..160].fill(0);
    let mut tampered = good(21);
    let n = tampered.len();
    tampered[n - 9] ^= 0x40;
    let mut other_car = hardware();
    other_car.max_steer_rad = 0.6;
    let small = llpm_deploy::CarDescriptor::new(other_car, "sim params");
    let wide = {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let p = llpm_nn::Policy::new(
            5,
            llpm_nn::PolicyAction::Continuous { act_dim: 2 },
            &[8],
            llpm_nn::Activation::Tanh,
            &mut rng,
        );
        let mut f = TensorFile::new();
        p.write_to(&mut f).unwrap();
        f.to_bytes().unwrap()
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "wrong key",
            encode_policy_update(&intruder, 3, 22, None, &d, &bytes),
            "signature",
        ),
        ("unsigned", unsigned, "signature"),
        ("tampered", tampered, "SHA-256"),
        (
            "other car params",
            encode_policy_update(&signer(&sb), 3, 23, None, &small, &bytes),
            "max_steer_rad",
        ),
        (
            "wrong shape",
            encode_policy_update(&signer(&sb), 3, 24, None, &d, &wide),
            "observations",
        ),
        (
            "NaN",
            encode_policy_update(&signer(&sb), 3, 25, None, &d, &poisoned(&policy, f32::NAN)),
            "finite",
        ),
        ("older", good(9), "not newer"),
    ];
    for (name, msg, reason) in &cases {
        op.put("policy", msg);
        let got = op.status_where(name, |v| {
            v["event"] == "policy"
                && v["accepted"] == false
                && v["reason"].as_str().is_some_and(|r| r.contains(reason))
        });
        assert!(
            got["reason"].as_str().unwrap().contains(reason),
            "{name}: {got}"
        );
    }
    let now = op.cycle_now();
    let later = op.telemetry_where("a cycle after the rejections", |v| {
        v["cycle"].as_u64() > Some(now)
    });
    assert_eq!(
        (
            later["policy_version"].as_u64(),
            later["command"]["stop"].as_bool()
        ),
        (Some(10), Some(false)),
        "{later}"
    );
    let rejected = op
        .status
        .lock()
        .unwrap()
        .iter()
        .filter(|v| v["accepted"] == false)
        .count();
    assert_eq!(rejected, cases.len());

    // E-stop, then resume: signed records, each counter taken once.
    let estop = control(&sb, 3, Control::EStop, 100);
    op.put("control", &estop);
    let stop = op.status_where("the e-stop", |v| {
        v["event"] == "stop" && v["reason"] == "estop"
    });
    let at = stop["cycle"].as_u64().unwrap();
    let stopped = op.telemetry_where("a stopped cycle", |v| v["cycle"].as_u64() > Some(at));
    assert_eq!(
        (
            stopped["stopped"].as_str(),
            stopped["command"]["stop"].as_bool()
        ),
        (Some("estop"), Some(true))
    );
    // Neither a plain word from a peer without the key, nor the e-stop's record replayed with
    // its word changed, nor a resume for another car lifts the e-stop.
    op.put("control", b"resume");
    let mut forged = control(&sb, 3, Control::Resume, 101);
    forged[24] ^= 1;
    op.put("control", &forged);
    op.put("control", &control(&sb, 4, Control::Resume, 102));
    for (what, cause) in [
        ("the plain resume", "signed control records"),
        ("the forged resume", "signature"),
        ("the other car's resume", "car 4"),
    ] {
        op.status_where(what, |v| {
            v["event"] == "control"
                && v["accepted"] == false
                && v["reason"].as_str().is_some_and(|r| r.contains(cause))
        });
    }
    let now = op.cycle_now();
    let still = op.telemetry_where("a cycle after the refused resumes", |v| {
        v["cycle"].as_u64() > Some(now)
    });
    assert_eq!(
        (
            still["stopped"].as_str(),
            still["command"]["stop"].as_bool()
        ),
        (Some("estop"), Some(true)),
        "{still}"
    );
    let resume = control(&sb, 3, Control::Resume, 103);
    op.put("control", &resume);
    let resumed = op.status_where("the resume", |v| v["event"] == "resume");
    assert_eq!(resumed["accepted"], true, "{resumed}");
    // The e-stop replayed later is refused: its counter was taken.
    op.put("control", &estop);
    op.status_where("the replayed e-stop", |v| {
        v["event"] == "control"
            && v["accepted"] == false
            && v["reason"].as_str().is_some_and(|r| r.contains("replay"))
    });
    let at = resumed["cycle"].as_u64().unwrap();
    let driving = op.telemetry_where("a driving cycle", |v| {
        v["cycle"].as_u64() > Some(at) && v["stopped"].is_null()
    });
    assert_eq!(driving["command"]["stop"], false);

    // A rollback names the version it replaces and is taken once: pushed again, after a newer
    // version, it is refused; so is a captured push older than the highest version taken.
    let rollback = encode_policy_update(&signer(&sb), 3, 5, Some(10), &d, &bytes);
    op.put("policy", &rollback);
    op.status_where("the rollback", |v| {
        v["event"] == "policy"
            && v["accepted"] == true
            && v["version"] == 5
            && v["rollback"] == true
    });
    // Driving 5: a captured push of 7 is newer than what drives, but not than the highest
    // version the car took (10).
    op.put("policy", &good(7));
    op.status_where("the captured older push", |v| {
        v["event"] == "policy"
            && v["accepted"] == false
            && v["version"] == 7
            && v["reason"].as_str().is_some_and(|r| r.contains("highest"))
    });
    op.put("policy", &good(30));
    op.status_where("version 30", |v| {
        v["event"] == "policy" && v["accepted"] == true && v["version"] == 30
    });
    op.put("policy", &rollback);
    op.status_where("the replayed rollback", |v| {
        v["event"] == "policy"
            && v["accepted"] == false
            && v["version"] == 5
            && v["reason"]
                .as_str()
                .is_some_and(|r| r.contains("replaces version 10"))
    });

    // A restarted car resumes with the policy it stored.
    car.signal("TERM");
    let out = car.finish(WAIT);
    let summary = json(out.ok());
    assert_eq!(summary["policy_version"], 30);
    assert_eq!(
        summary["policies_rejected"].as_u64(),
        Some(cases.len() as u64 + 2)
    );
    assert_eq!(summary["controls_rejected"], 4, "{summary}");
    op.status.lock().unwrap().clear();
    let (car, _) = spawn_car(&sb, 3, port, &["--max-cycles", "100"]);
    op.status_where("the stored policy", |v| {
        v["event"] == "policy" && v["accepted"] == true && v["version"] == 30 && v["stored"] == true
    });
    // What the car took before its restart is still refused: the rollback and the resume.
    op.put("policy", &rollback);
    op.status_where("the rollback after the restart", |v| {
        v["event"] == "policy" && v["accepted"] == false && v["version"] == 5
    });
    op.put("control", &resume);
    op.status_where("the resume after the restart", |v| {
        v["event"] == "control"
            && v["accepted"] == false
            && v["reason"].as_str().is_some_and(|r| r.contains("replay"))
    });
    let out = car.finish(WAIT);
    assert_eq!(json(out.ok())["policy_version"], 30);

    // Both logs open with the official MCAP reader, with a message per cycle.
    let logs: Vec<_> = std::fs::read_dir(sb.join("logs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(logs.len(), 2, "{logs:?}");
    let counts = util::mcap_check(
        &sb.join("logs/car-3-2.mcap"),
        &[
            ("/car/state", 100),
            ("/car/command", 100),
            ("/car/pose", 100),
        ],
    );
    assert!(counts["/car/scene"].as_u64() >= Some(2), "{counts}");
    assert!(counts["/car/log"].as_u64() >= Some(1), "{counts}");
    let first = util::mcap_check(&sb.join("logs/car-3.mcap"), &[]);
    assert!(
        first["/car/policy"].as_u64() >= Some(1 + cases.len() as u64),
        "{first}"
    );
}

#[test]
fn sensor_loss_stops_the_car_within_two_periods_and_resume_is_refused_while_it_lasts() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(5, port);
    let (car, car_port) = spawn_car(&sb, 5, port, &["--set", "car.sim.sensor_loss_after=40"]);
    op.status_where("start", |v| v["event"] == "started");
    push(&sb, 5, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    let stop = op.status_where("the watchdog stop", |v| v["event"] == "stop");
    assert_eq!(stop["reason"], "sensor_stale", "{stop}");
    // The car's own clock: the stop came two periods (2 × 50 ms) after the last reading, not
    // before, and at most one period (the loop's tick) later.
    let detail = stop["detail"].as_str().unwrap();
    let since_us: u64 = detail
        .rsplit("arrived ")
        .next()
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no time since the last reading in {detail:?}"));
    assert!(
        (100_000..=150_000).contains(&since_us),
        "stopped {since_us} µs after the last reading: {stop}"
    );
    // The last reading was cycle 39: no cycle ran after it, and the stop came without one.
    assert_eq!(stop["cycle"], 40, "{stop}");
    let last = op.telemetry_where("the last cycle", |v| v["cycle"] == 39);
    assert_eq!(last["command"]["stop"], false, "{last}");
    op.put("control", &control(&sb, 5, Control::Resume, 1));
    let refused = op.status_where("the refused resume", |v| v["event"] == "resume");
    assert_eq!(refused["accepted"], false);
    assert!(
        refused["reason"].as_str().unwrap().contains("sensor_stale"),
        "{refused}"
    );
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    assert_eq!(summary["stops"][0][1], "sensor_stale");
}

#[test]
fn the_python_bridge_drives_a_lap_with_the_zenoh_backend() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(3, port);
    let (car, car_port) = spawn_car(
        &sb,
        3,
        port,
        &["--backend", "zenoh", "--summary", "car.json"],
    );
    op.status_where("start", |v| v["event"] == "started");
    push(&sb, 3, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    let bridge = Command::new(python3())
        .arg(repo_root().join("tools/car_bridge.py"))
        .args([
            "--car",
            "3",
            "--connect",
            &format!("tcp/127.0.0.1:{car_port}"),
            "--path",
            "path-ii",
        ])
        .args([
            "--period",
            "0.05",
            "--until-end",
            "--end-radius",
            "0.15",
            "--max-readings",
            "600",
        ])
        .args(["--summary", sb.join("bridge.json").to_str().unwrap()])
        .current_dir(sb.path())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        bridge.status.success(),
        "{}",
        String::from_utf8_lossy(&bridge.stderr)
    );
    let b = json(&std::fs::read_to_string(sb.join("bridge.json")).unwrap());
    assert_eq!(b["reached_end"], true, "{b}");
    assert!(b["max_lateral_m"].as_f64().unwrap() < 0.1, "{b}");
    assert_eq!(b["commands_rejected"], 0, "{b}");
    // The bridge stops at the last waypoint; the car then sees its sensors go silent.
    let cycles = b["readings_sent"].as_u64().unwrap();
    op.status_where("the stop when the bridge left", |v| v["event"] == "stop");
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    assert_eq!(summary["cycles"].as_u64(), Some(cycles), "{summary}");
    assert_eq!(summary["stops"][0][1], "sensor_stale", "{summary}");
    assert_eq!(summary["sensor_rejected"], 0, "{summary}");
    assert!(
        summary["mean_abs_lateral_m"].as_f64().unwrap() < 0.05,
        "{summary}"
    );
    eprintln!(
        "zenoh backend on loopback: latency p50 {} µs, p99 {} µs, swap {:?} µs",
        summary["latency_p50_us"], summary["latency_p99_us"], summary["swap_us"]
    );
}

#[test]
fn a_training_pushes_each_better_policy_mid_drive_over_mutual_tls() {
    let sb = Sandbox::new();
    sb.llpm(&["keygen", "key"]).ok();
    sb.llpm(&["certs", "certs", "--car", "6"]).ok();
    sb.llpm(&["certs", "theirs", "--car", "6"]).ok();
    let port = free_port();
    let operator_tls = TlsConfig::in_dir(&sb.join("certs"), "operator");
    let op = Operator::listen_on(6, &format!("tls/127.0.0.1:{port}"), Some(operator_tls));
    let (car, car_port) = spawn_car_over(&sb, 6, port, "tls", &["--tls-dir", "certs"], &[]);
    op.status_where("start", |v| v["event"] == "started");
    let car_at = format!("tls/127.0.0.1:{car_port}");

    // A training with `--push-to`: each policy that beats the last one the car took goes out
    // signed, over TLS with the operator's certificate, while the car drives the previous one.
    let config = repo_root().join("configs/car-hardware-ii.toml");
    let out = sb.llpm(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--seed",
        "1",
        "--run-dir",
        "run",
        "--push-to",
        "6",
        "--push-connect",
        &car_at,
        "--push-key",
        "key",
        // Half the shipped budget: the pushes, not the policy, are under test, and the car
        // must still be on its path (about 10 s at this period) when the last one comes.
        "--set",
        "train.total_steps=200000",
        "--set",
        "push.tls.root_ca=\"certs/ca.pem\"",
        "--set",
        "push.tls.certificate=\"certs/operator.pem\"",
        "--set",
        "push.tls.key=\"certs/operator.key\"",
    ]);
    let stdout = out.ok();
    assert!(stdout.contains("pushed "), "{stdout}");
    let summary = json(&std::fs::read_to_string(sb.join("run/summary.json")).unwrap());
    let pushes = summary["pushes"]
        .as_array()
        .expect("pushes in summary.json");
    assert!(pushes.len() >= 2, "{pushes:?}");
    let mut last = (0u64, f64::NEG_INFINITY);
    for push in pushes {
        assert_eq!(push["accepted"], true, "{push}");
        let (version, score) = (
            push["version"].as_u64().unwrap(),
            push["normalized_score"].as_f64().unwrap(),
        );
        assert!(version > last.0 && score > last.1, "{pushes:?}");
        last = (version, score);
        let ack = op.status_where("the ack", |v| {
            v["event"] == "policy" && v["version"] == version
        });
        assert_eq!(ack["accepted"], true, "{ack}");
        // Taken at the cycle boundary: the cycle of the ack drives the new version.
        let cycle = ack["cycle"].as_u64().unwrap();
        let at = op.telemetry_where("the swap cycle", |v| v["cycle"].as_u64() == Some(cycle));
        assert_eq!(at["policy_version"], version, "{at}");
    }
    // Mid-drive: the cycle before the last swap was driven by the previous push.
    let swap = op.status_where("the last ack", |v| v["version"] == last.0)["cycle"]
        .as_u64()
        .unwrap();
    let before = op.telemetry_where("the cycle before", |v| {
        v["cycle"].as_u64() == Some(swap - 1)
    });
    assert_eq!(before["command"]["stop"], false, "{before}");
    assert_eq!(
        before["policy_version"],
        pushes[pushes.len() - 2]["version"],
        "{before}"
    );

    // A certificate of another CA, or the learner's, cannot push (its policy is signed by the
    // trusted key, so only the channel stops it).
    let theirs = push(&sb, 6, &car_at, &["--timeout", "3", "--tls-dir", "theirs"]);
    let err = theirs.failed();
    assert!(err.contains("did not"), "{err}");
    let learner = push(
        &sb,
        6,
        &car_at,
        &[
            "--timeout",
            "3",
            "--tls-ca",
            "certs/ca.pem",
            "--tls-cert",
            "certs/learner.pem",
            "--tls-key",
            "certs/learner.key",
        ],
    );
    let err = learner.failed();
    assert!(err.contains("did not"), "{err}");
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    assert_eq!(
        summary["policy_version"].as_u64(),
        Some(last.0),
        "{summary}"
    );
    assert_eq!(
        summary["policies_accepted"].as_u64(),
        Some(pushes.len() as u64),
        "{summary}"
    );

    // A demonstration: the car, restarted on its stored (best) policy, drives path II to its
    // end; its log, read back as expert observations, feeds a fit and a training.
    std::fs::rename(sb.join("logs"), sb.join("pushes")).unwrap();
    let demo = ["--tls-dir", "certs", "--exit-at-end"];
    let (car, _) = spawn_car_over(&sb, 6, port, "tls", &demo, &[]);
    let drive = json(car.finish(WAIT).ok());
    assert_eq!(drive["reached_end"], true, "{drive}");
    let config = config.to_str().unwrap();
    // (The drive is slow: this policy pulses the throttle, so llpm's fit finds V decreasing on
    // too few transitions and refuses it as degenerate; the quadratic proxy takes it.)
    let fit = [
        "fit",
        "--config",
        config,
        "--method",
        "quadratic",
        "--expert",
        "logs",
        "--out",
        "v.st",
    ];
    assert!(sb.llpm(&fit).ok().contains("fit"));
    let from_car = [
        "train",
        "--config",
        config,
        "--method",
        "quadratic",
        "--expert",
        "logs/car-6.mcap",
        "-k",
        "1",
        "--run-dir",
        "from-car",
        "--steps",
        "8192",
    ];
    sb.llpm(&from_car).ok();
    let from_car = json(&std::fs::read_to_string(sb.join("from-car/summary.json")).unwrap());
    assert_eq!(from_car["trajectories"], 1, "{from_car}");
    let wrong_env = ["fit", "--env", "acrobot", "--expert", "logs/car-6.mcap"];
    let err = sb.llpm(&wrong_env).failed().to_owned();
    assert!(
        err.contains("car-6.mcap") && err.contains("acrobot"),
        "{err}"
    );
}

/// Connects a Foxglove client to `port`, retrying while the process starts.
fn foxglove_at(port: u16) -> foxglove_client::FoxgloveClient {
    let start = Instant::now();
    loop {
        match foxglove_client::FoxgloveClient::connect_with(
            port,
            foxglove_client::SUBPROTOCOL,
            Duration::from_secs(5),
        ) {
            Ok(client) => return client,
            Err(e) if start.elapsed() > WAIT => panic!("no Foxglove server on {port}: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

#[test]
fn foxglove_sees_the_car_and_the_training_live_over_websocket() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(8, port);
    let live = free_port();
    let live_addr = format!("127.0.0.1:{live}");
    let (car, car_port) = spawn_car(&sb, 8, port, &["--foxglove", &live_addr]);
    op.status_where("start", |v| v["event"] == "started");
    let mut fox = foxglove_at(live);
    assert_eq!(fox.server_name(), "llpm car 8");
    let topics = [
        "/car/state",
        "/car/command",
        "/car/pose",
        "/car/scene",
        "/car/log",
    ];
    let channels = fox.wait_for_channels(&topics, WAIT);
    let schema = |t: &str| {
        let c = channels.iter().find(|c| c.topic == t).unwrap();
        (c.schema_name.clone(), c.encoding.clone())
    };
    assert_eq!(
        schema("/car/pose"),
        ("foxglove.PoseInFrame".into(), "json".into())
    );
    assert_eq!(schema("/car/scene").0, "foxglove.SceneUpdate");
    let wait = Duration::from_secs(10);
    fox.subscribe("/car/state", wait);
    fox.subscribe("/car/pose", wait);
    push(&sb, 8, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    // Decoded live: the states of cycles driven by the pushed policy, and the car's pose.
    let (mut driven, mut poses, mut last_cycle) = (0, 0, None);
    while driven < 5 || poses < 5 {
        let m = fox.next_message(wait);
        let v = m.json();
        match m.topic.as_str() {
            "/car/state" => {
                assert_eq!(v["obs_names"][2], "lateral_error", "{v}");
                let cycle = v["cycle"].as_u64().unwrap();
                assert!(last_cycle.is_none_or(|c| cycle > c), "{v}");
                last_cycle = Some(cycle);
                if v["stopped"].is_null() && v["policy_version"].is_u64() {
                    assert_eq!(v["features"].as_array().unwrap().len(), 4, "{v}");
                    driven += 1;
                }
            }
            "/car/pose" => {
                assert_eq!(v["frame_id"], "track", "{v}");
                assert!(v["pose"]["position"]["x"].is_f64(), "{v}");
                poses += 1;
            }
            other => panic!("not subscribed to {other}"),
        }
    }
    fox.close(wait);
    car.signal("INT");
    car.finish(WAIT).ok();

    // The training serves its log's channels the same way.
    let live = free_port();
    let config = repo_root().join("configs/car-hardware-ii.toml");
    let train = sb.spawn_llpm(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--run-dir",
        "live-run",
        "--steps",
        "3000000",
        "--foxglove",
        &format!("127.0.0.1:{live}"),
    ]);
    let mut fox = foxglove_at(live);
    fox.wait_for_channels(&["/train/metrics", "/train/weights"], WAIT);
    fox.subscribe("/train/metrics", wait);
    let rows = fox.messages(3, WAIT);
    let iterations: Vec<u64> = rows
        .iter()
        .map(|m| m.json()["iteration"].as_u64().unwrap())
        .collect();
    assert!(
        iterations.windows(2).all(|w| w[1] == w[0] + 1),
        "{iterations:?}"
    );
    train.signal("INT");
    let _ = train.finish(WAIT);
}

#[test]
fn report_car_paths_drives_each_policy_in_the_runtime_and_tabulates_its_logs() {
    let sb = Sandbox::new();
    trained(&sb);
    let config = repo_root().join("configs/car-hardware-ii.toml");
    let config = config.to_str().unwrap();
    let base = [
        "report",
        "car-paths",
        "--config",
        config,
        "--paths",
        "path-ii",
        "--drives",
        "2",
        "--policy",
        "llpm=run/policy.safetensors",
        "--policy",
        "copy=run/policy.safetensors",
    ];
    let with = |extra: &[&str]| {
        let mut args: Vec<&str> = base.to_vec();
        args.extend_from_slice(extra);
        sb.llpm(&args)
    };
    let out = with(&["--out", "gap"]).ok().to_owned();
    assert!(out.contains("| llpm | path II | 2 |"), "{out}");
    let report = json(&std::fs::read_to_string(sb.join("gap/car_paths.json")).unwrap());
    let drives = report["drives"].as_array().unwrap();
    assert_eq!(drives.len(), 4, "{report}");
    assert_eq!(report["gap"][0], "env.car.delay_s=0.1", "{report}");
    for d in drives {
        assert_eq!(d["reached_end"], true, "{d}");
        assert!(d["mean_abs_lateral_m"].as_f64().unwrap() < 0.1, "{d}");
        assert!(sb.join(d["log"].as_str().unwrap()).exists(), "{d}");
    }
    // The same policy with the same noise seeds drives the same; the seeds differ per drive.
    let lateral = |i: usize| drives[i]["mean_abs_lateral_m"].as_f64().unwrap();
    assert_eq!(lateral(0), lateral(2));
    assert_ne!(lateral(0), lateral(1));
    let png = std::fs::read(sb.join("gap/car_paths.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 20_000,
        "{}",
        png.len()
    );
    let table = std::fs::read_to_string(sb.join("gap/car_paths.md")).unwrap();
    assert_eq!(table.lines().count(), 4, "{table}");

    // A car log driven elsewhere joins the figure and the table.
    let log = drives[0]["log"].as_str().unwrap();
    let entry = format!("real:path-ii={log}");
    let out = with(&["--out", "both", "--log", &entry]).ok().to_owned();
    assert!(out.contains("| real | path II | 1 | 1 |"), "{out}");

    // Refused: a policy trained for the hardware driven with other vehicle parameters.
    let err = with(&["--out", "x", "--no-gap", "--set", "env.car.params=\"sim\""])
        .failed()
        .to_owned();
    assert!(err.contains("trained for the vehicle"), "{err}");
    let err = sb
        .llpm(&[
            "report",
            "car-paths",
            "--config",
            config,
            "--policy",
            "run/policy.safetensors",
        ])
        .failed()
        .to_owned();
    assert!(err.contains("expected METHOD=FILE"), "{err}");
}

/// A sensor reading for `car`, as a bridge sends it.
fn reading(seq: u64, stamp_ns: u64) -> Vec<u8> {
    llpm_deploy::SensorReading {
        seq,
        stamp_ns,
        pose: [0.0, 0.0, 0.0, 0.0],
    }
    .to_bytes()
    .to_vec()
}

fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

#[test]
fn a_reading_older_than_the_last_or_stamped_long_ago_drives_no_command() {
    let sb = Sandbox::new();
    sb.llpm(&["keygen", "key"]).ok();
    let port = free_port();
    let op = Operator::listen(7, port);
    // The test is the vehicle bridge: it sends readings and records the commands.
    let commands = Arc::new(Mutex::new(Vec::new()));
    let into = Arc::clone(&commands);
    let _sub = op
        .session
        .subscribe_to("7/command", move |p| {
            into.lock()
                .unwrap()
                .push(llpm_deploy::Command::from_bytes(&p.to_vec()).unwrap());
        })
        .unwrap();
    let (car, _) = spawn_car(&sb, 7, port, &["--backend", "zenoh"]);
    op.status_where("start", |v| v["event"] == "started");
    let answered = |seq: u64| {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(2) {
            if commands.lock().unwrap().iter().any(|c| c.sensor_seq == seq) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    };
    // Readings at least a period (50 ms) apart, so that none is dropped as early.
    let send = |seq: u64, stamp_ns: u64| {
        op.put("sensors", &reading(seq, stamp_ns));
        std::thread::sleep(Duration::from_millis(80));
    };
    send(100, unix_ns());
    assert!(answered(100), "the first reading was not answered");
    send(50, unix_ns()); // a lower seq: replayed or reordered
    send(101, unix_ns() - 10_000_000_000); // stamped 10 s ago
    send(102, unix_ns());
    assert!(
        answered(102),
        "a fresh newer reading after the dropped ones was not answered"
    );
    let seqs: Vec<u64> = commands
        .lock()
        .unwrap()
        .iter()
        .map(|c| c.sensor_seq)
        .collect();
    assert!(
        !seqs.contains(&50) && !seqs.contains(&101),
        "a dropped reading drove a command: {seqs:?}"
    );
    // A flood of junk control messages: every one counted, a few reported.
    let junk = 2000;
    let publisher = op.session.publisher("7/control").unwrap();
    for i in 0..junk {
        publisher.put(format!("resume {i}").as_bytes()).unwrap();
    }
    // Loopback delivers them well within a second; the car judges what came at its exit.
    std::thread::sleep(Duration::from_secs(1));
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    assert_eq!(summary["readings_dropped"]["not_newer"], 1, "{summary}");
    assert_eq!(summary["readings_dropped"]["stale"], 1, "{summary}");
    assert_eq!(summary["controls_rejected"], junk, "{summary}");
    let reported = op
        .status
        .lock()
        .unwrap()
        .iter()
        .filter(|v| v["event"] == "control")
        .count();
    assert!(
        (1..=20).contains(&reported),
        "{reported} status events for {junk} junk control messages"
    );
}

#[test]
fn a_full_log_disk_stops_the_car_and_every_command_after_it_is_stop() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(8, port);
    let envs = [("LLPM_FAULT_CAR_LOG_FULL_AFTER", "60")];
    let (car, car_port) = spawn_car_over(&sb, 8, port, "tcp", &[], &envs);
    op.status_where("start", |v| v["event"] == "started");
    push(&sb, 8, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    op.telemetry_where("a driving cycle", |v| v["command"]["stop"] == false);
    let stop = op.status_where("the stop of the full log", |v| {
        v["event"] == "stop" && v["reason"] == "log_failed"
    });
    assert!(
        stop["detail"].as_str().unwrap().contains("No space left"),
        "{stop}"
    );
    let at = stop["cycle"].as_u64().unwrap();
    // The loop goes on, every command a STOP, and the car still answers its operator.
    let later = op.telemetry_where("ten cycles later", |v| v["cycle"].as_u64() >= Some(at + 10));
    let after: Vec<Value> = op
        .telemetry
        .lock()
        .unwrap()
        .iter()
        .filter(|v| v["cycle"].as_u64() > Some(at))
        .cloned()
        .collect();
    assert!(after.len() >= 10, "{later}");
    assert!(
        after
            .iter()
            .all(|v| v["command"]["stop"] == true && v["stopped"].is_string()),
        "a command after the log failed was not a stop: {after:?}"
    );
    op.put("control", &control(&sb, 8, Control::Resume, 1));
    let refused = op.status_where("the refused resume", |v| v["event"] == "resume");
    assert!(
        refused["reason"].as_str().unwrap().contains("log_failed"),
        "{refused}"
    );
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    assert!(
        summary["stops"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s[1] == "log_failed"),
        "{summary}"
    );
}

#[test]
fn a_stalled_telemetry_link_does_not_delay_the_commands() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(9, port);
    // Every telemetry put blocks for a second, as a put under blocking congestion control to
    // a subscriber that stopped reading does. 60 cycles of 50 ms are 3 s of driving; with the
    // put on the control thread they would take a minute.
    let envs = [("LLPM_FAULT_STALL_TELEMETRY_MS", "1000")];
    let started = Instant::now();
    let (car, car_port) = spawn_car_over(&sb, 9, port, "tcp", &["--max-cycles", "60"], &envs);
    op.status_where("start", |v| v["event"] == "started");
    // The car stands and reports for 2 s first: some 40 telemetry records wait in their queue,
    // a second each. The answer to the push must not wait behind them (it did when status and
    // telemetry shared one queue: the push gave up after its 10 s).
    std::thread::sleep(Duration::from_secs(2));
    let pushed = Instant::now();
    push(&sb, 9, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    let answered = pushed.elapsed();
    assert!(
        answered < Duration::from_secs(8),
        "the car's answer to the push took {answered:?}"
    );
    let summary = json(car.finish(WAIT).ok());
    let took = started.elapsed();
    assert_eq!(summary["cycles"], 60, "{summary}");
    assert!(took < Duration::from_secs(17), "60 cycles took {took:?}");
    let p99 = summary["latency_p99_us"].as_f64().unwrap();
    assert!(
        p99 < 100_000.0,
        "reading-to-command p99 {p99} µs: {summary}"
    );
    // The link was stalled indeed: a telemetry record a second reached the operator.
    let received = op.telemetry.lock().unwrap().len();
    assert!(received < 30, "{received} telemetry records in {took:?}");
}

/// A policy that passes every check of the car (parameters within ±1e4, finite actions on
/// the probe observations, whose signs alternate) and still overflows to an infinite action
/// on the car's real observations: eight linear layers that add the four inputs.
fn overflowing_policy() -> Vec<u8> {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let mut p = llpm_nn::Policy::new(
        4,
        llpm_nn::PolicyAction::Continuous { act_dim: 2 },
        &[64; 8],
        llpm_nn::Activation::Identity,
        &mut rng,
    );
    for l in 0..p.net.num_layers() {
        let (w, b) = (p.net.weight_range(l), p.net.bias_range(l));
        p.net.params_mut()[w].fill(1e4);
        p.net.params_mut()[b].fill(0.0);
    }
    let mut f = TensorFile::new();
    p.write_to(&mut f).unwrap();
    f.to_bytes().unwrap()
}

#[test]
fn the_lateral_bound_and_a_non_finite_action_each_stop_the_car() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(10, port);
    // A bound of 5 mm: the first drift beyond it stops the car.
    let (car, car_port) = spawn_car(&sb, 10, port, &["--set", "car.max_lateral_m=0.005"]);
    op.status_where("start", |v| v["event"] == "started");
    push(&sb, 10, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    let stop = op.status_where("the lateral stop", |v| v["event"] == "stop");
    assert_eq!(stop["reason"], "lateral_error_bound", "{stop}");
    let at = stop["cycle"].as_u64().unwrap();
    let t = op.telemetry_where("the stopped cycle", |v| v["cycle"].as_u64() == Some(at));
    assert!(t["features"][2].as_f64().unwrap().abs() > 0.005, "{t}");
    assert_eq!(t["command"]["stop"], true, "{t}");
    car.signal("INT");
    car.finish(WAIT).ok();

    // A policy the verifier passes whose action on the road is infinite.
    let port = free_port();
    let op = Operator::listen(11, port);
    let (car, _) = spawn_car(&sb, 11, port, &[]);
    op.status_where("start", |v| v["event"] == "started");
    let d = CarDescriptor::new(hardware(), "overflowing");
    op.put(
        "policy",
        // Newer than the first car's policy, whose version the shared state directory keeps.
        &encode_policy_update(
            &signer(&sb),
            11,
            u64::MAX / 2,
            None,
            &d,
            &overflowing_policy(),
        ),
    );
    op.status_where("the policy", |v| {
        v["event"] == "policy" && v["accepted"] == true
    });
    let stop = op.status_where("the policy-output stop", |v| v["event"] == "stop");
    assert_eq!(stop["reason"], "policy_output_not_finite", "{stop}");
    let at = stop["cycle"].as_u64().unwrap();
    let t = op.telemetry_where("the stopped cycle", |v| v["cycle"].as_u64() == Some(at));
    assert_eq!(t["command"]["stop"], true, "{t}");
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    assert_eq!(
        summary["stops"][0][1], "policy_output_not_finite",
        "{summary}"
    );
}

#[test]
fn the_python_bridge_brakes_when_commands_stop_coming() {
    let sb = Sandbox::new();
    trained(&sb);
    let port = free_port();
    let op = Operator::listen(12, port);
    let (car, car_port) = spawn_car(&sb, 12, port, &["--backend", "zenoh"]);
    op.status_where("start", |v| v["event"] == "started");
    push(&sb, 12, &format!("tcp/127.0.0.1:{car_port}"), &[]).ok();
    let bridge = Command::new(python3())
        .arg(repo_root().join("tools/car_bridge.py"))
        .args([
            "--car",
            "12",
            "--connect",
            &format!("tcp/127.0.0.1:{car_port}"),
        ])
        .args([
            "--path",
            "path-ii",
            "--period",
            "0.05",
            "--max-readings",
            "120",
        ])
        .args(["--summary", sb.join("bridge.json").to_str().unwrap()])
        .current_dir(sb.path())
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The car drives for a while, then dies without a word (no STOP from it).
    op.telemetry_where("the car driving", |v| {
        v["cycle"].as_u64() >= Some(30) && v["command"]["stop"] == false
    });
    car.signal("KILL");
    let _ = car.finish(WAIT);
    let out = bridge.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b = json(&std::fs::read_to_string(sb.join("bridge.json")).unwrap());
    assert!(b["dead_man_stops"].as_u64() > Some(0), "{b}");
    assert!(
        b["final_pose"]["v"].as_f64().unwrap() < 1e-9,
        "the car rolled on without commands: {b}"
    );
}
