//! `.npy` round trips, NumPy's exact byte layout, conversions, and every malformed-file case
//! (each must be an `Error::File`, never a panic).

use autograd::{Error, Tensor};
use proptest::prelude::*;

/// The header `np.save` writes for a (2, 3) float64 array: 118 header bytes (0x76), so the
/// data starts at byte 128.
fn numpy_header(descr: &str, shape: &str) -> Vec<u8> {
    let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    let mut h = b"\x93NUMPY\x01\x00".to_vec();
    let len = (10 + dict.len() + 1).div_ceil(64) * 64 - 10;
    h.extend_from_slice(&(len as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h.resize(10 + len - 1, b' ');
    h.push(b'\n');
    h
}

fn with_data(mut header: Vec<u8>, data: &[u8]) -> Vec<u8> {
    header.extend_from_slice(data);
    header
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn file_error(bytes: &[u8]) -> String {
    match Tensor::<f32>::from_npy_bytes(bytes) {
        Err(Error::File { message, .. }) => message,
        Err(other) => panic!("expected Error::File, got {other:?}"),
        Ok(t) => panic!("expected an error, got {t:?}"),
    }
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("autograd-npy-{}-{name}", std::process::id()))
}

#[test]
fn writes_exactly_what_numpy_writes() {
    let values = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
    let t = Tensor::<f64>::from_vec(values.to_vec(), &[2, 3]).unwrap();
    let header = numpy_header("<f8", "(2, 3)");
    assert_eq!(&header[8..10], &[0x76, 0x00]);
    assert_eq!(t.to_npy_bytes(), with_data(header, &f64_bytes(&values)));
    let v = Tensor::<f32>::from_vec(vec![1.5], &[1]).unwrap();
    let want = with_data(numpy_header("<f4", "(1,)"), &1.5f32.to_le_bytes());
    assert_eq!(v.to_npy_bytes(), want);
    let s = Tensor::<f32>::scalar(-2.0);
    let want = with_data(numpy_header("<f4", "()"), &(-2.0f32).to_le_bytes());
    assert_eq!(s.to_npy_bytes(), want);
}

#[test]
fn files_round_trip_through_the_filesystem() {
    let t = Tensor::<f32>::normal(&[3, 1, 4], 0.0, 1.0, 9);
    let path = temp_path("round.npy");
    t.write_npy(&path).unwrap();
    let back = Tensor::<f32>::read_npy(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(back.shape(), &[3, 1, 4]);
    assert_eq!(back.data(), t.data());
}

#[test]
fn a_missing_file_or_directory_is_a_file_error_naming_the_path() {
    let path = temp_path("does-not-exist.npy");
    match Tensor::<f64>::read_npy(&path) {
        Err(Error::File { path: p, .. }) => assert_eq!(p, path),
        other => panic!("expected a file error, got {other:?}"),
    }
    let dir = temp_path("no-such-dir").join("x.npy");
    assert!(matches!(
        Tensor::<f64>::scalar(1.0).write_npy(&dir),
        Err(Error::File { .. })
    ));
}

#[test]
fn reads_other_element_types_by_converting() {
    // float64 into an f32 tensor and back.
    let bytes = with_data(numpy_header("<f8", "(2,)"), &f64_bytes(&[0.25, -3.0]));
    assert_eq!(
        Tensor::<f32>::from_npy_bytes(&bytes).unwrap().data(),
        &[0.25, -3.0]
    );
    // Big-endian float32.
    let be: Vec<u8> = [1.5f32, -2.0]
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    let bytes = with_data(numpy_header(">f4", "(2,)"), &be);
    assert_eq!(
        Tensor::<f64>::from_npy_bytes(&bytes).unwrap().data(),
        &[1.5, -2.0]
    );
    // Labels stored as uint8 and int64, booleans as b1.
    let bytes = with_data(numpy_header("|u1", "(3,)"), &[0, 1, 255]);
    assert_eq!(
        Tensor::<f32>::from_npy_bytes(&bytes).unwrap().data(),
        &[0.0, 1.0, 255.0]
    );
    let i: Vec<u8> = [-7i64, 40].iter().flat_map(|v| v.to_le_bytes()).collect();
    let bytes = with_data(numpy_header("<i8", "(2, 1)"), &i);
    let t = Tensor::<f64>::from_npy_bytes(&bytes).unwrap();
    assert_eq!((t.shape(), t.data()), (&[2usize, 1][..], &[-7.0, 40.0][..]));
    let bytes = with_data(numpy_header("|b1", "(2,)"), &[1, 0]);
    assert_eq!(
        Tensor::<f64>::from_npy_bytes(&bytes).unwrap().data(),
        &[1.0, 0.0]
    );
}

#[test]
fn accepts_versions_2_and_3_and_reordered_keys() {
    let dict = b"{\"shape\": (2,), 'fortran_order':False,'descr':'<f4'}";
    for version in [2u8, 3] {
        let mut b = b"\x93NUMPY".to_vec();
        b.extend_from_slice(&[version, 0]);
        b.extend_from_slice(&(dict.len() as u32 + 1).to_le_bytes());
        b.extend_from_slice(dict);
        b.push(b'\n');
        b.extend(1.0f32.to_le_bytes().iter().chain(&2.0f32.to_le_bytes()));
        assert_eq!(
            Tensor::<f32>::from_npy_bytes(&b).unwrap().data(),
            &[1.0, 2.0]
        );
    }
}

#[test]
fn empty_arrays_round_trip() {
    let t = Tensor::<f64>::zeros(&[0, 3]);
    let back = Tensor::<f64>::from_npy_bytes(&t.to_npy_bytes()).unwrap();
    assert_eq!(back.shape(), &[0, 3]);
}

#[test]
fn bad_magic_and_versions_are_refused() {
    assert!(file_error(b"").contains("magic"));
    assert!(file_error(b"\x93NUMPZ\x01\x00").contains("magic"));
    assert!(file_error(b"PK\x03\x04 a zip, e.g. an .npz").contains("magic"));
    assert!(file_error(b"\x93NUMPY").contains("version"));
    assert!(file_error(b"\x93NUMPY\x04\x00\x10\x00").contains("version 4.0"));
    assert!(file_error(b"\x93NUMPY\x01\x00\x10").contains("header length"));
}

#[test]
fn truncated_and_oversized_files_are_refused() {
    let full = with_data(numpy_header("<f8", "(2, 3)"), &f64_bytes(&[1.0; 6]));
    for cut in [20, 127, 128, 130, full.len() - 1] {
        let message = file_error(&full[..cut]);
        assert!(message.contains("truncated"), "cut at {cut}: {message}");
    }
    let mut long = full.clone();
    long.push(0);
    assert!(file_error(&long).contains("trailing"));
}

#[test]
fn unsupported_headers_are_refused_with_a_reason() {
    let cases = [
        (
            "{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }",
            "Fortran",
        ),
        (
            "{'descr': '<c8', 'fortran_order': False, 'shape': (2,), }",
            "unsupported dtype '<c8'",
        ),
        (
            "{'descr': '<U3', 'fortran_order': False, 'shape': (2,), }",
            "unsupported dtype",
        ),
        (
            "{'descr': '|O', 'fortran_order': False, 'shape': (2,), }",
            "unsupported dtype",
        ),
        (
            "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2,), }",
            "string",
        ),
        ("{'fortran_order': False, 'shape': (2,), }", "no 'descr'"),
        ("{'descr': '<f4', 'shape': (2,), }", "no 'fortran_order'"),
        ("{'descr': '<f4', 'fortran_order': False, }", "no 'shape'"),
        (
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2, -1), }",
            "shape entry",
        ),
        (
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'x': 1}",
            "key 'x'",
        ),
        (
            "{'descr': '<f4', 'fortran_order': Maybe, 'shape': (2,), }",
            "True or False",
        ),
        (
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2,) ",
            "expected '}'",
        ),
        ("{'descr': '<f4", "unterminated"),
        ("'descr'", "expected '{'"),
        (
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), } extra",
            "after the header",
        ),
    ];
    for (dict, reason) in cases {
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        b.extend_from_slice(dict.as_bytes());
        b.extend_from_slice(&[0; 8]);
        let message = file_error(&b);
        assert!(message.contains(reason), "{dict}: got '{message}'");
    }
    // Invalid UTF-8 in the header.
    let b = b"\x93NUMPY\x01\x00\x02\x00\xff\xfe";
    assert!(file_error(b).contains("UTF-8"));
    // A shape whose byte count overflows.
    let huge = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}",
        usize::MAX / 2,
        4
    );
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(huge.len() as u16).to_le_bytes());
    b.extend_from_slice(huge.as_bytes());
    assert!(file_error(&b).contains("too large"));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn every_shape_round_trips_in_both_types(shape in prop::collection::vec(0usize..5, 0..5), seed in 0u64..1000) {
        let t = Tensor::<f64>::normal(&shape, 0.0, 1e3, seed);
        let back = Tensor::<f64>::from_npy_bytes(&t.to_npy_bytes()).unwrap();
        prop_assert_eq!(back.shape(), &shape[..]);
        prop_assert_eq!(back.data(), t.data());
        let t32 = t.to_f32();
        let back32 = Tensor::<f32>::from_npy_bytes(&t32.to_npy_bytes()).unwrap();
        prop_assert_eq!(back32.data(), t32.data());
        prop_assert_eq!(t32.to_npy_bytes().len() % 64, (4 * t32.numel()) % 64);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200), keep in 0usize..140) {
        // Garbage after a valid prefix of a real file exercises every parser branch.
        let real = Tensor::<f32>::ones(&[2, 2]).to_npy_bytes();
        let mut b = real[..keep.min(real.len())].to_vec();
        b.extend_from_slice(&bytes);
        let _ = Tensor::<f32>::from_npy_bytes(&b);
        let _ = Tensor::<f64>::from_npy_bytes(&bytes);
    }
}
