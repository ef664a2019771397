//! PLY point clouds with part masks (docs/FORMATS.md, "PLY objects"): ASCII and binary little-endian.
//!
//! The reader takes the `vertex` element's `x`, `y`, `z` (float or double, metres) and an optional
//! integer `part_mask` (bit n = part n), plus two kinds of `comment` lines written by
//! `tools/make_objects.py`: `comment category NAME` and `comment part N LABEL` (the label may contain
//! spaces). Other elements (faces, …) are skipped, list properties included. Every malformed input
//! is a [`PlyError`] naming the line, element or property; nothing panics.
//!
//! The input is streamed ([`read_ply_from`] takes any [`BufRead`]) and never read beyond what the
//! header implies: the header is at most [`MAX_HEADER_BYTES`], element counts are bounded
//! ([`MAX_VERTICES`], `MAX_RECORDS`, `MAX_LIST_LEN`), an ASCII record line is at most
//! [`MAX_LINE_BYTES`], and after the declared records only up to [`MAX_TRAILING_WHITESPACE`]
//! bytes of whitespace (ASCII) or nothing (binary) may follow. Header/data disagreements (data
//! shorter or longer than declared), duplicate elements and duplicate properties are refused.
//! The bounds are listed in docs/FORMATS.md ("PLY objects").

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Largest `vertex` count accepted (a sanity bound against corrupt headers; the CLI's largest
/// `--max-points` is the same, docs/FORMATS.md).
pub const MAX_VERTICES: usize = crate::limits::MAX_POINTS_CAP;
/// Largest record count of any other element (faces, …), skipped but still read; also the
/// largest number of records of all elements together.
pub(crate) const MAX_RECORDS: usize = 1 << 22;
/// Largest length of one list property value (e.g. the vertices of one face).
pub(crate) const MAX_LIST_LEN: usize = 256;
/// Largest header, `ply` line to `end_header` line inclusive, in bytes.
pub const MAX_HEADER_BYTES: usize = 1 << 16;
/// Largest ASCII record line in bytes (newline included).
pub const MAX_LINE_BYTES: usize = 1 << 16;
/// Whitespace bytes an ASCII file may carry after its last declared record.
pub const MAX_TRAILING_WHITESPACE: usize = 4096;

/// A point cloud read from a PLY file.
///
/// Guarantees of a successful read: `points.len()` is the header's vertex count (at most
/// [`MAX_VERTICES`]), every coordinate is a finite f32, `part_mask` (if present) has one entry per
/// point, and `part_labels` are the `comment part N` labels for N = 0..P−1 without gaps.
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
    /// The file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The stream given to [`read_ply_from`] failed (no path known).
    #[error("PLY stream cannot be read: {source}")]
    Stream {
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
    /// Two `element` lines with the same name.
    #[error("PLY header line {line}: element `{name}` is declared twice")]
    DuplicateElement {
        /// Line of the second declaration.
        line: usize,
        /// Element name.
        name: String,
    },
    /// Two properties with the same name in one element.
    #[error("PLY header line {line}: element `{element}` declares property `{property}` twice")]
    DuplicateProperty {
        /// Line of the second declaration.
        line: usize,
        /// Element name.
        element: String,
        /// Property name.
        property: String,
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
    /// Data continues after the records the header declares (the header's counts are smaller
    /// than the data).
    #[error(
        "PLY data continues after the {records} records the header declares ({reason}): the \
         header's element counts disagree with the data"
    )]
    TrailingData {
        /// Records declared by the header, all elements together.
        records: usize,
        /// What follows.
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

    /// Inclusive value range of an integer type (floats: unbounded).
    fn int_range(self) -> (f64, f64) {
        match self {
            Self::I8 => (i8::MIN as f64, i8::MAX as f64),
            Self::U8 => (0.0, u8::MAX as f64),
            Self::I16 => (i16::MIN as f64, i16::MAX as f64),
            Self::U16 => (0.0, u16::MAX as f64),
            Self::I32 => (i32::MIN as f64, i32::MAX as f64),
            Self::U32 => (0.0, u32::MAX as f64),
            Self::F32 | Self::F64 => (f64::NEG_INFINITY, f64::INFINITY),
        }
    }

    /// Decode `b` (exactly [`Scalar::size`] bytes, little-endian).
    fn read_le(self, b: &[u8; 8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F64 => f64::from_le_bytes(*b),
        }
    }
}

#[derive(Debug, Clone)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar(n, _) | Property::List(n, _, _) => n,
        }
    }
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(PartialEq, Clone, Copy)]
enum Format {
    Ascii,
    BinaryLe,
}

