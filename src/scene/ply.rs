//! PLY triangle meshes as BOP stores its models: vertices `x y z` (float or double) and
//! faces `vertex_indices` (a list), ASCII or binary little-endian. Vertex colours
//! (`red green blue`, or `diffuse_red ...`; integers scaled by their type's largest
//! value, floats as given) and texture coordinates (`s t`, `u v` or `texture_u
//! texture_v`) are read when a vertex has all of theirs; normals and other properties
//! are skipped.

use super::Mesh;
use super::SceneError;
use glam::Vec3;
use std::path::Path;

/// The binary little-endian PLY of `mesh` with its positions multiplied by `scale`
/// (1000 writes metres as millimetres), and its vertex colours (8 bits) and texture
/// coordinates when it has one per vertex.
pub fn ply_bytes(mesh: &Mesh, scale: f32) -> Vec<u8> {
    let n = mesh.positions.len();
    let colors = mesh.colors.len() == n && n > 0;
    let uvs = mesh.uvs.len() == n && n > 0;
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment naivphys\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n{}{}element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        if colors {
            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        } else {
            ""
        },
        if uvs { "property float s\nproperty float t\n" } else { "" },
        mesh.triangles.len()
    )
    .into_bytes();
    for (i, p) in mesh.positions.iter().enumerate() {
        for c in (*p * scale).to_array() {
            out.extend(c.to_le_bytes());
        }
        if colors {
            out.extend(
                mesh.colors[i]
                    .to_array()
                    .map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8),
            );
        }
        if uvs {
            for c in mesh.uvs[i].to_array() {
                out.extend(c.to_le_bytes());
            }
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for i in t {
            out.extend((*i as i32).to_le_bytes());
        }
    }
    out
}

#[derive(Clone, Copy, PartialEq)]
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
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn read(self, b: &[u8]) -> f64 {
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")),
        }
    }
}

enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// A mesh read from a PLY file, positions multiplied by `scale` (0.001 reads mm as m).
pub fn read_ply(path: &Path, scale: f32) -> Result<Mesh, SceneError> {
    let bytes = crate::io::read(path)?;
    parse_ply(&bytes, scale).map_err(|e| SceneError::Ply(format!("{}: {e}", path.display())))
}

/// Parses PLY bytes (see [`read_ply`]). Every count in the header is checked against the
/// bytes that follow before anything is allocated; a model needs vertices with `x y z`
/// and faces whose indices are whole numbers naming those vertices.
pub fn parse_ply(bytes: &[u8], scale: f32) -> Result<Mesh, SceneError> {
    if !bytes.starts_with(b"ply") {
        return Err(SceneError::Ply(
            "line 1: expected 'ply': not a PLY file".into(),
        ));
    }
    let (end, eol) = find(bytes, b"end_header\n")
        .map(|e| (e, 1))
        .or_else(|| find(bytes, b"end_header\r\n").map(|e| (e, 2)))
        .ok_or(SceneError::Ply(
            "no 'end_header' line ending the header: the file is cut short, or not a PLY file"
                .into(),
        ))?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| SceneError::Ply("the header is not text".into()))?;
    let (binary, elements) = parse_header(header)?;
    let body = &bytes[end + "end_header".len() + eol..];
    let mesh = read_elements(&elements, Values::new(body, binary), scale)?;
    if mesh.positions.is_empty() {
        return Err(SceneError::Ply(
            "no vertices: a model needs an 'element vertex' with at least three".into(),
        ));
    }
    if mesh.triangles.is_empty() {
        return Err(SceneError::Ply(
            "no faces: a model needs an 'element face' with 'property list ... vertex_indices' (point clouds cannot be rendered)".into(),
        ));
    }
    Ok(mesh)
}

