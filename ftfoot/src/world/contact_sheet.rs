//! A contact sheet of a few frames for people to look at: per row one frame (day, dusk, dark),
//! columns RGB, depth, and traversability of two platforms painted over the image
//! (green = can go, red = cannot, sky unchanged).

use super::generate::{GenerateConfig, PreparedWorld};
use crate::formats::image::write_rgb_png;
use crate::world::driving::platform::PlatformKind;
use crate::world::sensors::conditions::Lighting;
use crate::world::sensors::render::FrameRender;
use crate::world::WorldError;
use std::path::Path;

/// Render the sheet for `seed` into `path` (PNG); panels are half the camera resolution.
pub fn contact_sheet(seed: u64, path: &Path) -> Result<(), WorldError> {
    let mut cfg = GenerateConfig {
        seed,
        frames: 260,
        ..GenerateConfig::default()
    };
    let prepared = PreparedWorld::new(seed, &cfg.world)?;
    let drive = prepared.drive(PlatformKind::Warthog, &cfg.rig, cfg.frames, seed)?;
    let platforms = [PlatformKind::Warthog, PlatformKind::Small];
    let (pw, ph) = (cfg.rig.camera.width / 2, cfg.rig.camera.height / 2);
    let columns = 2 + platforms.len() as u32;
    let rows = [
        (40, Lighting::Day),
        (140, Lighting::Dusk),
        (240, Lighting::Dark),
    ];
    let (sw, sh) = (pw * columns, ph * rows.len() as u32);
    let mut sheet = vec![0u8; (3 * sw * sh) as usize];
    for (r, &(frame, lighting)) in rows.iter().enumerate() {
        cfg.lighting = lighting;
        let (render, _) = prepared.sense(&cfg, &drive, frame);
        let mut panels = vec![render.rgb.clone(), depth_colours(&render)];
        for p in platforms {
            panels.push(overlay(&render, &render.traversability(prepared.trav(p))));
        }
        for (c, panel) in panels.iter().enumerate() {
            let small = half(panel, render.width, render.height);
            blit(&mut sheet, sw, &small, pw, ph, c as u32 * pw, r as u32 * ph);
        }
    }
    Ok(write_rgb_png(path, &sheet, sw, sh)?)
}

/// Inverse depth in a warm-to-cold ramp; black where there is no depth.
fn depth_colours(render: &FrameRender) -> Vec<u8> {
    render
        .depth
        .iter()
        .flat_map(|&d| {
            if d <= 0.0 {
                return [0, 0, 0];
            }
            let s = (2.0 / d).sqrt().clamp(0.0, 1.0);
            let r = (255.0 * (1.5 * s - 0.2).clamp(0.0, 1.0)) as u8;
            let g = (255.0 * (1.0 - (2.0 * s - 1.0).abs()).clamp(0.0, 1.0)) as u8;
            let b = (255.0 * (1.0 - 1.5 * s).clamp(0.0, 1.0)) as u8;
            [r, g, b]
        })
        .collect()
}

fn overlay(render: &FrameRender, trav: &[u8]) -> Vec<u8> {
    render
        .rgb
        .chunks(3)
        .zip(trav)
        .flat_map(|(px, &t)| {
            let tint = match t {
                255 => [40.0, 220.0, 60.0],
                0 => [230.0, 40.0, 40.0],
                _ => return [px[0], px[1], px[2]],
            };
            [0, 1, 2].map(|k| (0.45 * px[k] as f32 + 0.55 * tint[k]) as u8)
        })
        .collect()
}

/// 2×2 box downsample of an RGB image.
fn half(rgb: &[u8], w: u32, h: u32) -> Vec<u8> {
    let (w, h) = (w as usize, h as usize);
    let (hw, hh) = (w / 2, h / 2);
    let mut out = vec![0u8; 3 * hw * hh];
    for y in 0..hh {
        for x in 0..hw {
            for k in 0..3 {
                let at = |dx: usize, dy: usize| rgb[3 * ((2 * y + dy) * w + 2 * x + dx) + k] as u32;
                out[3 * (y * hw + x) + k] =
                    ((at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1) + 2) / 4) as u8;
            }
        }
    }
    out
}

fn blit(dst: &mut [u8], dw: u32, src: &[u8], sw: u32, sh: u32, x0: u32, y0: u32) {
    for y in 0..sh as usize {
        let d = 3 * ((y0 as usize + y) * dw as usize + x0 as usize);
        let s = 3 * y * sw as usize;
        dst[d..d + 3 * sw as usize].copy_from_slice(&src[s..s + 3 * sw as usize]);
    }
}
