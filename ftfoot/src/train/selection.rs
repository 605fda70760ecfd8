//! Which number picks `model_best`: the reference's validation IoU where the validation split
//! has freespace ground truth (ORFD), its validation loss on any other validation split
//! (RELLIS-3D), and the epoch's mean training loss when there is no validation split.

use serde::{Deserialize, Serialize};

use crate::data::Source;

/// Written as "iou", "validation_loss" and "loss" (in the log, the summary and the config's
/// `selection` key).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectionMetric {
    /// Freespace IoU on the validation split: higher is better.
    Iou,
    /// The weighted total loss over the validation frames, in evaluation mode
    /// (`train::validation_loss`): lower is better.
    ValidationLoss,
    /// Mean total training loss of the epoch: lower is better.
    Loss,
}

impl SelectionMetric {
    /// IoU if the validation split can measure it, else its loss, else the training loss.
    pub fn for_validation(val_set: Option<&Source>) -> SelectionMetric {
        match val_set {
            Some(set) if set.has_freespace() => SelectionMetric::Iou,
            Some(_) => SelectionMetric::ValidationLoss,
            None => SelectionMetric::Loss,
        }
    }

    /// Whether this metric can be measured on `val_set`.
    pub fn fits(self, val_set: Option<&Source>) -> bool {
        match self {
            SelectionMetric::Iou => val_set.is_some_and(Source::has_freespace),
            SelectionMetric::ValidationLoss => val_set.is_some(),
            SelectionMetric::Loss => true,
        }
    }

    /// Whether `value` beats `best` (a run's first value always does).
    pub fn improves(self, value: f64, best: Option<f64>) -> bool {
        match (self, best) {
            (_, None) => true,
            (SelectionMetric::Iou, Some(b)) => value > b,
            (SelectionMetric::Loss | SelectionMetric::ValidationLoss, Some(b)) => value < b,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            SelectionMetric::Iou => "iou",
            SelectionMetric::ValidationLoss => "validation_loss",
            SelectionMetric::Loss => "loss",
        }
    }
}

impl std::fmt::Display for SelectionMetric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Keyed {
        metric: SelectionMetric,
    }

    #[test]
    fn round_trips_through_toml_as_iou_and_loss() {
        for (metric, text) in [
            (SelectionMetric::Iou, "metric = \"iou\"\n"),
            (SelectionMetric::Loss, "metric = \"loss\"\n"),
            (
                SelectionMetric::ValidationLoss,
                "metric = \"validation_loss\"\n",
            ),
        ] {
            assert_eq!(toml::to_string(&Keyed { metric }).unwrap(), text);
            assert_eq!(toml::from_str::<Keyed>(text).unwrap(), Keyed { metric });
            assert_eq!(metric.to_string(), metric.name());
        }
        assert!(toml::from_str::<Keyed>("metric = \"accuracy\"").is_err());
    }

    #[test]
    fn iou_rises_and_loss_falls() {
        assert!(SelectionMetric::Iou.improves(0.6, Some(0.5)));
        assert!(!SelectionMetric::Iou.improves(0.4, Some(0.5)));
        assert!(SelectionMetric::Loss.improves(0.4, Some(0.5)));
        assert!(!SelectionMetric::Loss.improves(0.6, Some(0.5)));
        assert!(SelectionMetric::Loss.improves(9.0, None));
        assert!(SelectionMetric::ValidationLoss.improves(0.4, Some(0.5)));
        assert!(!SelectionMetric::ValidationLoss.improves(0.6, Some(0.5)));
    }
}
