//! `llpm.ray` on a real Ray cluster of two nodes on this machine's loopback (`ray start
//! --head` and a second `ray start`, at 127.0.0.2 and 127.0.0.3: Ray turns 127.0.0.1 into
//! the machine's own network address, which the tests never use), usage statistics and the
//! dashboard off. The learner and three Ray-placed `llpm actor`s train a run; one actor's
//! worker is killed mid-run, Ray restarts it, and the run ends with exact counts.

mod util;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use util::python::{install_llpm_package, run, venv};
use util::{free_ports, json, kill, repo_root, Background, Sandbox};

/// The driver's environment: the package's build tools and Ray, pinned.
const RAY_PACKAGES: [&str; 4] = [
    "maturin==1.16.0",
    "numpy==2.2.6",
    "gymnasium==1.4.0",
    "ray==2.60.0",
];

/// Every Ray process of the tests gets these: nothing leaves the machine.
const RAY_ENV: [(&str, &str); 2] = [
    ("RAY_USAGE_STATS_ENABLED", "0"),
    ("RAY_DISABLE_DOCKER_CPU_WARNING", "1"),
];

/// The venv's python with Ray and a fresh build of `python/` (its cargo build shared with
/// tests/python_package.rs).
fn python_with_ray() -> PathBuf {
    let python = venv("py-ray-venv", &RAY_PACKAGES);
    install_llpm_package(&python, &repo_root().join("python"));
    python
}

/// A `ray start --block` node: stopped with SIGTERM (it then ends its raylet, workers and,
/// for the head, the GCS) and killed if that takes more than 20 s.
struct RayNode(Option<Background>);

