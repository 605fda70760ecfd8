//! Planning end to end on a small procedural world: the ground truth pushed through the map
//! accumulation agrees with the world's own cost map; `costmap`, `plan` and
//! `benchmark-planning` run from the command line, write their tables and figures, and the
//! same seed gives the same table.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use indicatif::ProgressBar;

use ftfoot::planning::accumulate::AccumulateConfig;
use ftfoot::planning::costmap::{agreement, agreement_near, build_maps};
use ftfoot::planning::views::{Method, WorldFrames};
use ftfoot::planning::world_truth::WorldTruth;
use ftfoot::world::{generate, GenerateConfig, Layout};

/// A small ORFD world's testing split (every third pose a frame), generated once per test.
fn world(name: &str, frames: usize) -> PathBuf {
    let base = std::env::temp_dir().join(format!("ftfoot-planning-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let mut cfg = GenerateConfig::small(Layout::Orfd, frames, 11, 80.0);
    cfg.split = "testing".into();
    cfg.frame_every = 3;
    generate(&cfg, &base.join("world"), &|_| {}).unwrap();
    base
}

fn ftfoot(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_ftfoot"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ftfoot {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_truth_through_the_accumulation_agrees_with_the_world_cost_map() {
    let base = world("agree", 30);
    let root = base.join("world");
    let frames = WorldFrames::open(&root, "testing", None).unwrap();
    let truth = WorldTruth::read(&frames.extras, "warthog").unwrap();
    let method = Method::Truth {
        platform: "warthog".into(),
    };
    let maps = build_maps(
        &frames,
        std::slice::from_ref(&method),
        0..frames.len(),
        &AccumulateConfig::default(),
        &ProgressBar::hidden(),
    )
    .unwrap();
    let a = agreement(&maps[0].map, &truth.cost);
    assert!(a.seen_cells > 20_000, "only {} cells seen", a.seen_cells);
    assert!(a.fraction() >= 0.95, "agreement {:.4}: {a:?}", a.fraction());
    // A map that calls everything passable does not agree as well: the world has obstacles.
    let mut all_free = maps[0].map.clone();
    for c in all_free.cost.iter_mut().filter(|c| !c.is_nan()) {
        *c = 0.0;
    }
    let free = agreement(&all_free, &truth.cost);
    assert!(free.fraction() < a.fraction() - 0.02);
    // It calls every blocked cell passable; the truth's own map almost none.
    assert!(
        free.blocked_cells > 0 && free.missed_blocked() == 1.0,
        "{free:?}"
    );
    assert!(a.missed_blocked() < 0.05, "{a:?}");
    // Near the drive is a part of what was seen, counted the same way.
    let route: Vec<[f64; 2]> = truth.route.iter().map(|p| [p.x, p.y]).collect();
    let near = agreement_near(&all_free, &truth.cost, &route, 3.0);
    assert!(
        near.seen_cells > 0 && near.seen_cells < free.seen_cells,
        "{near:?}"
    );
    assert!(near.false_passable == near.blocked_cells && near.blocked_cells <= free.blocked_cells);
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn costmap_plan_and_benchmark_run_from_the_command_line_and_repeat_exactly() {
    let base = world("cli", 60);
    let root = base.join("world");
    let map_dir = base.join("map");
    ftfoot(&[
        "costmap",
        "--data",
        s(&root),
        "--method",
        "truth",
        "--out",
        s(&map_dir),
    ]);
    for f in ["cost.png", "meta.json", "costmap.png", "agreement.json"] {
        assert!(map_dir.join(f).exists(), "costmap wrote no {f}");
    }
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(map_dir.join("agreement.json")).unwrap()).unwrap();
    assert!(
        report["agreement_with_truth"].as_f64().unwrap() >= 0.95,
        "{report}"
    );

    // One plan along the driven route, on the map just built, from a pose whose ground the
    // frames before it have seen (unseen ground is planned as blocked).
    let truth = WorldTruth::read(&root.join("world/testing"), "warthog").unwrap();
    let (a, b) = (
        truth.route[truth.route.len() / 3],
        truth.route[truth.route.len() - 1],
    );
    let plan_dir = base.join("plan");
    ftfoot(&[
        "plan",
        "--map",
        s(&map_dir),
        "--start",
        &format!("{},{}", a.x, a.y),
        "--goal",
        &format!("{},{}", b.x, b.y),
        "--planner",
        "astar",
        "--out",
        s(&plan_dir),
    ]);
    let path = std::fs::read_to_string(plan_dir.join("path.csv")).unwrap();
    assert!(path.lines().count() > 5 && plan_dir.join("plan.png").exists());

    let bench = |out: &Path| {
        ftfoot(&[
            "benchmark-planning",
            "--data",
            s(&root),
            "--quick",
            "--out",
            s(out),
        ])
    };
    let (first, second) = (base.join("bench-a"), base.join("bench-b"));
    bench(&first);
    bench(&second);
    let table = std::fs::read_to_string(first.join("table.csv")).unwrap();
    let again = std::fs::read_to_string(second.join("table.csv")).unwrap();
    // Runtimes differ between runs; everything else must not.
    let timed: Vec<usize> = (table.lines().next().unwrap().split(','))
        .enumerate()
        .filter(|(_, h)| h.ends_with("seconds") || h.ends_with("ms_per_frame"))
        .map(|(k, _)| k)
        .collect();
    assert_eq!(timed.len(), 3, "{table}");
    let strip = |t: &str| -> Vec<String> {
        t.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(k, _)| !timed.contains(k))
                    .map(|(_, v)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(strip(&table), strip(&again));
    let rows: Vec<&str> = table.lines().skip(1).collect();
    assert_eq!(
        rows.len(),
        3 * 3,
        "three routes x geometry, footprint, truth:\n{table}"
    );
    for k in 1..=3 {
        assert!(first.join(format!("route_{k}.png")).exists());
    }
    // The truth's map plans every path and drives it to the goal.
    for row in rows.iter().filter(|r| r.starts_with("ground truth")) {
        let sr: f64 = row.split(',').nth(4).unwrap().parse().unwrap();
        assert!(sr >= 0.8, "ground truth row {row}");
    }
    std::fs::remove_dir_all(&base).ok();
}
