//! The tables of an experiment: per testing world, every row's five scores as `mean ± sd`
//! over seeds (Markdown) and every seed's value (CSV); across testing worlds, one metric per
//! row and world.

use crate::experiments::aggregate::RowSummary;
use crate::experiments::spec::Metric;

/// The paper's format: a row per method, accuracy, precision, recall, F and IoU; then the
/// spread of the model's prediction across frames (near 0: the same map for every frame).
pub fn markdown(rows: &[RowSummary], seeds: usize) -> String {
    let mut s = format!(
        "| method ({seeds} seed{}) | accuracy | precision | recall | F | IoU | prediction sd |\n\
         |---|---|---|---|---|---|---|\n",
        if seeds == 1 { "" } else { "s" }
    );
    for r in rows {
        let cells: Vec<String> = r.metrics.iter().map(|m| m.show()).collect();
        let spread = match r.prediction_std.n {
            0 => "-".to_string(),
            _ => r.prediction_std.show(),
        };
        s.push_str(&format!(
            "| {} | {} | {spread} |\n",
            r.name,
            cells.join(" | ")
        ));
    }
    s
}

/// `metric` of every row (lines) on every testing world (columns).
pub fn across_tests(tests: &[(String, Vec<RowSummary>)], metric: Metric) -> String {
    let Some((_, first)) = tests.first() else {
        return String::new();
    };
    let names: Vec<&str> = tests.iter().map(|(n, _)| n.as_str()).collect();
    let mut s = format!(
        "| {} | {} |\n|---|{}\n",
        metric.name(),
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for (k, row) in first.iter().enumerate() {
        let cells: Vec<String> = tests
            .iter()
            .map(|(_, rows)| rows.get(k).map_or("n/a".into(), |r| r.get(metric).show()))
            .collect();
        s.push_str(&format!("| {} | {} |\n", row.name, cells.join(" | ")));
    }
    s
}

/// A row's name and, per seed, its five scores.
pub type SeedRow = (String, Vec<(u64, [f64; 5])>);

/// `row,seed,accuracy,precision,recall,f,iou` for every row and seed (empty where undefined).
pub fn csv(rows: &[SeedRow]) -> String {
    let mut s = String::from("row,seed,accuracy,precision,recall,f,iou\n");
    for (name, seeds) in rows {
        for (seed, values) in seeds {
            let cells: Vec<String> = values
                .iter()
                .map(|v| {
                    if v.is_finite() {
                        format!("{v:.6}")
                    } else {
                        String::new()
                    }
                })
                .collect();
            s.push_str(&format!("\"{name}\",{seed},{}\n", cells.join(",")));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_prints_mean_and_spread_per_metric() {
        let row = RowSummary::new(
            "GFL4",
            &[[0.8, 0.7, 0.6, 0.65, 0.5], [0.8, 0.7, 0.6, 0.65, 0.7]],
        );
        let md = markdown(&[row.clone(), row.with_prediction_std(&[0.1, 0.3])], 2);
        assert!(md.contains("| GFL4 | 0.800 ± 0.000 | 0.700 ± 0.000 | 0.600 ± 0.000 | 0.650 ± 0.000 | 0.600 ± 0.141 | - |"), "{md}");
        assert!(md.contains("| 0.600 ± 0.141 | 0.200 ± 0.141 |"), "{md}");
        let c = csv(&[("GFL4".into(), vec![(0, [0.5, f64::NAN, 0.0, 0.0, 1.0])])]);
        assert!(
            c.ends_with("\"GFL4\",0,0.500000,,0.000000,0.000000,1.000000\n"),
            "{c}"
        );
    }
}
