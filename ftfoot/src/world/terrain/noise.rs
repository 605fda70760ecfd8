//! Seeded 2-D gradient noise and its fractal sums.
//!
//! Everything in the world that looks random (terrain, class patches, texture) comes from
//! these pure functions of (seed, x, y), so a world is a deterministic function of its seed.

/// A 64-bit mix of a seed and two lattice coordinates (splitmix64 finaliser).
pub fn hash2(seed: u64, ix: i64, iy: i64) -> u64 {
    let mut z = seed
        ^ (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform value in [0, 1) from a hash.
pub fn unit(h: u64) -> f32 {
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Per-lattice-cell uniform value in [0, 1): "white" noise for fine texture.
pub fn cell_value(seed: u64, x: f32, y: f32, cell: f32) -> f32 {
    unit(hash2(
        seed,
        (x / cell).floor() as i64,
        (y / cell).floor() as i64,
    ))
}

/// Seeded Perlin-style gradient noise over the plane, roughly in [-1, 1].
#[derive(Clone, Copy, Debug)]
pub struct Noise2 {
    seed: u64,
}

fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

impl Noise2 {
    /// Noise stream `stream` of world seed `seed`; different streams are independent.
    pub fn new(seed: u64, stream: u64) -> Self {
        Noise2 {
            seed: hash2(seed, stream as i64, 0x5EED),
        }
    }

    fn gradient_dot(&self, ix: i64, iy: i64, dx: f32, dy: f32) -> f32 {
        let angle = unit(hash2(self.seed, ix, iy)) * std::f32::consts::TAU;
        angle.cos() * dx + angle.sin() * dy
    }

    /// Gradient noise at (x, y) with unit lattice spacing.
    pub fn at(&self, x: f32, y: f32) -> f32 {
        let (fx, fy) = (x.floor(), y.floor());
        let (ix, iy) = (fx as i64, fy as i64);
        let (dx, dy) = (x - fx, y - fy);
        let n00 = self.gradient_dot(ix, iy, dx, dy);
        let n10 = self.gradient_dot(ix + 1, iy, dx - 1.0, dy);
        let n01 = self.gradient_dot(ix, iy + 1, dx, dy - 1.0);
        let n11 = self.gradient_dot(ix + 1, iy + 1, dx - 1.0, dy - 1.0);
        let (u, v) = (fade(dx), fade(dy));
        let a = n00 + (n10 - n00) * u;
        let b = n01 + (n11 - n01) * u;
        // Perlin 2-D gradient noise peaks near +-0.7; scale to about +-1.
        1.41 * (a + (b - a) * v)
    }

    /// Fractal Brownian motion: `octaves` octaves starting at wavelength `scale` (metres),
    /// each octave half the wavelength and `gain` times the amplitude. Normalised to ~[-1, 1].
    pub fn fbm(&self, x: f32, y: f32, scale: f32, octaves: u32, gain: f32) -> f32 {
        let (mut sum, mut amp, mut norm, mut freq) = (0.0, 1.0, 0.0, 1.0 / scale);
        for octave in 0..octaves {
            // Offset each octave so lattice points do not line up.
            let shift = octave as f32 * 17.31;
            sum += amp * self.at(x * freq + shift, y * freq - shift);
            norm += amp;
            amp *= gain;
            freq *= 2.0;
        }
        sum / norm
    }

    /// Ridged fractal noise in [0, 1]: sharp crests where the base noise crosses zero.
    pub fn ridged(&self, x: f32, y: f32, scale: f32, octaves: u32) -> f32 {
        let (mut sum, mut amp, mut norm, mut freq) = (0.0, 1.0, 0.0, 1.0 / scale);
        for octave in 0..octaves {
            let shift = octave as f32 * 31.7;
            let ridge = 1.0 - self.at(x * freq + shift, y * freq + shift).abs().min(1.0);
            sum += amp * ridge * ridge;
            norm += amp;
            amp *= 0.5;
            freq *= 2.0;
        }
        sum / norm
    }
}

/// Hermite smooth step of `x` between `edge0` and `edge1`.
pub fn smoothstep(edge0: f32, edge1: f32, x: f32) -> f32 {
    let t = ((x - edge0) / (edge1 - edge0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_deterministic_and_seed_dependent() {
        let a = Noise2::new(7, 1);
        let b = Noise2::new(7, 1);
        let c = Noise2::new(8, 1);
        let pts = [(0.3, 0.7), (12.5, -3.25), (100.1, 55.9)];
        for &(x, y) in &pts {
            assert_eq!(a.at(x, y), b.at(x, y));
        }
        let differs = pts.iter().any(|&(x, y)| a.at(x, y) != c.at(x, y));
        assert!(differs);
    }

    #[test]
    fn noise_is_bounded_and_continuous() {
        let n = Noise2::new(3, 0);
        let mut max_jump = 0.0f32;
        for i in 0..2000 {
            let x = i as f32 * 0.01;
            let v = n.at(x, 0.37 * x);
            assert!(v.abs() <= 1.5, "noise {v} out of range at {x}");
            max_jump = max_jump.max((n.at(x + 0.001, 0.37 * x) - v).abs());
            let f = n.fbm(x, x, 5.0, 5, 0.5);
            assert!(f.abs() <= 1.5);
            let r = n.ridged(x, x, 5.0, 4);
            assert!((0.0..=1.0).contains(&r));
        }
        assert!(max_jump < 0.01, "noise jumps by {max_jump} over 1 mm");
    }
}
