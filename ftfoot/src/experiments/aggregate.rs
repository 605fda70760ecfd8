//! Over seeds: the mean and the sample standard deviation of each row's scores, and the
//! claims of an experiment checked on them, each as a sentence that says whether it held.

use crate::experiments::spec::Metric;

/// Mean and sample standard deviation (n - 1) of the values that are numbers; `sd` is
/// `None` below two of them, `mean` `None` with none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    pub n: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
}

impl Spread {
    pub fn of(values: &[f64]) -> Spread {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let n = finite.len();
        if n == 0 {
            return Spread {
                n,
                mean: None,
                sd: None,
            };
        }
        let mean = finite.iter().sum::<f64>() / n as f64;
        let sd = (n > 1).then(|| {
            let ss: f64 = finite.iter().map(|v| (v - mean) * (v - mean)).sum();
            (ss / (n - 1) as f64).sqrt()
        });
        Spread {
            n,
            mean: Some(mean),
            sd,
        }
    }

    /// `0.617 ± 0.012`, `0.617` for one value, `n/a` for none.
    pub fn show(&self) -> String {
        match (self.mean, self.sd) {
            (Some(m), Some(s)) => format!("{m:.3} ± {s:.3}"),
            (Some(m), None) => format!("{m:.3}"),
            _ => "n/a".into(),
        }
    }
}

/// One row of a table: its name and, per metric of [`Metric::ALL`], the spread over seeds.
#[derive(Clone, Debug)]
pub struct RowSummary {
    pub name: String,
    pub metrics: [Spread; 5],
    /// The spread of the model's prediction across frames (`RunScores::prediction_std`) over
    /// seeds; none for a baseline.
    pub prediction_std: Spread,
}

impl RowSummary {
    /// `per_seed[k]` holds seed k's five scores (NaN where undefined).
    pub fn new(name: &str, per_seed: &[[f64; 5]]) -> RowSummary {
        let metrics = std::array::from_fn(|m| {
            let values: Vec<f64> = per_seed.iter().map(|s| s[m]).collect();
            Spread::of(&values)
        });
        RowSummary {
            name: name.to_string(),
            metrics,
            prediction_std: Spread::of(&[]),
        }
    }

    /// The row with the prediction's spread across frames of each seed.
    pub fn with_prediction_std(self, per_seed: &[f64]) -> RowSummary {
        RowSummary {
            prediction_std: Spread::of(per_seed),
            ..self
        }
    }

    pub fn get(&self, metric: Metric) -> Spread {
        self.metrics[metric as usize]
    }
}

/// A claim side that names a row of one testing world: `row @ test`.
pub fn split_side(side: &str) -> Option<(&str, &str)> {
    side.split_once('@').map(|(r, t)| (r.trim(), t.trim()))
}

/// Whether a claim compares rows of different testing worlds (`row @ test` on a side).
pub fn across_tests(claim: &[String; 3]) -> bool {
    split_side(&claim[0]).is_some() || split_side(&claim[2]).is_some()
}

/// The rows of every testing world renamed `row @ test`, for the claims across them.
pub fn rows_across(per_test: &[(String, Vec<RowSummary>)]) -> Vec<RowSummary> {
    let mut all = Vec::new();
    for (test, rows) in per_test {
        for r in rows {
            all.push(RowSummary {
                name: format!("{} @ {test}", r.name),
                ..r.clone()
            });
        }
    }
    all
}

/// The sentence for the claim `left op right` on `metric` over `rows`.
pub fn check_claim(rows: &[RowSummary], [left, op, right]: &[String; 3], metric: Metric) -> String {
    let same = |a: &str, b: &str| match (split_side(a), split_side(b)) {
        (Some(a), Some(b)) => a == b,
        _ => a == b,
    };
    let find = |name: &str| {
        rows.iter()
            .find(|r| same(&r.name, name))
            .map(|r| r.get(metric))
    };
    let (Some(a), Some(b)) = (find(left), find(right)) else {
        return format!("{left} {op} {right}: a row is missing.");
    };
    let (Some(ma), Some(mb)) = (a.mean, b.mean) else {
        return format!(
            "{left} {op} {right} ({}): not measured (no finished run).",
            metric.name()
        );
    };
    let m = metric.name();
    if op == "/" {
        let ratio = ma / mb;
        return format!(
            "{left} reaches {ratio:.2} of {right} on {m} ({} / {}).",
            a.show(),
            b.show()
        );
    }
    let holds = match op.as_str() {
        ">=" => ma >= mb,
        ">" => ma > mb,
        "<=" => ma <= mb,
        _ => ma < mb,
    };
    let spread = a.sd.unwrap_or(0.0).max(b.sd.unwrap_or(0.0));
    let diff = ma - mb;
    let values = format!("{m} {} vs {}", a.show(), b.show());
    if a.sd.is_none() && b.sd.is_none() {
        let verdict = if holds { "holds" } else { "does not hold" };
        return format!(
            "{left} {op} {right}: {verdict} on the means ({values}); one seed, no spread to \
             judge it by."
        );
    }
    if diff.abs() < spread {
        format!(
            "{left} {op} {right}: within spread ({values}; the difference {diff:+.3} is below \
             the larger standard deviation {spread:.3})."
        )
    } else if holds {
        format!("{left} {op} {right}: holds ({values}; difference {diff:+.3}).")
    } else {
        format!("{left} {op} {right}: does not hold ({values}; difference {diff:+.3}).")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_sd_are_right_on_hand_made_values() {
        let s = Spread::of(&[0.5, 0.7, 0.9]);
        assert_eq!(s.n, 3);
        assert!((s.mean.unwrap() - 0.7).abs() < 1e-12);
        // Deviations -0.2, 0, 0.2: sum of squares 0.08 over n - 1 = 2 -> 0.04 -> 0.2.
        assert!((s.sd.unwrap() - 0.2).abs() < 1e-12);
        assert_eq!(s.show(), "0.700 ± 0.200");
        let one = Spread::of(&[0.25, f64::NAN]);
        assert_eq!((one.n, one.mean, one.sd), (1, Some(0.25), None));
        assert_eq!(Spread::of(&[]).show(), "n/a");
    }

    #[test]
    fn claims_say_whether_they_held_and_when_the_spread_decides() {
        let row = |name: &str, ious: &[f64]| {
            let per_seed: Vec<[f64; 5]> = ious.iter().map(|&v| [0.0, 0.0, 0.0, 0.0, v]).collect();
            RowSummary::new(name, &per_seed)
        };
        let rows = [
            row("A", &[0.60, 0.62, 0.64]),
            row("B", &[0.50, 0.51, 0.52]),
            row("C", &[0.59, 0.63, 0.55]),
        ];
        let claim = |l: &str, op: &str, r: &str| {
            check_claim(&rows, &[l.into(), op.into(), r.into()], Metric::Iou)
        };
        assert!(
            claim("A", ">=", "B").contains(": holds"),
            "{}",
            claim("A", ">=", "B")
        );
        assert!(claim("B", ">=", "A").contains("does not hold"));
        // A 0.62 vs C 0.59 (sd 0.04): a difference of 0.03 is within spread.
        assert!(claim("A", ">=", "C").contains("within spread"));
        assert!(claim("B", "/", "A").contains("reaches 0.82 of A"));
    }
}
