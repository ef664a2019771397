//! Pictures and mesh files of a grasp: a small z-buffered rasteriser (flat-shaded triangles and
//! point splats, orthographic), PNG output (the `png` crate), PLY/OBJ writers.

use std::io::Write;
use std::path::Path;

/// An RGB image with a depth buffer.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// Width in pixels.
    pub w: usize,
    /// Height in pixels.
    pub h: usize,
    rgb: Vec<[u8; 3]>,
    depth: Vec<f32>,
}

/// An orthographic view: `right`, `up` and `toward` (viewer) unit axes, a centre and a scale.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// Screen-right axis in world coordinates.
    pub right: [f32; 3],
    /// Screen-up axis.
    pub up: [f32; 3],
    /// Axis toward the viewer.
    pub toward: [f32; 3],
    /// World point at the centre of the panel.
    pub centre: [f32; 3],
    /// Pixels per metre.
    pub scale: f32,
    /// Panel offset (x, y) and size in pixels.
    pub panel: (usize, usize, usize, usize),
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl View {
    fn project(&self, p: [f32; 3]) -> (f32, f32, f32) {
        let d = sub(p, self.centre);
        let (px, py, pw, ph) = self.panel;
        let x = px as f32 + pw as f32 / 2.0 + dot(d, self.right) * self.scale;
        let y = py as f32 + ph as f32 / 2.0 - dot(d, self.up) * self.scale;
        (x, y, dot(d, self.toward))
    }
}

impl Canvas {
    /// A canvas filled with `bg`.
    pub fn new(w: usize, h: usize, bg: [u8; 3]) -> Self {
        Self { w, h, rgb: vec![bg; w * h], depth: vec![f32::NEG_INFINITY; w * h] }
    }

    fn plot(&mut self, x: i64, y: i64, z: f32, c: [u8; 3], clip: (usize, usize, usize, usize)) {
        let (px, py, pw, ph) = clip;
        if x < px as i64 || y < py as i64 || x >= (px + pw) as i64 || y >= (py + ph) as i64 {
            return;
        }
        let i = y as usize * self.w + x as usize;
        if z > self.depth[i] {
            self.depth[i] = z;
            self.rgb[i] = c;
        }
    }

    /// Draw points as discs of `radius` pixels, coloured per point.
    pub fn points(
        &mut self,
        v: &View,
        pts: &[[f32; 3]],
        colour: impl Fn(usize) -> [u8; 3],
        radius: i64,
    ) {
        for (i, p) in pts.iter().enumerate() {
            let (x, y, z) = v.project(*p);
            let c = colour(i);
            for dy in -radius..=radius {
                for dx in -radius..=radius {
                    if dx * dx + dy * dy <= radius * radius {
                        self.plot(x as i64 + dx, y as i64 + dy, z, c, v.panel);
                    }
                }
            }
        }
    }

    /// Draw a triangle mesh, flat-shaded by the angle of each face to the viewer.
    pub fn mesh(&mut self, v: &View, verts: &[[f32; 3]], faces: &[[u32; 3]], base: [u8; 3]) {
        for f in faces {
            let (a, b, c) = (verts[f[0] as usize], verts[f[1] as usize], verts[f[2] as usize]);
            let n = cross(sub(b, a), sub(c, a));
            let len = dot(n, n).sqrt().max(1e-12);
            let shade = 0.35 + 0.65 * (dot(n, v.toward) / len).abs();
            let col = [
                (base[0] as f32 * shade) as u8,
                (base[1] as f32 * shade) as u8,
                (base[2] as f32 * shade) as u8,
            ];
            let (p0, p1, p2) = (v.project(a), v.project(b), v.project(c));
            let (minx, maxx) =
                (p0.0.min(p1.0).min(p2.0).floor() as i64, p0.0.max(p1.0).max(p2.0).ceil() as i64);
            let (miny, maxy) =
                (p0.1.min(p1.1).min(p2.1).floor() as i64, p0.1.max(p1.1).max(p2.1).ceil() as i64);
            let area = (p1.0 - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (p1.1 - p0.1);
            if area.abs() < 1e-9 || maxx - minx > 4000 || maxy - miny > 4000 {
                continue;
            }
            for y in miny..=maxy {
                for x in minx..=maxx {
                    let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
                    let w0 = ((p1.0 - fx) * (p2.1 - fy) - (p2.0 - fx) * (p1.1 - fy)) / area;
                    let w1 = ((p2.0 - fx) * (p0.1 - fy) - (p0.0 - fx) * (p2.1 - fy)) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                        let z = w0 * p0.2 + w1 * p1.2 + w2 * p2.2;
                        self.plot(x, y, z, col, v.panel);
                    }
                }
            }
        }
    }

