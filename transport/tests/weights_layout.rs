//! The byte tables of the weights message in docs/architecture.md are the encoder's: each
//! header row's offset and width hold exactly that field of an encoded header (and of the
//! `#[repr(C)]` header iceoryx2 carries), the constants the table states are the ones the
//! encoder writes, the kind values are `WeightsKind`'s, and the body parts sit at the
//! documented offsets of an encoded message. Changing the encoder or the doc without the
//! other turns this red.

use std::mem::{offset_of, size_of};

use llpm_transport::weights::{encode, WEIGHTS_HEADER_BYTES};
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};

/// The rows of the markdown table between `<!-- NAME -->` and `<!-- /NAME -->`, as cells.
fn table(name: &str) -> Vec<Vec<String>> {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/architecture.md"
    ))
    .expect("docs/architecture.md");
    let start = doc
        .find(&format!("<!-- {name} -->"))
        .unwrap_or_else(|| panic!("the start marker of {name}"));
    let end = doc
        .find(&format!("<!-- /{name} -->"))
        .unwrap_or_else(|| panic!("the end marker of {name}"));
    doc[start..end]
        .lines()
        .filter(|line| line.starts_with('|'))
        .skip(2) // the column names and the rule
        .map(|line| {
            let cells: Vec<String> = line.split('|').map(|c| c.trim().to_string()).collect();
            cells[1..cells.len() - 1].to_vec()
        })
        .collect()
}

/// A number as the tables write it: decimal or `0x` hex, optionally followed by words.
fn number(cell: &str) -> u64 {
    let word = cell.split([' ', ',']).next().unwrap();
    match word.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => word.parse(),
    }
    .unwrap_or_else(|e| panic!("{cell:?} does not start with a number: {e}"))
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
    let fresh = header;
    header.reserved = 0x3132_3334;
    header.signature = std::array::from_fn(|i| i as u8 ^ 0xa5);
    let bytes = header.to_bytes();
    let rows = table("weights-header-table");
    assert_eq!(rows.len(), 12, "{rows:?}");
    let mut next = 0;
    for row in &rows {
        let [offset, width, field, ty, value] = &row[..] else {
            panic!("a header row has 5 cells: {row:?}");
        };
        let (offset, width): (usize, usize) = (offset.parse().unwrap(), width.parse().unwrap());
        assert_eq!(offset, next, "{field} follows the previous field");
        next += width;
        let got = &bytes[offset..offset + width];
        // What the encoder wrote there, its offset in the `#[repr(C)]` struct, and the width
        // of the documented type.
        let (want, in_struct): (Vec<u8>, usize) = match field.as_str() {
            "magic" => (
                header.magic.to_le_bytes().into(),
                offset_of!(WeightsHeader, magic),
            ),
            "format_version" => (
                header.format_version.to_le_bytes().into(),
                offset_of!(WeightsHeader, format_version),
            ),
            "run_id" => (
                header.run_id.to_le_bytes().into(),
                offset_of!(WeightsHeader, run_id),
            ),
            "version" => (
                header.version.to_le_bytes().into(),
                offset_of!(WeightsHeader, version),
            ),
            "request" => (
                header.request.to_le_bytes().into(),
                offset_of!(WeightsHeader, request),
            ),
            "kind" => (
                header.kind.to_le_bytes().into(),
                offset_of!(WeightsHeader, kind),
            ),
            "reserved" => (
                header.reserved.to_le_bytes().into(),
                offset_of!(WeightsHeader, reserved),
            ),
            "config_len" => (
                3u64.to_le_bytes().into(),
                offset_of!(WeightsHeader, config_len),
            ),
            "policy_len" => (
                5u64.to_le_bytes().into(),
                offset_of!(WeightsHeader, policy_len),
            ),
            "reward_len" => (
                7u64.to_le_bytes().into(),
                offset_of!(WeightsHeader, reward_len),
            ),
            "sha256" => (header.sha256.into(), offset_of!(WeightsHeader, sha256)),
            "signature" => (
                header.signature.into(),
                offset_of!(WeightsHeader, signature),
            ),
            other => panic!("the table names a field the header does not have: {other}"),
        };
        assert_eq!(got, &want[..], "{field} at offset {offset}");
        assert_eq!(in_struct, offset, "{field}: the repr(C) header's offset");
        let type_width = match ty.as_str() {
            "u32" => 4,
            "u64" => 8,
            t => t
                .strip_prefix("u8[")
                .and_then(|t| t.strip_suffix(']'))
                .unwrap_or_else(|| panic!("{field}: unknown type {t}"))
                .parse()
                .unwrap(),
        };
        assert_eq!(type_width, width, "{field}: type {ty} in {width} bytes");
        // The constants the table states are the ones a fresh header carries.
        match field.as_str() {
            "magic" => {
                assert_eq!(number(value), u64::from(fresh.magic), "{value}");
                assert!(value.contains(&format!("`{}`", "LLWT")), "{value}");
                assert_eq!(&bytes[..4], b"LLWT");
            }
            "format_version" => assert_eq!(number(value), u64::from(fresh.format_version)),
            "reserved" => assert_eq!(number(value), u64::from(fresh.reserved)),
            _ => {}
        }
    }
    assert_eq!(
        next, WEIGHTS_HEADER_BYTES,
        "the rows cover the whole header"
    );
    assert_eq!(
        size_of::<WeightsHeader>(),
        WEIGHTS_HEADER_BYTES,
        "no padding"
    );
}