/// The header's format (binary or not) and its elements with their properties.
fn parse_header(header: &str) -> Result<(bool, Vec<Element>), SceneError> {
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err(SceneError::Ply("line 1: expected 'ply'".into()));
    }
    let mut binary = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines.enumerate() {
        let at = n + 2;
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", "ascii", _] => binary = Some(false),
            ["format", "binary_little_endian", _] => binary = Some(true),
            ["format", f, _] => {
                return Err(SceneError::Ply(format!(
                    "line {at}: format {f} is not supported (ascii or binary_little_endian)"
                )));
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count.parse().map_err(|_| {
                    SceneError::Ply(format!("line {at}: bad element count '{count}'"))
                })?,
                properties: Vec::new(),
            }),
            ["property", "list", c, t, name] => {
                let (c, t) = (Scalar::parse(c), Scalar::parse(t));
                let e = elements.last_mut().ok_or(SceneError::Ply(format!(
                    "line {at}: property before any element"
                )))?;
                match (c, t) {
                    (Some(c), Some(t)) => e.properties.push(Property::List(name.to_string(), c, t)),
                    _ => return Err(SceneError::Ply(format!("line {at}: unknown list types"))),
                }
            }
            ["property", t, name] => {
                let t = Scalar::parse(t)
                    .ok_or(SceneError::Ply(format!("line {at}: unknown type '{t}'")))?;
                let e = elements.last_mut().ok_or(SceneError::Ply(format!(
                    "line {at}: property before any element"
                )))?;
                e.properties.push(Property::Scalar(name.to_string(), t));
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            _ => return Err(SceneError::Ply(format!("line {at}: unexpected '{line}'"))),
        }
    }
    let binary = binary.ok_or(SceneError::Ply("no format line".into()))?;
    Ok((binary, elements))
}

/// The fewest bytes one entry of `e` takes: each scalar's size, each list's count
/// (binary); at least one character and a separator per value (ASCII).
fn min_entry_bytes(e: &Element, binary: bool) -> usize {
    e.properties
        .iter()
        .map(|p| match (p, binary) {
            (Property::Scalar(_, t), true) => t.size(),
            (Property::List(_, c, _), true) => c.size(),
            (_, false) => 2,
        })
        .sum()
}

/// The vertices (scaled) and faces (fanned into triangles) of the body.
fn read_elements(elements: &[Element], mut values: Values, scale: f32) -> Result<Mesh, SceneError> {
    let mut mesh = Mesh::default();
    let mut vertices_declared = 0usize;
    for e in elements {
        use VertexSlot::{Color, Position, Uv};
        if e.name == "vertex" {
            if e.count > 0 && !has_all(e, &[Position(0), Position(1), Position(2)]) {
                return Err(SceneError::Ply(
                    "element vertex has no 'property float x', 'y' and 'z'".into(),
                ));
            }
            vertices_declared += e.count;
        }
        if e.properties.is_empty() {
            // Entries without properties take no bytes: nothing to read, however many.
            continue;
        }
        let need = (e.count as u128) * min_entry_bytes(e, values.binary) as u128;
        let left = values.remaining() as u128 + 1;
        if need > left {
            return Err(SceneError::Ply(format!(
                "element {} declares {} entries, at least {need} bytes, but only {} bytes follow the header: the header's count is wrong or the file is cut short",
                e.name,
                e.count,
                values.remaining()
            )));
        }
        let layout = VertexLayout {
            colors: has_all(e, &[Color(0), Color(1), Color(2)]),
            uvs: has_all(e, &[Uv(0), Uv(1)]),
        };
        for entry in 0..e.count {
            read_entry(
                (e, layout),
                entry,
                &mut values,
                scale,
                vertices_declared,
                &mut mesh,
            )?;
        }
    }
    Ok(mesh)
}

/// Where a vertex property goes: position, colour or texture coordinate, by index.
#[derive(Clone, Copy, PartialEq)]
enum VertexSlot {
    Position(usize),
    Color(usize),
    Uv(usize),
}

