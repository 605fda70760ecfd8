//! Camera rendering by ray casting: shaded RGB, dense depth, per-pixel class, exact surface
//! normal and the world vertex each pixel sees (for per-platform traversability images).

use crate::formats::freespace;
use crate::world::driving::traversability::Traversability;
use crate::world::sensors::camera::CameraConfig;
use crate::world::sensors::conditions::Conditions;
use crate::world::terrain::classes::Class;
use crate::world::terrain::noise::{cell_value, hash2, unit, Noise2};
use crate::world::terrain::scene::{Layer, SceneHit, World};
use crate::world::terrain::trees::TreePart;
use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

/// Rays travel at most this far, metres.
pub const MAX_RANGE: f32 = 150.0;
/// Vertex index meaning "no ground vertex" (sky, void or a tree).
pub const NO_VERTEX: u32 = u32::MAX;

/// Everything rendered for one camera frame, row-major.
#[derive(Clone, Debug)]
pub struct FrameRender {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// sRGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Camera-frame depth (z) in metres, 0 where nothing was hit.
    pub depth: Vec<f32>,
    /// Class id per pixel.
    pub class: Vec<u8>,
    /// Unit surface normal in the camera frame (x right, y down, z forward), zeros for sky.
    pub normal: Vec<[f32; 3]>,
    /// World vertex seen by the pixel, [`NO_VERTEX`] for sky, void and trees.
    pub vertex: Vec<u32>,
}

impl FrameRender {
    /// Traversability image for `trav`'s platform: 255 where the pixel shows ground it can
    /// stand on, 0 where not (including trees), 128 for sky and void (unreachable).
    pub fn traversability(&self, trav: &Traversability) -> Vec<u8> {
        self.vertex
            .iter()
            .zip(&self.class)
            .map(|(&v, &c)| {
                if c == Class::Sky as u8 || c == Class::Void as u8 {
                    freespace::UNREACHABLE
                } else if v != NO_VERTEX && trav.passable[v as usize] == 1 {
                    freespace::TRAVERSABLE
                } else {
                    freespace::BLOCKED
                }
            })
            .collect()
    }
}

/// Render the view of a camera whose pose in the world is `camera_pose` (camera frame to world).
pub fn render_frame(
    world: &World,
    camera_pose: &Isometry3<f32>,
    camera: &CameraConfig,
    conditions: &Conditions,
) -> FrameRender {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut out = FrameRender {
        width: camera.width,
        height: camera.height,
        rgb: vec![0; 3 * w * h],
        depth: vec![0.0; w * h],
        class: vec![0; w * h],
        normal: vec![[0.0; 3]; w * h],
        vertex: vec![NO_VERTEX; w * h],
    };
    let shader = Shader::new(world, conditions);
    let origin = camera_pose.translation.vector;
    let to_camera = camera_pose.rotation.inverse();
    out.rgb
        .par_chunks_mut(3 * w)
        .zip(out.depth.par_chunks_mut(w))
        .zip(out.class.par_chunks_mut(w))
        .zip(out.normal.par_chunks_mut(w))
        .zip(out.vertex.par_chunks_mut(w))
        .enumerate()
        .for_each(|(row, ((((rgb, depth), class), normal), vertex))| {
            for col in 0..w {
                let d = camera_pose.rotation * camera.pixel_ray(col as u32, row as u32);
                let hit = world.cast(origin, d, 0.0, MAX_RANGE, Layer::Surface);
                let dither = unit(hash2(world.seed, (row * w + col) as i64, 0xD17)) - 0.5;
                let colour = match &hit {
                    Some(hit) => {
                        depth[col] = hit.t;
                        class[col] = hit.class as u8;
                        let n = to_camera * hit.normal;
                        normal[col] = [n.x, n.y, n.z];
                        if hit.tree_part.is_none() {
                            vertex[col] = world.vertex_index(hit.point.x, hit.point.y) as u32;
                        }
                        shader.surface(hit, &d)
                    }
                    None => {
                        let seen = if d.z < 0.0 { Class::Void } else { Class::Sky };
                        class[col] = seen as u8;
                        shader.sky(&d.normalize())
                    }
                };
                for k in 0..3 {
                    rgb[3 * col + k] = encode_srgb(colour[k], dither);
                }
            }
        });
    out
}

/// Filmic tone curve then sRGB gamma, with a little dither against banding.
fn encode_srgb(linear: f32, dither: f32) -> u8 {
    let mapped = 1.0 - (-1.4 * linear.max(0.0)).exp();
    (255.0 * mapped.powf(1.0 / 2.2) + 1.5 * dither)
        .round()
        .clamp(0.0, 255.0) as u8
}

struct Shader<'a> {
    world: &'a World,
    cond: &'a Conditions,
    sun: Vector3<f32>,
    blotches: Noise2,
    tint: Noise2,
}

impl<'a> Shader<'a> {
    fn new(world: &'a World, cond: &'a Conditions) -> Self {
        Shader {
            world,
            cond,
            sun: cond.sun_direction(),
            blotches: Noise2::new(world.seed, 40),
            tint: Noise2::new(world.seed, 41),
        }
    }

