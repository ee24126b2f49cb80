//! Property tests: seeding, energy conservation, thread-count independence.

mod common;

use common::{all_configs, build, random_action};
use llpm_sim::{Acrobot, AcrobotExpert, Env, VecEnv, VecStepOut};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Acrobot start states with moderate energy (velocities stay inside Gymnasium's bounds).
fn acrobot_state() -> impl Strategy<Value = [f64; 4]> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(a, b, c, d)| [a, b, c, d])
}

fn config_index() -> impl Strategy<Value = usize> {
    0..all_configs().len()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn same_seed_gives_same_reset(seed in any::<u64>(), which in config_index()) {
        let (_, config) = &all_configs()[which];
        let (mut a, mut b) = (build(config), build(config));
        let d = a.spec().obs_dim();
        let (mut oa, mut ob) = (vec![0.0f32; d], vec![0.0f32; d]);
        // b first runs another episode: reseeding must make it forget.
        b.reset(Some(seed ^ 1), &mut ob);
        a.reset(Some(seed), &mut oa);
        b.reset(Some(seed), &mut ob);
        prop_assert_eq!(&oa, &ob);
        let (mut sa, mut sb) = (vec![0.0; a.spec().state_dim()], vec![0.0; b.spec().state_dim()]);
        a.state_into(&mut sa);
        b.state_into(&mut sb);
        prop_assert_eq!(sa, sb);
    }

    /// Without torque (and Acrobot has no friction) RK4 at dt = 0.2 s keeps the mechanical
    /// energy within 12% of the start energy over 100 steps (20 s): RK4's own drift is 1.7%
    /// of it for small swings and at most 10% in this box of start states (measured on
    /// 40 000 of them, half near its corners). A bound fixed in joules (it was 0.78 J) says
    /// nothing of the many starts whose energy is a fraction of that.
    #[test]
    fn acrobot_energy_drift_is_bounded_without_torque(s0 in acrobot_state()) {
        let mut env = Acrobot::new();
        env.set_state(&[s0[0], s0[1], s0[2], s0[3], 0.0]).unwrap();
        let e0 = AcrobotExpert::energy(&env.physical_state());
        let mut obs = [0.0f32; 6];
        let mut worst = 0.0f64;
        for _ in 0..100 {
            env.step(&[1.0], &mut obs).unwrap();
            worst = worst.max((AcrobotExpert::energy(&env.physical_state()) - e0).abs());
        }
        prop_assert!(e0 > 0.0, "start energy {}", e0);
        prop_assert!(worst <= 0.12 * e0, "energy drift {} from {} J", worst, e0);
    }

    #[test]
    fn vec_env_is_identical_with_and_without_rayon(seed in any::<u64>(), e in 1usize..12, which in config_index()) {
        let (_, config) = &all_configs()[which];
        let run = |parallel: bool| {
            let mut venv = VecEnv::from_config(config, e, seed).unwrap();
            venv.set_parallel(parallel);
            let spec = venv.spec().clone();
            let (od, ad) = (spec.obs_dim(), spec.action_dim());
            let mut obs = vec![0.0f32; e * od];
            let mut fin = vec![0.0f32; e * od];
            let (mut r, mut te, mut tr) = (vec![0.0f32; e], vec![0.0f32; e], vec![0.0f32; e]);
            let mut act = vec![0.0f32; e * ad];
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut trace = Vec::new();
            venv.reset(&mut obs).unwrap();
            for _ in 0..120 {
                for a in act.chunks_mut(ad) {
                    random_action(&spec.action_space, &mut rng, a);
                }
                venv.step(&act, VecStepOut { obs: &mut obs, task_reward: &mut r, terminated: &mut te, truncated: &mut tr, final_obs: &mut fin }).unwrap();
                trace.push((obs.clone(), r.clone(), te.clone(), tr.clone(), fin.clone()));
            }
            (trace, venv.finished().to_vec())
        };
        let (seq, par) = (run(false), run(true));
        prop_assert!(seq == par);
    }
}