fn vertex_slot(name: &str) -> Option<VertexSlot> {
    Some(match name {
        "x" => VertexSlot::Position(0),
        "y" => VertexSlot::Position(1),
        "z" => VertexSlot::Position(2),
        "red" | "diffuse_red" => VertexSlot::Color(0),
        "green" | "diffuse_green" => VertexSlot::Color(1),
        "blue" | "diffuse_blue" => VertexSlot::Color(2),
        "s" | "u" | "texture_u" => VertexSlot::Uv(0),
        "t" | "v" | "texture_v" => VertexSlot::Uv(1),
        _ => return None,
    })
}

/// Whether element `e` gives every slot of a kind (all three colours, both texture
/// coordinates).
fn has_all(e: &Element, slots: &[VertexSlot]) -> bool {
    slots.iter().all(|s| {
        e.properties
            .iter()
            .any(|p| matches!(p, Property::Scalar(n, _) if vertex_slot(n) == Some(*s)))
    })
}

/// A colour channel in 0 to 1: an integer over its type's largest value.
fn channel(v: f64, t: Scalar) -> f32 {
    let top = match t {
        Scalar::U8 | Scalar::I8 => 255.0,
        Scalar::U16 | Scalar::I16 => 65535.0,
        Scalar::U32 | Scalar::I32 => u32::MAX as f64,
        Scalar::F32 | Scalar::F64 => 1.0,
    };
    (v / top).clamp(0.0, 1.0) as f32
}

/// Which of a vertex's colours and texture coordinates an element gives in full.
#[derive(Clone, Copy)]
struct VertexLayout {
    colors: bool,
    uvs: bool,
}

/// Reads entry `entry` of element `e` (with its layout) into `mesh`.
fn read_entry(
    (e, layout): (&Element, VertexLayout),
    entry: usize,
    values: &mut Values,
    scale: f32,
    vertices: usize,
    mesh: &mut Mesh,
) -> Result<(), SceneError> {
    let mut xyz = [0.0f64; 3];
    let mut rgb = [0.0f32; 3];
    let mut uv = [0.0f32; 2];
    for p in &e.properties {
        match p {
            Property::Scalar(name, t) => {
                let v = values.next(*t)?;
                match vertex_slot(name) {
                    Some(VertexSlot::Position(k)) => xyz[k] = v,
                    Some(VertexSlot::Color(k)) => rgb[k] = channel(v, *t),
                    Some(VertexSlot::Uv(k)) => uv[k] = v as f32,
                    None => {}
                }
            }
            Property::List(name, c, t) => {
                read_list(e, entry, name, (*c, *t), values, vertices, mesh)?
            }
        }
    }
    if e.name == "vertex" {
        if xyz
            .iter()
            .any(|v| !v.is_finite() || v.abs() > f32::MAX as f64)
        {
            return Err(SceneError::Ply(format!(
                "vertex {entry} is not finite: ({}, {}, {})",
                xyz[0], xyz[1], xyz[2]
            )));
        }
        mesh.positions
            .push(Vec3::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32) * scale);
        if layout.colors {
            mesh.colors.push(Vec3::from_array(rgb));
        }
        if layout.uvs {
            if !uv.iter().all(|c| c.is_finite()) {
                return Err(SceneError::Ply(format!(
                    "vertex {entry}: texture coordinates ({}, {}) are not finite",
                    uv[0], uv[1]
                )));
            }
            mesh.uvs.push(glam::Vec2::from_array(uv));
        }
    }
    Ok(())
}

