//! The PLY reader on the shipped sample objects and on malformed files.

use std::path::Path;

use partdex::ply::{parse_ply, read_ply, PlyError};

const OBJECTS: &[(&str, &[&str])] = &[
    ("bottle", &["body", "neck", "cap", "body surface"]),
    ("mug", &["body", "handle", "rim", "base"]),
    ("knife", &["blade", "handle", "edge", "tip"]),
    ("trigger_sprayer", &["body", "neck", "head", "trigger", "nozzle"]),
    ("pen", &["barrel", "cap", "clip", "grip", "nib"]),
    ("scissors", &["blade", "handle", "finger loop", "pivot"]),
];

fn objects_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("weights").join("objects")
}

#[test]
fn shipped_objects_read_in_both_encodings() {
    for (cat, labels) in OBJECTS {
        for suffix in ["", "-v1", "-v2"] {
            let path = objects_dir().join(format!("{cat}{suffix}.ply"));
            let pc = read_ply(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(pc.category.as_deref(), Some(*cat));
            assert_eq!(pc.part_labels, *labels);
            assert!(pc.points.len() >= 4096);
            let mask = pc.part_mask.as_ref().unwrap();
            assert_eq!(mask.len(), pc.points.len());
            assert!(
                mask.iter().all(|m| (*m as u32) < (1 << labels.len())),
                "{cat}: mask bits beyond the labels"
            );
            for n in 0..labels.len() {
                assert!(mask.iter().any(|m| (m >> n) & 1 == 1), "{cat}{suffix}: part {n} is empty");
            }
            // real sizes: every object fits in a 40 cm box and is at least 1 cm thick somewhere
            let ext: Vec<f32> = (0..3)
                .map(|a| {
                    let (lo, hi) = pc
                        .points
                        .iter()
                        .fold((f32::MAX, f32::MIN), |(l, h), p| (l.min(p[a]), h.max(p[a])));
                    hi - lo
                })
                .collect();
            assert!(
                ext.iter().all(|e| *e < 0.4) && ext.iter().any(|e| *e > 0.05),
                "{cat}: extent {ext:?}"
            );
        }
    }
}

fn header(format: &str, extra: &str, vertex_props: &str, n: usize) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment category mug\ncomment part 0 body\ncomment part 1 side surface\n{extra}element vertex {n}\n{vertex_props}end_header\n"
    )
}

const XYZM: &str =
    "property float x\nproperty float y\nproperty float z\nproperty ushort part_mask\n";

