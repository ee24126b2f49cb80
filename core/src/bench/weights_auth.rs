//! What authenticating a weights message costs, printed by `llpm bench transport`.

use std::time::Instant;

use llpm_transport::signing::{Trust, WeightsSigner};
use llpm_transport::{WeightsHeader, WeightsKind};

use super::transport::{fmt_secs, percentiles};

/// What authenticating a weights message costs: the SHA-256 of bodies of llpm's sizes (a
/// default 64×64 policy is about 20 kB) against the ed25519 signature over the header, which
/// costs the same for any body.
pub(super) fn run() {
    let signer = WeightsSigner::from_seed([7; 32]);
    let trust = Trust::key(signer.public());
    let median = |f: &mut dyn FnMut()| {
        let mut times: Vec<f64> = (0..200)
            .map(|_| {
                let start = Instant::now();
                f();
                start.elapsed().as_secs_f64()
            })
            .collect();
        percentiles(&mut times).0
    };
    println!("weights message authentication (median of 200):");
    for body_bytes in [20_000usize, 1 << 20] {
        let parts: [&[u8]; 3] = [b"", &vec![3u8; body_bytes], b""];
        let mut header = WeightsHeader::new(1, 1, 0, WeightsKind::Weights, parts);
        let hash = median(&mut || {
            std::hint::black_box(WeightsHeader::new(1, 1, 0, WeightsKind::Weights, parts));
        });
        let sign = median(&mut || signer.sign(std::hint::black_box(&mut header)));
        let verify = median(&mut || {
            trust
                .verify(std::hint::black_box(&header))
                .expect("own signature");
        });
        println!(
            "  body {:>8} B: SHA-256 {:>9}   sign {:>9}   verify {:>9}   (verify / SHA-256 = {:.2})",
            body_bytes,
            fmt_secs(hash),
            fmt_secs(sign),
            fmt_secs(verify),
            verify / hash
        );
    }
}
