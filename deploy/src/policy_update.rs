//! A policy for the car on the wire: a signed weights message of kind
//! [`WeightsKind::CarPolicy`] whose parts are a [`CarDescriptor`] (JSON) and the policy
//! (safetensors). [`PolicyCheck::verify`] is everything the car checks before it drives one.

use llpm_nn::{Policy, PolicyAction, TensorFile};
use llpm_sim::car::CarParams;
use llpm_transport::signing::{Trust, WeightsSigner};
use llpm_transport::weights::{encode, WEIGHTS_HEADER_BYTES};
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};
use serde::{Deserialize, Serialize};

use crate::error::Rejection;
use crate::store::CarState;

/// [`WeightsHeader::request`] bit: a rollback — the sender asks the car to take this policy
/// although it is not newer than the highest version it accepted; the descriptor names the
/// version it replaces ([`CarDescriptor::replaces`]).
pub const ALLOW_ROLLBACK: u64 = 1;
/// Largest descriptor read (it is a few hundred bytes).
pub const MAX_DESCRIPTOR_BYTES: u64 = 64 * 1024;
/// Largest policy read: far above a car policy (~20 kB), far below what could hurt the car.
pub const MAX_POLICY_BYTES: u64 = 16 << 20;
/// Largest magnitude of any network parameter, log-std and normaliser statistic accepted.
pub const MAX_ABS_PARAMETER: f64 = 1e4;
/// Observation width of the car's policy: `(V_t − v, θ_e, d_e, v)`.
pub const CAR_OBS_DIM: usize = 4;
/// Action width of the car's policy: `(a, δ)` normalised to `[−1, 1]`.
pub const CAR_ACT_DIM: usize = 2;
/// Relative tolerance of a vehicle parameter compared with the car's own.
const PARAM_TOLERANCE: f64 = 1e-9;

/// The vehicle parameters a policy depends on: what it was trained on must be what it drives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Control period `Δt` (s).
    pub dt_s: f64,
    /// Target speed `V_t` (m/s).
    pub target_speed_mps: f64,
    /// Wheelbase (m).
    pub wheelbase_m: f64,
    /// Steering limit (rad): action `δ = ±1`.
    pub max_steer_rad: f64,
    /// Acceleration limit (m/s²): action `a = ±1`.
    pub max_accel_mps2: f64,
    /// Speed limit (m/s).
    pub max_speed_mps: f64,
}

impl VehicleParams {
    /// The parameters of a car env.
    pub fn of(params: &CarParams) -> Self {
        Self {
            dt_s: params.dt_s,
            target_speed_mps: params.target_speed_mps,
            wheelbase_m: params.wheelbase_m,
            max_steer_rad: params.max_steer_rad,
            max_accel_mps2: params.max_accel_mps2,
            max_speed_mps: params.max_speed_mps,
        }
    }

    fn fields(&self) -> [(&'static str, f64); 6] {
        [
            ("dt_s", self.dt_s),
            ("target_speed_mps", self.target_speed_mps),
            ("wheelbase_m", self.wheelbase_m),
            ("max_steer_rad", self.max_steer_rad),
            ("max_accel_mps2", self.max_accel_mps2),
            ("max_speed_mps", self.max_speed_mps),
        ]
    }

    /// The first parameter that differs from `ours`, as a sentence.
    fn differs_from(&self, ours: &Self) -> Option<String> {
        self.fields()
            .iter()
            .zip(ours.fields())
            .find(|((_, theirs), (_, ours))| {
                beyond((theirs - ours).abs(), PARAM_TOLERANCE * ours.abs().max(1.0))
            })
            .map(|((name, theirs), (_, ours))| format!("{name} = {theirs}, this car has {ours}"))
    }
}

/// What a car policy says about itself: part 1 of the message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarDescriptor {
    /// Always `car`.
    pub env: String,
    /// Observation width ([`CAR_OBS_DIM`]).
    pub obs_dim: usize,
    /// Action width ([`CAR_ACT_DIM`]).
    pub act_dim: usize,
    /// The parameters the policy was trained with.
    pub params: VehicleParams,
    /// Where the policy came from (a file, a run and its method), for the logs.
    pub source: String,
    /// A rollback's: the version it replaces, which must be the one driving. A rollback is
    /// taken once; absent for a policy that is not one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replaces: Option<u64>,
}