    /// Encode as PNG (8-bit RGB, deflate-compressed by the `png` crate).
    pub fn png(&self) -> Result<Vec<u8>, png::EncodingError> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Balanced);
        let mut writer = enc.write_header()?;
        writer.write_image_data(self.rgb.as_flattened())?;
        writer.finish()?;
        Ok(out)
    }
}

/// Distinct colours for part indices.
pub fn part_colour(n: usize) -> [u8; 3] {
    const C: [[u8; 3]; 8] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
    ];
    C[n % C.len()]
}

/// Write points with per-point colours as ASCII PLY.
pub fn write_points_ply(
    path: &Path,
    pts: &[[f32; 3]],
    colour: impl Fn(usize) -> [u8; 3],
) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z", pts.len())?;
    writeln!(f, "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header")?;
    for (i, p) in pts.iter().enumerate() {
        let c = colour(i);
        writeln!(f, "{} {} {} {} {} {}", p[0], p[1], p[2], c[0], c[1], c[2])?;
    }
    Ok(())
}

/// Write a triangle mesh as OBJ.
pub fn write_obj(path: &Path, verts: &[[f32; 3]], faces: &[[u32; 3]]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "# partdex grasped hand")?;
    for v in verts {
        writeln!(f, "v {} {} {}", v[0], v[1], v[2])?;
    }
    for t in faces {
        writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}

/// Write a triangle mesh as ASCII PLY.
pub fn write_mesh_ply(path: &Path, verts: &[[f32; 3]], faces: &[[u32; 3]]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z", verts.len())?;
    writeln!(
        f,
        "element face {}\nproperty list uchar int vertex_indices\nend_header",
        faces.len()
    )?;
    for v in verts {
        writeln!(f, "{} {} {}", v[0], v[1], v[2])?;
    }
    for t in faces {
        writeln!(f, "3 {} {} {}", t[0], t[1], t[2])?;
    }
    Ok(())
}

/// Two views (front: x right, z up; top: x right, y up) of the object points and the hand.
/// `point_colour(i)` colours object point i.
pub fn grasp_picture(
    pts: &[[f32; 3]],
    point_colour: impl Fn(usize) -> [u8; 3],
    verts: &[[f32; 3]],
    faces: &[[u32; 3]],
) -> Canvas {
    let (pw, ph) = (480usize, 480usize);
    let mut c = Canvas::new(2 * pw, ph, [250, 250, 250]);
    let all = pts.iter().chain(verts);
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in all {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0];
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.01f32, f32::max);
    let scale = 0.85 * pw as f32 / extent;
    let views = [
        View {
            right: [1.0, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            toward: [0.0, -1.0, 0.0],
            centre,
            scale,
            panel: (0, 0, pw, ph),
        },
        View {
            right: [1.0, 0.0, 0.0],
            up: [0.0, 1.0, 0.0],
            toward: [0.0, 0.0, 1.0],
            centre,
            scale,
            panel: (pw, 0, pw, ph),
        },
    ];
    for v in &views {
        c.points(v, pts, &point_colour, 2);
        c.mesh(v, verts, faces, [230, 180, 140]);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_decodes_to_the_canvas_pixels() {
        let mut c = Canvas::new(40, 30, [1, 2, 3]);
        let v = View {
            right: [1.0, 0.0, 0.0],
            up: [0.0, 1.0, 0.0],
            toward: [0.0, 0.0, 1.0],
            centre: [0.0; 3],
            scale: 10.0,
            panel: (0, 0, 40, 30),
        };
        c.points(&v, &[[0.0, 0.0, 0.0], [0.5, 0.3, 0.0]], |i| [9, 9 * i as u8, 200], 2);
        let bytes = c.png().unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes)).read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!((info.width, info.height), (40, 30));
        assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgb, png::BitDepth::Eight));
        assert_eq!(&pixels[..info.buffer_size()], c.rgb.as_flattened(), "same pixels");
        assert!(c.rgb.contains(&[9, 9, 200]), "the splat was drawn");
        // compressed: far below the 3 bytes per pixel of stored deflate
        assert!(bytes.len() < 40 * 30, "{} bytes", bytes.len());
    }
}
