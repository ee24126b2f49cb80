//! [`ExpertDataset`]: validated state-only expert trajectories.

use std::path::{Path, PathBuf};

use super::npy::Dtype;
use super::{csv_format, npz};
use crate::DatasetError;

/// The file formats an expert dataset is stored in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatasetFormat {
    /// `numpy.savez` archive with `observations` and `traj_lengths`.
    Npz,
    /// CSV with a `traj` column, then one column per observation.
    Csv,
}

/// State-only expert trajectories, stored back to back.
///
/// `observations` is row-major `[N][obs_dim]`; trajectory `i` covers the next
/// `traj_lengths[i]` rows. Every value is finite, every trajectory has at least one
/// state, and the dataset has at least one transition `(s, s')` within a trajectory.
///
/// # Examples
/// ```
/// use llpm_proxy::ExpertDataset;
/// // Two trajectories of a 2-dim system: 3 states and 2 states.
/// let obs = vec![1.0, 1.0, 0.5, 0.5, 0.0, 0.0, 2.0, 0.0, 1.0, 0.0];
/// let data = ExpertDataset::new(obs, 2, vec![3, 2])?;
/// assert_eq!(data.num_transitions(), 3);
/// let (s, s_next) = data.transitions();
/// assert_eq!(s[..2], [1.0, 1.0]);
/// assert_eq!(s_next[..2], [0.5, 0.5]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertDataset {
    observations: Vec<f32>,
    obs_dim: usize,
    traj_lengths: Vec<usize>,
}

const MEMORY: &str = "<memory>";

impl ExpertDataset {
    /// Builds a dataset from row-major observations and trajectory lengths.
    ///
    /// # Errors
    /// [`DatasetError::Invalid`] when the lengths do not add up to the rows, a value is
    /// not finite, a trajectory is empty, or there is no transition at all.
    pub fn new(
        observations: Vec<f32>,
        obs_dim: usize,
        traj_lengths: Vec<usize>,
    ) -> Result<Self, DatasetError> {
        Self::validated(observations, obs_dim, traj_lengths, Path::new(MEMORY))
    }

    fn validated(
        observations: Vec<f32>,
        obs_dim: usize,
        traj_lengths: Vec<usize>,
        path: &Path,
    ) -> Result<Self, DatasetError> {
        let invalid = |reason: String| DatasetError::Invalid {
            path: path.into(),
            reason,
        };
        if obs_dim == 0 {
            return Err(invalid("`observations` has 0 columns".into()));
        }
        if !observations.len().is_multiple_of(obs_dim) {
            return Err(invalid(format!(
                "{} values do not form rows of {obs_dim}",
                observations.len()
            )));
        }
        let rows = observations.len() / obs_dim;
        let total = traj_lengths
            .iter()
            .try_fold(0usize, |sum, &l| sum.checked_add(l))
            .ok_or_else(|| invalid("`traj_lengths` adds up to more than usize::MAX".into()))?;
        if total != rows {
            return Err(invalid(format!(
                "`traj_lengths` adds up to {total}, but `observations` has {rows} rows"
            )));
        }
        if let Some(i) = traj_lengths.iter().position(|&l| l == 0) {
            return Err(invalid(format!("trajectory {i} has length 0")));
        }
        if let Some(at) = observations.iter().position(|v| !v.is_finite()) {
            return Err(invalid(format!(
                "`observations` row {}, column {} is {} (expected a finite value)",
                at / obs_dim,
                at % obs_dim,
                observations[at]
            )));
        }
        let data = Self {
            observations,
            obs_dim,
            traj_lengths,
        };
        if data.num_transitions() == 0 {
            return Err(invalid(
                "no transition: every trajectory has a single state (expected at least one of length ≥ 2)".into(),
            ));
        }
        Ok(data)
    }