#[test]
fn the_documented_kinds_are_the_ones_a_receiver_accepts() {
    let rows = table("weights-kind-table");
    let kinds = [
        WeightsKind::Weights,
        WeightsKind::Shutdown,
        WeightsKind::CarPolicy,
    ];
    assert_eq!(rows.len(), kinds.len(), "{rows:?}");
    for (row, kind) in rows.iter().zip(kinds) {
        assert_eq!(number(&row[0]), kind as u64, "{row:?}");
        assert_eq!(row[1], format!("{kind:?}"), "{row:?}");
        let parts: [&[u8]; 3] = [b"x", b"y", b""];
        let mut out = Vec::new();
        encode(&WeightsHeader::new(9, 1, 0, kind, parts), parts, &mut out);
        assert_eq!(WeightsMsg::decode(&out, Some(9)).unwrap().kind, kind);
    }
    // One past the documented kinds is refused.
    let parts: [&[u8]; 3] = [b"", b"", b""];
    let mut header = WeightsHeader::new(9, 1, 0, WeightsKind::Weights, parts);
    header.kind = rows.len() as u32 + 1;
    assert!(WeightsMsg::parse(header, &[], Some(9)).is_err());
}

#[test]
fn the_documented_body_offsets_hold_the_parts() {
    let parts: [&[u8]; 3] = [b"seed = 1\n", &[7; 11], &[8; 5]];
    let header = WeightsHeader::new(1, 2, 3, WeightsKind::Weights, parts);
    let mut out = Vec::new();
    encode(&header, parts, &mut out);
    let lens = [
        ("config_len", parts[0].len()),
        ("policy_len", parts[1].len()),
    ];
    let rows = table("weights-body-table");
    assert_eq!(rows.len(), 3, "{rows:?}");
    let mut end = 0;
    for (row, (part, name)) in rows
        .iter()
        .zip(parts.iter().zip(["config", "policy", "reward"]))
    {
        // `160 + config_len + policy_len`: a number plus named lengths.
        let offset: usize = row[0]
            .split('+')
            .map(str::trim)
            .map(|term| match lens.iter().find(|(n, _)| *n == term) {
                Some((_, len)) => *len,
                None => term.parse().unwrap_or_else(|_| panic!("{row:?}: {term}")),
            })
            .sum();
        assert_eq!(row[1], format!("{name}_len"), "{row:?}");
        assert_eq!(row[2], name, "{row:?}");
        assert_eq!(
            &out[offset..offset + part.len()],
            *part,
            "{name} at {offset}"
        );
        end = offset + part.len();
    }
    assert_eq!(end, out.len(), "the reward part ends the message");
}
