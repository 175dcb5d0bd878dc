//! Stanford PLY meshes, ASCII and binary (both byte orders).
//!
//! ```xml
//! <shape type="ply">
//!     <string name="filename" value="mesh.ply"/>
//!     <boolean name="face_normals" value="false"/>
//!     <boolean name="flip_normals" value="false"/>
//!     <boolean name="flip_tex_coords" value="false"/>   <!-- true: v' = 1 - v -->
//!     <transform name="to_world"> ... </transform>
//! </shape>
//! ```
//! Reads `vertex` (x y z, optional nx ny nz, u v / s t / texture_u texture_v) and
//! `face` (a list of vertex indices, polygons fanned into triangles). Texture
//! coordinates are kept as stored: Mitsuba 3 flips v for OBJ files only.
//!
//! Other properties become mesh attributes (for the `mesh_attribute` texture) by
//! Mitsuba 3.9.1's rules: `r g b` or `red green blue` make `vertex_color` / `face_color`
//! (values as stored, integers not rescaled, as Mitsuba, which warns); otherwise
//! consecutive properties `NAME_P` whose one-character postfixes run `x y z`, `r g b`,
//! `0 1 2` or `1 2 3` make a 1- or 3-channel attribute `vertex_NAME` (`r g b`:
//! `vertex_NAME_color`); a property without such a postfix is skipped with a warning.

use super::mesh::{Mesh, MeshAttribute};

/// Vertex properties read as geometry, never as attributes.
const GEOMETRY_PROPS: [&str; 14] =
    ["x", "y", "z", "nx", "ny", "nz", "u", "v", "s", "t", "texture_u", "texture_v", "texture_s", "texture_t"];
use crate::error::{Error, Result};
use crate::math::{Vec2, Vec3};
use std::path::Path;

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    Le,
    Be,
}

#[derive(Clone, Copy)]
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
}

enum Prop {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

struct Element {
    name: String,
    count: usize,
    props: Vec<Prop>,
}

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    format: Format,
    tokens: std::iter::Peekable<std::str::SplitAsciiWhitespace<'a>>,
}

impl<'a> Cursor<'a> {
    fn read(&mut self, t: Scalar) -> std::result::Result<f64, String> {
        if self.format == Format::Ascii {
            let tok = self.tokens.next().ok_or("unexpected end of file")?;
            return tok.parse::<f64>().map_err(|_| format!("'{tok}' is not a number"));
        }
        let n = t.size();
        let b = self.data.get(self.pos..self.pos + n).ok_or("unexpected end of file")?;
        self.pos += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.format == Format::Be {
            a[..n].reverse();
        }
        Ok(match t {
            Scalar::I8 => a[0] as i8 as f64,
            Scalar::U8 => a[0] as f64,
            Scalar::I16 => i16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(a),
        })
    }
}

/// Mitsuba's grouping of an element's other properties into attributes: for each, its
/// name and the indices of its properties (1 or 3). `names` are the element's
/// properties (None for lists), `reserved` those read as geometry.
fn group_attributes(kind: &str, names: &[Option<&str>], reserved: &[&str]) -> Vec<(String, Vec<usize>)> {
    let mut out = Vec::new();
    let pos = |n: &str| names.iter().position(|m| *m == Some(n));
    let rgb = match (pos("r"), pos("g"), pos("b")) {
        (Some(r), Some(g), Some(b)) => Some([r, g, b]),
        _ => match (pos("red"), pos("green"), pos("blue")) {
            (Some(r), Some(g), Some(b)) => Some([r, g, b]),
            _ => None,
        },
    };
    if let Some(c) = rgb {
        out.push((format!("{kind}color"), c.to_vec()));
    }
    const POSTFIXES: [&[u8; 4]; 3] = [b"xr01", b"yg12", b"zb23"];
    let skip = |n: &str| reserved.contains(&n) || ["r", "g", "b", "a", "red", "green", "blue", "alpha"].contains(&n);
    let mut seen: Vec<String> = Vec::new();
    // The attribute being read: its prefix, postfix family and properties so far.
    let mut current: Option<(String, usize, Vec<usize>)> = None;
    let mut flush = |cur: &mut Option<(String, usize, Vec<usize>)>, seen: &mut Vec<String>| {
        if let Some((prefix, family, fields)) = cur.take() {
            if fields.len() == 1 || fields.len() == 3 {
                let color = if family == 1 { "_color" } else { "" };
                out.push((format!("{kind}{prefix}{color}"), fields));
            } else {
                tracing::warn!(attribute = %format!("{kind}{prefix}"), fields = fields.len(), "PLY attributes need 1 or 3 fields: ignored");
            }
            seen.push(prefix);
        }
    };
    for (i, name) in names.iter().enumerate() {
        let Some(name) = *name else { continue };
        if skip(name) {
            continue;
        }
        let Some((prefix, postfix)) = name.rsplit_once('_').filter(|(_, p)| p.len() == 1) else {
            tracing::warn!(
                property = name,
                "PLY property without a one-letter postfix (NAME_x): ignored, as Mitsuba does"
            );
            flush(&mut current, &mut seen);
            continue;
        };
        let ch = postfix.as_bytes()[0];
        if current.as_ref().is_some_and(|c| c.0 != prefix) {
            flush(&mut current, &mut seen);
        }
        match current.as_mut() {
            None => {
                if seen.iter().any(|s| s == prefix) {
                    tracing::warn!(property = name, "PLY attribute prefix seen before: ignored");
                    continue;
                }
                let Some(family) = POSTFIXES[0].iter().position(|&c| c == ch) else {
                    tracing::warn!(property = name, "PLY attribute cannot start with this postfix: ignored");
                    continue;
                };
                current = Some((prefix.to_string(), family, vec![i]));
            }
            Some((_, family, fields)) => {
                let level = fields.len();
                if level >= 3 || POSTFIXES[level][*family] != ch {
                    tracing::warn!(property = name, "PLY attribute postfixes out of sequence: attribute ignored");
                    seen.push(prefix.to_string());
                    current = None;
                } else {
                    fields.push(i);
                }
            }
        }
    }
    flush(&mut current, &mut seen);
    out
}

