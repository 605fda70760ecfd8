//! What the footprint loss rewards when a predictor uses position alone, or position and a
//! perfect reading of what each pixel shows (issue #15's "the footprint's share of pixels,
//! the loss terms' balance").
//!
//! L_ce is the mean cross-entropy over a frame's footprint pixels (label: traversable) plus
//! 0.1 x the mean over all its other pixels (label: not). A predictor whose output depends
//! only on a key k(x) of the pixel minimises the sum over frames of that loss at
//! `p(k) = a(k) / (a(k) + b(k))`, with `a(k) = sum_t sum_{x in F_t, k(x) = k} 1 / |F_t|` and
//! `b(k) = 0.1 sum_t sum_{x not in F_t, k(x) = k} 1 / (N - |F_t|)`; training flips half the
//! frames, so every frame counts half as itself and half mirrored. Two keys:
//! - position: the pixel itself, the best predictor that looks at no image;
//! - appearance: the pixel's 8 x 8 block and the world's class under it (dirt, grass, rock,
//!   ...), a predictor that reads the image perfectly and knows roughly where it is;
//! - coarse appearance: the block and its most common class, the same reader at about the
//!   resolution of the network's output (2 ceil(H/16) x 2 ceil(W/16), 8 x 8 pixels a cell).
//!
//! The program fits both optima on a split's footprints (frames without one are left out, as
//! training leaves them) and scores them, thresholded at 0.5 as the model is, against the
//! ground truth of each (root, split) named after it (a root may be another world of the same
//! frame size, such as a relabelled one). If the footprint-trained models score near the
//! position optimum, they learned what L_ce rewards by position; the appearance optimum is
//! what footprints could teach on this world if the network read it perfectly.
//!
//! It also measures how often the fitted split gives footprints a reason to read the image:
//! the footprints' usual region is every pixel a footprint covers in at least 10 % of the
//! frames (flips included), and a frame "has an obstacle there" when at least 5 % of that
//! region is ground its truth calls not traversable.
//!
//! Run: `cargo run --release --example footprint_prior -- <root> <fit split> [<root> <split>]...`
//! Footprints are placed at the future poses' own heights, as `scripts/demo.sh` trains.

use std::path::Path;

use ftfoot::data::{OrfdConfig, OrfdDataset};
use ftfoot::eval::metrics::Confusion;
use ftfoot::formats::image::read_gray;
use ftfoot::world::writers::extras::ExtrasWriter;

type Error = Box<dyn std::error::Error>;

/// Weight of the non-footprint term in L_ce (the reference's 0.1).
const OTHER_WEIGHT: f64 = 0.1;
/// A pixel is in the footprints' usual region when footprints cover it this often.
const USUAL: f64 = 0.1;
/// A frame has an obstacle in that region when this share of it is not traversable.
const OBSTACLE_SHARE: f64 = 0.05;
/// Side of the position blocks of the appearance key, pixels.
const BLOCK: usize = 8;
/// Class ids are bytes.
const CLASSES: usize = 256;

/// Per key, the optimum's sums: footprint weight, other weight, and the part of the other
/// weight on pixels the ground truth calls not traversable (what reading those could drop).
struct Sums {
    a: Vec<f64>,
    b: Vec<f64>,
    blocked: Vec<f64>,
}

impl Sums {
    fn new(keys: usize) -> Sums {
        Sums {
            a: vec![0.0; keys],
            b: vec![0.0; keys],
            blocked: vec![0.0; keys],
        }
    }

    /// Pixel with key `k`: a footprint or not, on blocked ground or not, counted `w` times.
    fn add(&mut self, k: usize, footprint: bool, blocked: bool, (wa, wb): (f64, f64), w: f64) {
        if footprint {
            self.a[k] += w * wa;
        } else {
            self.b[k] += w * wb;
            if blocked {
                self.blocked[k] += w * wb;
            }
        }
    }

    /// The optimum's output for key `k`, or None for a key never seen.
    fn optimum(&self, k: usize) -> Option<f64> {
        let total = self.a[k] + self.b[k];
        (total > 0.0).then(|| (self.a[k] / total).clamp(1e-9, 1.0 - 1e-9))
    }

    /// Total L_ce the optimum reaches, and the part of it paid on blocked pixels.
    fn loss(&self) -> (f64, f64) {
        let (mut loss, mut blocked) = (0.0, 0.0);
        for k in 0..self.a.len() {
            if let Some(q) = self.optimum(k) {
                loss -= self.a[k] * q.ln() + self.b[k] * (1.0 - q).ln();
                blocked -= self.blocked[k] * (1.0 - q).ln();
            }
        }
        (loss, blocked)
    }
}

