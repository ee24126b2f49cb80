//! The byte table of the weights header in docs/architecture.md is the encoder's: each row's
//! offset and width hold exactly that field of an encoded header, and the rows cover the
//! header without gaps.

use llpm_transport::weights::WEIGHTS_HEADER_BYTES;
use llpm_transport::{WeightsHeader, WeightsKind};

fn table() -> Vec<(usize, usize, String)> {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/architecture.md"
    ))
    .expect("docs/architecture.md");
    let start = doc
        .find("<!-- weights-header-table -->")
        .expect("the table's start marker");
    let end = doc
        .find("<!-- /weights-header-table -->")
        .expect("the table's end marker");
    doc[start..end]
        .lines()
        .filter_map(|line| {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            let offset = cells.get(1)?.parse().ok()?;
            let width = cells.get(2)?.parse().ok()?;
            Some((offset, width, cells.get(3)?.to_string()))
        })
        .collect()
}

#[test]
fn the_documented_weights_header_layout_is_the_encoders() {
    let mut header = WeightsHeader::new(
        0x0102_0304_0506_0708,
        0x1112_1314_1516_1718,
        0x2122_2324_2526_2728,
        WeightsKind::Shutdown,
        [&[1; 3], &[2; 5], &[3; 7]],
    );
    header.reserved = 0x3132_3334;
    header.signature = std::array::from_fn(|i| i as u8 ^ 0xa5);
    let bytes = header.to_bytes();
    let rows = table();
    assert_eq!(rows.len(), 12, "{rows:?}");
    let mut next = 0;
    for (offset, width, field) in &rows {
        assert_eq!(*offset, next, "{field} follows the previous field");
        next += width;
        let got = &bytes[*offset..*offset + *width];
        let want: Vec<u8> = match field.as_str() {
            "magic" => header.magic.to_le_bytes().to_vec(),
            "format_version" => header.format_version.to_le_bytes().to_vec(),
            "run_id" => header.run_id.to_le_bytes().to_vec(),
            "version" => header.version.to_le_bytes().to_vec(),
            "request" => header.request.to_le_bytes().to_vec(),
            "kind" => header.kind.to_le_bytes().to_vec(),
            "reserved" => header.reserved.to_le_bytes().to_vec(),
            "config_len" => 3u64.to_le_bytes().to_vec(),
            "policy_len" => 5u64.to_le_bytes().to_vec(),
            "reward_len" => 7u64.to_le_bytes().to_vec(),
            "sha256" => header.sha256.to_vec(),
            "signature" => header.signature.to_vec(),
            other => panic!("the table names a field the header does not have: {other}"),
        };
        assert_eq!(got, &want[..], "{field} at offset {offset}");
    }
    assert_eq!(
        next, WEIGHTS_HEADER_BYTES,
        "the rows cover the whole header"
    );
    assert_eq!(&bytes[..4], b"LLWT");
    assert_eq!((header.format_version, header.kind), (2, 2));
}