/// Read a PLY file from disk, streaming it (the bounds of [`read_ply_from`] apply; a file
/// longer than its header implies is refused without being read to its end).
pub fn read_ply(path: &Path) -> Result<PointCloud, PlyError> {
    let file = std::fs::File::open(path)
        .map_err(|source| PlyError::Io { path: path.to_path_buf(), source })?;
    read_ply_from(BufReader::with_capacity(1 << 16, file)).map_err(|e| match e {
        PlyError::Stream { source } => PlyError::Io { path: path.to_path_buf(), source },
        e => e,
    })
}

/// Parse PLY bytes held in memory.
pub fn parse_ply(bytes: &[u8]) -> Result<PointCloud, PlyError> {
    read_ply_from(bytes)
}

fn herr(line: usize, reason: impl Into<String>) -> PlyError {
    PlyError::Header { line, reason: reason.into() }
}

fn stream(source: std::io::Error) -> PlyError {
    PlyError::Stream { source }
}

/// Parse a PLY stream. Reads at most [`MAX_HEADER_BYTES`] of header, then the records the header
/// declares, then checks that nothing but at most [`MAX_TRAILING_WHITESPACE`] bytes of whitespace
/// (ASCII; nothing at all in binary) follows — reading at most one byte past that allowance. The
/// memory used grows with the data actually read, never with the counts the header declares.
pub fn read_ply_from<R: BufRead>(mut r: R) -> Result<PointCloud, PlyError> {
    let header = read_header(&mut r)?;
    let last = header.last_line;
    let format = header.format.ok_or_else(|| herr(2, "no format line"))?;
    let layout = VertexLayout::of(&header.elements, last)?;
    let part_labels = part_labels(header.labels, last)?;
    let mut body = Body { r: &mut r, ascii: format == Format::Ascii, line: Vec::new(), at: 0 };
    let (points, mask) = body.records(&header.elements, &layout)?;
    let records: usize = header.elements.iter().map(|e| e.count).sum();
    body.finish(records)?;
    Ok(PointCloud { points, part_mask: mask, category: header.category, part_labels })
}

/// What the header declares, collected line by line.
#[derive(Default)]
struct Header {
    /// The `format` line's format.
    format: Option<Format>,
    /// Elements in declaration order with their properties.
    elements: Vec<Element>,
    /// `comment category NAME`.
    category: Option<String>,
    /// `comment part N LABEL` lines as (N, LABEL), in file order.
    labels: Vec<(usize, String)>,
    /// Line number of `end_header`.
    last_line: usize,
}

/// Read the header: lines up to and including `end_header` (at most [`MAX_HEADER_BYTES`]),
/// parsed as they arrive.
fn read_header<R: BufRead>(r: &mut R) -> Result<Header, PlyError> {
    let mut h = Header::default();
    let mut header_bytes = 0usize;
    let mut buf = Vec::new();
    let mut ln = 0usize;
    loop {
        ln += 1;
        buf.clear();
        let left = MAX_HEADER_BYTES - header_bytes;
        let n = (&mut *r).take(left as u64).read_until(b'\n', &mut buf).map_err(stream)?;
        header_bytes += n;
        if buf.last() != Some(&b'\n') {
            let why = if header_bytes >= MAX_HEADER_BYTES {
                format!("no end_header within the first {MAX_HEADER_BYTES} bytes")
            } else {
                "no end_header (truncated or not a PLY file)".to_string()
            };
            return Err(herr(ln, why));
        }
        let raw = &buf[..buf.len() - 1];
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let line = std::str::from_utf8(raw).map_err(|_| herr(ln, "header is not UTF-8"))?;
        if ln == 1 {
            if line.trim() != "ply" {
                return Err(herr(1, "missing the `ply` magic line"));
            }
            continue;
        }
        if h.line(ln, line)? {
            h.last_line = ln;
            return Ok(h);
        }
    }
}

