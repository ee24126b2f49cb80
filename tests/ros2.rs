//! `llpm car --backend ros2` against a ROS 2 car written independently of llpm's Rust code:
//! `tools/ros2_car.py` speaks rmw_zenoh's format with eclipse-zenoh and the rosbags package's
//! CDR codec (its own virtualenv under the target directory), through a Zenoh router on
//! loopback standing in for rmw_zenohd. It checks the car's liveliness tokens, every
//! command's key, attachment and fields, and drives the path with them.

mod util;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use util::python::venv;
use util::{free_port, json, repo_root, Sandbox};

/// The ROS 2 car's packages, pinned: eclipse-zenoh speaks the protocol of the Rust zenoh 1.10
/// llpm links; rosbags 0.11.9 has the Jazzy message definitions and REP-2016 hashes.
const ROS2_PACKAGES: [&str; 3] = ["numpy==2.2.6", "eclipse-zenoh==1.10.0", "rosbags==0.11.9"];

const WAIT: Duration = Duration::from_secs(30);

/// A car policy trained in the sandbox (car-hardware-ii, ~5 s), and a signing key pair.
fn trained(sb: &Sandbox) -> PathBuf {
    let config = repo_root().join("configs/car-hardware-ii.toml");
    let config = config.to_str().unwrap();
    sb.llpm(&[
        "train",
        "--config",
        config,
        "--seed",
        "0",
        "--run-dir",
        "run",
    ])
    .ok();
    sb.llpm(&["keygen", "key"]).ok();
    sb.join("run/policy.safetensors")
}

#[test]
fn a_ros2_car_on_rmw_zenoh_is_driven_without_a_bridge() {
    let python = venv("py-ros2-venv", &ROS2_PACKAGES);
    let sb = Sandbox::new();
    trained(&sb);
    // The robot's router (rmw_zenohd's role) and the car's own endpoint for `llpm push`.
    let router_port = free_port();
    let router = format!("tcp/127.0.0.1:{router_port}");
    let mut router_process = sb.spawn_llpm(&["router", "--listen", &router]);
    // The car connects once at its start (a car whose robot is not there does not start).
    router_process.wait_for("the router to listen", WAIT, |_| {
        std::net::TcpStream::connect(("127.0.0.1", router_port))
            .ok()
            .map(|_| ())
    });
    let own = format!("tcp/127.0.0.1:{}", free_port());
    let config = repo_root().join("configs/car-hardware-ii.toml");
    let connect = format!("car.ros2.connect=[\"{router}\"]");
    let car = sb.spawn_llpm(&[
        "car",
        "--config",
        config.to_str().unwrap(),
        "--car",
        "4",
        "--backend",
        "ros2",
        "--period",
        "0.05",
        "--trust-key",
        "key.pub",
        "--state-dir",
        "state",
        "--log-dir",
        "logs",
        "--listen",
        &own,
        "--summary",
        "car.json",
        "--set",
        &connect,
        "--set",
        "car.ros2.cmd_vel_topic=\"/cmd_vel\"",
    ]);
    let push = sb.llpm(&[
        "push",
        "--car",
        "4",
        "run/policy.safetensors",
        "--key",
        "key",
        "--connect",
        &own,
        "--timeout",
        "60",
    ]);
    assert_eq!(
        push.code,
        Some(0),
        "llpm push failed:\n{}\nthe car's log:\n{}",
        push.stderr,
        car.stderr()
    );
    let ros2_car = Command::new(&python)
        .arg(repo_root().join("tools/ros2_car.py"))
        .args([
            "--connect",
            &router,
            "--path",
            "path-ii",
            "--period",
            "0.05",
        ])
        .args(["--until-end", "--max-readings", "600", "--hostile", "3"])
        .args(["--wait-car", "30"])
        .args(["--summary", sb.join("ros2.json").to_str().unwrap()])
        .current_dir(sb.path())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        ros2_car.status.success(),
        "tools/ros2_car.py failed:\n{}",
        String::from_utf8_lossy(&ros2_car.stderr)
    );
    let r = json(&std::fs::read_to_string(sb.join("ros2.json")).unwrap());
    // Every command was on rmw_zenoh's key with its attachment and decoded field by field.
    assert_eq!(r["errors"], serde_json::json!([]), "{r}");
    assert_eq!(r["reached_end"], true, "{r}");
    assert!(r["max_lateral_m"].as_f64().unwrap() < 0.1, "{r}");
    let drives = r["commands"]["drive"].as_u64().unwrap();
    let readings = r["readings_sent"].as_u64().unwrap();
    assert!(
        drives >= readings * 9 / 10,
        "{drives} drive commands for {readings} readings"
    );
    assert!(
        r["twists_paired"].as_u64().unwrap() >= drives * 9 / 10,
        "{r}"
    );
    assert_eq!(r["first_drive"]["frame_id"], "base_link", "{r}");
    // The car's node and entities, as `ros2 node list` / `ros2 topic list` would see them.
    let tokens: Vec<&str> = r["car_tokens"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|t| t.as_str())
        .filter(|t| t.contains("/llpm_car"))
        .collect();
    assert_eq!(
        tokens.len(),
        4,
        "node, odometry, drive, cmd_vel: {tokens:?}"
    );
    assert!(
        tokens.iter().any(|t| t.ends_with("/NN/%/%/llpm_car")),
        "{tokens:?}"
    );
    car.signal("INT");
    let summary = json(car.finish(WAIT).ok());
    // The malformed odometry (no attachment, cut, NaN) was dropped and counted.
    assert_eq!(summary["sensor_rejected"], 3, "{summary}");
    let cycles = summary["cycles"].as_u64().unwrap();
    assert!(
        cycles >= readings * 9 / 10,
        "{cycles} cycles for {readings} readings"
    );
    assert!(
        summary["mean_abs_lateral_m"].as_f64().unwrap() < 0.05,
        "{summary}"
    );
    eprintln!(
        "ros2 backend on loopback: {readings} odometry messages, {cycles} cycles, {drives} drive commands; latency p50 {} µs, p99 {} µs",
        summary["latency_p50_us"], summary["latency_p99_us"]
    );
}