/// The two keys of a pixel of a `w`-wide image.
struct Keys {
    w: usize,
    blocks_wide: usize,
}

impl Keys {
    fn appearance(&self, p: usize, class: u8) -> usize {
        self.block(p) * CLASSES + class as usize
    }

    fn block(&self, p: usize) -> usize {
        (p / self.w / BLOCK) * self.blocks_wide + (p % self.w) / BLOCK
    }

    /// Each block's most common class (ties: the lowest id).
    fn majority(&self, class: &[u8]) -> Vec<u8> {
        let blocks = (class.len() / self.w).div_ceil(BLOCK) * self.blocks_wide;
        let mut counts = vec![[0u32; CLASSES]; blocks];
        for (p, &c) in class.iter().enumerate() {
            counts[self.block(p)][c as usize] += 1;
        }
        counts
            .iter()
            .map(|n| {
                (0..CLASSES)
                    .max_by_key(|&c| (n[c], CLASSES - c))
                    .unwrap_or(0) as u8
            })
            .collect()
    }

    fn mirror(&self, p: usize) -> usize {
        p - p % self.w + (self.w - 1 - p % self.w)
    }
}

fn open(root: &Path, split: &str) -> Result<OrfdDataset, Error> {
    let mut cfg = OrfdConfig::reference(split);
    if let Some(f) = cfg.footprint.as_mut() {
        if let Some(z) = f.flatten_z.take() {
            f.centre[2] = z; // FootprintHeights::Poses, as the demo trains
        }
    }
    Ok(OrfdDataset::open(root, cfg)?)
}