impl Header {
    /// Take header line `ln` (after the magic line); true at `end_header`.
    fn line(&mut self, ln: usize, line: &str) -> Result<bool, PlyError> {
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("end_header") => return Ok(true),
            Some("format") => self.format_line(ln, tok)?,
            Some("comment") => self.comment(ln, tok.collect())?,
            Some("obj_info") => {}
            Some("element") => self.element(ln, tok)?,
            Some("property") => self.property(ln, tok.collect())?,
            Some(other) => return Err(herr(ln, format!("unknown header keyword `{other}`"))),
            None => {}
        }
        Ok(false)
    }

    fn format_line<'a>(
        &mut self,
        ln: usize,
        mut tok: impl Iterator<Item = &'a str>,
    ) -> Result<(), PlyError> {
        if self.format.is_some() {
            return Err(herr(ln, "second format line"));
        }
        self.format = Some(match (tok.next(), tok.next(), tok.next()) {
            (Some("ascii"), Some("1.0"), None) => Format::Ascii,
            (Some("binary_little_endian"), Some("1.0"), None) => Format::BinaryLe,
            (Some(f), _, _) => return Err(herr(ln, format!("unsupported format `{f}`"))),
            _ => return Err(herr(ln, "malformed format line")),
        });
        Ok(())
    }

    /// `comment category NAME` and `comment part N LABEL`; other comments are ignored.
    fn comment(&mut self, ln: usize, rest: Vec<&str>) -> Result<(), PlyError> {
        match rest.as_slice() {
            ["category", name] => {
                if self.category.is_some() {
                    return Err(herr(ln, "second `comment category` line"));
                }
                self.category = Some(name.to_string());
            }
            ["part", n, label @ ..] if !label.is_empty() => {
                let n: usize = n.parse().map_err(|_| herr(ln, "part comment needs an index"))?;
                if self.labels.iter().any(|(k, _)| *k == n) {
                    return Err(herr(ln, format!("part {n} is named twice")));
                }
                self.labels.push((n, label.join(" ")));
            }
            _ => {}
        }
        Ok(())
    }

    /// `element NAME COUNT`, its count bounded alone and with the elements before it.
    fn element<'a>(
        &mut self,
        ln: usize,
        mut tok: impl Iterator<Item = &'a str>,
    ) -> Result<(), PlyError> {
        let (Some(name), Some(count), None) = (tok.next(), tok.next(), tok.next()) else {
            return Err(herr(ln, "malformed element line"));
        };
        if self.elements.iter().any(|e| e.name == name) {
            return Err(PlyError::DuplicateElement { line: ln, name: name.to_string() });
        }
        let count: usize = count.parse().map_err(|_| herr(ln, "element count is not a number"))?;
        let max = if name == "vertex" { MAX_VERTICES } else { MAX_RECORDS };
        if count > max {
            return Err(herr(
                ln,
                format!("element `{name}` count {count} exceeds the maximum {max}"),
            ));
        }
        // all records together are bounded too: records of elements without properties
        // cost no bytes, so only this keeps the time of a small file bounded
        let total: usize = self.elements.iter().map(|e| e.count).sum::<usize>() + count;
        if total > MAX_RECORDS {
            return Err(herr(
                ln,
                format!("the elements declare {total} records in all, more than {MAX_RECORDS}"),
            ));
        }
        self.elements.push(Element { name: name.to_string(), count, props: Vec::new() });
        Ok(())
    }

    /// `property TYPE NAME` or `property list COUNT_TYPE VALUE_TYPE NAME` of the last element.
    fn property(&mut self, ln: usize, t: Vec<&str>) -> Result<(), PlyError> {
        let Some(el) = self.elements.last_mut() else {
            return Err(herr(ln, "property before any element"));
        };
        let prop = match t.as_slice() {
            ["list", c, v, name] => match (Scalar::parse(c), Scalar::parse(v)) {
                (Some(c), Some(v)) if c.is_int() => Property::List(name.to_string(), c, v),
                _ => return Err(herr(ln, "bad list property types")),
            },
            [ty, name] => match Scalar::parse(ty) {
                Some(s) => Property::Scalar(name.to_string(), s),
                None => return Err(herr(ln, format!("unknown property type `{ty}`"))),
            },
            _ => return Err(herr(ln, "malformed property line")),
        };
        if el.props.iter().any(|p| p.name() == prop.name()) {
            return Err(PlyError::DuplicateProperty {
                line: ln,
                element: el.name.clone(),
                property: prop.name().to_string(),
            });
        }
        el.props.push(prop);
        Ok(())
    }
}

/// Where the vertex element and its `x`, `y`, `z` and `part_mask` properties are.
struct VertexLayout {
    /// Index of the `vertex` element.
    element: usize,
    /// Property indices of x, y, z.
    xyz: [usize; 3],
    /// Property index of `part_mask`, if any.
    mask: Option<usize>,
}

