//! The PLY reader on the shipped sample objects and on malformed files.

mod common;

use std::path::Path;

use partdex::ply::{parse_ply, read_ply, read_ply_from, PlyError};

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
    let ascii = header("ascii", "", XYZM, 2) + "0.5 -1 2 1\n3 4.25 5 3\n\n";
    // trailing whitespace after the declared records is allowed (trailing data is not: below)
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

// --- regressions of the adversarial review (issue 12, item 5)

#[test]
fn two_vertex_elements_are_refused_naming_the_element() {
    // used to panic (index out of bounds): the second vertex element has fewer properties
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement vertex 1\nproperty float x\nend_header\n1 2 3\n4\n";
    match parse_ply(text.as_bytes()) {
        Err(PlyError::DuplicateElement { name, line }) => {
            assert_eq!((name.as_str(), line), ("vertex", 7))
        }
        other => panic!("expected DuplicateElement, got {other:?}"),
    }
    let faces = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n";
    assert!(
        matches!(parse_ply(faces.as_bytes()), Err(PlyError::DuplicateElement { name, .. }) if name == "face")
    );
}

#[test]
fn duplicate_property_is_refused_naming_it() {
    let props = "property float x\nproperty float y\nproperty float z\nproperty float x\n";
    let text = header("ascii", "", props, 1) + "1 2 3 4\n";
    match parse_ply(text.as_bytes()) {
        Err(e @ PlyError::DuplicateProperty { .. }) => {
            let PlyError::DuplicateProperty { element, property, .. } = &e else { unreachable!() };
            assert_eq!((element.as_str(), property.as_str()), ("vertex", "x"));
            assert!(e.to_string().contains("`x`") && e.to_string().contains("`vertex`"), "{e}");
        }
        other => panic!("expected DuplicateProperty, got {other:?}"),
    }
    let lists = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int idx\nproperty uchar idx\nend_header\n";
    assert!(matches!(
        parse_ply(lists.as_bytes()),
        Err(PlyError::DuplicateProperty { property, .. }) if property == "idx"
    ));
}

#[test]
fn header_count_smaller_than_the_data_is_refused_in_both_formats() {
    // used to succeed with the first two points only
    let ascii = header("ascii", "", XYZM, 2) + "0 0 0 1\n1 1 1 1\n2 2 2 1\n";
    assert!(matches!(parse_ply(ascii.as_bytes()), Err(PlyError::TrailingData { records: 2, .. })));
    let mut bin = header("binary_little_endian", "", XYZM, 2).into_bytes();
    for i in 0..3u16 {
        for v in [i as f32; 3] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        bin.extend_from_slice(&1u16.to_le_bytes());
    }
    let e = parse_ply(&bin).unwrap_err();
    assert!(matches!(e, PlyError::TrailingData { records: 2, .. }), "{e}");
    assert!(e.to_string().contains("disagree"), "{e}");
    // even one stray byte in binary, or text after whitespace in ASCII
    let mut one = parse_bytes_with_count(2);
    one.push(b'\n');
    assert!(matches!(parse_ply(&one), Err(PlyError::TrailingData { .. })));
    let junk = header("ascii", "", XYZM, 1) + "0 0 0 1\n\n  element_data\n";
    assert!(matches!(parse_ply(junk.as_bytes()), Err(PlyError::TrailingData { .. })));
    // a shipped object with its last record cut off the count
    let shipped = std::fs::read(objects_dir().join("mug.ply")).unwrap();
    let cut =
        String::from_utf8(shipped).unwrap().replace("element vertex 6000", "element vertex 5999");
    assert!(matches!(parse_ply(cut.as_bytes()), Err(PlyError::TrailingData { .. })));
}

/// A valid binary cloud of `n` points (x = y = z = index, mask 1).
fn parse_bytes_with_count(n: u16) -> Vec<u8> {
    let mut bin = header("binary_little_endian", "", XYZM, n as usize).into_bytes();
    for i in 0..n {
        for v in [i as f32; 3] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        bin.extend_from_slice(&1u16.to_le_bytes());
    }
    assert_eq!(parse_ply(&bin).unwrap().points.len(), n as usize);
    bin
}

