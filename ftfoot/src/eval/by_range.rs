//! The model's decisions on the ground by distance from the sensor. A positional prior need
//! not be a row: a model can learn "near is traversable, far is not" from footprints, which
//! always lie close ahead, and still score well over a whole frame. The obstacles a planner
//! meets are the near ones, so the ground is scored again per band of LiDAR range, at the
//! pixels with a return.

use serde::Serialize;

use crate::eval::metrics::Confusion;

/// Lower edges of the range bands, metres; the last band is open above.
pub const BAND_EDGES_M: [f64; 6] = [0.0, 5.0, 10.0, 15.0, 20.0, 30.0];

/// One band's decisions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RangeBand {
    pub from_m: f64,
    /// `None` for the last, open band.
    pub to_m: Option<f64>,
    pub confusion: Confusion,
    /// The share of the band's non-traversable ground the model calls non-traversable.
    pub obstacles_found: f64,
    /// The share of the band's traversable ground the model calls traversable (recall).
    pub traversable_found: f64,
}

/// Confusion matrices of the ground pixels with a LiDAR return, one per band.
#[derive(Clone, Debug, Default)]
pub struct RangeTally {
    bands: [Confusion; BAND_EDGES_M.len()],
}

impl RangeTally {
    /// Adds one frame: per pixel, the truth, the decision, whether it is ground and its
    /// range in metres (0 or not finite: no return, left out).
    pub fn add(&mut self, truth: &[bool], predicted: &[bool], ground: &[bool], range_m: &[f32]) {
        assert_eq!(truth.len(), range_m.len(), "a depth image of another size");
        for k in 0..truth.len() {
            let r = range_m[k] as f64;
            if !(ground[k] && r.is_finite() && r > 0.0) {
                continue;
            }
            let band = BAND_EDGES_M.iter().rposition(|&lo| r >= lo).unwrap_or(0);
            self.bands[band].count(truth[k], predicted[k]);
        }
    }

    pub fn bands(&self) -> Vec<RangeBand> {
        (0..BAND_EDGES_M.len())
            .map(|b| {
                let c = self.bands[b];
                RangeBand {
                    from_m: BAND_EDGES_M[b],
                    to_m: BAND_EDGES_M.get(b + 1).copied(),
                    confusion: c,
                    obstacles_found: c.negatives_found(),
                    traversable_found: c.scores().recall,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixels_fall_into_their_band_and_unseen_or_sky_pixels_into_none() {
        // Ranges: 2 m (obstacle, found), 7 m (obstacle, missed), 7 m (traversable, found),
        // 40 m (traversable, missed), no return, and a sky pixel at 3 m.
        let truth = [false, false, true, true, false, false];
        let predicted = [false, true, true, false, true, true];
        let ground = [true, true, true, true, true, false];
        let range = [2.0, 7.0, 7.0, 40.0, 0.0, 3.0];
        let mut t = RangeTally::default();
        t.add(&truth, &predicted, &ground, &range);
        let bands = t.bands();
        assert_eq!(bands.len(), 6);
        assert_eq!((bands[0].from_m, bands[0].to_m), (0.0, Some(5.0)));
        assert_eq!((bands[5].from_m, bands[5].to_m), (30.0, None));
        assert_eq!(bands[0].confusion.total(), 1);
        assert_eq!(bands[0].obstacles_found, 1.0);
        assert_eq!(bands[1].confusion.total(), 2);
        assert_eq!(
            (bands[1].obstacles_found, bands[1].traversable_found),
            (0.0, 1.0)
        );
        assert_eq!(bands[5].traversable_found, 0.0);
        let counted: u64 = bands.iter().map(|b| b.confusion.total()).sum();
        assert_eq!(counted, 4, "no return and sky are left out");
    }
}
