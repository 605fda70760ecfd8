//! `ftfoot costmap` (one method's global map of a split, compared with the world's truth)
//! and what the planning commands share: platform names, frame ranges, methods by name.
//! `plan` and `benchmark-planning` are in `plan.rs` and `benchmark.rs`.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use indicatif::ProgressBar;

use super::writable_folder;
use crate::data::DataConfig;
use crate::error::{Error, Result};
use crate::planning::accumulate::AccumulateConfig;
use crate::planning::costmap::{agreement, agreement_near, build_maps, NEAR_ROUTE_M};
use crate::planning::figure::{cost_map_figure, MapLayer};
use crate::planning::map_files::write_map;
use crate::planning::views::{Method, WorldFrames};
use crate::planning::world_truth::WorldTruth;
use crate::world::PlatformKind;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// A trained checkpoint (`--checkpoint`).
    Model,
    /// LiDAR normals within the platform's slope limit.
    Geometry,
    /// The footprint mask alone.
    Footprint,
    /// The world's per-pixel ground truth.
    Truth,
}

#[derive(Args)]
pub struct CostmapArgs {
    /// A procedural world root in the ORFD layout (`ftfoot generate --layout orfd`).
    #[arg(long)]
    pub data: PathBuf,
    #[arg(long, default_value = "testing")]
    pub split: String,
    #[arg(long, value_enum, default_value = "truth")]
    pub method: MethodArg,
    /// The checkpoint of `--method model`.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Whose ground truth (and slope limit) the map is compared with.
    #[arg(long, default_value = "warthog")]
    pub platform: String,
    /// Frames `FIRST..END` of the split (default: all).
    #[arg(long)]
    pub frames: Option<String>,
    /// Grid cell, metres.
    #[arg(long, default_value_t = 0.1)]
    pub cell_m: f64,
    /// Where cost.png, meta.json, costmap.png and agreement.json go.
    #[arg(long)]
    pub out: PathBuf,
}

/// The platform named on the command line.
pub fn platform_named(name: &str) -> Result<PlatformKind> {
    PlatformKind::from_name(name)
        .ok_or_else(|| Error::Config(format!("unknown platform {name:?}: warthog, atv or small")))
}

/// A frame range `A..B` within `len` frames.
pub fn frame_range(spec: Option<&str>, len: usize) -> Result<std::ops::Range<usize>> {
    let Some(spec) = spec else { return Ok(0..len) };
    let bad = || {
        Error::Config(format!(
            "--frames {spec:?}: expected FIRST..END within 0..{len}"
        ))
    };
    let (a, b) = spec.split_once("..").ok_or_else(bad)?;
    let (a, b): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a >= b || b > len {
        return Err(bad());
    }
    Ok(a..b)
}

/// The method `arg` stands for (loading the checkpoint for a model) and the data config its
/// frames must be served with.
pub fn method_for(
    arg: MethodArg,
    checkpoint: Option<&Path>,
    platform: PlatformKind,
) -> Result<(Method, Option<DataConfig>)> {
    Ok(match arg {
        MethodArg::Model => {
            let path = checkpoint
                .ok_or_else(|| Error::Config("--method model needs --checkpoint".into()))?;
            let (method, data) = Method::from_checkpoint(path, None)?;
            (method, Some(data))
        }
        MethodArg::Geometry => (Method::geometry(platform), None),
        MethodArg::Footprint => (Method::Footprint, None),
        MethodArg::Truth => (Method::truth(platform), None),
    })
}

pub fn run_costmap(a: &CostmapArgs) -> Result<()> {
    writable_folder(&a.out)?;
    let platform = platform_named(&a.platform)?;
    let (method, trained) = method_for(a.method, a.checkpoint.as_deref(), platform)?;
    let world = WorldFrames::open(&a.data, &a.split, trained.as_ref())?;
    let frames = frame_range(a.frames.as_deref(), world.len())?;
    let truth = WorldTruth::read(&world.extras, platform.name())?;
    let cfg = AccumulateConfig {
        cell_m: a.cell_m,
        ..AccumulateConfig::default()
    };
    let bar = ProgressBar::new(frames.len() as u64);
    let built = build_maps(
        &world,
        std::slice::from_ref(&method),
        frames.clone(),
        &cfg,
        &bar,
    )?
    .remove(0);
    bar.finish_and_clear();
    write_map(&a.out, &built.map)?;
    let agree = agreement(&built.map, &truth.cost);
    let route: Vec<[f64; 2]> = truth.route[frames.clone()]
        .iter()
        .map(|p| [p.x, p.y])
        .collect();
    let near = agreement_near(&built.map, &truth.cost, &route, NEAR_ROUTE_M);
    cost_map_figure(
        &a.out.join("costmap.png"),
        &format!(
            "{} cost map, {} frames {}..{}",
            method.name(),
            a.split,
            frames.start,
            frames.end
        ),
        &built.map,
        &[MapLayer::route("driven route", &route)],
    )?;
    let report = serde_json::json!({
        "method": method.name(), "split": a.split, "frames": [frames.start, frames.end],
        "platform": a.platform, "seen_fraction": built.map.seen_fraction(),
        "agreement_with_truth": agree.fraction(), "cells": agree,
        "missed_blocked": agree.missed_blocked(),
        "near_route_m": NEAR_ROUTE_M, "near_route": near,
        "near_route_agreement": near.fraction(), "near_route_missed_blocked": near.missed_blocked(),
        "seconds_per_frame": built.total_seconds_per_frame,
        "method_seconds_per_frame": built.method_seconds_per_frame,
    });
    let path = a.out.join("agreement.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .map_err(Error::io("write", &path))?;
    println!(
        "{}: {} frames, {:.1}% of {} cells seen; passable/blocked agrees with the {} truth on {:.1}% of them \
         ({} falsely passable, {} falsely blocked; {:.0}% of the blocked cells called passable, \
         {:.0}% within {NEAR_ROUTE_M} m of the drive); {:.0} ms per frame; wrote {}",
        method.name(),
        built.frames,
        100.0 * built.map.seen_fraction(),
        built.map.frame.len(),
        a.platform,
        100.0 * agree.fraction(),
        agree.false_passable,
        agree.false_blocked,
        100.0 * agree.missed_blocked(),
        100.0 * near.missed_blocked(),
        1e3 * built.total_seconds_per_frame,
        a.out.display()
    );
    Ok(())
}