#[test]
fn non_finite_and_out_of_range_values_are_refused() {
    let h = header("ascii", "", XYZM, 1);
    for bad in ["nan 0 0 1\n", "0 inf 0 1\n", "0 0 1e300 1\n"] {
        let e = body_err((h.clone() + bad).as_bytes());
        assert!(e.contains("not a finite f32"), "{bad}: {e}");
    }
    let mut bin = header("binary_little_endian", "", XYZM, 1).into_bytes();
    for v in [0.0f32, f32::NAN, 0.0] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    bin.extend_from_slice(&1u16.to_le_bytes());
    assert!(body_err(&bin).contains("y = NaN"));
    let uchar = header(
        "ascii",
        "",
        "property float x\nproperty float y\nproperty float z\nproperty uchar part_mask\n",
        1,
    );
    assert!(body_err((uchar + "0 0 0 300\n").as_bytes()).contains("outside"));
    let list = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int idx\nend_header\n4000000000\n";
    assert!(body_err(list.as_bytes()).contains("length"));
}

/// An endless reader (like `/dev/zero` or a pipe that never closes): `prefix`, then `fill`
/// repeated forever. Counts the bytes handed out.
struct Endless {
    prefix: Vec<u8>,
    fill: Vec<u8>,
    served: usize,
}

impl std::io::Read for Endless {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        for b in out.iter_mut() {
            *b = if self.served < self.prefix.len() {
                self.prefix[self.served]
            } else {
                self.fill[(self.served - self.prefix.len()) % self.fill.len()]
            };
            self.served += 1;
        }
        Ok(out.len())
    }
}

fn endless(prefix: &[u8], fill: &[u8]) -> (Result<partdex::ply::PointCloud, PlyError>, usize) {
    let mut src = Endless { prefix: prefix.to_vec(), fill: fill.to_vec(), served: 0 };
    let res = read_ply_from(std::io::BufReader::with_capacity(8192, &mut src));
    (res, src.served)
}

#[test]
fn endless_streams_are_refused_after_a_bounded_read() {
    use partdex::ply::{MAX_HEADER_BYTES, MAX_LINE_BYTES, MAX_TRAILING_WHITESPACE};
    const SLACK: usize = 8192; // one buffer of read-ahead
                               // /dev/zero: no newline ever
    let (res, served) = endless(b"", b"\0");
    assert!(matches!(res, Err(PlyError::Header { .. })), "{res:?}");
    assert!(served <= MAX_HEADER_BYTES + SLACK, "read {served} bytes");
    // a header that never ends (endless comment lines)
    let (res, served) = endless(b"ply\nformat ascii 1.0\n", b"comment x\n");
    assert!(matches!(&res, Err(PlyError::Header { reason, .. }) if reason.contains("end_header")));
    assert!(served <= MAX_HEADER_BYTES + SLACK, "read {served} bytes");
    // valid header, endless ASCII records beyond the declared count
    let h = header("ascii", "", XYZM, 3);
    let (res, served) = endless(h.as_bytes(), b"0.1 0.2 0.3 1\n");
    assert!(matches!(res, Err(PlyError::TrailingData { records: 3, .. })), "{res:?}");
    assert!(served <= h.len() + 3 * 14 + SLACK, "read {served} bytes");
    // endless whitespace after the records
    let (res, served) = endless((h.clone() + "0 0 0 1\n0 0 0 1\n0 0 0 1\n").as_bytes(), b" ");
    assert!(matches!(res, Err(PlyError::TrailingData { .. })), "{res:?}");
    assert!(served <= h.len() + 24 + MAX_TRAILING_WHITESPACE + 2 * SLACK, "read {served} bytes");
    // one endless ASCII record line
    let (res, served) = endless(h.as_bytes(), b"1");
    assert!(matches!(&res, Err(PlyError::Body { reason, .. }) if reason.contains("longer")));
    assert!(served <= h.len() + MAX_LINE_BYTES + SLACK, "read {served} bytes");
    // binary: endless zeros after the header
    let hb = header("binary_little_endian", "", XYZM, 5);
    let (res, served) = endless(hb.as_bytes(), b"\0");
    assert!(matches!(res, Err(PlyError::TrailingData { records: 5, .. })), "{res:?}");
    assert!(served <= hb.len() + 5 * 14 + SLACK, "read {served} bytes");
    // the largest declared count does not allocate for it up front: a 1 Mi-vertex header
    // followed by nothing is an early-EOF error
    let big = header("binary_little_endian", "", XYZM, partdex::ply::MAX_VERTICES);
    assert!(body_err(big.as_bytes()).contains("record 0"));
}

#[cfg(unix)]
#[test]
fn dev_zero_is_refused() {
    let p = Path::new("/dev/zero");
    if p.exists() {
        assert!(matches!(read_ply(p), Err(PlyError::Header { .. })));
    }
}

// --- property tests: no input panics; every accepted cloud is consistent with its header

mod props {
    use super::*;
    use proptest::prelude::*;