/// The world's class image of frame `stem` of `split`, or an error naming the file.
fn classes(root: &Path, split: &str, stem: &str, n: usize) -> Result<Vec<u8>, Error> {
    let path = ExtrasWriter::class_image(root, split, stem);
    let image = read_gray(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    if image.data.len() != n {
        return Err(format!("{}: not the footprint's size", path.display()).into());
    }
    Ok(image.data)
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 || args.len().is_multiple_of(2) {
        return Err("usage: footprint_prior <root> <fit split> [<root> <split>]...".into());
    }
    let (root, fit_split) = (Path::new(&args[1]), args[2].as_str());
    let fit = open(root, fit_split)?;
    let mut size = (0, 0);
    let (mut position, mut appearance, mut coarse) = (Sums::new(0), Sums::new(0), Sums::new(0));
    let mut keys = Keys {
        w: 1,
        blocks_wide: 1,
    };
    // How often each pixel is a footprint, and each frame's not-traversable pixels.
    let (mut covered, mut blocked_frames) = (Vec::<f64>::new(), Vec::<Vec<bool>>::new());
    let (mut frames, mut share) = (0usize, 0.0);
    for i in 0..fit.frames().len() {
        let Some(f) = fit.footprint(i)? else { continue };
        let n = f.data.len();
        let inside = f.data.iter().filter(|&&v| v > 0).count();
        if inside == 0 {
            continue;
        }
        if frames == 0 {
            size = (f.height, f.width);
            keys = Keys {
                w: f.width,
                blocks_wide: f.width.div_ceil(BLOCK),
            };
            position = Sums::new(n);
            appearance = Sums::new(f.height.div_ceil(BLOCK) * keys.blocks_wide * CLASSES);
            coarse = Sums::new(f.height.div_ceil(BLOCK) * keys.blocks_wide * CLASSES);
            covered = vec![0.0; n];
        }
        if (f.height, f.width) != size {
            return Err(format!(
                "frame {i}: footprint {}x{}, not {size:?}",
                f.height, f.width
            )
            .into());
        }
        let weights = (
            1.0 / inside as f64,
            OTHER_WEIGHT / (n - inside).max(1) as f64,
        );
        let truth = fit
            .freespace(i)?
            .filter(|t| t.data.len() == n)
            .ok_or_else(|| format!("{fit_split} frame {i}: no ground truth of the image's size"))?;
        let blocked: Vec<bool> = truth.data.iter().map(|&v| v == 0).collect();
        let class = classes(root, fit_split, &fit.frames()[i].timestamp, n)?;
        // A mirrored block has the same majority (exactly so when BLOCK divides the width).
        let majority = keys.majority(&class);
        for p in 0..n {
            let (foot, m) = (f.data[p] > 0, keys.mirror(p));
            covered[p] += 0.5 * f64::from(u8::from(foot));
            covered[m] += 0.5 * f64::from(u8::from(foot));
            // As itself at p, and flipped at its mirror image, half each.
            position.add(p, foot, blocked[p], weights, 0.5);
            position.add(m, foot, blocked[p], weights, 0.5);
            appearance.add(keys.appearance(p, class[p]), foot, blocked[p], weights, 0.5);
            appearance.add(keys.appearance(m, class[p]), foot, blocked[p], weights, 0.5);
            let c = majority[keys.block(p)];
            coarse.add(keys.appearance(p, c), foot, blocked[p], weights, 0.5);
            coarse.add(keys.appearance(m, c), foot, blocked[p], weights, 0.5);
        }
        blocked_frames.push(blocked);
        frames += 1;
        share += inside as f64 / n as f64;
    }
    if frames == 0 {
        return Err(format!("no frame of {fit_split} has a footprint").into());
    }
    let (h, w) = size;
    let prior: Vec<bool> = (0..h * w)
        .map(|p| position.optimum(p).is_some_and(|q| q > 0.5))
        .collect();
    println!(
        "fitted on {fit_split} of {}: {frames} frames with a footprint, footprint {:.2} % of a \
         frame's pixels on average",
        root.display(),
        100.0 * share / frames as f64,
    );
    let optima = [
        ("position", &position),
        ("appearance", &appearance),
        ("coarse appearance", &coarse),
    ];
    for (name, sums) in optima {
        let (loss, blocked) = sums.loss();
        println!(
            "  {name} optimum: mean L_ce {:.3} on these frames, {:.3} of it on pixels the \
             ground truth calls not traversable",
            loss / frames as f64,
            blocked / frames as f64
        );
    }
    println!(
        "  the position optimum calls {:.1} % of the image traversable",
        100.0 * prior.iter().filter(|&&v| v).count() as f64 / prior.len() as f64,
    );
    let usual: Vec<usize> = (0..h * w)
        .filter(|&p| covered[p] >= USUAL * frames as f64)
        .collect();
    let with_obstacle = blocked_frames
        .iter()
        .filter(|m| {
            let n = usual.iter().filter(|&&p| m[p]).count();
            n as f64 >= OBSTACLE_SHARE * usual.len() as f64
        })
        .count();
    println!(
        "  the footprints' usual region (covered in >= {:.0} % of frames) is {:.1} % of the \
         image; {with_obstacle} of {frames} frames ({:.1} %) have >= {:.0} % of it not \
         traversable",
        100.0 * USUAL,
        100.0 * usual.len() as f64 / (h * w) as f64,
        100.0 * with_obstacle as f64 / frames as f64,
        100.0 * OBSTACLE_SHARE
    );
    for pair in args[3..].chunks(2) {
        let (score_root, split) = (Path::new(&pair[0]), pair[1].as_str());
        let ds = open(score_root, split)?;
        // Per optimum: over all pixels, and on the ground only.
        let mut scores = [(); 3].map(|_| (Confusion::default(), Confusion::default()));
        for i in 0..ds.frames().len() {
            let Some((truth, region)) = ds.ground_truth(i)? else {
                continue;
            };
            if (truth.height, truth.width) != size {
                return Err(format!("{split} frame {i}: truth is not {size:?}").into());
            }
            let class = classes(score_root, split, &ds.frames()[i].timestamp, h * w)?;
            let majority = keys.majority(&class);
            let read = |sums: &Sums, c: &dyn Fn(usize) -> u8| -> Vec<bool> {
                (0..h * w)
                    .map(|p| match sums.optimum(keys.appearance(p, c(p))) {
                        Some(q) => q > 0.5,
                        None => prior[p],
                    })
                    .collect()
            };
            let predictions = [
                &prior,
                &read(&appearance, &|p| class[p]),
                &read(&coarse, &|p| majority[keys.block(p)]),
            ];
            let truth: Vec<bool> = truth.data.iter().map(|&v| v > 0).collect();
            let region: Vec<bool> = region.data.iter().map(|&v| v > 0).collect();
            for ((all, ground), prediction) in scores.iter_mut().zip(predictions) {
                all.add(&truth, prediction);
                ground.add_where(&truth, prediction, &region);
            }
        }
        println!("scored on {split} of {}:", score_root.display());
        for ((name, _), (all, ground)) in optima.iter().zip(&scores) {
            let (all, ground) = (all.scores(), ground.scores());
            println!(
                "  {name} optimum: IoU {:.3}, precision {:.3}, recall {:.3}, accuracy {:.3}; \
                 on the ground only (128 left out): IoU {:.3}, accuracy {:.3}",
                all.iou, all.precision, all.recall, all.accuracy, ground.iou, ground.accuracy
            );
        }
    }
    Ok(())
}
