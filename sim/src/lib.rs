//! llpm-sim: the simulators llpm trains on (Acrobot, car, quadrotor, Hopper, Walker).
//! Each implements [`Env`]: physics in f64, observations written as f32 into your buffer.
//! A leaf: knows nothing of networks, rewards or transport.

pub mod physics;