    /// Reads a dataset: a directory holding `observations.npz`, or a `.npz` / `.csv` file.
    ///
    /// # Errors
    /// A [`DatasetError`] naming the file and what is wrong with it.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, DatasetError> {
        let path = path.as_ref();
        let file: PathBuf = if path.is_dir() {
            let npz = path.join("observations.npz");
            let csv = path.join("observations.csv");
            if !npz.exists() && csv.exists() {
                csv
            } else {
                npz
            }
        } else {
            path.to_path_buf()
        };
        let Some(format) = format_of(&file) else {
            return Err(DatasetError::UnknownFormat { path: file });
        };
        let bytes = std::fs::read(&file).map_err(|source| DatasetError::Io {
            path: file.clone(),
            source,
        })?;
        Self::parse(&bytes, &file, format)
    }

    /// Parses the contents of an expert file in `format`; `file` names it in errors.
    pub(crate) fn parse(
        bytes: &[u8],
        file: &Path,
        format: DatasetFormat,
    ) -> Result<Self, DatasetError> {
        match format {
            DatasetFormat::Npz => Self::parse_npz(bytes, file),
            DatasetFormat::Csv => {
                let (obs, dim, lengths) = csv_format::parse(bytes, file)?;
                Self::validated(obs, dim, lengths, file)
            }
        }
    }

    fn parse_npz(bytes: &[u8], file: &Path) -> Result<Self, DatasetError> {
        let (obs, lengths) = npz::parse(bytes, file)?;
        let bad = |name: &str, reason: String| DatasetError::BadArray {
            path: file.into(),
            name: name.into(),
            reason,
        };
        if obs.shape.len() != 2 {
            return Err(bad(
                "observations",
                format!("shape {:?}, expected 2 dimensions [N, obs_dim]", obs.shape),
            ));
        }
        if !matches!(obs.dtype, Dtype::F32 | Dtype::F64) {
            return Err(bad(
                "observations",
                "integer dtype, expected float32 or float64".into(),
            ));
        }
        if lengths.shape.len() != 1 {
            return Err(bad(
                "traj_lengths",
                format!("shape {:?}, expected 1 dimension [K]", lengths.shape),
            ));
        }
        if !matches!(lengths.dtype, Dtype::I32 | Dtype::I64) {
            return Err(bad(
                "traj_lengths",
                "float dtype, expected int64 or int32".into(),
            ));
        }
        let mut traj_lengths = Vec::with_capacity(lengths.data.len());
        for (i, &l) in lengths.data.iter().enumerate() {
            if l < 0.0 {
                return Err(bad(
                    "traj_lengths",
                    format!("entry {i} is {l}, expected ≥ 0"),
                ));
            }
            traj_lengths.push(l as usize);
        }
        let observations = obs.data.iter().map(|&v| v as f32).collect();
        Self::validated(observations, obs.shape[1], traj_lengths, file)
    }

    /// Checks that the observation width is the environment's.
    ///
    /// # Errors
    /// [`DatasetError::ObsDim`] naming `path` when it is not.
    pub fn expect_obs_dim(&self, expected: usize, path: &Path) -> Result<(), DatasetError> {
        if self.obs_dim != expected {
            return Err(DatasetError::ObsDim {
                path: path.into(),
                got: self.obs_dim,
                expected,
            });
        }
        Ok(())
    }

    /// Writes the dataset atomically in `format`; `names` label the CSV columns.
    ///
    /// # Errors
    /// [`DatasetError::Write`] when the file cannot be written.
    pub fn write(
        &self,
        path: impl AsRef<Path>,
        format: DatasetFormat,
        names: &[String],
    ) -> Result<(), DatasetError> {
        let path = path.as_ref();
        match format {
            DatasetFormat::Npz => {
                npz::write(path, &self.observations, self.obs_dim, &self.traj_lengths)
            }
            DatasetFormat::Csv => {
                let default_names: Vec<String>;
                let names = if names.len() == self.obs_dim {
                    names
                } else {
                    default_names = (0..self.obs_dim).map(|i| format!("obs{i}")).collect();
                    &default_names
                };
                csv_format::write(
                    path,
                    &self.observations,
                    self.obs_dim,
                    &self.traj_lengths,
                    names,
                )
            }
        }
    }

    /// Width of one observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// All observations, row-major `[N][obs_dim]`.
    pub fn observations(&self) -> &[f32] {
        &self.observations
    }

    /// Length of each trajectory, in states.
    pub fn traj_lengths(&self) -> &[usize] {
        &self.traj_lengths
    }

    /// Number of trajectories.
    pub fn num_trajectories(&self) -> usize {
        self.traj_lengths.len()
    }

    /// Number of observations (states) over all trajectories.
    pub fn num_states(&self) -> usize {
        self.observations.len() / self.obs_dim
    }

    /// Number of transitions `(s, s')` within trajectories.
    pub fn num_transitions(&self) -> usize {
        self.traj_lengths.iter().map(|&l| l - 1).sum()
    }

    /// Trajectory `i`'s observations, row-major `[len][obs_dim]`.
    ///
    /// # Panics
    /// If `i >= num_trajectories()`.
    pub fn trajectory(&self, i: usize) -> &[f32] {
        let start: usize = self.traj_lengths[..i].iter().sum();
        let len = self.traj_lengths[i];
        &self.observations[start * self.obs_dim..(start + len) * self.obs_dim]
    }

    /// The first `k` trajectories as a new dataset.
    ///
    /// # Errors
    /// [`DatasetError::Invalid`] when `k` is 0, more than there are, or the first `k`
    /// trajectories hold no transition.
    pub fn take_trajectories(&self, k: usize) -> Result<Self, DatasetError> {
        if k == 0 || k > self.num_trajectories() {
            return Err(DatasetError::Invalid {
                path: MEMORY.into(),
                reason: format!(
                    "asked for {k} trajectories, the dataset has {}",
                    self.num_trajectories()
                ),
            });
        }
        let rows: usize = self.traj_lengths[..k].iter().sum();
        Self::new(
            self.observations[..rows * self.obs_dim].to_vec(),
            self.obs_dim,
            self.traj_lengths[..k].to_vec(),
        )
    }

    /// All transitions within trajectories as two row-major arrays `(s, s')`, each
    /// `[num_transitions][obs_dim]`; no pair spans two trajectories.
    pub fn transitions(&self) -> (Vec<f32>, Vec<f32>) {
        let n = self.num_transitions() * self.obs_dim;
        let (mut s, mut s_next) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let d = self.obs_dim;
        let mut start = 0;
        for &len in &self.traj_lengths {
            let traj = &self.observations[start * d..(start + len) * d];
            s.extend_from_slice(&traj[..(len - 1) * d]);
            s_next.extend_from_slice(&traj[d..]);
            start += len;
        }
        (s, s_next)
    }

    /// The last state of every trajectory, row-major `[K][obs_dim]`.
    pub fn final_states(&self) -> Vec<f32> {
        (0..self.num_trajectories())
            .flat_map(|i| {
                let t = self.trajectory(i);
                t[t.len() - self.obs_dim..].to_vec()
            })
            .collect()
    }
}

