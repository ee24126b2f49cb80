//! TensorBoard event files, read by TensorBoard's own reader: a tiny `llpm experiment` grid
//! whose runs `tensorboard --logdir OUT` lists as `ENV/METHOD/kK/seedS/tensorboard`; in its
//! LLPM cell every metrics.csv column is a scalar with the CSV's values (as float32) at
//! step = env steps, and the landscape and learning curve are images that decode to their
//! PNGs; and a run whose events cannot be written warns once and trains to the end.
//!
//! The reader is `tensorboard.backend.event_processing` (`event_multiplexer`, which finds
//! the runs as TensorBoard does, and `event_accumulator`) of the pip package `tensorboard`, in a virtualenv made under the
//! target directory on first use (`<target>/py-tb-venv`, pinned), PNGs decoded by Pillow.

mod util;

use std::path::Path;
use std::process::Command;

use util::python::{run, venv};
use util::{json, read_csv, Sandbox};

/// The reader's packages, pinned.
const PINNED: [&str; 2] = ["tensorboard==2.21.0", "pillow==13.0.0"];

/// Two cells of the tiny budget of tests/train.rs (512 steps per iteration, 8 iterations).
const GRID: &str = r#"
envs = ["car"]
methods = ["llpm", "quadratic"]
trajectories = [2]
seeds = [1]
set = ["actors.actors=2", "actors.steps_per_env=64", "train.eval_episodes=3", "proxy.updates=200"]

[steps]
car = 4096
"#;

/// Reads every run under argv[1] with TensorBoard's multiplexer and prints, per run, every
/// scalar series and every image (its size, and Pillow's decoded size and bytes' length).
const READER: &str = r#"
import io, json, math, sys
from PIL import Image
from tensorboard.backend.event_processing import event_accumulator as ea
from tensorboard.backend.event_processing.event_multiplexer import EventMultiplexer

mux = EventMultiplexer(size_guidance={ea.SCALARS: 0, ea.IMAGES: 0})
mux.AddRunsFromDirectory(sys.argv[1])
mux.Reload()
out = {}
for run in sorted(mux.Runs()):
    acc = mux.GetAccumulator(run)
    tags = acc.Tags()
    scalars = {t: [[s.step, None if math.isnan(s.value) else s.value] for s in acc.Scalars(t)]
               for t in tags[ea.SCALARS]}
    images = {}
    for t in tags[ea.IMAGES]:
        im = acc.Images(t)[-1]
        decoded = Image.open(io.BytesIO(im.encoded_image_string))
        decoded.load()
        images[t] = {"step": im.step, "width": im.width, "height": im.height,
                     "decoded": list(decoded.size), "bytes": len(im.encoded_image_string)}
    out[run] = {"scalars": scalars, "images": images}
print(json.dumps(out))
"#;

fn read_runs(sb: &Sandbox, logdir: &Path) -> serde_json::Value {
    let python = venv("py-tb-venv", &PINNED);
    let script = sb.write("read_tb.py", READER);
    json(&run(Command::new(python).arg(script).arg(logdir)))
}

#[test]
fn tensorboard_reads_the_grids_runs_by_cell_with_the_metrics_and_figures() {
    let sb = Sandbox::new();
    let grid = sb.write("grid.toml", GRID);
    let out = sb.join("out");
    sb.llpm(&[
        "experiment",
        grid.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .ok();
    let runs = read_runs(&sb, &out);
    let names: Vec<&String> = runs.as_object().unwrap().keys().collect();
    assert_eq!(
        names,
        [
            "car/llpm/k2/seed1/tensorboard",
            "car/quadratic/k2/seed1/tensorboard"
        ],
        "the runs TensorBoard lists under the grid's --out"
    );
    let cell = out.join("car/llpm/k2/seed1");
    let tb = &runs["car/llpm/k2/seed1/tensorboard"];
    let (header, rows) = read_csv(&cell.join("metrics.csv"));
    assert_eq!(rows.len(), 8);
    let scalars = tb["scalars"].as_object().unwrap();
    assert_eq!(
        scalars.len(),
        header.len(),
        "a scalar per column: {header:?}"
    );
    let steps_col = header.iter().position(|h| h == "env_steps").unwrap();
    for (c, column) in header.iter().enumerate() {
        let series = scalars[column.as_str()].as_array().unwrap();
        assert_eq!(series.len(), rows.len(), "{column}");
        for (row, point) in rows.iter().zip(series) {
            let step: u64 = row[steps_col].parse().unwrap();
            assert_eq!(point[0].as_u64(), Some(step), "{column}: step = env steps");
            let csv: f64 = row[c].parse().unwrap();
            match point[1].as_f64() {
                // TensorBoard keeps float32: the CSV's value rounded to it.
                Some(v) => assert_eq!(v as f32, csv as f32, "{column} at step {step}"),
                None => assert!(csv.is_nan(), "{column} at step {step}: NaN in TensorBoard"),
            }
        }
    }
    let last_steps: u64 = rows[7][steps_col].parse().unwrap();
    for name in ["landscape", "learning_curve"] {
        let image = &tb["images"][format!("plots/{name}")];
        let png = std::fs::read(cell.join(format!("plots/{name}.png"))).unwrap();
        assert_eq!(
            image["bytes"].as_u64(),
            Some(png.len() as u64),
            "{name}: {image}"
        );
        assert_eq!(image["step"].as_u64(), Some(last_steps), "{name}");
        assert_eq!(
            image["decoded"],
            serde_json::json!([image["width"], image["height"]]),
            "{name} decodes to the size its event states"
        );
        assert!(image["width"].as_u64().unwrap() > 100, "{image}");
    }
    // A method without a fitted proxy has no landscape, and the same columns.
    let quadratic = &runs["car/quadratic/k2/seed1/tensorboard"];
    assert_eq!(
        quadratic["scalars"].as_object().unwrap().len(),
        header.len()
    );
}

#[test]
fn a_run_whose_events_cannot_be_written_warns_once_and_trains_to_the_end() {
    let sb = Sandbox::new();
    let run = sb.llpm_with_env(
        &[("LLPM_FAULT_TENSORBOARD_FILE", "/dev/full")],
        &[
            "train",
            "--env",
            "car",
            "--method",
            "quadratic",
            "--run-dir",
            "run",
            "--steps",
            "4096",
            "--actors",
            "2",
            "--set",
            "actors.steps_per_env=64",
            "--set",
            "train.eval_episodes=3",
        ],
    );
    run.ok();
    let warnings: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.contains("TensorBoard:"))
        .collect();
    assert_eq!(warnings.len(), 1, "one warning:\n{}", run.stderr);
    assert!(
        warnings[0].contains("WARN") && warnings[0].contains("the training goes on"),
        "{}",
        warnings[0]
    );
    let (_, rows) = read_csv(&sb.join("run/metrics.csv"));
    assert_eq!(rows.len(), 8);
    assert!(sb.join("run/summary.json").is_file());
}