pub fn decode(bytes: &[u8], path: &Path) -> Result<Mesh> {
    parse(bytes).map_err(|msg| Error::file(path, format!("cannot read PLY: {msg}")))
}

fn parse(bytes: &[u8]) -> std::result::Result<Mesh, String> {
    let end = bytes.windows(10).position(|w| w == b"end_header").ok_or("no end_header")?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "header is not text")?;
    let mut body = end + 10;
    while body < bytes.len() && (bytes[body] == b'\r' || bytes[body] == b' ') {
        body += 1;
    }
    if body < bytes.len() && bytes[body] == b'\n' {
        body += 1;
    }
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err("missing 'ply' magic".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, _] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Le,
                    "binary_big_endian" => Format::Be,
                    other => return Err(format!("unknown format '{other}'")),
                })
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count.parse().map_err(|_| format!("bad element count '{count}'"))?,
                props: Vec::new(),
            }),
            ["property", "list", ct, it, name] => {
                let e = elements.last_mut().ok_or("property before element")?;
                let ct = Scalar::parse(ct).ok_or(format!("unknown type '{ct}'"))?;
                let it = Scalar::parse(it).ok_or(format!("unknown type '{it}'"))?;
                e.props.push(Prop::List(name.to_string(), ct, it));
            }
            ["property", t, name] => {
                let e = elements.last_mut().ok_or("property before element")?;
                let t = Scalar::parse(t).ok_or(format!("unknown type '{t}'"))?;
                e.props.push(Prop::Scalar(name.to_string(), t));
            }
            [] | ["comment", ..] | ["obj_info", ..] => {}
            other => return Err(format!("unexpected header line '{}'", other.join(" "))),
        }
    }
    let format = format.ok_or("missing format line")?;
    let text = if format == Format::Ascii {
        std::str::from_utf8(&bytes[body..]).map_err(|_| "ASCII body is not text")?
    } else {
        ""
    };
    let mut cur = Cursor { data: bytes, pos: body, format, tokens: text.split_ascii_whitespace().peekable() };
    let mut mesh = Mesh::default();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    for e in &elements {
        // Cap allocations by what the file could possibly hold.
        if e.count > bytes.len() {
            return Err(format!("element '{}' claims {} entries, more than the file holds", e.name, e.count));
        }
        let names: Vec<&str> = e
            .props
            .iter()
            .map(|p| match p {
                Prop::Scalar(n, _) | Prop::List(n, _, _) => n.as_str(),
            })
            .collect();
        let find = |opts: &[&str]| opts.iter().find_map(|o| names.iter().position(|n| n == o));
        let (ix, iy, iz) = (find(&["x"]), find(&["y"]), find(&["z"]));
        let (inx, iny, inz) = (find(&["nx"]), find(&["ny"]), find(&["nz"]));
        let iu = find(&["u", "s", "texture_u", "texture_s"]);
        let iv = find(&["v", "t", "texture_v", "texture_t"]);
        let scalars: Vec<Option<&str>> = e
            .props
            .iter()
            .map(|p| match p {
                Prop::Scalar(n, _) => Some(n.as_str()),
                Prop::List(..) => None,
            })
            .collect();
        let groups = match e.name.as_str() {
            "vertex" => group_attributes("vertex_", &scalars, &GEOMETRY_PROPS),
            "face" => group_attributes("face_", &scalars, &[]),
            _ => Vec::new(),
        };
        let first_attr = mesh.attributes.len();
        for (name, fields) in &groups {
            let per_face = e.name == "face";
            mesh.attributes.push(MeshAttribute {
                name: name.clone(),
                per_face,
                channels: fields.len(),
                data: Vec::new(),
            });
        }
        let mut vals = vec![0.0f64; e.props.len()];
        for _ in 0..e.count {
            let mut list: Vec<u32> = Vec::new();
            for (k, p) in e.props.iter().enumerate() {
                match p {
                    Prop::Scalar(_, t) => vals[k] = cur.read(*t)?,
                    Prop::List(name, ct, it) => {
                        let n = cur.read(*ct)? as usize;
                        let is_face = e.name == "face" && (name == "vertex_indices" || name == "vertex_index");
                        for _ in 0..n {
                            let v = cur.read(*it)?;
                            if is_face {
                                if v < 0.0 {
                                    return Err("negative vertex index".into());
                                }
                                list.push(v as u32);
                            }
                        }
                    }
                }
            }
            if e.name == "vertex" {
                let (Some(x), Some(y), Some(z)) = (ix, iy, iz) else { return Err("vertex without x, y, z".into()) };
                mesh.positions.push(Vec3::new(vals[x] as f32, vals[y] as f32, vals[z] as f32));
                if let (Some(a), Some(b), Some(c)) = (inx, iny, inz) {
                    normals.push(Vec3::new(vals[a] as f32, vals[b] as f32, vals[c] as f32));
                }
                if let (Some(a), Some(b)) = (iu, iv) {
                    // Unlike OBJ, Mitsuba 3 keeps PLY texture coordinates as stored.
                    uvs.push(Vec2::new(vals[a] as f32, vals[b] as f32));
                }
            } else if e.name == "face" && list.len() >= 3 {
                for k in 1..list.len() - 1 {
                    mesh.indices.push([list[0], list[k], list[k + 1]]);
                }
            }
            // One value per vertex, or per triangle of this face's fan.
            let copies = if e.name == "face" { list.len().saturating_sub(2) } else { 1 };
            for (g, (_, fields)) in groups.iter().enumerate() {
                let data = &mut mesh.attributes[first_attr + g].data;
                for _ in 0..copies {
                    data.extend(fields.iter().map(|&f| vals[f] as f32));
                }
            }
        }
    }
    let nv = mesh.positions.len() as u32;
    if mesh.indices.iter().flatten().any(|&i| i >= nv) {
        return Err("face refers to a vertex that does not exist".into());
    }
    if mesh.indices.is_empty() {
        return Err("no faces".into());
    }
    if normals.len() == mesh.positions.len() {
        mesh.normals = Some(normals);
    }
    if uvs.len() == mesh.positions.len() {
        mesh.uvs = Some(uvs);
    }
    Ok(mesh)
}

