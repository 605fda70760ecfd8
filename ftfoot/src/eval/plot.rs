//! A precision-recall curve drawn to PNG: axes, a grid at every 0.1, and the curve.

use std::path::Path;

use image::{Rgb, RgbImage};

const SIZE: u32 = 420;
const MARGIN: u32 = 30;

/// Draws the (recall, precision) points, in the order given, as a connected curve.
pub fn precision_recall_png(points: &[(f64, f64)], path: &Path) -> image::ImageResult<()> {
    let mut img = RgbImage::from_pixel(SIZE, SIZE, Rgb([255, 255, 255]));
    let span = (SIZE - 2 * MARGIN) as f64;
    let to_px = |recall: f64, precision: f64| {
        (
            MARGIN as f64 + recall.clamp(0.0, 1.0) * span,
            (SIZE - MARGIN) as f64 - precision.clamp(0.0, 1.0) * span,
        )
    };
    for i in 0..=10 {
        let v = i as f64 / 10.0;
        let grey = if i == 0 {
            Rgb([0, 0, 0])
        } else {
            Rgb([225, 225, 225])
        };
        line(&mut img, to_px(v, 0.0), to_px(v, 1.0), grey);
        line(&mut img, to_px(0.0, v), to_px(1.0, v), grey);
    }
    for w in points.windows(2) {
        line(
            &mut img,
            to_px(w[0].0, w[0].1),
            to_px(w[1].0, w[1].1),
            Rgb([200, 30, 30]),
        );
    }
    img.save(path)
}

/// A one-pixel line by uniform sampling along its length.
fn line(img: &mut RgbImage, (x0, y0): (f64, f64), (x1, y1): (f64, f64), colour: Rgb<u8>) {
    let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, colour);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_is_drawn_where_its_points_are() {
        let dir = std::env::temp_dir().join(format!("ftfoot-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("pr.png");
        precision_recall_png(&[(0.0, 1.0), (1.0, 0.0)], &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        // The diagonal from (recall 0, precision 1) to (1, 0) passes through the centre.
        let c = SIZE / 2;
        let red = (c - 1..=c + 1).any(|x| img.get_pixel(x, c)[0] == 200);
        assert!(red);
        assert_eq!(
            img.get_pixel(MARGIN + 5, MARGIN + 20),
            &Rgb([255, 255, 255])
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