#[test]
fn ascii_and_binary_give_the_same_cloud_and_extra_elements_are_skipped() {
    let ascii = header("ascii", "", XYZM, 2) + "0.5 -1 2 1\n3 4.25 5 3\nelement_data_ignored\n";
    // the trailing junk is past the declared elements: allowed (ignored)
    let a = parse_ply(ascii.as_bytes()).unwrap();
    assert_eq!(a.points, vec![[0.5, -1.0, 2.0], [3.0, 4.25, 5.0]]);
    assert_eq!(a.part_mask, Some(vec![1, 3]));
    assert_eq!(a.part_labels, vec!["body", "side surface"]);

    let faces = "element face 1\nproperty list uchar int vertex_indices\n";
    let mut bin = (header("binary_little_endian", "", XYZM, 2).replace("end_header\n", "")
        + faces
        + "end_header\n")
        .into_bytes();
    for (p, m) in a.points.iter().zip([1u16, 3]) {
        for v in p {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        bin.extend_from_slice(&m.to_le_bytes());
    }
    bin.push(3);
    for i in [0i32, 1, 0] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let b = parse_ply(&bin).unwrap();
    assert_eq!(a, b);

    let crlf = ascii.replace('\n', "\r\n");
    assert_eq!(parse_ply(crlf.as_bytes()).unwrap().points, a.points);
    let doubles =
        header("ascii", "", "property double x\nproperty double y\nproperty double z\n", 1)
            + "1 2 3\n";
    let d = parse_ply(doubles.as_bytes()).unwrap();
    assert_eq!(d.points, vec![[1.0, 2.0, 3.0]]);
    assert_eq!(d.part_mask, None);
}

fn header_err(bytes: &[u8]) -> String {
    match parse_ply(bytes) {
        Err(e @ PlyError::Header { .. }) => e.to_string(),
        other => panic!("expected a header error, got {other:?}"),
    }
}

fn body_err(bytes: &[u8]) -> String {
    match parse_ply(bytes) {
        Err(e @ PlyError::Body { .. }) => e.to_string(),
        other => panic!("expected a body error, got {other:?}"),
    }
}

#[test]
fn malformed_headers_are_refused_with_the_line() {
    assert!(header_err(b"").contains("end_header"));
    assert!(header_err(b"hello\nend_header\n").contains("magic"));
    assert!(header_err(b"ply\nformat ascii 1.0\nelement vertex 1\n").contains("end_header"));
    let be = header("binary_big_endian", "", XYZM, 1);
    assert!(header_err(be.as_bytes()).contains("unsupported format"));
    let no_z = header("ascii", "", "property float x\nproperty float y\n", 1) + "1 2\n";
    assert!(header_err(no_z.as_bytes()).contains("x, y or z"));
    let huge = header("ascii", "", XYZM, 999_999_999);
    assert!(header_err(huge.as_bytes()).contains("exceeds"));
    let float_mask = header(
        "ascii",
        "",
        "property float x\nproperty float y\nproperty float z\nproperty float part_mask\n",
        1,
    );
    assert!(header_err(float_mask.as_bytes()).contains("part_mask must be an integer"));
    let gap = "ply\nformat ascii 1.0\ncomment part 1 body\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    assert!(header_err(gap.as_bytes()).contains("0..P-1"));
    let orphan = "ply\nformat ascii 1.0\nproperty float x\nend_header\n";
    assert!(header_err(orphan.as_bytes()).contains("line 3"));
    let kw = "ply\nformat ascii 1.0\nbogus\nend_header\n";
    assert!(header_err(kw.as_bytes()).contains("unknown header keyword"));
    let ty = header("ascii", "", "property float128 x\n", 0);
    assert!(header_err(ty.as_bytes()).contains("unknown property type"));
    let mut bad_utf8 = b"ply\nformat ascii 1.0\ncomment ".to_vec();
    bad_utf8.extend_from_slice(&[0xff, 0xfe, b'\n']);
    bad_utf8.extend_from_slice(b"end_header\n");
    assert!(header_err(&bad_utf8).contains("UTF-8"));
}

#[test]
fn malformed_bodies_are_refused_with_the_record() {
    let h = header("ascii", "", XYZM, 2);
    assert!(body_err((h.clone() + "1 2 3 1\n").as_bytes()).contains("record 1"));
    assert!(body_err((h.clone() + "1 2 3\n4 5 6 1\n").as_bytes()).contains("record 0"));
    assert!(body_err((h.clone() + "1 2 3 1 9\n4 5 6 1\n").as_bytes()).contains("too many values"));
    assert!(body_err((h.clone() + "1 two 3 1\n4 5 6 1\n").as_bytes()).contains("not a number"));
    assert!(body_err((h.clone() + "1 2 3 1.5\n4 5 6 1\n").as_bytes()).contains("not an integer"));
    let wide = header(
        "ascii",
        "",
        "property float x\nproperty float y\nproperty float z\nproperty uint part_mask\n",
        1,
    );
    assert!(body_err((wide + "1 2 3 70000\n").as_bytes()).contains("16 bits"));
    let mut bin = header("binary_little_endian", "", XYZM, 2).into_bytes();
    bin.extend_from_slice(&[0u8; 14 + 7]);
    assert!(body_err(&bin).contains("record 1"));
    let shipped = std::fs::read(objects_dir().join("mug-v1.ply")).unwrap();
    let e = body_err(&shipped[..shipped.len() - 3]);
    assert!(e.contains("ends inside"), "{e}");
}

#[test]
fn missing_file_is_an_io_error() {
    assert!(matches!(read_ply(Path::new("/nonexistent/object.ply")), Err(PlyError::Io { .. })));
}
