//! `llpm eval --video FILE.gif`, decoded with the `gif` crate: a frame per env step for every
//! env, the frames change, the last frame is exactly what `llpm_sim::render` draws for the
//! episode's end (so Python's `render()` and the video are one drawing), and the car's
//! trace ends at the car's final position in pixel space. MP4 is refused, saying why.

mod util;

use std::path::Path;

use llpm_sim::render::{color, Renderer};
use llpm_sim::{derive_seed, AnyEnv, AnyExpert, Env, EnvConfig, Expert, ENV_STREAM};
use util::{json, repo_root, Sandbox};

/// A decoded GIF: its side, and every frame as palette indices (composited: each stored
/// frame is the rectangle that changed, over the frame before).
struct Decoded {
    width: usize,
    frames: Vec<Vec<u8>>,
    palette: Vec<u8>,
}

fn decode(path: &Path) -> Decoded {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap();
    let (width, height) = (decoder.width() as usize, decoder.height() as usize);
    assert_eq!(width, height, "square frames");
    let palette = decoder.global_palette().expect("a global palette").to_vec();
    let mut canvas = vec![0u8; width * height];
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!(frame.dispose, gif::DisposalMethod::Keep);
        let (l, t, w) = (
            frame.left as usize,
            frame.top as usize,
            frame.width as usize,
        );
        for (r, row) in frame.buffer.chunks_exact(w).enumerate() {
            let at = (t + r) * width + l;
            canvas[at..at + w].copy_from_slice(row);
        }
        frames.push(canvas.clone());
    }
    Decoded {
        width,
        frames,
        palette,
    }
}

/// The `[env]` table of `configs/NAME.toml` (what `--env NAME` resolves).
fn shipped_env(name: &str) -> EnvConfig {
    let text = std::fs::read_to_string(repo_root().join(format!("configs/{name}.toml"))).unwrap();
    let table: toml::Table = text.parse().unwrap();
    table["env"].clone().try_into().unwrap()
}

/// `llpm eval --env NAME --policy POLICY -n 1 --video NAME.gif` plus `extra`: the decoded
/// video and the episode's length.
fn video(sb: &Sandbox, name: &str, policy: &str, extra: &[&str]) -> (Decoded, usize) {
    let path = sb.join(&format!("{name}.gif"));
    let mut args = vec![
        "eval",
        "--env",
        name,
        "--policy",
        policy,
        "-n",
        "1",
        "--json",
        "--video",
        path.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let report = json(sb.llpm(&args).ok());
    let length = report["length"]["mean"].as_f64().unwrap() as usize;
    eprintln!(
        "{name}: {length} steps, {} bytes",
        std::fs::metadata(&path).unwrap().len()
    );
    (decode(&path), length)
}

#[test]
fn the_cars_video_has_a_frame_per_step_and_its_trace_ends_where_the_car_did() {
    let sb = Sandbox::new();
    let (gif, steps) = video(&sb, "car", "expert", &[]);
    assert_eq!(gif.width, 400);
    assert_eq!(gif.frames.len(), steps, "a frame per env step");
    for (t, pair) in gif.frames.windows(2).enumerate() {
        assert_ne!(pair[0], pair[1], "frames {t} and {} are the same", t + 1);
    }
    // The same episode in-process: eval's episode 0 of seed 0, the built-in expert.
    let mut env = AnyEnv::from_config(&shipped_env("car")).unwrap();
    let mut expert = AnyExpert::for_env(&env);
    let spec = env.spec().clone();
    let (mut obs, mut act) = (
        vec![0.0f32; spec.obs_dim()],
        vec![0.0f32; spec.action_dim()],
    );
    env.reset(Some(derive_seed(0, ENV_STREAM, 0)), &mut obs);
    let mut renderer = Renderer::new(400, 400);
    renderer.reset(&env);
    for _ in 0..steps {
        expert.act(&env, &obs, &mut act);
        env.step(&act, &mut obs).unwrap();
        renderer.record(&env);
    }
    let AnyEnv::Car(car) = &env else {
        unreachable!()
    };
    let [x, y, _, _] = car.pose();
    let (i, j) = renderer.view(&env).pixel_of([x, y]);
    let at = j as usize * 400 + i as usize;
    let index = |rgb: [u8; 3]| {
        gif.palette
            .chunks_exact(3)
            .position(|c| c == rgb)
            .expect("in the palette") as u8
    };
    let last = gif.frames.last().unwrap();
    assert_eq!(last[at], index(color::TRACE), "the trace's end at the car");
    // The last frame in which the car was more than 8 pixels (the trace's end dot and
    // more) short of there: the trace did not reach it yet. Frame f follows step f + 1.
    let view = renderer.view(&env);
    let far = (0..steps)
        .rev()
        .find(|&f| {
            let (a, b) = view.pixel_of(renderer.trace()[f + 1]);
            (a - i).abs().max((b - j).abs()) > 8
        })
        .expect("the car moved");
    assert_ne!(
        gif.frames[far][at],
        index(color::TRACE),
        "frame {far} of {steps}: the trace already reached the end"
    );
    // The last frame is the renderer's picture of the end, pixel for pixel.
    let picture = renderer.render(&env);
    let rgb: Vec<u8> = last
        .iter()
        .flat_map(|&k| gif.palette[3 * k as usize..3 * k as usize + 3].to_vec())
        .collect();
    assert!(
        rgb == picture.pixels(),
        "the video's last frame is the renderer's"
    );
}

#[test]
fn every_envs_video_has_a_frame_per_step_that_changes_and_mp4_is_refused() {
    let sb = Sandbox::new();
    for name in ["acrobot", "quadrotor", "hopper-standing", "walker-standing"] {
        // Random actions: the figures move (the experts hold them nearly still).
        let (gif, steps) = video(&sb, name, "random", &["--video-size", "96"]);
        assert_eq!(gif.width, 96, "{name}");
        assert_eq!(gif.frames.len(), steps, "{name}: a frame per env step");
        let changed = gif.frames.windows(2).filter(|p| p[0] != p[1]).count();
        assert!(
            changed * 2 > steps,
            "{name}: only {changed} of {steps} frames differ from the one before"
        );
    }
    let err = sb
        .llpm(&[
            "eval", "--env", "car", "--policy", "expert", "-n", "1", "--video", "v.mp4",
        ])
        .failed()
        .to_string();
    assert!(err.contains("MP4 is not offered"), "{err}");
}