    fn sky(&self, d: &Vector3<f32>) -> [f32; 3] {
        let s = self.cond.sky(d);
        let f = 1.0 - (-self.cond.fog_density * 60.0).exp();
        let fog = self.fog_colour();
        [0, 1, 2].map(|k| s[k] + (fog[k] - s[k]) * f)
    }

    fn fog_colour(&self) -> [f32; 3] {
        let level = 0.35 * self.cond.ambient + 0.15 * self.cond.sun_intensity;
        [0, 1, 2].map(|k| self.cond.sky_horizon[k] * level.min(1.0) * 1.2)
    }

    /// Albedo with texture: fine grain noise, metre-scale blotches and per-class detail.
    fn albedo(&self, hit: &SceneHit) -> [f32; 3] {
        let p = hit.point;
        let look = hit.class.appearance();
        let mut base = look.albedo;
        if hit.tree_part == Some(TreePart::Trunk) {
            base = [0.20, 0.14, 0.09];
        }
        // Texture coordinates on the dominant plane of the surface.
        let (u, v) = if hit.normal.z.abs() > 0.6 {
            (p.x, p.y)
        } else {
            (p.x + p.y, p.z)
        };
        let seed = self.world.seed ^ hit.class as u64;
        let grain = cell_value(seed, u, v, look.grain) - 0.5;
        let grain2 = cell_value(seed ^ 0xABCD, u, v, look.grain * 3.0) - 0.5;
        let blotch = self.blotches.fbm(u, v, 1.2, 2, 0.5);
        let variation = 1.0 + look.texture * (0.9 * grain + 0.5 * grain2 + 0.6 * blotch);
        let mut c = base.map(|a| (a * variation).max(0.0));
        match hit.class {
            Class::Grass => {
                // Patches of drier, yellower grass.
                let dry = (self.tint.fbm(p.x, p.y, 6.0, 2, 0.5) * 0.8 + 0.2).clamp(0.0, 0.6);
                c = [c[0] + 0.12 * dry, c[1] + 0.03 * dry, c[2]];
            }
            Class::Reeds => {
                // Lighter tops, darker stems lower down.
                let top = (p.z - self.world.ground.height(p.x, p.y)).clamp(0.0, 1.3) / 1.3;
                let k = 0.55 + 0.6 * top;
                c = c.map(|a| a * k);
            }
            Class::Dirt => {
                // Two darker wheel ruts along the trail are not modelled; pebbles are.
                let pebble = cell_value(seed ^ 0x51, u, v, 0.09);
                if pebble > 0.93 {
                    c = c.map(|a| a * 1.5);
                }
            }
            _ => {}
        }
        c
    }

    fn surface(&self, hit: &SceneHit, d: &Vector3<f32>) -> [f32; 3] {
        let cond = self.cond;
        let albedo = self.albedo(hit);
        let n = hit.normal;
        let view = d.normalize();
        let mut light = [0.0f32; 3];
        // Sun, with shadows cast by trees.
        let lit = n.dot(&self.sun);
        if cond.sun_intensity > 0.0 && lit > 0.0 {
            let start = hit.point + n * 0.05;
            let shadow = self
                .world
                .forest
                .intersect(start, self.sun, 0.0, 40.0)
                .is_some();
            if !shadow {
                for (k, l) in light.iter_mut().enumerate() {
                    *l += cond.sun_intensity * cond.sun_colour[k] * lit;
                }
            }
        }
        // Sky light, stronger on surfaces facing up.
        let sky_w = cond.ambient * (0.55 + 0.45 * n.z.max(-1.0));
        for (k, l) in light.iter_mut().enumerate() {
            *l += sky_w * cond.sky_zenith[k] * 1.3;
        }
        // Headlight: a cone along the camera's view falling off with distance squared.
        let dist = hit.t * d.norm();
        if cond.headlight > 0.0 {
            let facing = (-n.dot(&view)).max(0.0);
            let k = cond.headlight * facing / (1.0 + dist * dist / 9.0);
            for l in light.iter_mut() {
                *l += k;
            }
        }
        let mut c = [0, 1, 2].map(|k| albedo[k] * light[k]);
        // Glossy surfaces (water, mud) mirror the sky.
        let look = hit.class.appearance();
        if look.roughness < 0.5 {
            let cos = (-n.dot(&view)).clamp(0.0, 1.0);
            let fresnel = 0.04 + 0.96 * (1.0 - cos).powi(5);
            let r = view - n * 2.0 * n.dot(&view);
            let sky = cond.sky(&r);
            let mirror = (1.0 - look.roughness) * (0.35 + 0.65 * fresnel);
            c = [0, 1, 2].map(|k| c[k] + (sky[k] - c[k]) * mirror);
        }
        // Fog and haze.
        let f = 1.0 - (-cond.fog_density * dist).exp();
        let fog = self.fog_colour();
        [0, 1, 2].map(|k| c[k] + (fog[k] - c[k]) * f)
    }
}