    /// The `element vertex N` count of an accepted file's header (first match before
    /// `end_header`; an accepted header has exactly one).
    fn declared_vertices(bytes: &[u8]) -> Option<usize> {
        let end = bytes.windows(10).position(|w| w == b"end_header")?;
        let text = String::from_utf8_lossy(&bytes[..end]);
        text.lines().find_map(|l| {
            let t: Vec<&str> = l.split_whitespace().collect();
            match t.as_slice() {
                ["element", "vertex", n] => n.parse().ok(),
                _ => None,
            }
        })
    }

    fn write_binary(pc: &partdex::ply::PointCloud) -> Vec<u8> {
        let mut s = String::from("ply\nformat binary_little_endian 1.0\n");
        if let Some(c) = &pc.category {
            s += &format!("comment category {c}\n");
        }
        for (i, l) in pc.part_labels.iter().enumerate() {
            s += &format!("comment part {i} {l}\n");
        }
        s += &format!(
            "element vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
            pc.points.len()
        );
        if pc.part_mask.is_some() {
            s += "property ushort part_mask\n";
        }
        s += "end_header\n";
        let mut b = s.into_bytes();
        for (i, p) in pc.points.iter().enumerate() {
            for v in p {
                b.extend_from_slice(&v.to_le_bytes());
            }
            if let Some(m) = &pc.part_mask {
                b.extend_from_slice(&m[i].to_le_bytes());
            }
        }
        b
    }

    /// What every accepted result must satisfy.
    fn check_accepted(bytes: &[u8], pc: &partdex::ply::PointCloud) -> Result<(), TestCaseError> {
        prop_assert_eq!(Some(pc.points.len()), declared_vertices(bytes));
        prop_assert!(pc.points.len() <= partdex::ply::MAX_VERTICES);
        prop_assert!(pc.points.iter().flatten().all(|v| v.is_finite()));
        if let Some(m) = &pc.part_mask {
            prop_assert_eq!(m.len(), pc.points.len());
        }
        // the cloud survives a round trip through the binary encoding unchanged (labels are
        // whitespace-normalised by the reader, so they re-encode exactly)
        let again = parse_ply(&write_binary(pc));
        prop_assert!(again.as_ref().is_ok_and(|a| a == pc), "round trip: {:?}", again);
        Ok(())
    }

    use crate::common::mutate::{apply, Mutation};

    /// Apply `muts` (focused on the header) to `b`; whatever the reader accepts must satisfy
    /// [`check_accepted`].
    fn mutate_and_check(mut b: Vec<u8>, muts: &[Mutation]) -> Result<(), TestCaseError> {
        let focus = header_len(&b);
        for m in muts {
            apply(&mut b, m, focus);
        }
        if let Ok(pc) = parse_ply(&b) {
            check_accepted(&b, &pc)?;
        }
        Ok(())
    }

    /// Bytes that matter to a PLY header and its ASCII data.
    const PLY_BYTES: &[u8] = b" \n\r\t0123456789-+.eE";

    fn mutation() -> impl Strategy<Value = Mutation> {
        crate::common::mutate::mutation(PLY_BYTES)
    }

    fn header_len(bytes: &[u8]) -> usize {
        bytes.windows(11).position(|w| w == b"end_header\n").map_or(bytes.len(), |p| p + 11)
    }

