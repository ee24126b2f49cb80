//! `npz`: an expert dataset file, `ExpertDataset::read` on an `.npz` path (the input is
//! written to one file in the scratch directory, RAM-backed when `/dev/shm` exists, and
//! reused); a dataset read is then used (transitions, trajectories, final states).
//!
//! Seeds: small datasets written by `ExpertDataset::write`.

use std::path::{Path, PathBuf};

use llpm_proxy::{DatasetFormat, ExpertDataset};

use crate::target::{Field, Rejection, Shape, Target};

/// The NPZ dataset target.
pub struct Npz {
    path: PathBuf,
    seeds: Vec<Vec<u8>>,
}

impl Npz {
    /// Writes the seed datasets into `scratch`.
    pub fn new(scratch: &Path) -> Self {
        let path = scratch.join("input.npz");
        let datasets = [
            (6, vec![3, 4]),
            (4, vec![5]),
            (1, vec![2, 2, 2]),
            (12, vec![2]),
        ];
        let seeds = datasets
            .into_iter()
            .map(|(dim, lengths)| {
                let rows: usize = lengths.iter().sum();
                let obs = (0..rows * dim).map(|i| i as f32 * 0.25 - 1.0).collect();
                let data = ExpertDataset::new(obs, dim, lengths).expect("a valid dataset");
                data.write(&path, DatasetFormat::Npz, &[])
                    .expect("the scratch directory is writable");
                std::fs::read(&path).expect("the file just written")
            })
            .collect();
        Self { path, seeds }
    }
}

impl Target for Npz {
    fn name(&self) -> &'static str {
        "npz"
    }

    fn seeds(&self) -> Vec<Vec<u8>> {
        self.seeds.clone()
    }

    fn shape(&self) -> Shape {
        let tokens: [&[u8]; 20] = [
            b"PK\x03\x04",
            b"PK\x01\x02",
            b"PK\x05\x06",
            b"observations.npy",
            b"traj_lengths.npy",
            b"\x93NUMPY",
            b"'descr': '<f4'",
            b"'<i8'",
            b"'<f8'",
            b"'|u1'",
            b"'>f4'",
            b"'fortran_order': True",
            b"'shape': (",
            b"(0,)",
            b"(4294967296, 4294967296)",
            b"(-1,)",
            b"), }",
            b"18446744073709551615",
            b"-1",
            b"0",
        ];
        Shape {
            // The first local file header's CRC and sizes.
            fields: [14, 18, 22].map(|at| Field::new(at, 4)).to_vec(),
            f32_body: None,
            tokens: tokens.iter().map(|t| t.to_vec()).collect(),
            structured: None,
        }
    }

    fn run(&mut self, input: &[u8]) -> Result<(), Rejection> {
        std::fs::write(&self.path, input)?;
        let data = ExpertDataset::read(&self.path)?;
        let (s, next) = data.transitions();
        std::hint::black_box((s.len(), next.len(), data.final_states().len()));
        for i in 0..data.num_trajectories() {
            std::hint::black_box(data.trajectory(i).len());
        }
        std::hint::black_box(data.take_trajectories(1)?.num_states());
        Ok(())
    }
}