/// `type="ply"`.
pub fn load<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    // Mitsuba's PLY reads `flip_tex_coords` too, but defaults it to false.
    crate::loader::shapes::file_mesh(p, b, decode, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    #[test]
    fn ascii_quad_becomes_two_triangles() {
        let m = parse(ASCII.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn binary_matches_ascii() {
        for (fmt, be) in [("binary_little_endian", false), ("binary_big_endian", true)] {
            let mut b = format!("ply\nformat {fmt} 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n").into_bytes();
            for v in [0.0f32, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0, 0.0] {
                b.extend(if be { v.to_be_bytes() } else { v.to_le_bytes() });
            }
            b.push(3);
            for i in [0u32, 1, 2] {
                b.extend(if be { i.to_be_bytes() } else { i.to_le_bytes() });
            }
            let m = parse(&b).unwrap();
            assert_eq!(m.positions[1], Vec3::new(2.0, 0.0, 0.0));
            assert_eq!(m.positions[2], Vec3::new(0.0, 3.0, 0.0));
            assert_eq!(m.indices, vec![[0, 1, 2]]);
        }
    }

    #[test]
    fn broken_files_are_errors() {
        assert!(parse(b"ply\nformat ascii 1.0\nelement vertex 1\n").unwrap_err().contains("end_header"));
        let bad = ASCII.replace("4 0 1 2 3", "3 0 1 9");
        assert!(parse(bad.as_bytes()).unwrap_err().contains("does not exist"));
        let huge = ASCII.replace("element vertex 4", "element vertex 99999999999");
        assert!(parse(huge.as_bytes()).unwrap_err().contains("more than the file holds"));
    }
}
