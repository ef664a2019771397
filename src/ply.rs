//! PLY point clouds with part masks (SPEC §7.3): ASCII and binary little-endian.
//!
//! The reader takes the `vertex` element's `x`, `y`, `z` (float or double, metres) and an optional
//! integer `part_mask` (bit n = part n), plus two kinds of `comment` lines written by
//! `tools/make_objects.py`: `comment category NAME` and `comment part N LABEL` (the label may contain
//! spaces). Other elements (faces, …) are skipped, list properties included. Every malformed input
//! is a [`PlyError`] naming the line, element or property; nothing panics.

use std::path::{Path, PathBuf};

/// Largest vertex count accepted (a sanity bound against corrupt headers).
pub const MAX_VERTICES: usize = 10_000_000;
const MAX_HEADER_BYTES: usize = 1 << 20;

/// A point cloud read from a PLY file.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    /// Points in metres.
    pub points: Vec<[f32; 3]>,
    /// Per-point part mask (bit n = part n); `None` if the file has no `part_mask` property.
    pub part_mask: Option<Vec<u16>>,
    /// Category from `comment category NAME`.
    pub category: Option<String>,
    /// Part labels in part-index order, from `comment part N LABEL`.
    pub part_labels: Vec<String>,
}

/// Why a PLY file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PlyError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A header problem on a given (1-based) line.
    #[error("PLY header line {line}: {reason}")]
    Header {
        /// Line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The body ended early or has a bad value.
    #[error("PLY element `{element}` record {index}: {reason}")]
    Body {
        /// Element name.
        element: String,
        /// 0-based record index.
        index: usize,
        /// What is wrong.
        reason: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn is_int(self) -> bool {
        !matches!(self, Self::F32 | Self::F64)
    }

    fn read_le(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

#[derive(Debug, Clone)]
enum Property {
    Scalar(String, Scalar),
    List(Scalar, Scalar),
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(PartialEq)]
enum Format {
    Ascii,
    BinaryLe,
}

/// Read a PLY file from disk.
pub fn read_ply(path: &Path) -> Result<PointCloud, PlyError> {
    let bytes =
        std::fs::read(path).map_err(|source| PlyError::Io { path: path.to_path_buf(), source })?;
    parse_ply(&bytes)
}

/// Parse PLY bytes.
pub fn parse_ply(bytes: &[u8]) -> Result<PointCloud, PlyError> {
    let herr = |line: usize, reason: &str| PlyError::Header { line, reason: reason.to_string() };
    // --- header: lines up to and including `end_header`
    let mut pos = 0usize;
    let mut lines = Vec::new();
    loop {
        if pos >= bytes.len() || pos > MAX_HEADER_BYTES {
            return Err(herr(lines.len() + 1, "no end_header (truncated or not a PLY file)"));
        }
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map(|i| pos + i);
        let Some(end) = end else {
            return Err(herr(lines.len() + 1, "no end_header (truncated or not a PLY file)"));
        };
        let raw = &bytes[pos..end];
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let text =
            std::str::from_utf8(raw).map_err(|_| herr(lines.len() + 1, "header is not UTF-8"))?;
        lines.push(text.to_string());
        pos = end + 1;
        if text.trim() == "end_header" {
            break;
        }
    }
    if lines.first().map(|l| l.trim()) != Some("ply") {
        return Err(herr(1, "missing the `ply` magic line"));
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut category = None;
    let mut labels: Vec<(usize, String)> = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(1) {
        let ln = i + 1;
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("format") => {
                format = Some(match (tok.next(), tok.next()) {
                    (Some("ascii"), Some("1.0")) => Format::Ascii,
                    (Some("binary_little_endian"), Some("1.0")) => Format::BinaryLe,
                    (Some(f), _) => return Err(herr(ln, &format!("unsupported format `{f}`"))),
                    _ => return Err(herr(ln, "malformed format line")),
                })
            }
            Some("comment") => {
                let rest: Vec<&str> = tok.collect();
                match rest.as_slice() {
                    ["category", name] => category = Some(name.to_string()),
                    ["part", n, label @ ..] if !label.is_empty() => {
                        let n: usize =
                            n.parse().map_err(|_| herr(ln, "part comment needs an index"))?;
                        labels.push((n, label.join(" ")));
                    }
                    _ => {}
                }
            }
            Some("obj_info") | Some("end_header") => {}
            Some("element") => {
                let (Some(name), Some(count), None) = (tok.next(), tok.next(), tok.next()) else {
                    return Err(herr(ln, "malformed element line"));
                };
                let count: usize =
                    count.parse().map_err(|_| herr(ln, "element count is not a number"))?;
                if count > MAX_VERTICES {
                    return Err(herr(ln, &format!("element count {count} exceeds {MAX_VERTICES}")));
                }
                elements.push(Element { name: name.to_string(), count, props: Vec::new() });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(herr(ln, "property before any element"));
                };
                let t: Vec<&str> = tok.collect();
                let prop = match t.as_slice() {
                    ["list", c, v, _name] => match (Scalar::parse(c), Scalar::parse(v)) {
                        (Some(c), Some(v)) if c.is_int() => Property::List(c, v),
                        _ => return Err(herr(ln, "bad list property types")),
                    },
                    [ty, name] => match Scalar::parse(ty) {
                        Some(s) => Property::Scalar(name.to_string(), s),
                        None => return Err(herr(ln, &format!("unknown property type `{ty}`"))),
                    },
                    _ => return Err(herr(ln, "malformed property line")),
                };
                el.props.push(prop);
            }
            Some(other) => return Err(herr(ln, &format!("unknown header keyword `{other}`"))),
            None => {}
        }
    }
    let format = format.ok_or_else(|| herr(2, "no format line"))?;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| herr(lines.len(), "no vertex element"))?;
    let find = |name: &str| {
        elements[vi].props.iter().position(|p| matches!(p, Property::Scalar(n, _) if n == name))
    };
    let (Some(px), Some(py), Some(pz)) = (find("x"), find("y"), find("z")) else {
        return Err(herr(lines.len(), "vertex element lacks x, y or z"));
    };
    let pm = find("part_mask");
    if let Some(i) = pm {
        if let Property::Scalar(_, s) = &elements[vi].props[i] {
            if !s.is_int() {
                return Err(herr(lines.len(), "part_mask must be an integer property"));
            }
        }
    }
    if elements[vi].props.iter().any(|p| matches!(p, Property::List(..))) {
        return Err(herr(lines.len(), "list properties on vertices are not supported"));
    }
    labels.sort_by_key(|(n, _)| *n);
    for (k, (n, _)) in labels.iter().enumerate() {
        if *n != k {
            return Err(herr(
                lines.len(),
                &format!("part comments must number parts 0..P-1 without gaps (found {n})"),
            ));
        }
    }
    let part_labels: Vec<String> = labels.into_iter().map(|(_, l)| l).collect();

    // --- body
    let nv = elements[vi].count;
    let mut points = Vec::with_capacity(nv);
    let mut mask = pm.map(|_| Vec::with_capacity(nv));
    let mut row = Vec::new();
    let body = &bytes[pos..];
    let mut cursor = Cursor { bytes: body, pos: 0, format_ascii: format == Format::Ascii };
    for el in &elements {
        for index in 0..el.count {
            let berr = |reason: String| PlyError::Body { element: el.name.clone(), index, reason };
            row.clear();
            for p in &el.props {
                match p {
                    Property::Scalar(_, s) => row.push(cursor.value(*s).map_err(berr)?),
                    Property::List(c, v) => {
                        let n = cursor.value(*c).map_err(berr)?;
                        if !(0.0..=1e6).contains(&n) {
                            return Err(berr(format!("bad list length {n}")));
                        }
                        for _ in 0..n as usize {
                            cursor.value(*v).map_err(berr)?;
                        }
                        row.push(n);
                    }
                }
            }
            if format == Format::Ascii {
                cursor.end_line().map_err(berr)?;
            }
            if el.name == "vertex" {
                points.push([row[px] as f32, row[py] as f32, row[pz] as f32]);
                if let (Some(i), Some(m)) = (pm, mask.as_mut()) {
                    let v = row[i];
                    if !(0.0..=65535.0).contains(&v) || v.fract() != 0.0 {
                        return Err(berr(format!("part_mask {v} does not fit in 16 bits")));
                    }
                    m.push(v as u16);
                }
            }
        }
    }
    Ok(PointCloud { points, part_mask: mask, category, part_labels })
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    format_ascii: bool,
}

impl Cursor<'_> {
    fn value(&mut self, s: Scalar) -> Result<f64, String> {
        if !self.format_ascii {
            let n = s.size();
            let Some(b) = self.bytes.get(self.pos..self.pos + n) else {
                return Err("file ends inside this record".into());
            };
            self.pos += n;
            return Ok(s.read_le(b));
        }
        // skip spaces/tabs (not newlines: a record is one line)
        while self.pos < self.bytes.len() && matches!(self.bytes[self.pos], b' ' | b'\t') {
            self.pos += 1;
        }
        let start = self.pos;
        while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return Err("too few values on this line (or file ends)".into());
        }
        let tok = std::str::from_utf8(&self.bytes[start..self.pos])
            .map_err(|_| "value is not text".to_string())?;
        let v: f64 = tok.parse().map_err(|_| format!("`{tok}` is not a number"))?;
        if s.is_int() && v.fract() != 0.0 {
            return Err(format!("`{tok}` is not an integer"));
        }
        Ok(v)
    }

    fn end_line(&mut self) -> Result<(), String> {
        while self.pos < self.bytes.len() && matches!(self.bytes[self.pos], b' ' | b'\t' | b'\r') {
            self.pos += 1;
        }
        match self.bytes.get(self.pos) {
            Some(b'\n') => {
                self.pos += 1;
                Ok(())
            }
            None => Ok(()),
            Some(_) => Err("too many values on this line".into()),
        }
    }
}
