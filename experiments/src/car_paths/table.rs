//! The car-paths table: a row per method and path from the drives' figures, as markdown.

use super::*;

/// The table as Markdown.
pub fn markdown_table(rows: &[TableRow]) -> String {
    let mut out = String::from(
        "| method | target path | drives | reached the end | time to end (s) | time to end / expert's | mean abs d_e per metre (m) | mean abs θ_e (rad) | throttle sign changes per s | accel at limit | steer at limit |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let or_dash =
        |x: Option<f64>, digits: usize| x.map_or("–".to_owned(), |t| format!("{t:.digits$}"));
    let pct = |x: Option<f64>| x.map_or("–".to_owned(), |t| format!("{:.1}%", 100.0 * t));
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {} | {} | {} |\n",
            r.method,
            path_title(&r.path),
            r.drives,
            r.reached_end,
            or_dash(r.time_to_end_s, 1),
            or_dash(r.time_to_end_ratio, 3),
            r.mean_abs_lateral_m,
            r.mean_abs_heading_rad,
            or_dash(r.throttle_sign_changes_per_s, 3),
            pct(r.accel_at_limit),
            pct(r.steer_at_limit),
        ));
    }
    out
}

/// "path I" for "path-i".
pub(super) fn path_title(path: &str) -> String {
    match path {
        "path-i" => "path I".into(),
        "path-ii" => "path II".into(),
        other => other.into(),
    }
}

/// One row per method and path, in the order given; `references` holds the expert's time to
/// the end of each path.
pub(super) fn table_of(
    methods: &[String],
    paths: &[String],
    drives: &[Drive],
    references: &[(String, Option<f64>)],
) -> Vec<TableRow> {
    let mut rows = Vec::new();
    for method in methods {
        for path in paths {
            let of: Vec<&Drive> = drives
                .iter()
                .filter(|d| &d.method == method && &d.path == path)
                .collect();
            if of.is_empty() {
                continue;
            }
            let n = of.len() as f64;
            let reached: Vec<f64> = of.iter().filter_map(|d| d.time_to_end_s).collect();
            let mean_of =
                |xs: Vec<f64>| (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64);
            let time_to_end_s = mean_of(reached);
            let reference = references.iter().find(|(p, _)| p == path).and_then(|r| r.1);
            rows.push(TableRow {
                method: method.clone(),
                path: path.clone(),
                drives: of.len(),
                reached_end: of.iter().filter(|d| d.reached_end).count(),
                mean_abs_lateral_m: of.iter().map(|d| d.mean_abs_lateral_m).sum::<f64>() / n,
                mean_abs_heading_rad: of.iter().map(|d| d.mean_abs_heading_rad).sum::<f64>() / n,
                time_to_end_s,
                time_to_end_ratio: time_to_end_s.zip(reference).map(|(t, r)| t / r),
                throttle_sign_changes_per_s: mean_of(
                    of.iter()
                        .filter_map(|d| d.throttle_sign_changes_per_s)
                        .collect(),
                ),
                accel_at_limit: mean_of(of.iter().filter_map(|d| d.accel_at_limit).collect()),
                steer_at_limit: mean_of(of.iter().filter_map(|d| d.steer_at_limit).collect()),
            });
        }
    }
    rows
}
