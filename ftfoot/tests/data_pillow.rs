//! `data::resize` against outputs that Pillow itself produced (see
//! `fixtures/data/make_pillow_fixtures.py`): every pixel must match exactly.

use std::path::{Path, PathBuf};

use ftfoot::data::{Filter, ImageU8};
use ftfoot::formats::image::{read_gray, read_rgb};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/data")
}

fn read(name: &str) -> ImageU8 {
    let path = fixtures().join(name);
    if name.contains("label") {
        read_gray(&path).unwrap()
    } else {
        read_rgb(&path).unwrap()
    }
}

#[test]
fn resize_matches_pillow_bit_for_bit() {
    let manifest = std::fs::read_to_string(fixtures().join("pillow_manifest.txt")).unwrap();
    let mut cases = 0;
    for line in manifest
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [source, filter, width, height, output] = fields[..] else {
            panic!("bad manifest line `{line}`");
        };
        let filter = match filter {
            "bilinear" => Filter::Bilinear,
            "bicubic" => Filter::Bicubic,
            other => panic!("unknown filter {other}"),
        };
        let (width, height): (usize, usize) = (width.parse().unwrap(), height.parse().unwrap());
        let ours = read(source).resize(width, height, filter);
        let pillow = read(output);
        assert_eq!((pillow.width, pillow.height), (width, height), "{output}");
        let differing = ours
            .data
            .iter()
            .zip(&pillow.data)
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(
            differing,
            0,
            "{output}: {differing} of {} values differ",
            ours.data.len()
        );
        cases += 1;
    }
    assert_eq!(cases, 28, "every fixture was compared");
}
