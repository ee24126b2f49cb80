//! Every way out of the car's loop leaves the vehicle with STOP: the end of a run, a runtime
//! dropped without running (an error on the caller's side), and a panic in the middle of a
//! cycle. The vehicle here records every command the runtime sends.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use llpm_deploy::store::PolicyStore;
use llpm_deploy::vehicle::{Reading, SimVehicle, SimVehicleConfig, Vehicle, Waker};
use llpm_deploy::{
    encode_policy_update, CarDescriptor, CarRuntime, CarSetup, Command, PolicyCheck, VehicleParams,
};
use llpm_sim::car::{CarConfig, CarParams};
use llpm_transport::net::{NetSession, Role, ZenohConfig};
use llpm_transport::signing::{Trust, WeightsSigner};

/// The simulated car, recording what it is told; it panics at reading `panic_at`.
struct Recording {
    sim: SimVehicle,
    sent: Arc<Mutex<Vec<Command>>>,
    readings: u64,
    panic_at: Option<u64>,
}

impl Vehicle for Recording {
    fn poll(&mut self, now: Instant) -> Option<Reading> {
        let reading = self.sim.poll(now)?;
        self.readings += 1;
        if self.panic_at == Some(self.readings) {
            panic!("a bug in the vehicle backend");
        }
        Some(reading)
    }

    fn next_due(&self) -> Option<Instant> {
        self.sim.next_due()
    }

    fn send(&mut self, command: &Command) -> Result<(), llpm_deploy::CarError> {
        self.sent.lock().unwrap().push(*command);
        self.sim.send(command)
    }
}

/// A car runtime on a session with no endpoints (nothing leaves the process), with a
/// recording vehicle; returns it and the commands it sends.
fn car(dir: &std::path::Path, panic_at: Option<u64>) -> (CarRuntime, Arc<Mutex<Vec<Command>>>) {
    let period = Duration::from_millis(10);
    let car = CarConfig::default();
    let params = CarParams::from_config(&car);
    let sent = Arc::new(Mutex::new(Vec::new()));
    let vehicle = Recording {
        sim: SimVehicle::new(&car, SimVehicleConfig::default(), period).unwrap(),
        sent: Arc::clone(&sent),
        readings: 0,
        panic_at,
    };
    // A stored, signed policy: the car drives from its first reading.
    let store = PolicyStore::open(&dir.join("state")).unwrap();
    let signer = WeightsSigner::from_seed([1; 32]);
    let policy = {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let action = llpm_nn::PolicyAction::Continuous { act_dim: 2 };
        let p = llpm_nn::Policy::new(4, action, &[8], llpm_nn::Activation::Tanh, &mut rng);
        let mut file = llpm_nn::TensorFile::new();
        p.write_to(&mut file).unwrap();
        file.to_bytes().unwrap()
    };
    let d = CarDescriptor::new(VehicleParams::of(&params), "test");
    store
        .save(&encode_policy_update(&signer, 1, 1, None, &d, &policy))
        .unwrap();
    let session = NetSession::open(&ZenohConfig::default(), Role::Car(1), "car").unwrap();
    let setup = CarSetup {
        id: 1,
        car,
        period,
        deadline: period,
        max_reading_age: Duration::from_secs(1),
        max_lateral_m: 0.3,
        check: PolicyCheck {
            car_id: 1,
            trust: Trust::key(signer.public()),
            params: VehicleParams::of(&params),
        },
        store,
        log_path: dir.join("car-1.mcap"),
        live: None,
        max_cycles: Some(20),
        exit_at_end: false,
    };
    let runtime = CarRuntime::new(
        setup,
        &session,
        Box::new(vehicle),
        Arc::new(Waker::default()),
    )
    .unwrap();
    (runtime, sent)
}

fn last_is_stop(sent: &Mutex<Vec<Command>>) -> bool {
    sent.lock().unwrap().last().is_some_and(Command::is_stop)
}

#[test]
fn a_run_that_ends_leaves_the_vehicle_with_stop() {
    let dir = tempfile::tempdir().unwrap();
    let (runtime, sent) = car(dir.path(), None);
    let summary = runtime.run(&AtomicBool::new(false)).unwrap();
    assert_eq!(summary.cycles, 20);
    assert!(last_is_stop(&sent));
}

#[test]
fn a_runtime_dropped_without_running_sends_stop() {
    let dir = tempfile::tempdir().unwrap();
    let (runtime, sent) = car(dir.path(), None);
    assert!(sent.lock().unwrap().is_empty());
    drop(runtime);
    assert_eq!(sent.lock().unwrap().len(), 1);
    assert!(last_is_stop(&sent), "the drop guard's STOP");
}

#[test]
fn a_panic_in_the_middle_of_the_loop_still_ends_in_stop() {
    let dir = tempfile::tempdir().unwrap();
    let (runtime, sent) = car(dir.path(), Some(5));
    let result = catch_unwind(AssertUnwindSafe(|| runtime.run(&AtomicBool::new(false))));
    assert!(result.is_err(), "the vehicle panicked");
    let sent = sent.lock().unwrap();
    assert!(sent.len() >= 4, "{} commands", sent.len());
    assert!(
        !sent[sent.len() - 2].is_stop(),
        "the car drove before the panic: {sent:?}"
    );
    assert!(
        sent.last().unwrap().is_stop(),
        "the last of {} commands",
        sent.len()
    );
}