impl CarDescriptor {
    /// The descriptor of a car policy trained with `params`.
    pub fn new(params: VehicleParams, source: impl Into<String>) -> Self {
        Self {
            env: "car".into(),
            obs_dim: CAR_OBS_DIM,
            act_dim: CAR_ACT_DIM,
            params,
            source: source.into(),
            replaces: None,
        }
    }
}

/// Builds the signed message carrying `policy` (safetensors bytes) to car `car_id` as
/// `version`; `rollback_of`, for a rollback, is the version it replaces (the one driving).
pub fn encode_policy_update(
    signer: &WeightsSigner,
    car_id: u32,
    version: u64,
    rollback_of: Option<u64>,
    descriptor: &CarDescriptor,
    policy: &[u8],
) -> Vec<u8> {
    let descriptor = CarDescriptor {
        replaces: rollback_of,
        ..descriptor.clone()
    };
    // A descriptor of plain numbers and strings always serialises.
    let descriptor = serde_json::to_vec(&descriptor).unwrap_or_default();
    let parts: [&[u8]; 3] = [&descriptor, policy, &[]];
    let flags = if rollback_of.is_some() {
        ALLOW_ROLLBACK
    } else {
        0
    };
    let mut header = WeightsHeader::new(
        u64::from(car_id),
        version,
        flags,
        WeightsKind::CarPolicy,
        parts,
    );
    signer.sign(&mut header);
    let mut out = Vec::new();
    encode(&header, parts, &mut out);
    out
}

/// A policy that passed every check, ready to drive.
#[derive(Debug, Clone)]
pub struct VerifiedPolicy {
    /// Its version.
    pub version: u64,
    /// SHA-256 of the message body, hex.
    pub sha256: String,
    /// Its descriptor.
    pub descriptor: CarDescriptor,
    /// The policy.
    pub policy: Policy,
    /// Whether it was a rollback (accepted once: its digest goes into the car's state).
    pub rollback: bool,
}

/// What a policy's version is checked against.
#[derive(Debug, Clone, Copy)]
pub enum VersionRule<'a> {
    /// The stored message at start: the car accepted it before.
    Stored,
    /// A new message: newer than every version the car accepted, or a rollback naming the
    /// version driving as the one it replaces and not taken before.
    New {
        /// The version driving.
        driving: Option<u64>,
        /// What the car accepted over its life.
        state: &'a CarState,
    },
}

/// What the car accepts: whose signatures, for which car, trained on which vehicle.
#[derive(Debug, Clone)]
pub struct PolicyCheck {
    /// The car's id: the message's run id must be it.
    pub car_id: u32,
    /// Trusted signing keys.
    pub trust: Trust,
    /// This car's parameters.
    pub params: VehicleParams,
}

impl PolicyCheck {
    /// Checks a policy message, in this order: the signature against the trusted keys (before
    /// anything the header describes is read), the format, car id, kind, lengths and SHA-256,
    /// the descriptor against this car, the policy file (shapes, finite values, every parameter
    /// within ±[`MAX_ABS_PARAMETER`], finite actions on probe observations), and last the
    /// version by `rule`.
    ///
    /// # Errors
    /// The first [`Rejection`] met.
    pub fn verify(&self, bytes: &[u8], rule: VersionRule<'_>) -> Result<VerifiedPolicy, Rejection> {
        let header = WeightsHeader::from_bytes(bytes)?;
        self.trust.verify(&header)?;
        if header.config_len > MAX_DESCRIPTOR_BYTES || header.policy_len > MAX_POLICY_BYTES {
            return Err(Rejection::Policy(format!(
                "descriptor of {} bytes or policy of {} bytes, limits {MAX_DESCRIPTOR_BYTES} and {MAX_POLICY_BYTES}",
                header.config_len, header.policy_len
            )));
        }
        let msg = WeightsMsg::parse(
            header,
            &bytes[WEIGHTS_HEADER_BYTES..],
            Some(u64::from(self.car_id)),
        )?;
        if msg.kind != WeightsKind::CarPolicy {
            return Err(Rejection::Kind { kind: header.kind });
        }
        let descriptor: CarDescriptor = serde_json::from_str(msg.config)
            .map_err(|e| Rejection::Mismatch(format!("descriptor: {e}")))?;
        self.check_descriptor(&descriptor)?;
        let policy = check_policy(msg.policy, header.version)?;
        let rollback = header.request & ALLOW_ROLLBACK != 0;
        let sha256 = hex(&header.sha256);
        if let VersionRule::New { driving, state } = rule {
            check_version(
                header.version,
                rollback,
                &descriptor,
                &sha256,
                driving,
                state,
            )?;
        }
        Ok(VerifiedPolicy {
            version: header.version,
            sha256,
            descriptor,
            policy,
            rollback,
        })
    }