impl VertexLayout {
    /// Find the layout in `elements`; errors are reported on line `last` (`end_header`).
    fn of(elements: &[Element], last: usize) -> Result<Self, PlyError> {
        let vi = elements
            .iter()
            .position(|e| e.name == "vertex")
            .ok_or_else(|| herr(last, "no vertex element"))?;
        let vprops = &elements[vi].props;
        let find = |name: &str| {
            vprops.iter().position(|p| matches!(p, Property::Scalar(n, _) if n == name))
        };
        let (Some(px), Some(py), Some(pz)) = (find("x"), find("y"), find("z")) else {
            return Err(herr(last, "vertex element lacks x, y or z"));
        };
        let pm = find("part_mask");
        if let Some(Property::Scalar(_, s)) = pm.and_then(|i| vprops.get(i)) {
            if !s.is_int() {
                return Err(herr(last, "part_mask must be an integer property"));
            }
        }
        if vprops.iter().any(|p| matches!(p, Property::List(..))) {
            return Err(herr(last, "list properties on vertices are not supported"));
        }
        Ok(Self { element: vi, xyz: [px, py, pz], mask: pm })
    }

    /// The point and part mask of one vertex record's values `row`.
    fn vertex(
        &self,
        row: &[f64],
        berr: impl Fn(String) -> PlyError,
    ) -> Result<([f32; 3], Option<u16>), PlyError> {
        let mut p = [0f32; 3];
        for (c, (&k, axis)) in self.xyz.iter().zip(["x", "y", "z"]).enumerate() {
            let v = row.get(k).copied().unwrap_or(f64::NAN) as f32;
            if !v.is_finite() {
                return Err(berr(format!("{axis} = {v} is not a finite f32")));
            }
            p[c] = v;
        }
        let Some(i) = self.mask else { return Ok((p, None)) };
        let v = row.get(i).copied().unwrap_or(f64::NAN);
        if !(0.0..=65535.0).contains(&v) || v.fract() != 0.0 {
            return Err(berr(format!("part_mask {v} does not fit in 16 bits")));
        }
        Ok((p, Some(v as u16)))
    }
}

/// The `comment part N` labels in part order; they must number parts 0..P−1 without gaps.
fn part_labels(mut labels: Vec<(usize, String)>, last: usize) -> Result<Vec<String>, PlyError> {
    labels.sort_by_key(|(n, _)| *n);
    for (k, (n, _)) in labels.iter().enumerate() {
        if *n != k {
            return Err(herr(
                last,
                format!("part comments must number parts 0..P-1 without gaps (found {n})"),
            ));
        }
    }
    Ok(labels.into_iter().map(|(_, l)| l).collect())
}

/// A body read failure: a message for the record, or an I/O error of the stream.
enum BodyErr {
    Msg(String),
    Io(std::io::Error),
}

impl BodyErr {
    fn into_ply(self, berr: &impl Fn(String) -> PlyError) -> PlyError {
        match self {
            BodyErr::Msg(m) => berr(m),
            BodyErr::Io(e) => stream(e),
        }
    }
}

/// The record reader: binary values straight from the stream, ASCII records one bounded line at
/// a time (the line buffer is reused).
struct Body<'a, R: BufRead> {
    r: &'a mut R,
    ascii: bool,
    line: Vec<u8>,
    at: usize,
}

/// Points and (if the vertices have one) part masks read from the body.
type Vertices = (Vec<[f32; 3]>, Option<Vec<u16>>);

