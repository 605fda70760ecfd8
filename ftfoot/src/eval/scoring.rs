//! How P(traversable) becomes a traversable / not decision per ground-truth pixel
//! (docs/method.md §6.1). The default thresholds the upsampled probability, as the reference
//! validates during training. The reference's offline script instead reads the maps its test
//! script saved (P x 255 truncated to 8 bits at the network's output size), keeps only the
//! value 255 and resizes that binary map with Pillow's bicubic filter: in effect only P = 1.0
//! counts. It is offered to compare with the paper's printed numbers, not as the default: a
//! confident but not saturated prediction (P = 0.99) counts as non-traversable there.

use serde::{Deserialize, Serialize};

use crate::data::{Filter, ImageU8};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scoring {
    /// P > threshold, P bilinearly upsampled (align corners) to the ground truth's size.
    #[default]
    Threshold,
    /// The reference's offline chain: traversable only where P = 1.0 in float32.
    ReferenceOffline,
}

impl std::str::FromStr for Scoring {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "threshold" => Ok(Scoring::Threshold),
            "reference-offline" => Ok(Scoring::ReferenceOffline),
            _ => Err(format!(
                "unknown scoring {s:?}: threshold or reference-offline"
            )),
        }
    }
}

/// The reference-offline decision at `(height, width)` from P(traversable) at the network's
/// output size (`low_height x low_width`, row-major): `floor(P * 255) == 255` as its saved
/// 8-bit map, then the binary map resized with Pillow's bicubic filter; a pixel is
/// traversable where the resized value is not 0.
pub fn reference_offline(
    prob: &[f32],
    (low_height, low_width): (usize, usize),
    (height, width): (usize, usize),
) -> Vec<bool> {
    // `as u8` truncates like numpy's astype(uint8) for values in [0, 255].
    let binary: Vec<u8> = prob
        .iter()
        .map(|&p| u8::from((p * 255.0) as u8 == 255))
        .collect();
    let map = ImageU8::new(low_width, low_height, 1, binary);
    let resized = map.resize(width, height, Filter::Bicubic);
    resized.data.iter().map(|&v| v > 0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::metrics::Confusion;

    #[test]
    fn only_saturated_probabilities_count_offline() {
        // Four pixels: saturated, the float32 value just below 1, confident, unsure.
        let prob = [1.0, 1.0 - f32::EPSILON / 2.0, 0.99, 0.3];
        let truth = [true, true, true, false];
        let threshold: Vec<bool> = prob.iter().map(|&p| p as f64 > 0.5).collect();
        let offline = reference_offline(&prob, (2, 2), (2, 2));
        let (mut a, mut b) = (Confusion::default(), Confusion::default());
        a.add(&truth, &threshold);
        b.add(&truth, &offline);
        assert_eq!((a.true_pos, a.false_neg, a.true_neg), (3, 0, 1));
        assert_eq!(a.scores().iou, 1.0);
        assert_eq!(offline, [true, false, false, false]);
        assert_eq!((b.true_pos, b.false_neg, b.true_neg), (1, 2, 1));
        assert!((b.scores().iou - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_binary_map_is_upsampled_by_bicubic() {
        // A saturated left half of a 2 x 4 map, upsampled 4x: the left half, and only it.
        let prob = [1.0, 1.0, 0.9, 0.9, 1.0, 1.0, 0.9, 0.9];
        let up = reference_offline(&prob, (2, 4), (8, 16));
        for row in up.chunks(16) {
            assert!(row[..8].iter().all(|&v| v), "{row:?}");
            assert!(row[8..].iter().all(|&v| !v), "{row:?}");
        }
        assert_eq!("reference-offline".parse(), Ok(Scoring::ReferenceOffline));
        assert!("p1".parse::<Scoring>().is_err());
    }
}