    fn check_descriptor(&self, d: &CarDescriptor) -> Result<(), Rejection> {
        if d.env != "car" {
            return Err(Rejection::Mismatch(format!(
                "env {:?}, expected \"car\"",
                d.env
            )));
        }
        if (d.obs_dim, d.act_dim) != (CAR_OBS_DIM, CAR_ACT_DIM) {
            return Err(Rejection::Mismatch(format!(
                "obs_dim {} and act_dim {}, expected {CAR_OBS_DIM} and {CAR_ACT_DIM}",
                d.obs_dim, d.act_dim
            )));
        }
        match d.params.differs_from(&self.params) {
            Some(diff) => Err(Rejection::Mismatch(diff)),
            None => Ok(()),
        }
    }
}

/// The version rules of a new message: not a rollback, newer than the highest version
/// accepted (and than the one driving); a rollback, naming the version driving as the one it
/// replaces, and not taken before.
fn check_version(
    version: u64,
    rollback: bool,
    descriptor: &CarDescriptor,
    sha256: &str,
    driving: Option<u64>,
    state: &CarState,
) -> Result<(), Rejection> {
    if !rollback {
        let highest = state.highest_version.max(driving);
        return match highest {
            Some(highest) if version <= highest => Err(Rejection::Stale {
                got: version,
                highest,
            }),
            _ => Ok(()),
        };
    }
    let Some(replaces) = descriptor.replaces else {
        return Err(Rejection::Rollback(
            "the rollback does not name the version it replaces".into(),
        ));
    };
    if Some(replaces) != driving {
        return Err(Rejection::Rollback(format!(
            "it replaces version {replaces}, but the car drives {}",
            driving.map_or("none".to_owned(), |d| d.to_string())
        )));
    }
    if state.rollback_taken(sha256) {
        return Err(Rejection::Rollback(
            "this rollback was taken before (a replay)".into(),
        ));
    }
    Ok(())
}

/// Reads the policy file of a message and checks it can drive this car.
fn check_policy(bytes: &[u8], version: u64) -> Result<Policy, Rejection> {
    let bad = |reason: String| Rejection::Policy(reason);
    let file = TensorFile::from_bytes(bytes, &format!("policy version {version}"))
        .map_err(|e| bad(e.to_string()))?;
    let policy = Policy::read_from(&file).map_err(|e| bad(e.to_string()))?;
    if policy.obs_dim() != CAR_OBS_DIM
        || policy.action
            != (PolicyAction::Continuous {
                act_dim: CAR_ACT_DIM,
            })
    {
        return Err(bad(format!(
            "{} observations and action {}, expected {CAR_OBS_DIM} and continuous:{CAR_ACT_DIM}",
            policy.obs_dim(),
            policy.action.to_text()
        )));
    }
    let bounded = |what: &str, values: &mut dyn Iterator<Item = f64>| {
        let mut at = None;
        for (i, v) in values.enumerate() {
            if beyond(v.abs(), MAX_ABS_PARAMETER) {
                at = Some(i);
                break;
            }
        }
        match at {
            Some(i) => Err(bad(format!(
                "{what} entry {i} is beyond ±{MAX_ABS_PARAMETER:e}"
            ))),
            None => Ok(()),
        }
    };
    bounded(
        "network parameter",
        &mut policy.net.params().iter().map(|&v| f64::from(v)),
    )?;
    bounded("obs_mean", &mut policy.obs_norm.mean().iter().copied())?;
    let (mut mean, mut var) = ([0f32; CAR_OBS_DIM], [0f32; CAR_OBS_DIM]);
    policy.obs_norm.mean_var_into(&mut mean, &mut var);
    bounded("obs_var", &mut var.iter().map(|&v| f64::from(v)))?;
    // Probe observations spanning the clip range: the mean action must be finite everywhere.
    let mut scratch = policy.scratch(1);
    let (mut action, mut log_prob) = ([0f32; CAR_ACT_DIM], [0f32; 1]);
    for probe in [
        [0.0, 0.0, 0.0, 0.0],
        [1e3, -1e3, 1e3, -1e3],
        [-1e3, 1e3, -1e3, 1e3],
        [f32::MAX, f32::MIN, f32::MAX, f32::MIN],
    ] {
        policy.act_into(
            &probe,
            &mut scratch,
            None::<&mut rand_chacha::ChaCha8Rng>,
            &mut action,
            &mut log_prob,
        );
        if action.iter().any(|a| !a.is_finite()) {
            return Err(bad(format!(
                "its action on the probe observation {probe:?} is not finite"
            )));
        }
    }
    Ok(policy)
}

