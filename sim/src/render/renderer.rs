//! [`Draw`] (what an env shows of its state), [`Pen`] (drawing in world coordinates) and
//! [`Renderer`] (a canvas, the trace an env leaves, and the buffers drawing needs).

use super::canvas::{Canvas, Rgb, MAX_POLYGON_VERTICES};
use super::color;
use super::view::View;
use crate::env::Env;
use crate::physics::{Data, Model};

/// Widths in pixels are given for a canvas of this size and scaled to the actual one.
pub const REFERENCE_SIZE_PX: usize = 400;

/// What an env shows of its current state in a picture (implemented by every llpm env and
/// by [`crate::AnyEnv`]).
pub trait Draw: Env {
    /// The world box `(lo, hi)` (m; x right, y up) the picture frames for the current state.
    fn camera(&self) -> ([f64; 2], [f64; 2]);

    /// The world point whose path the picture keeps as a trace (the car's rear axle), or
    /// `None` for an env without one.
    fn trace_point(&self) -> Option<[f64; 2]> {
        None
    }

    /// Draws the current state (the background is already painted).
    fn draw(&self, pen: &mut Pen<'_>);
}

/// Draws on a canvas in world coordinates (m) through a [`View`].
pub struct Pen<'a> {
    canvas: &'a mut Canvas,
    view: View,
    unit_px: f64,
    trace: &'a [[f64; 2]],
    kinematics: &'a mut Option<Data>,
}

impl Pen<'_> {
    /// The view from world to pixels.
    pub fn view(&self) -> &View {
        &self.view
    }

    /// The trace so far: [`Draw::trace_point`] after the reset and after every step since.
    pub fn trace(&self) -> &[[f64; 2]] {
        self.trace
    }

    /// `px` pixels of a [`REFERENCE_SIZE_PX`] canvas, scaled to this one.
    fn px(&self, px: f64) -> f64 {
        px * self.unit_px
    }

    /// A segment between world points, `width_px` wide (at the reference size).
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width_px: f64, color: Rgb) {
        let w = self.px(width_px);
        self.canvas.line(self.view.px(a), self.view.px(b), w, color);
    }

    /// Segments through `points` in order, `width_px` wide, round-jointed when thick.
    pub fn polyline(
        &mut self,
        points: impl IntoIterator<Item = [f64; 2]>,
        width_px: f64,
        color: Rgb,
    ) {
        let w = self.px(width_px);
        let mut last: Option<[f64; 2]> = None;
        for p in points {
            let q = self.view.px(p);
            if let Some(l) = last {
                self.canvas.line(l, q, w, color);
                if w > 1.0 {
                    self.canvas.disc(q, w / 2.0, color);
                }
            }
            last = Some(q);
        }
    }

    /// The trace (see [`Pen::trace`]) as a polyline `width_px` wide.
    pub fn trace_polyline(&mut self, width_px: f64, color: Rgb) {
        let trace = self.trace;
        self.polyline(trace.iter().copied(), width_px, color);
    }

    /// A filled disc of `radius_px` pixels (at the reference size) around world point `c`.
    pub fn dot(&mut self, c: [f64; 2], radius_px: f64, color: Rgb) {
        let r = self.px(radius_px);
        self.canvas.disc(self.view.px(c), r, color);
    }

    /// A capsule (a segment with round ends) of `radius_m` metres about `a → b`.
    pub fn capsule(&mut self, a: [f64; 2], b: [f64; 2], radius_m: f64, color: Rgb) {
        let r = radius_m * self.view.scale_px_per_m();
        self.canvas
            .capsule(self.view.px(a), self.view.px(b), r, color);
    }

    /// A filled convex polygon of world points.
    ///
    /// # Panics
    /// With more than [`MAX_POLYGON_VERTICES`] points.
    pub fn polygon(&mut self, points: &[[f64; 2]], color: Rgb) {
        let mut px = [[0.0; 2]; MAX_POLYGON_VERTICES];
        assert!(
            points.len() <= MAX_POLYGON_VERTICES,
            "a polygon of {} points",
            points.len()
        );
        for (q, p) in px.iter_mut().zip(points) {
            *q = self.view.px(*p);
        }
        self.canvas.convex_polygon(&px[..points.len()], color);
    }

    /// A scratch [`Data`] of `model` (made on first use, kept by the renderer) for drawing
    /// bodies from a state: the env's own data may hold the poses of a mid-step stage.
    pub fn kinematics(&mut self, model: &Model) -> &mut Data {
        let fits = self
            .kinematics
            .as_ref()
            .is_some_and(|d| d.qpos.len() == model.nq());
        if !fits {
            *self.kinematics = Some(Data::new(model));
        }
        self.kinematics.as_mut().expect("made above")
    }
}

/// Renders an env's state into an RGB canvas, keeping what a picture needs across steps
/// (the car's trace). Call [`Renderer::reset`] after the env's reset, [`Renderer::record`]
/// after every step, and [`Renderer::render`] for a picture. Sized once: the trace holds an
/// episode's points (`max_episode_steps + 1`) without growing.
///
/// # Examples
/// ```
/// use llpm_sim::render::{color, Renderer};
/// use llpm_sim::{Acrobot, Env};
/// let mut env = Acrobot::new();
/// let mut obs = [0.0f32; 6];
/// env.reset(Some(0), &mut obs);
/// let mut renderer = Renderer::new(200, 200);
/// renderer.reset(&env);
/// env.step(&[2.0], &mut obs)?;
/// renderer.record(&env);
/// let frame = renderer.render(&env);
/// assert_eq!(frame.pixels().len(), 200 * 200 * 3);
/// assert_eq!(frame.pixel(0, 199), color::BACKGROUND);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Renderer {
    canvas: Canvas,
    trace: Vec<[f64; 2]>,
    kinematics: Option<Data>,
}