    /// Small generated clouds: random points, optional mask, optional face element with lists,
    /// either encoding; parsing must return exactly what was written.
    fn generated() -> impl Strategy<Value = (Vec<u8>, Vec<[f32; 3]>, Option<Vec<u16>>)> {
        (
            prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 0..24),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
            prop::collection::vec(prop::collection::vec(0i32..24, 0..5), 0..4),
        )
            .prop_map(|(points, binary, with_mask, double, faces)| {
                let mask: Option<Vec<u16>> =
                    with_mask.then(|| (0..points.len()).map(|i| (i % 7) as u16).collect());
                let ty = if double { "double" } else { "float" };
                let mut s = format!(
                    "ply\nformat {} 1.0\ncomment category mug\ncomment part 0 body\ncomment part 1 side surface\nelement vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\n",
                    if binary { "binary_little_endian" } else { "ascii" },
                    points.len()
                );
                if with_mask {
                    s += "property ushort part_mask\n";
                }
                s += &format!("element face {}\nproperty list uchar int vertex_indices\nend_header\n", faces.len());
                let mut b = s.into_bytes();
                for (i, p) in points.iter().enumerate() {
                    if binary {
                        for v in p {
                            if double {
                                b.extend_from_slice(&(*v as f64).to_le_bytes());
                            } else {
                                b.extend_from_slice(&v.to_le_bytes());
                            }
                        }
                        if let Some(m) = &mask {
                            b.extend_from_slice(&m[i].to_le_bytes());
                        }
                    } else {
                        // {:?} of an f32 round-trips exactly
                        let mut line = format!("{:?} {:?} {:?}", p[0], p[1], p[2]);
                        if let Some(m) = &mask {
                            line += &format!(" {}", m[i]);
                        }
                        b.extend_from_slice(line.as_bytes());
                        b.push(b'\n');
                    }
                }
                for f in &faces {
                    if binary {
                        b.push(f.len() as u8);
                        for i in f {
                            b.extend_from_slice(&i.to_le_bytes());
                        }
                    } else {
                        let items: Vec<String> = f.iter().map(i32::to_string).collect();
                        b.extend_from_slice(format!("{} {}\n", f.len(), items.join(" ")).as_bytes());
                    }
                }
                (b, points, mask)
            })
    }

    fn shipped() -> &'static [Vec<u8>] {
        static FILES: std::sync::OnceLock<Vec<Vec<u8>>> = std::sync::OnceLock::new();
        FILES.get_or_init(|| {
            let mut v: Vec<_> = std::fs::read_dir(objects_dir())
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "ply"))
                .collect();
            v.sort();
            v.iter().map(|p| std::fs::read(p).unwrap()).collect()
        })
    }

    /// A shipped file cut to its first `keep` records (count edited to match), so that mutation
    /// cases stay fast and still reach the body and the trailing-data check.
    fn shipped_cut(index: usize, keep: usize) -> Vec<u8> {
        let full = &shipped()[index % shipped().len()];
        let h = header_len(full);
        let head = String::from_utf8_lossy(&full[..h])
            .replace("element vertex 6000", &format!("element vertex {keep}"));
        let mut out = head.into_bytes();
        if full.starts_with(b"ply\nformat ascii") {
            let body = &full[h..];
            let end = body
                .iter()
                .enumerate()
                .filter(|(_, b)| **b == b'\n')
                .nth(keep.saturating_sub(1))
                .map_or(0, |(i, _)| if keep == 0 { 0 } else { i + 1 });
            out.extend_from_slice(&body[..end]);
        } else {
            out.extend_from_slice(&full[h..h + 14 * keep]);
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512), ply_prefix in any::<bool>()) {
            let mut b = if ply_prefix { b"ply\nformat ascii 1.0\nelement vertex 1\n".to_vec() } else { Vec::new() };
            b.extend_from_slice(&bytes);
            if let Ok(pc) = parse_ply(&b) {
                check_accepted(&b, &pc)?;
            }
        }

        #[test]
        fn generated_clouds_read_back_exactly((bytes, points, mask) in generated()) {
            let pc = parse_ply(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(&pc.points, &points);
            prop_assert_eq!(&pc.part_mask, &mask);
            prop_assert_eq!(pc.part_labels, vec!["body".to_string(), "side surface".to_string()]);
        }

        #[test]
        fn mutated_generated_clouds_never_panic(
            (bytes, _, _) in generated(),
            muts in prop::collection::vec(mutation(), 1..4),
        ) {
            mutate_and_check(bytes, &muts)?;
        }

        #[test]
        fn mutated_shipped_objects_never_panic(
            index in 0usize..18,
            keep in 0usize..40,
            muts in prop::collection::vec(mutation(), 1..4),
        ) {
            let b = shipped_cut(index, keep);
            prop_assume!(parse_ply(&b).is_ok_and(|p| p.points.len() == keep));
            mutate_and_check(b, &muts)?;
        }
    }

    proptest! {
        // whole shipped files (6000 records each): fewer cases, every case parses a full body
        #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn mutated_whole_shipped_files_never_panic(
            index in 0usize..18,
            muts in prop::collection::vec(mutation(), 1..3),
        ) {
            mutate_and_check(shipped()[index % shipped().len()].clone(), &muts)?;
        }
    }
}

#[test]
fn many_empty_elements_are_refused_by_the_total_record_bound() {
    // elements without properties cost no bytes per record: without a bound on the total, a
    // few kilobytes of header would declare ~10^10 records to loop over
    let mut head = String::from("ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n");
    for i in 0..8 {
        head.push_str(&format!("element e{i} 4000000\n"));
    }
    head.push_str("end_header\n");
    let mut bytes = head.into_bytes();
    bytes.extend_from_slice(&[0u8; 12]);
    let err = partdex::ply::parse_ply(&bytes).expect_err("must be refused");
    assert!(err.to_string().contains("records in all"), "{err}");
}