/// `x > bound`, or `x` is NaN.
fn beyond(x: f64, bound: f64) -> bool {
    x.is_nan() || x > bound
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use llpm_nn::{Activation, Policy, PolicyAction, TensorFile};
    use llpm_sim::car::CarParams;
    use llpm_transport::signing::{Trust, WeightsSigner};
    use rand::SeedableRng;

    use super::*;

    fn policy_bytes(obs: usize, act: usize, poison: Option<f32>) -> Vec<u8> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut policy = Policy::new(
            obs,
            PolicyAction::Continuous { act_dim: act },
            &[8],
            Activation::Tanh,
            &mut rng,
        );
        if let Some(v) = poison {
            policy.net.params_mut()[3] = v;
        }
        let mut file = TensorFile::new();
        policy.write_to(&mut file).unwrap();
        file.to_bytes().unwrap()
    }

    fn hardware() -> VehicleParams {
        VehicleParams::of(&CarParams::hardware())
    }

    fn check() -> PolicyCheck {
        PolicyCheck {
            car_id: 3,
            trust: Trust::key(WeightsSigner::from_seed([1; 32]).public()),
            params: hardware(),
        }
    }

    fn message(
        signer: u8,
        car: u32,
        version: u64,
        params: VehicleParams,
        policy: &[u8],
    ) -> Vec<u8> {
        let d = CarDescriptor::new(params, "test");
        encode_policy_update(
            &WeightsSigner::from_seed([signer; 32]),
            car,
            version,
            None,
            &d,
            policy,
        )
    }

    /// A new message checked against `driving` and the history `state`.
    fn new_rule(driving: Option<u64>, state: &CarState) -> VersionRule<'_> {
        VersionRule::New { driving, state }
    }

    #[test]
    fn a_signed_policy_for_this_car_verifies() {
        let good = message(1, 3, 7, hardware(), &policy_bytes(4, 2, None));
        let v = check()
            .verify(&good, new_rule(Some(6), &CarState::default()))
            .unwrap();
        assert_eq!((v.version, v.descriptor.source.as_str()), (7, "test"));
        assert_eq!(v.policy.obs_dim(), 4);
    }

    #[test]
    fn every_bad_policy_is_rejected_with_its_reason() {
        let policy = policy_bytes(4, 2, None);
        let none = CarState::default();
        let reason = |bytes: &[u8], driving: Option<u64>| {
            check()
                .verify(bytes, new_rule(driving, &none))
                .unwrap_err()
                .to_string()
        };
        // Another key, and no signature at all.
        assert!(reason(&message(2, 3, 7, hardware(), &policy), None).contains("signature"));
        let mut unsigned = message(1, 3, 7, hardware(), &policy);
        unsigned[96..160].fill(0);
        assert!(reason(&unsigned, None).contains("signature"));
        // Tampered: one body byte flipped after signing.
        let mut tampered = message(1, 3, 7, hardware(), &policy);
        let last = tampered.len() - 1;
        tampered[last] ^= 1;
        assert!(
            reason(&tampered, None).contains("SHA-256")
                || reason(&tampered, None).contains("checksum"),
            "{}",
            reason(&tampered, None)
        );
        // For car 4, for a car with another wheelbase, of the wrong shape, with a NaN or a huge
        // parameter, and older than the version driving.
        assert!(reason(&message(1, 4, 7, hardware(), &policy), None).contains("run id"));
        let mut other = hardware();
        other.wheelbase_m = 2.9;
        assert!(reason(&message(1, 3, 7, other, &policy), None).contains("wheelbase_m"));
        let wide = policy_bytes(5, 2, None);
        assert!(reason(&message(1, 3, 7, hardware(), &wide), None).contains("observations"));
        let nan = policy_bytes(4, 2, Some(f32::NAN));
        assert!(reason(&message(1, 3, 7, hardware(), &nan), None).contains("finite"));
        let huge = policy_bytes(4, 2, Some(1e9));
        assert!(reason(&message(1, 3, 7, hardware(), &huge), None).contains("beyond"));
        let good = message(1, 3, 7, hardware(), &policy);
        assert!(reason(&good, Some(7)).contains("not newer"));
        assert!(reason(&good, Some(9)).contains("not newer"));
        // A rollback passes only when the signed flag asks for it.
        let d = CarDescriptor::new(hardware(), "old");
        let key = WeightsSigner::from_seed([1; 32]);
        let rollback = encode_policy_update(&key, 3, 5, Some(9), &d, &policy);
        let v = check().verify(&rollback, new_rule(Some(9), &none)).unwrap();
        assert!(v.rollback && v.version == 5);
        let mut unflagged = rollback.clone();
        unflagged[32] = 0; // the request word (offset 32) holds the flag; the signature breaks
        assert!(reason(&unflagged, Some(9)).contains("signature"));
    }

    #[test]
    fn no_old_version_is_taken_again_and_a_rollback_is_taken_once() {
        let policy = policy_bytes(4, 2, None);
        let key = WeightsSigner::from_seed([1; 32]);
        let d = CarDescriptor::new(hardware(), "test");
        let push = |v: u64| encode_policy_update(&key, 3, v, None, &d, &policy);
        let rollback = |v: u64, of: u64| encode_policy_update(&key, 3, v, Some(of), &d, &policy);
        let mut state = CarState::default();
        let accept = |bytes: &[u8], driving: Option<u64>, state: &mut CarState| {
            let v = check().verify(bytes, new_rule(driving, state))?;
            state.accepted(v.version, v.rollback.then_some(v.sha256.as_str()));
            Ok::<u64, Rejection>(v.version)
        };
        assert_eq!(accept(&push(10), None, &mut state).unwrap(), 10);
        assert_eq!(accept(&push(20), Some(10), &mut state).unwrap(), 20);
        // Back to 10, naming 20 as the version it replaces.
        let back = rollback(10, 20);
        assert_eq!(accept(&back, Some(20), &mut state).unwrap(), 10);
        // Driving 10 now: a captured push of 15 (newer than 10, older than the highest 20) is
        // refused, as is the rollback itself once more, also after a newer version.
        let err = accept(&push(15), Some(10), &mut state).unwrap_err();
        assert!(err.to_string().contains("highest"), "{err}");
        assert_eq!(accept(&push(30), Some(10), &mut state).unwrap(), 30);
        let again = rollback(10, 30);
        assert_ne!(again, back, "a new rollback is a new message");
        let replay = accept(&back, Some(30), &mut state).unwrap_err();
        assert!(
            replay.to_string().contains("replaces version 20"),
            "{replay}"
        );
        // A rollback that names the version driving, but was taken before.
        let mut twice = CarState::default();
        accept(&back, Some(20), &mut twice).unwrap();
        let replay = accept(&back, Some(20), &mut twice).unwrap_err();
        assert!(replay.to_string().contains("taken before"), "{replay}");
        // A rollback without the version it replaces.
        let flagged = {
            let mut d = d.clone();
            d.replaces = None;
            let descriptor = serde_json::to_vec(&d).unwrap();
            let parts: [&[u8]; 3] = [&descriptor, &policy, &[]];
            let mut header =
                WeightsHeader::new(3, 4, ALLOW_ROLLBACK, WeightsKind::CarPolicy, parts);
            key.sign(&mut header);
            let mut out = Vec::new();
            encode(&header, parts, &mut out);
            out
        };
        let err = accept(&flagged, Some(30), &mut state).unwrap_err();
        assert!(err.to_string().contains("does not name"), "{err}");
    }
}