impl Renderer {
    /// A renderer of `width × height` pixels.
    ///
    /// # Panics
    /// If either side is 0.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            canvas: Canvas::new(width, height),
            trace: Vec::new(),
            kinematics: None,
        }
    }

    /// Starts a new episode's trace at the env's (just reset) state.
    pub fn reset<E: Draw + ?Sized>(&mut self, env: &E) {
        self.trace.clear();
        self.trace.reserve(env.spec().max_episode_steps + 1);
        self.record(env);
    }

    /// Adds the env's state after a step to the trace.
    pub fn record<E: Draw + ?Sized>(&mut self, env: &E) {
        if let Some(p) = env.trace_point() {
            self.trace.push(p);
        }
    }

    /// The trace so far (world points, m).
    pub fn trace(&self) -> &[[f64; 2]] {
        &self.trace
    }

    /// The view the env's current state is drawn through.
    pub fn view<E: Draw + ?Sized>(&self, env: &E) -> View {
        let (lo, hi) = env.camera();
        View::fit(lo, hi, self.canvas.width(), self.canvas.height())
    }

    /// Draws the env's current state and returns the picture.
    pub fn render<E: Draw + ?Sized>(&mut self, env: &E) -> &Canvas {
        let view = self.view(env);
        self.canvas.fill(color::BACKGROUND);
        let side = self.canvas.width().min(self.canvas.height());
        let mut pen = Pen {
            unit_px: side as f64 / REFERENCE_SIZE_PX as f64,
            canvas: &mut self.canvas,
            view,
            trace: &self.trace,
            kinematics: &mut self.kinematics,
        };
        env.draw(&mut pen);
        &self.canvas
    }

    /// The last picture drawn.
    pub fn canvas(&self) -> &Canvas {
        &self.canvas
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AnyEnv, AnyExpert, EnvConfig, Expert};

    const NAMES: [&str; 5] = [
        "acrobot",
        "car",
        "quadrotor",
        "hopper-standing",
        "walker-standing",
    ];

    /// `steps` expert steps of env `name` from seed 4, each recorded; the env and renderer.
    fn drive(name: &str, steps: usize, size: usize) -> (AnyEnv, Renderer) {
        let mut env = AnyEnv::from_config(&EnvConfig::named(name).unwrap()).unwrap();
        let mut expert = AnyExpert::for_env(&env);
        let spec = env.spec().clone();
        let (mut obs, mut act) = (
            vec![0.0f32; spec.obs_dim()],
            vec![0.0f32; spec.action_dim()],
        );
        env.reset(Some(4), &mut obs);
        let mut renderer = Renderer::new(size, size);
        renderer.reset(&env);
        for _ in 0..steps {
            expert.act(&env, &obs, &mut act);
            env.step(&act, &mut obs).unwrap();
            renderer.record(&env);
        }
        (env, renderer)
    }

    #[test]
    fn every_env_draws_in_palette_colours_and_its_picture_changes_as_it_moves() {
        for name in NAMES {
            let (env, mut renderer) = drive(name, 0, 120);
            let first = renderer.render(&env).clone();
            let (env, mut renderer) = drive(name, 30, 120);
            let later = renderer.render(&env).clone();
            assert_ne!(first, later, "{name}: 30 steps drew the same picture");
            for px in later.pixels().chunks_exact(3) {
                let rgb = [px[0], px[1], px[2]];
                assert!(color::palette_index(rgb).is_some(), "{name}: {rgb:?}");
            }
            let drawn = later
                .pixels()
                .chunks_exact(3)
                .filter(|p| *p != color::BACKGROUND)
                .count();
            assert!(drawn > 200, "{name}: only {drawn} pixels drawn");
        }
    }

    #[test]
    fn the_cars_trace_ends_at_its_rear_axle() {
        let (env, mut renderer) = drive("car", 40, 400);
        let AnyEnv::Car(car) = &env else {
            unreachable!()
        };
        assert_eq!(
            renderer.trace().len(),
            41,
            "the reset's point and one per step"
        );
        let [x, y, _, _] = car.pose();
        assert_eq!(renderer.trace().last(), Some(&[x, y]));
        let (i, j) = renderer.view(&env).pixel_of([x, y]);
        let frame = renderer.render(&env);
        assert_eq!(frame.pixel(i as usize, j as usize), color::TRACE);
        // The start of the trace is far behind, and drawn too.
        let (i0, j0) = renderer.view(&env).pixel_of(renderer.trace()[0]);
        assert_eq!(
            renderer.canvas().pixel(i0 as usize, j0 as usize),
            color::TRACE
        );
        assert!((i - i0).abs() + (j - j0).abs() > 20);
    }

    #[test]
    fn the_standing_figures_follow_the_state_not_the_engines_mid_step_poses() {
        for name in ["hopper-standing", "walker-standing"] {
            let (mut env, mut renderer) = drive(name, 20, 120);
            let picture = renderer.render(&env).clone();
            // The same state restored into a fresh env (whose data holds its own poses).
            let mut state = vec![0.0; env.spec().state_dim()];
            env.state_into(&mut state);
            let mut fresh = AnyEnv::from_config(&EnvConfig::named(name).unwrap()).unwrap();
            fresh.set_state(&state).unwrap();
            assert_eq!(renderer.render(&fresh), &picture, "{name}");
            // And a changed pose draws another picture.
            state[2] += 0.3;
            env.set_state(&state).unwrap();
            assert_ne!(renderer.render(&env), &picture, "{name}");
        }
    }
}
