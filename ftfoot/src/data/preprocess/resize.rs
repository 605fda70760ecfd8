//! Image resizing that reproduces Pillow's `Image.resize` for 8-bit images (modes L and RGB)
//! bit for bit: the reference resizes every image and label with Pillow.
//!
//! Pillow's algorithm (libImaging/Resample.c): a separable convolution whose kernel is
//! stretched by the scale when shrinking (antialiasing), coefficients normalised per output
//! pixel and converted to 22-bit fixed point, the horizontal pass first with its result
//! rounded to 8 bits, then the vertical pass.

use rayon::prelude::*;

use crate::formats::image::ImageU8;
use serde::{Deserialize, Serialize};

/// Pillow's resampling filters that the reference uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Filter {
    /// Triangle filter, support 1.
    Bilinear,
    /// Keys cubic with a = -0.5, support 2.
    Bicubic,
}

impl Filter {
    fn support(self) -> f64 {
        match self {
            Filter::Bilinear => 1.0,
            Filter::Bicubic => 2.0,
        }
    }

    fn weight(self, x: f64) -> f64 {
        let x = x.abs();
        match self {
            Filter::Bilinear => {
                if x < 1.0 {
                    1.0 - x
                } else {
                    0.0
                }
            }
            Filter::Bicubic => {
                const A: f64 = -0.5;
                if x < 1.0 {
                    ((A + 2.0) * x - (A + 3.0)) * x * x + 1.0
                } else if x < 2.0 {
                    (((x - 5.0) * x + 8.0) * x - 4.0) * A
                } else {
                    0.0
                }
            }
        }
    }
}

const PRECISION_BITS: u32 = 32 - 8 - 2;

/// Per output pixel: the first source index and its fixed-point weights.
struct Coefficients {
    first: Vec<usize>,
    weights: Vec<Vec<i32>>,
}

/// Pillow's `precompute_coeffs` + `normalize_coeffs_8bpc` for a full-image box.
fn coefficients(in_size: usize, out_size: usize, filter: Filter) -> Coefficients {
    let scale = in_size as f64 / out_size as f64;
    let filter_scale = scale.max(1.0);
    let support = filter.support() * filter_scale;
    // Pillow multiplies by the reciprocal; dividing could round differently.
    let inverse_scale = 1.0 / filter_scale;
    let mut first = Vec::with_capacity(out_size);
    let mut weights = Vec::with_capacity(out_size);
    for xx in 0..out_size {
        let center = (xx as f64 + 0.5) * scale;
        // Pillow rounds with (int)(v + 0.5), truncating toward zero, then clamps.
        let xmin = ((center - support + 0.5) as i64).max(0) as usize;
        let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
        let count = xmax.saturating_sub(xmin);
        let raw: Vec<f64> = (0..count)
            .map(|x| filter.weight((x as f64 + xmin as f64 - center + 0.5) * inverse_scale))
            .collect();
        let total: f64 = raw.iter().sum();
        let fixed = raw
            .iter()
            .map(|&w| {
                let w = if total != 0.0 { w / total } else { w };
                let scaled = w * (1u32 << PRECISION_BITS) as f64;
                (if w < 0.0 { scaled - 0.5 } else { scaled + 0.5 }) as i32
            })
            .collect();
        first.push(xmin);
        weights.push(fixed);
    }
    Coefficients { first, weights }
}

fn clip8(v: i64) -> u8 {
    if v >= (1i64 << PRECISION_BITS << 8) {
        255
    } else if v <= 0 {
        0
    } else {
        (v >> PRECISION_BITS) as u8
    }
}