/// The format a path's extension names.
fn format_of(path: &Path) -> Option<DatasetFormat> {
    match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "npz" => Some(DatasetFormat::Npz),
        "csv" => Some(DatasetFormat::Csv),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ExpertDataset {
        let obs: Vec<f32> = (0..14).map(|i| i as f32 * 0.25 - 1.0).collect();
        ExpertDataset::new(obs, 2, vec![4, 1, 2]).unwrap()
    }

    #[test]
    fn transitions_never_span_two_trajectories() {
        let data = sample();
        // 3 + 0 + 1 transitions in trajectories of 4, 1 and 2 states.
        assert_eq!(data.num_transitions(), 4);
        let (s, s_next) = data.transitions();
        let obs = data.observations();
        // Trajectory 0: rows 0..4, trajectory 1: row 4, trajectory 2: rows 5..7.
        assert_eq!(&s[..6], &obs[..6]);
        assert_eq!(&s_next[..6], &obs[2..8]);
        assert_eq!(&s[6..], &obs[10..12]);
        assert_eq!(&s_next[6..], &obs[12..14]);
    }

    #[test]
    fn npz_and_csv_round_trips_are_exact() {
        let dir = tempfile::tempdir().unwrap();
        let data = sample();
        for (name, format) in [("d.npz", DatasetFormat::Npz), ("d.csv", DatasetFormat::Csv)] {
            let path = dir.path().join(name);
            data.write(&path, format, &["a".into(), "b".into()])
                .unwrap();
            assert_eq!(ExpertDataset::read(&path).unwrap(), data, "{name}");
        }
        // A directory with observations.npz reads too.
        data.write(dir.path().join("observations.npz"), DatasetFormat::Npz, &[])
            .unwrap();
        assert_eq!(ExpertDataset::read(dir.path()).unwrap(), data);
    }

    #[test]
    fn inconsistent_lengths_non_finite_and_no_transition_are_rejected() {
        let err = ExpertDataset::new(vec![0.0; 6], 2, vec![2]).unwrap_err();
        assert!(err.to_string().contains("adds up to 2"), "{err}");
        let err = ExpertDataset::new(vec![0.0, f32::NAN, 1.0, 1.0], 2, vec![2]).unwrap_err();
        assert!(err.to_string().contains("row 0, column 1 is NaN"), "{err}");
        let err = ExpertDataset::new(vec![0.0; 4], 2, vec![1, 1]).unwrap_err();
        assert!(err.to_string().contains("no transition"), "{err}");
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.csv");
        let cases = [
            ("", "line 1, column 0: file is empty"),
            ("traj,a,b\n", "no data rows"),
            ("t,a\n0,1\n", "line 1, column 1: first column is `t`"),
            (
                "traj,a,b\n0,1,2\n0,1\n",
                "line 3, column 0: 2 cells, expected 3",
            ),
            (
                "traj,a,b\n0,1,2\n0,1,x\n",
                "line 3, column 3: `x` is not a number",
            ),
            (
                "traj,a\n0,1\n1,2\n0,3\n",
                "line 4, column 1: trajectory 0 appears again",
            ),
        ];
        for (text, expected) in cases {
            std::fs::write(&path, text).unwrap();
            let err = ExpertDataset::read(&path).unwrap_err().to_string();
            assert!(err.contains(expected), "{text:?}: {err}");
            assert!(err.contains("bad.csv"), "{err}");
        }
    }

    #[test]
    fn csv_comments_blank_lines_and_a_byte_order_mark_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.csv");
        let text = concat!(
            "\u{feff}# expert run 3\ntraj, a, b\n\n",
            "0, -1, -0.75\n0,-0.5,-0.25\n0,0,0.25\n0,0.5,0.75\n",
            "  # next\n1,1,1.25\n2,1.5,1.75\n\n2,2,2.25"
        );
        std::fs::write(&path, text).unwrap();
        assert_eq!(ExpertDataset::read(&path).unwrap(), sample());
        std::fs::write(&path, "# header below\ntraj,a\n0,1\n0,x\n").unwrap();
        let err = ExpertDataset::read(&path).unwrap_err().to_string();
        assert!(
            err.contains("line 4, column 2: `x` is not a number"),
            "{err}"
        );
    }

    #[test]
    fn a_failed_write_names_the_file_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        for (name, format) in [("d.npz", DatasetFormat::Npz), ("d.csv", DatasetFormat::Csv)] {
            let path = dir.path().join("missing").join(name);
            let err = sample().write(&path, format, &[]).unwrap_err();
            assert!(matches!(err, DatasetError::Write(_)), "{err}");
            assert!(err.to_string().contains(name), "{err}");
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn npz_with_wrong_arrays_is_rejected_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.npz");
        std::fs::write(&path, b"not a zip").unwrap();
        let err = ExpertDataset::read(&path).unwrap_err().to_string();
        assert!(err.contains("not a valid NPZ"), "{err}");

        // Archive with only observations.
        let file = std::fs::File::create(&path).unwrap();
        let mut zip = zip::ZipWriter::new(file);
        zip.start_file("observations.npy", zip::write::SimpleFileOptions::default())
            .unwrap();
        let bytes: Vec<u8> = [0f32; 4].iter().flat_map(|v| v.to_le_bytes()).collect();
        std::io::Write::write_all(&mut zip, &super::super::npy::encode("<f4", &[2, 2], &bytes))
            .unwrap();
        zip.finish().unwrap();
        let err = ExpertDataset::read(&path).unwrap_err().to_string();
        assert!(err.contains("missing array `traj_lengths`"), "{err}");
    }

    #[test]
    fn obs_dim_mismatch_names_both_widths() {
        let err = sample()
            .expect_obs_dim(6, Path::new("e/observations.npz"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("has 2 columns, expected 6"), "{err}");
    }
}