/// Reads one list property of entry `entry` of `e`: a face's vertex indices become
/// triangles (fanned); other lists are read past.
fn read_list(
    e: &Element,
    entry: usize,
    name: &str,
    (c, t): (Scalar, Scalar),
    values: &mut Values,
    vertices: usize,
    mesh: &mut Mesh,
) -> Result<(), SceneError> {
    let n = values.next(c)?;
    if !(n >= 0.0 && n.fract() == 0.0) {
        return Err(SceneError::Ply(format!(
            "{} {entry}: list {name} has a length of {n}",
            e.name
        )));
    }
    let n = n as usize;
    if n.saturating_mul(t.size().min(2)) > values.remaining() {
        return Err(SceneError::Ply(format!(
            "{} {entry}: list {name} of {n} values runs past the end of the file",
            e.name
        )));
    }
    let mut idx = Vec::with_capacity(n);
    for _ in 0..n {
        idx.push(values.next(t)?);
    }
    if e.name == "face" && (name == "vertex_indices" || name == "vertex_index") {
        let idx = vertex_indices(&idx, entry, vertices)?;
        for k in 1..n.saturating_sub(1) {
            mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    Ok(())
}

/// A face's indices as vertex numbers: whole numbers in `0..vertices`.
fn vertex_indices(idx: &[f64], face: usize, vertices: usize) -> Result<Vec<u32>, SceneError> {
    idx.iter()
        .map(|&i| {
            if i >= 0.0 && i.fract() == 0.0 && i < vertices as f64 {
                Ok(i as u32)
            } else {
                Err(SceneError::Ply(format!(
                    "face {face}: vertex index {i} is not a vertex: expected a whole number from 0 to {}",
                    vertices as i64 - 1
                )))
            }
        })
        .collect()
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

struct Values<'a> {
    body: &'a [u8],
    at: usize,
    binary: bool,
}

impl<'a> Values<'a> {
    fn new(body: &'a [u8], binary: bool) -> Values<'a> {
        Values {
            body,
            at: 0,
            binary,
        }
    }

    /// Bytes not yet read.
    fn remaining(&self) -> usize {
        self.body.len() - self.at.min(self.body.len())
    }

    fn next(&mut self, t: Scalar) -> Result<f64, SceneError> {
        let ended = || SceneError::Ply("the file ends before its elements do".into());
        if self.binary {
            let b = self
                .body
                .get(self.at..self.at + t.size())
                .ok_or_else(ended)?;
            self.at += t.size();
            return Ok(t.read(b));
        }
        let rest = &self.body[self.at.min(self.body.len())..];
        let start = rest
            .iter()
            .position(|c| !c.is_ascii_whitespace())
            .ok_or_else(ended)?;
        let len = rest[start..]
            .iter()
            .position(|c| c.is_ascii_whitespace())
            .unwrap_or(rest.len() - start);
        self.at += start + len;
        let w = String::from_utf8_lossy(&rest[start..start + len]);
        w.parse::<f64>()
            .map_err(|_| SceneError::Ply(format!("'{w}' is not a number")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mesh_survives_binary_ply_in_millimetres_and_ascii_quads_split() {
        let mesh = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X * 0.1, Vec3::Y * 0.2],
            uvs: vec![],
            colors: vec![],
            triangles: vec![[0, 1, 2]],
        };
        let bytes = ply_bytes(&mesh, 1000.0);
        let back = parse_ply(&bytes, 0.001).unwrap();
        assert_eq!(back.triangles, mesh.triangles);
        assert!((back.positions[2] - mesh.positions[2]).length() < 1e-6);
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3\n";
        let q = parse_ply(ascii, 1.0).unwrap();
        assert_eq!(q.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(q.positions[2], Vec3::new(1.0, 1.0, 0.0));
        let crlf = String::from_utf8_lossy(ascii).replace('\n', "\r\n");
        assert_eq!(
            parse_ply(crlf.as_bytes(), 1.0).unwrap().triangles,
            q.triangles
        );
        let short = &bytes[..bytes.len() - 2];
        assert_eq!(
            parse_ply(short, 1.0).unwrap_err().to_string(),
            "the file ends before its elements do"
        );
    }

    #[test]
    fn colours_and_texture_coordinates_are_read_in_either_format_and_written_back() {
        // As BOP ships LM-O's models: normals, 8-bit colours with alpha.
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\nproperty float texture_u\nproperty float texture_v\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0 1 255 0 0 255 0 0\n1 0 0 0 0 1 0 255 0 255 1 0\n0 1 0 0 0 1 148 57 51 255 0 1\n3 0 1 2\n";
        let m = parse_ply(ascii, 1.0).unwrap();
        assert_eq!(m.colors.len(), 3);
        assert_eq!(m.colors[0], Vec3::X);
        assert!((m.colors[2] - Vec3::new(148.0, 57.0, 51.0) / 255.0).length() < 1e-6);
        assert_eq!(m.uvs[2], glam::Vec2::Y);
        assert_eq!(m.positions[1], Vec3::X);
        let back = parse_ply(&ply_bytes(&m, 1.0), 1.0).unwrap();
        assert!((back.colors[2] - m.colors[2]).length() < 1e-6);
        assert_eq!(back.uvs, m.uvs);
        assert_eq!(back.positions, m.positions);
        // Floats as given; a vertex without all three channels has no colour.
        let float = String::from_utf8_lossy(ascii)
            .replace("uchar red", "float red")
            .replace("0 0 0 0 0 1 255", "0 0 0 0 0 1 0.25");
        assert_eq!(parse_ply(float.as_bytes(), 1.0).unwrap().colors[0].x, 0.25);
        let two = String::from_utf8_lossy(ascii)
            .replace("property uchar blue\n", "")
            .replace(" 255 0 0 255 ", " 255 0 255 ")
            .replace(" 0 255 0 255 ", " 0 255 255 ")
            .replace(" 148 57 51 255 ", " 148 57 255 ");
        let no = parse_ply(two.as_bytes(), 1.0).unwrap();
        assert!(no.colors.is_empty());
        assert_eq!(no.uvs.len(), 3);
    }

    fn header(vertex: &str, face: &str, extra: &str) -> String {
        format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {vertex}\nelement face {face}\nproperty list uchar int vertex_indices\n{extra}end_header\n"
        )
    }

    #[test]
    fn counts_past_the_file_and_meshes_without_triangles_are_refused_at_once() {
        let xyz = "property float x\nproperty float y\nproperty float z";
        let cases: Vec<(String, &str)> = vec![
            (
                header(&format!("3\n{xyz}"), "4294967295", ""),
                "element face declares 4294967295 entries",
            ),
            (header("100000000000", "1", ""), "no 'property float x'"),
            (
                header(&format!("3\n{xyz}"), "1", "element extra 1000000000000\n"),
                "the file ends",
            ),
            (header(&format!("0\n{xyz}"), "0", ""), "no vertices"),
            (header(&format!("3\n{xyz}"), "0", ""), "no faces"),
        ];
        for (h, expected) in cases {
            let mut bytes = h.into_bytes();
            if !expected.starts_with("no vertices") && !expected.starts_with("no 'property") {
                for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
                    bytes.extend(v.to_le_bytes());
                }
            }
            let t = std::time::Instant::now();
            let e = parse_ply(&bytes, 1.0).unwrap_err().to_string();
            assert!(e.contains(expected), "{e}");
            assert!(t.elapsed().as_secs_f64() < 0.5, "{:?}", t.elapsed());
        }
        let ascii = |face: &str| {
            format!(
                "ply\nformat ascii 1.0\nelement vertex 3\n{xyz}\nelement face 1\nproperty list uchar float vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n{face}\n"
            )
        };
        for (face, expected) in [
            ("3 0 1 -1", "vertex index -1 is not a vertex"),
            ("3 0 0.7 2", "vertex index 0.7 is not a vertex"),
            ("3 0 1 3", "vertex index 3 is not a vertex"),
            ("4294967295 0 1 2", "runs past the end"),
        ] {
            let e = parse_ply(ascii(face).as_bytes(), 1.0)
                .unwrap_err()
                .to_string();
            assert!(e.contains(expected), "{face}: {e}");
        }
        assert_eq!(
            parse_ply(ascii("3 0 1 2").as_bytes(), 1.0)
                .unwrap()
                .triangles,
            vec![[0, 1, 2]]
        );
        let huge = ascii("3 0 1 2").replace("1 0 0\n", "1e300 0 0\n");
        assert!(
            parse_ply(huge.as_bytes(), 1.0)
                .unwrap_err()
                .to_string()
                .contains("not finite")
        );
    }
}
