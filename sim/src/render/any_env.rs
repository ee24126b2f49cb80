//! [`Draw`] for [`AnyEnv`]: the variant's own drawing.

use super::renderer::{Draw, Pen};
use crate::any_env::AnyEnv;

impl Draw for AnyEnv {
    fn camera(&self) -> ([f64; 2], [f64; 2]) {
        match self {
            AnyEnv::Acrobot(e) => e.camera(),
            AnyEnv::Car(e) => e.camera(),
            AnyEnv::Quadrotor(e) => e.camera(),
            AnyEnv::Standing(e) => e.camera(),
        }
    }

    fn trace_point(&self) -> Option<[f64; 2]> {
        match self {
            AnyEnv::Acrobot(e) => e.trace_point(),
            AnyEnv::Car(e) => e.trace_point(),
            AnyEnv::Quadrotor(e) => e.trace_point(),
            AnyEnv::Standing(e) => e.trace_point(),
        }
    }

    fn draw(&self, pen: &mut Pen<'_>) {
        match self {
            AnyEnv::Acrobot(e) => e.draw(pen),
            AnyEnv::Car(e) => e.draw(pen),
            AnyEnv::Quadrotor(e) => e.draw(pen),
            AnyEnv::Standing(e) => e.draw(pen),
        }
    }
}