/// Pillow's resize as a method of the image type (the type itself: `formats::image`).
impl ImageU8 {
    /// Resizes as Pillow's `Image.resize((width, height), filter)` does.
    pub fn resize(&self, width: usize, height: usize, filter: Filter) -> ImageU8 {
        assert!(width > 0 && height > 0, "resize to an empty image");
        if width == self.width && height == self.height {
            return self.clone();
        }
        let vertical = coefficients(self.height, height, filter);
        if width == self.width {
            return self.vertical(&vertical, 0, height);
        }
        // The horizontal pass covers only the source rows the vertical pass reads, as Pillow.
        let first_row = vertical.first[0];
        let last = height - 1;
        let last_row = vertical.first[last] + vertical.weights[last].len();
        let horizontal = self.horizontal(width, filter, first_row, last_row);
        if height == self.height {
            return horizontal;
        }
        horizontal.vertical(&vertical, first_row, height)
    }

    fn horizontal(
        &self,
        width: usize,
        filter: Filter,
        first_row: usize,
        last_row: usize,
    ) -> ImageU8 {
        let c = self.channels;
        let coeffs = coefficients(self.width, width, filter);
        let rows = last_row - first_row;
        let mut out = vec![0u8; rows * width * c];
        out.par_chunks_mut(width * c)
            .enumerate()
            .for_each(|(r, out_row)| {
                let src = &self.data
                    [(first_row + r) * self.width * c..(first_row + r + 1) * self.width * c];
                for (xx, (&start, weights)) in coeffs.first.iter().zip(&coeffs.weights).enumerate()
                {
                    for ch in 0..c {
                        let mut acc = 1i64 << (PRECISION_BITS - 1);
                        for (x, &w) in weights.iter().enumerate() {
                            acc += src[(start + x) * c + ch] as i64 * w as i64;
                        }
                        out_row[xx * c + ch] = clip8(acc);
                    }
                }
            });
        ImageU8::new(width, rows, c, out)
    }

    /// The vertical pass; `row_offset` is the first source row held by `self`.
    fn vertical(&self, coeffs: &Coefficients, row_offset: usize, height: usize) -> ImageU8 {
        let stride = self.width * self.channels;
        let mut out = vec![0u8; height * stride];
        out.par_chunks_mut(stride)
            .enumerate()
            .for_each(|(yy, out_row)| {
                let start = coeffs.first[yy] - row_offset;
                let weights = &coeffs.weights[yy];
                for (i, value) in out_row.iter_mut().enumerate() {
                    let mut acc = 1i64 << (PRECISION_BITS - 1);
                    for (y, &w) in weights.iter().enumerate() {
                        acc += self.data[(start + y) * stride + i] as i64 * w as i64;
                    }
                    *value = clip8(acc);
                }
            });
        ImageU8::new(self.width, height, self.channels, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_of_each_output_pixel_sum_to_one_in_fixed_point() {
        for (n_in, n_out) in [(1920, 640), (7, 13), (720, 360), (5, 2)] {
            for filter in [Filter::Bilinear, Filter::Bicubic] {
                let c = coefficients(n_in, n_out, filter);
                for w in &c.weights {
                    let sum: i64 = w.iter().map(|&v| v as i64).sum();
                    assert!(
                        (sum - (1 << PRECISION_BITS)).abs() <= w.len() as i64,
                        "{sum}"
                    );
                }
            }
        }
    }

    #[test]
    fn constant_image_stays_constant() {
        let image = ImageU8::new(9, 7, 3, vec![200; 9 * 7 * 3]);
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            let out = image.resize(4, 11, filter);
            assert!(out.data.iter().all(|&v| v == 200));
        }
    }

    #[test]
    fn exact_halving_with_bilinear_averages_pixel_pairs_and_their_neighbours() {
        // Shrinking by 2 with the triangle stretched to support 2: output pixel 0 is centred
        // at 1.0 and weighs source pixels 0 and 1 by 0.75 and pixel 2 by 0.25, normalised.
        let image = ImageU8::new(4, 1, 1, vec![0, 100, 200, 40]);
        let out = image.resize(2, 1, Filter::Bilinear);
        // (0*0.75 + 100*0.75 + 200*0.25) / 1.75 = 71.43 -> 71
        assert_eq!(out.data[0], 71);
    }
}
