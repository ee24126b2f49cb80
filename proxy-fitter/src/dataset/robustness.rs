//! Hostile expert files: the attacks found by reading the code, each an error naming the
//! file, and thousands of seeded mutations of valid NPY, NPZ and CSV files that give `Ok`
//! or `Err`, never a panic.

use std::panic::catch_unwind;
use std::path::Path;

use llpm_nn::mutation::Mutator;

use super::npy;
use super::{DatasetFormat, ExpertDataset};

/// Reads `path` and, if accepted, uses every accessor (a panic there counts too).
fn read_and_use(path: &Path) -> Result<ExpertDataset, String> {
    let data = ExpertDataset::read(path).map_err(|e| e.to_string())?;
    use_all(&data);
    Ok(data)
}

fn use_all(data: &ExpertDataset) {
    let (s, n) = data.transitions();
    assert_eq!(s.len(), n.len());
    for k in 0..data.num_trajectories() {
        assert!(!data.trajectory(k).is_empty());
    }
    let _ = data.final_states();
    let _ = data.take_trajectories(1);
}

fn sample() -> ExpertDataset {
    let obs: Vec<f32> = (0..12).map(|k| k as f32 * 0.25 - 1.0).collect();
    ExpertDataset::new(obs, 2, vec![4, 2]).unwrap()
}

/// An NPZ file holding the given `.npy` entries (stored, as numpy.savez writes them).
fn npz_with(path: &Path, entries: &[(&str, Vec<u8>)]) {
    let file = std::fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    for (name, bytes) in entries {
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        zip.start_file(*name, options).unwrap();
        std::io::Write::write_all(&mut zip, bytes).unwrap();
    }
    zip.finish().unwrap();
}

fn f32_npy(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    npy::encode("<f4", shape, &bytes)
}

fn i64_npy(values: &[i64]) -> Vec<u8> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    npy::encode("<i8", &[values.len()], &bytes)
}

#[test]
fn trajectory_lengths_whose_sum_overflows_are_refused() {
    let result = catch_unwind(|| {
        ExpertDataset::new(vec![0.0; 4], 2, vec![usize::MAX, 3]).map(|d| d.transitions())
    });
    let err = result.expect("no panic").unwrap_err().to_string();
    assert!(err.contains("traj_lengths"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("overflow.npz");
    npz_with(
        &path,
        &[
            ("observations.npy", f32_npy(&[2, 2], &[0.0, 1.0, 2.0, 3.0])),
            ("traj_lengths.npy", i64_npy(&[i64::MAX, i64::MAX, 4])),
        ],
    );
    let err = catch_unwind(|| read_and_use(&path))
        .expect("no panic")
        .unwrap_err();
    assert!(
        err.contains("overflow.npz") && err.contains("traj_lengths"),
        "{err}"
    );
}

#[test]
fn npy_headers_with_a_reversed_or_overflowing_shape_are_errors() {
    let valid = f32_npy(&[2, 2], &[0.0; 4]);
    let header_end = valid.len() - 16;
    let header = String::from_utf8(valid[10..header_end].to_vec()).unwrap();
    for shape in [
        ")(",
        "(4611686018427387904, 8)",
        "(18446744073709551615, 2)",
        "(268435457,)",
        "(2, -2)",
    ] {
        let text = header.replace("(2, 2)", shape);
        let mut bytes = valid[..8].to_vec();
        bytes.extend_from_slice(&(text.len() as u16).to_le_bytes());
        bytes.extend_from_slice(text.as_bytes());
        bytes.extend_from_slice(&valid[header_end..]);
        let result = catch_unwind(|| npy::decode(&bytes));
        let err = result.expect("no panic").unwrap_err();
        assert!(err.contains("shape"), "{shape}: {err}");
    }
}

#[test]
fn an_npz_entry_larger_than_the_limit_is_refused_whatever_it_declares() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.npz");
    let big = f32_npy(&[64, 2], &[0.5; 128]);
    npz_with(
        &path,
        &[
            ("observations.npy", big.clone()),
            ("traj_lengths.npy", i64_npy(&[64])),
        ],
    );
    let bytes = std::fs::read(&path).unwrap();
    let err = super::npz::parse_limited(&bytes, &path, big.len() as u64 - 1)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("observations") && err.contains("at most"),
        "{err}"
    );
    assert!(super::npz::parse_limited(&bytes, &path, big.len() as u64).is_ok());
}

#[test]
fn non_finite_csv_values_name_their_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("inf.csv");
    for (text, needle) in [
        ("traj,a,b\n0,1,2\n0,1e39,2\n", "line 3, column 2"),
        ("traj,a,b\n0,1,2\n0,1,NaN\n", "line 3, column 3"),
        ("traj,a\n0,1\n0,-inf\n", "line 3, column 2"),
    ] {
        std::fs::write(&path, text).unwrap();
        let err = ExpertDataset::read(&path).unwrap_err().to_string();
        assert!(
            err.contains(needle) && err.contains("finite"),
            "{text:?}: {err}"
        );
    }
}

#[test]
fn mutated_npy_arrays_never_panic_the_decoder() {
    let mut m = Mutator::new(21);
    let valid = [
        f32_npy(&[3, 2], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
        i64_npy(&[3, 1, 4]),
    ];
    for case in 0..4000 {
        let bytes = m.bytes(&valid[case % 2]);
        if catch_unwind(|| npy::decode(&bytes)).is_err() {
            panic!("case {case} panicked on {bytes:?}");
        }
    }
}

#[test]
fn mutated_npz_and_csv_files_never_panic_the_reader() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = Mutator::new(22);
    for (name, format) in [("e.npz", DatasetFormat::Npz), ("e.csv", DatasetFormat::Csv)] {
        let path = dir.path().join(name);
        sample().write(&path, format, &[]).unwrap();
        let valid = std::fs::read(&path).unwrap();
        let mut accepted = 0;
        for case in 0..2000 {
            let bytes = m.bytes(&valid);
            let result = catch_unwind(|| {
                ExpertDataset::parse(&bytes, &path, format).map(|data| use_all(&data))
            });
            match result {
                Ok(result) => accepted += usize::from(result.is_ok()),
                Err(_) => panic!("{name}: case {case} panicked"),
            }
        }
        assert!(accepted > 0, "{name}: no mutation was accepted");
    }
}