impl Drop for RayNode {
    fn drop(&mut self) {
        if let Some(mut node) = self.0.take() {
            node.signal("TERM");
            let deadline = Instant::now() + Duration::from_secs(20);
            while node.is_running() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// `ray start` with every port taken from `ports` (`ports[0]`, `ports[1]`, ...).
fn ray_node(sb: &Sandbox, ray: &Path, ip: &str, ports: &[u16], head: Option<u16>) -> RayNode {
    let p = |i: usize| ports[i].to_string();
    let mut args = vec![
        "start".to_owned(),
        "--block".into(),
        format!("--node-ip-address={ip}"),
    ];
    match head {
        None => args.extend([
            "--head".into(),
            format!("--port={}", p(6)),
            "--include-dashboard=false".into(),
            format!("--temp-dir={}", sb.join("ray").display()),
            "--num-cpus=4".into(),
            "--resources={\"llpm_head\": 1}".into(),
        ]),
        Some(gcs) => args.extend([
            format!("--address={ip_head}:{gcs}", ip_head = "127.0.0.2"),
            "--num-cpus=2".into(),
        ]),
    }
    args.extend([
        "--disable-usage-stats".into(),
        "--object-store-memory=100000000".into(),
        format!("--node-manager-port={}", p(0)),
        format!("--object-manager-port={}", p(1)),
        format!("--metrics-export-port={}", p(2)),
        format!("--dashboard-agent-listen-port={}", p(3)),
        format!("--dashboard-agent-grpc-port={}", p(4)),
        format!("--runtime-env-agent-port={}", p(5)),
        format!("--min-worker-port={}", ports[7]),
        format!("--max-worker-port={}", ports[ports.len() - 1]),
    ]);
    RayNode(Some(sb.spawn_program(ray, &args, &RAY_ENV)))
}

/// Ray processes still running whose command line names `dir` (the cluster's temp dir).
fn ray_processes_under(dir: &Path) -> Vec<String> {
    let dir = dir.to_string_lossy().into_owned();
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        if let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains(&dir) {
                found.push(cmd);
            }
        }
    }
    found
}

#[test]
fn ray_places_three_actors_restarts_a_killed_one_and_the_counts_stay_exact() {
    let python = python_with_ray();
    let ray = python.with_file_name("ray");
    let sb = Sandbox::new();
    let base = free_ports(56);
    let ports: Vec<u16> = (base..base + 56).collect();
    let (head_ports, rest) = ports.split_at(27);
    let (node_ports, zenoh) = rest.split_at(28);
    let gcs = head_ports[6];
    let started = Instant::now();
    let head = ray_node(&sb, &ray, "127.0.0.2", head_ports, None);
    let address = format!("127.0.0.2:{gcs}");
    // The second node joins once the head answers.
    let wait_nodes = |n: usize| {
        let script = format!(
            "import ray, time\nray.init(address='{address}', _node_ip_address='127.0.0.2', log_to_driver=False)\n\
             end = time.time() + 120\n\
             while sum(x['Alive'] for x in ray.nodes()) < {n}:\n    assert time.time() < end, ray.nodes()\n    time.sleep(0.5)\n"
        );
        run(Command::new(&python).args(["-c", &script]).envs(RAY_ENV));
    };
    wait_nodes(1);
    let node = ray_node(&sb, &ray, "127.0.0.3", node_ports, Some(gcs));
    wait_nodes(2);
    let cluster_s = started.elapsed().as_secs_f64();

    // 40 iterations of the car (the plan counts the learner's one batch of 4 envs × 256
    // steps each; `take = "all"` trains on the Ray actors' too). Each vectorised step waits
    // 1 ms, so that a batch takes at least 256 ms and collection, not this machine's two
    // cores, bounds the run.
    let iterations = 40;
    let steps = (iterations * 1024).to_string();
    let llpm = env!("CARGO_BIN_EXE_llpm");
    let port = zenoh[0].to_string();
    let run_dir = sb.join("run");
    let info = sb.join("slots.json");
    let actor_logs = sb.join("actors");
    let args = [
        "-m",
        "llpm.ray",
        "--env",
        "car",
        "--actors",
        "3",
        "--run-dir",
        run_dir.to_str().unwrap(),
        "--address",
        &address,
        "--node-ip-address",
        "127.0.0.2",
        "--binary",
        llpm,
        "--port",
        &port,
        "--learner-resource",
        "llpm_head=1",
        "--max-restarts",
        "3",
        "--wait-s",
        "30",
        "--actor-log-dir",
        actor_logs.to_str().unwrap(),
        "--info-file",
        info.to_str().unwrap(),
        "--set",
        &format!("train.total_steps={steps}"),
        "--set",
        "train.eval_episodes=3",
        "--set",
        "proxy.updates=200",
        "--set",
        "env.step_wall_s=0.001",
        "--set",
        "seed=5",
    ];
    let mut driver = sb.spawn_program(&python, &args, &RAY_ENV);
    let deadline = Instant::now() + Duration::from_secs(300);
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("metrics.csv"))
            .map_or(0, |t| t.lines().count().saturating_sub(1))
    };
    while !(info.is_file() && rows(&run_dir) >= 5) {
        assert!(
            driver.is_running(),
            "python -m llpm.ray exited:\n{}",
            driver.stderr()
        );
        assert!(
            Instant::now() < deadline,
            "no 5 iterations within 300 s:\n{}",
            driver.stderr()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let slots = json(&std::fs::read_to_string(&info).unwrap());
    let nodes: std::collections::BTreeSet<&str> = slots["slots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["node"].as_str().unwrap())
        .collect();
    assert_eq!(
        nodes.len(),
        2,
        "SPREAD places the actors on both nodes: {slots}"
    );
    // Kill slot 1's Ray worker (its `llpm actor` follows it out): Ray restarts the slot.
    let killed_at = rows(&run_dir);
    kill(
        slots["slots"][1]["worker_pid"].as_u64().unwrap() as u32,
        "KILL",
    );
    let out = driver.finish(Duration::from_secs(300));
    let stdout = out.ok().to_owned();
    let result = json(&stdout[stdout.find('{').unwrap()..]);
    assert_eq!(
        result["restarts"],
        serde_json::json!({"0": 0, "1": 1, "2": 0}),
        "{result}"
    );

    // Exact counts: every batch received is accepted, stale or rejected; none rejected (the
    // restarted slot is a new incarnation, not a replay) and none lost.
    let t = &result["summary"]["transport"];
    let n = |k: &str| t[k].as_u64().unwrap();
    assert_eq!(
        n("received"),
        n("accepted") + n("stale") + n("rejected"),
        "{t}"
    );
    assert_eq!((n("rejected"), n("lost")), (0, 0), "{t}");
    assert!(n("accepted_remote") > 0, "{t}");
    let (header, rows_) = util::read_csv(&run_dir.join("metrics.csv"));
    let col = header.iter().position(|h| h == "batches_accepted").unwrap();
    let accepted: Vec<f64> = rows_.iter().map(|r| r[col].parse().unwrap()).collect();
    let per_iteration: Vec<f64> = accepted.windows(2).map(|w| w[1] - w[0]).collect();
    // After the restart the fleet is whole again: an iteration with the learner's own batch
    // and all three Ray actors'.
    assert!(
        per_iteration.iter().skip(killed_at + 2).any(|&b| b == 4.0),
        "batches per iteration after the kill at row {killed_at}: {per_iteration:?}"
    );
    assert!(
        sb.join("actors/actor-11-1.log").is_file(),
        "slot 1's second incarnation"
    );
    let trained_s = started.elapsed().as_secs_f64() - cluster_s;
    drop(node);
    drop(head);
    let mut leftover = ray_processes_under(&sb.join("ray"));
    leftover.extend(ray_processes_under(&sb.join("actors")));
    assert!(leftover.is_empty(), "Ray processes left: {leftover:?}");
    eprintln!(
        "ray: cluster of 2 nodes up in {cluster_s:.1} s; run of {} iterations with 3 Ray actors and a restart in {trained_s:.1} s; {t}",
        accepted.len()
    );
}