impl<R: BufRead> Body<'_, R> {
    /// Read every element's records in order, keeping the vertices' points and part masks.
    fn records(
        &mut self,
        elements: &[Element],
        layout: &VertexLayout,
    ) -> Result<Vertices, PlyError> {
        let nv = elements[layout.element].count;
        // capacity follows the data actually read, not the declared count
        let mut points = Vec::with_capacity(nv.min(1 << 12));
        let mut mask = layout.mask.map(|_| Vec::with_capacity(nv.min(1 << 12)));
        let mut row: Vec<f64> = Vec::new();
        for (ei, el) in elements.iter().enumerate() {
            for index in 0..el.count {
                let berr =
                    |reason: String| PlyError::Body { element: el.name.clone(), index, reason };
                self.record(el, &mut row, &berr)?;
                if ei == layout.element {
                    let (p, m) = layout.vertex(&row, berr)?;
                    points.push(p);
                    if let (Some(m), Some(mask)) = (m, mask.as_mut()) {
                        mask.push(m);
                    }
                }
            }
        }
        Ok((points, mask))
    }

    /// Read one record of `el` into `row` (one value per property; a list's length for a list).
    fn record(
        &mut self,
        el: &Element,
        row: &mut Vec<f64>,
        berr: &impl Fn(String) -> PlyError,
    ) -> Result<(), PlyError> {
        row.clear();
        self.start_record().map_err(|e| e.into_ply(berr))?;
        for p in &el.props {
            match p {
                Property::Scalar(_, s) => row.push(self.value(*s).map_err(|e| e.into_ply(berr))?),
                Property::List(name, c, v) => {
                    let n = self.value(*c).map_err(|e| e.into_ply(berr))?;
                    if !(0.0..=MAX_LIST_LEN as f64).contains(&n) {
                        return Err(berr(format!(
                            "list `{name}` has length {n} (allowed 0..={MAX_LIST_LEN})"
                        )));
                    }
                    for _ in 0..n as usize {
                        self.value(*v).map_err(|e| e.into_ply(berr))?;
                    }
                    row.push(n);
                }
            }
        }
        self.end_record().map_err(|e| e.into_ply(berr))
    }

    fn start_record(&mut self) -> Result<(), BodyErr> {
        if !self.ascii {
            return Ok(());
        }
        self.line.clear();
        self.at = 0;
        let n = (&mut *self.r)
            .take(MAX_LINE_BYTES as u64)
            .read_until(b'\n', &mut self.line)
            .map_err(BodyErr::Io)?;
        if n == 0 {
            return Err(BodyErr::Msg(
                "file ends before this record (the header declares more records than the data has)"
                    .into(),
            ));
        }
        if n == MAX_LINE_BYTES && self.line.last() != Some(&b'\n') {
            return Err(BodyErr::Msg(format!("line is longer than {MAX_LINE_BYTES} bytes")));
        }
        Ok(())
    }

    fn value(&mut self, s: Scalar) -> Result<f64, BodyErr> {
        if !self.ascii {
            let mut b = [0u8; 8];
            let n = s.size();
            return match self.r.read_exact(&mut b[..n]) {
                Ok(()) => Ok(s.read_le(&b)),
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    Err(BodyErr::Msg("file ends inside this record".into()))
                }
                Err(e) => Err(BodyErr::Io(e)),
            };
        }
        let l = &self.line;
        // skip spaces/tabs/CR (a record is one line)
        while self.at < l.len() && matches!(l[self.at], b' ' | b'\t' | b'\r') {
            self.at += 1;
        }
        let start = self.at;
        while self.at < l.len() && !l[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        if start == self.at {
            return Err(BodyErr::Msg("too few values on this line (or file ends)".into()));
        }
        let tok = std::str::from_utf8(&l[start..self.at])
            .map_err(|_| BodyErr::Msg("value is not text".into()))?;
        let v: f64 = tok.parse().map_err(|_| BodyErr::Msg(format!("`{tok}` is not a number")))?;
        if s.is_int() {
            if v.fract() != 0.0 {
                return Err(BodyErr::Msg(format!("`{tok}` is not an integer")));
            }
            let (lo, hi) = s.int_range();
            if !(lo..=hi).contains(&v) {
                return Err(BodyErr::Msg(format!("`{tok}` is outside {lo}..={hi}")));
            }
        }
        Ok(v)
    }

    fn end_record(&mut self) -> Result<(), BodyErr> {
        if !self.ascii {
            return Ok(());
        }
        let rest = self.line.get(self.at..).unwrap_or_default();
        if rest.iter().all(|b| matches!(b, b' ' | b'\t' | b'\r' | b'\n')) {
            Ok(())
        } else {
            Err(BodyErr::Msg("too many values on this line".into()))
        }
    }

    /// After the last record: nothing (binary) or at most [`MAX_TRAILING_WHITESPACE`] bytes of
    /// whitespace (ASCII) may follow. Reads at most that allowance plus one buffer.
    fn finish(self, records: usize) -> Result<(), PlyError> {
        let trailing = |reason: String| PlyError::TrailingData { records, reason };
        let allowance = if self.ascii { MAX_TRAILING_WHITESPACE } else { 0 };
        let mut seen = 0usize;
        loop {
            let chunk = self.r.fill_buf().map_err(stream)?;
            if chunk.is_empty() {
                return Ok(());
            }
            if let Some(i) = chunk.iter().position(|b| !(self.ascii && b.is_ascii_whitespace())) {
                return Err(trailing(format!("byte {} after them is {:#04x}", seen + i, chunk[i])));
            }
            seen += chunk.len();
            let n = chunk.len();
            self.r.consume(n);
            if seen > allowance {
                return Err(trailing(format!(
                    "more than {allowance} bytes of whitespace follow them"
                )));
            }
        }
    }
}
