//! What the footprint loss rewards when a predictor uses position alone (issue #15's "the
//! footprint's share of pixels, the loss terms' balance").
//!
//! L_ce is the mean cross-entropy over a frame's footprint pixels (label: traversable) plus
//! 0.1 x the mean over all its other pixels (label: not). A predictor that sees only a pixel's
//! position, p(x), minimises the sum over frames of that loss at
//! `p(x) = a(x) / (a(x) + b(x))`, with `a(x) = sum_t [x in F_t] / |F_t|` and
//! `b(x) = 0.1 sum_t [x not in F_t] / (N - |F_t|)`; training flips half the frames, so both
//! are averaged with their mirror image. This program fits that optimum on a split's
//! footprints (frames without one are left out, as training leaves them) and scores it,
//! thresholded at 0.5 as the model is, against the ground truth of each (root, split) named
//! after it (a root may be another world of the same frames size, such as a relabelled one).
//! If the footprint-trained models score near it, they learned what L_ce rewards by position.
//!
//! Run: `cargo run --release --example footprint_prior -- <root> <fit split> [<root> <split>]...`
//! Footprints are placed at the future poses' own heights, as `scripts/demo.sh` trains.

use std::path::Path;

use ftfoot::data::{OrfdConfig, OrfdDataset};
use ftfoot::eval::metrics::Confusion;

/// Weight of the non-footprint term in L_ce (the reference's 0.1).
const OTHER_WEIGHT: f64 = 0.1;

fn open(root: &Path, split: &str) -> Result<OrfdDataset, Box<dyn std::error::Error>> {
    let mut cfg = OrfdConfig::reference(split);
    if let Some(f) = cfg.footprint.as_mut() {
        if let Some(z) = f.flatten_z.take() {
            f.centre[2] = z; // FootprintHeights::Poses, as the demo trains
        }
    }
    Ok(OrfdDataset::open(root, cfg)?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 || args.len().is_multiple_of(2) {
        return Err("usage: footprint_prior <root> <fit split> [<root> <split>]...".into());
    }
    let root = Path::new(&args[1]);
    let fit = open(root, &args[2])?;
    // a: footprint weight, b: other-pixel weight, c: the part of b on pixels the ground truth
    // calls not traversable (obstacles, sky), what a predictor that reads them could drop.
    let (mut a, mut b, mut c) = (Vec::<f64>::new(), Vec::<f64>::new(), Vec::<f64>::new());
    let (mut size, mut frames, mut share) = ((0, 0), 0usize, 0.0);
    for i in 0..fit.frames().len() {
        let Some(f) = fit.footprint(i)? else { continue };
        let n = f.data.len();
        let inside = f.data.iter().filter(|&&v| v > 0).count();
        if inside == 0 {
            continue;
        }
        if a.is_empty() {
            (a, b, c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            size = (f.height, f.width);
        }
        if (f.height, f.width) != size {
            return Err(format!(
                "frame {i}: footprint {}x{}, not {size:?}",
                f.height, f.width
            )
            .into());
        }
        let (wa, wb) = (
            1.0 / inside as f64,
            OTHER_WEIGHT / (n - inside).max(1) as f64,
        );
        let truth = fit.freespace(i)?.filter(|t| t.data.len() == n);
        for (p, &v) in f.data.iter().enumerate() {
            match v > 0 {
                true => a[p] += wa,
                false => b[p] += wb,
            }
            if let (false, Some(t)) = (v > 0, &truth) {
                c[p] += if t.data[p] == 0 { wb } else { 0.0 };
            }
        }
        frames += 1;
        share += inside as f64 / n as f64;
    }
    if frames == 0 {
        return Err(format!("no frame of {} has a footprint", args[2]).into());
    }
    let (h, w) = size;
    let mirror = |v: &[f64], p: usize| v[p - p % w + (w - 1 - p % w)];
    // The optimum, and the mean L_ce it reaches on the fitted frames (flipped half the time).
    let (mut loss, mut blocked_part) = (0.0, 0.0);
    let prior: Vec<bool> = (0..h * w)
        .map(|p| {
            let (ap, bp) = (0.5 * (a[p] + mirror(&a, p)), 0.5 * (b[p] + mirror(&b, p)));
            let q = (ap / (ap + bp)).clamp(1e-9, 1.0 - 1e-9);
            loss -= ap * q.ln() + bp * (1.0 - q).ln();
            blocked_part -= 0.5 * (c[p] + mirror(&c, p)) * (1.0 - q).ln();
            q > 0.5
        })
        .collect();
    println!(
        "fitted on {} of {}: {frames} frames with a footprint, footprint {:.2} % of a frame's \
         pixels on average; the position-only optimum calls {:.1} % of the image traversable \
         and reaches a mean L_ce of {:.3} on these frames, {:.3} of it on pixels the ground \
         truth calls not traversable (what a predictor that reads those could drop)",
        args[2],
        root.display(),
        100.0 * share / frames as f64,
        100.0 * prior.iter().filter(|&&v| v).count() as f64 / prior.len() as f64,
        loss / frames as f64,
        blocked_part / frames as f64
    );
    for pair in args[3..].chunks(2) {
        let (score_root, split) = (Path::new(&pair[0]), &pair[1]);
        let ds = open(score_root, split)?;
        let (mut all, mut ground) = (Confusion::default(), Confusion::default());
        for i in 0..ds.frames().len() {
            let Some((truth, region)) = ds.ground_truth(i)? else {
                continue;
            };
            if (truth.height, truth.width) != size {
                return Err(format!("{split} frame {i}: truth is not {size:?}").into());
            }
            let truth: Vec<bool> = truth.data.iter().map(|&v| v > 0).collect();
            let region: Vec<bool> = region.data.iter().map(|&v| v > 0).collect();
            all.add(&truth, &prior);
            ground.add_where(&truth, &prior, &region);
        }
        let (s, g) = (all.scores(), ground.scores());
        println!(
            "scored on {split} of {}: IoU {:.3}, precision {:.3}, recall {:.3}, accuracy {:.3}; \
             on the ground only (128 left out): IoU {:.3}, accuracy {:.3}",
            score_root.display(),
            s.iou,
            s.precision,
            s.recall,
            s.accuracy,
            g.iou,
            g.accuracy
        );
    }
    Ok(())
}
