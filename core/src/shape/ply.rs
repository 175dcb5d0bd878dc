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
use rayon::prelude::*;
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
        Ok(binary_scalar(b, t, self.format == Format::Be))
    }
}

/// The value of a binary scalar at the start of `b` (which holds at least its size).
#[inline]
fn binary_scalar(b: &[u8], t: Scalar, big_endian: bool) -> f64 {
    let n = t.size();
    let mut a = [0u8; 8];
    a[..n].copy_from_slice(&b[..n]);
    if big_endian {
        a[..n].reverse();
    }
    match t {
        Scalar::I8 => a[0] as i8 as f64,
        Scalar::U8 => a[0] as f64,
        Scalar::I16 => i16::from_le_bytes([a[0], a[1]]) as f64,
        Scalar::U16 => u16::from_le_bytes([a[0], a[1]]) as f64,
        Scalar::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
        Scalar::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
        Scalar::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
        Scalar::F64 => f64::from_le_bytes(a),
    }
}

/// Where each property sits in a record of a binary element whose records all have the
/// same layout (no lists, or lists of the same length in every record, as a triangle
/// mesh's faces): such an element is decoded in parallel, straight from the bytes.
struct FixedLayout {
    stride: usize,
    /// Per property: its offset in the record (a list's: its first item).
    offsets: Vec<usize>,
    /// Per property: a list's length (0 for a scalar).
    list_lens: Vec<usize>,
}

impl FixedLayout {
    /// The layout of `e`'s records starting at `start`, if every record has the first
    /// one's (checked for each record) and the file holds them all.
    fn of(e: &Element, data: &[u8], start: usize, big_endian: bool) -> Option<FixedLayout> {
        let (mut offsets, mut list_lens, mut counts) = (Vec::new(), Vec::new(), Vec::new());
        let mut at = 0;
        for p in &e.props {
            match p {
                Prop::Scalar(_, t) => {
                    offsets.push(at);
                    list_lens.push(0);
                    at += t.size();
                }
                Prop::List(_, ct, it) => {
                    let len = binary_scalar(data.get(start + at..)?.get(..ct.size())?, *ct, big_endian);
                    if !(0.0..=1e6).contains(&len) {
                        return None;
                    }
                    counts.push((at, *ct, len));
                    at += ct.size();
                    offsets.push(at);
                    list_lens.push(len as usize);
                    at += len as usize * it.size();
                }
            }
        }
        let stride = at;
        let body = data.get(start..start.checked_add(stride.checked_mul(e.count)?)?)?;
        if stride == 0 {
            return None;
        }
        let same = |r: &[u8]| counts.iter().all(|&(o, ct, len)| binary_scalar(&r[o..], ct, big_endian) == len);
        if !counts.is_empty() && !body.par_chunks_exact(stride).with_min_len(4096).all(same) {
            return None;
        }
        Some(FixedLayout { stride, offsets, list_lens })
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
    parse_with(bytes, true).map(|(mesh, _)| mesh)
}

/// `fixed_layouts`: decode binary elements of fixed layout in parallel (false only in
/// tests, which check that both ways give the same mesh). Also returns how many
/// elements were decoded so.
fn parse_with(bytes: &[u8], fixed_layouts: bool) -> std::result::Result<(Mesh, usize), String> {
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
    let mut fixed_elements = 0;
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
        let face_lists = e.props.iter().filter(|p| is_index_list(p)).count();
        let fixed = match format {
            _ if !fixed_layouts => None,
            Format::Ascii => None,
            _ if e.name == "face" && face_lists > 1 => None,
            _ => FixedLayout::of(e, bytes, cur.pos, format == Format::Be),
        };
        if let Some(layout) = fixed {
            fixed_elements += 1;
            let records = &bytes[cur.pos..cur.pos + layout.stride * e.count];
            cur.pos += records.len();
            let wanted = Wanted { x: [ix, iy, iz], n: [inx, iny, inz], uv: [iu, iv] };
            let out = Decoded { mesh: &mut mesh, normals: &mut normals, uvs: &mut uvs };
            decode_fixed(e, &layout, records, format == Format::Be, &wanted, &groups, first_attr, out)?;
            continue;
        }
        let mut vals = vec![0.0f64; e.props.len()];
        for _ in 0..e.count {
            let mut list: Vec<u32> = Vec::new();
            for (k, p) in e.props.iter().enumerate() {
                match p {
                    Prop::Scalar(_, t) => vals[k] = cur.read(*t)?,
                    Prop::List(_, ct, it) => {
                        let n = cur.read(*ct)? as usize;
                        let is_face = e.name == "face" && is_index_list(p);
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
    if mesh.indices.par_iter().with_min_len(1 << 14).any(|t| t.iter().any(|&i| i >= nv)) {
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
    Ok((mesh, fixed_elements))
}

/// Whether a face's property is its list of vertex indices.
fn is_index_list(p: &Prop) -> bool {
    matches!(p, Prop::List(n, _, _) if n == "vertex_indices" || n == "vertex_index")
}

/// Which vertex properties hold the position, normal and texture coordinates.
struct Wanted {
    x: [Option<usize>; 3],
    n: [Option<usize>; 3],
    uv: [Option<usize>; 2],
}

/// What the elements are decoded into.
struct Decoded<'m> {
    mesh: &'m mut Mesh,
    normals: &'m mut Vec<Vec3>,
    uvs: &'m mut Vec<Vec2>,
}

/// A binary element of fixed layout, decoded in parallel into what the record by record
/// loop of `parse` makes of it (the same values and errors).
#[allow(clippy::too_many_arguments)]
fn decode_fixed(
    e: &Element,
    layout: &FixedLayout,
    records: &[u8],
    big_endian: bool,
    wanted: &Wanted,
    groups: &[(String, Vec<usize>)],
    first_attr: usize,
    out: Decoded,
) -> std::result::Result<(), String> {
    const MIN_RECORDS: usize = 4096;
    let stride = layout.stride;
    // A scalar property's value (a list read as a scalar is 0, as in the record loop).
    let value = |r: &[u8], k: usize| match e.props[k] {
        Prop::Scalar(_, t) => binary_scalar(&r[layout.offsets[k]..], t, big_endian),
        Prop::List(..) => 0.0,
    };
    let recs = || records.par_chunks_exact(stride).with_min_len(MIN_RECORDS);
    let mut fan = 0;
    if e.name == "vertex" {
        let [Some(x), Some(y), Some(z)] = wanted.x else {
            return if e.count > 0 { Err("vertex without x, y, z".into()) } else { Ok(()) };
        };
        let vec3 =
            |r: &[u8], [a, b, c]: [usize; 3]| Vec3::new(value(r, a) as f32, value(r, b) as f32, value(r, c) as f32);
        out.mesh.positions.par_extend(recs().map(|r| vec3(r, [x, y, z])));
        if let [Some(a), Some(b), Some(c)] = wanted.n {
            out.normals.par_extend(recs().map(|r| vec3(r, [a, b, c])));
        }
        if let [Some(a), Some(b)] = wanted.uv {
            out.uvs.par_extend(recs().map(|r| Vec2::new(value(r, a) as f32, value(r, b) as f32)));
        }
    } else if e.name == "face" {
        let list = e.props.iter().position(is_index_list);
        if let Some(li) = list.filter(|&li| layout.list_lens[li] >= 3) {
            let Prop::List(_, _, it) = e.props[li] else { unreachable!("a list") };
            let (at, len) = (layout.offsets[li], layout.list_lens[li]);
            let corner = move |r: &[u8], j: usize| binary_scalar(&r[at + j * it.size()..], it, big_endian);
            if recs().any(|r| (0..len).any(|j| corner(r, j) < 0.0)) {
                return Err("negative vertex index".into());
            }
            fan = len - 2;
            // Triangle t of the fans: record t / fan, corners 0, k, k + 1.
            out.mesh.indices.par_extend((0..e.count * fan).into_par_iter().with_min_len(MIN_RECORDS).map(|t| {
                let (r, k) = (&records[t / fan * stride..], t % fan + 1);
                [corner(r, 0) as u32, corner(r, k) as u32, corner(r, k + 1) as u32]
            }));
        }
    }
    // One value per vertex, or per triangle of this face's fan (attributes are rare).
    let copies = if e.name == "face" { fan } else { 1 };
    for (g, (_, fields)) in groups.iter().enumerate() {
        let data = &mut out.mesh.attributes[first_attr + g].data;
        for r in records.chunks_exact(stride) {
            for _ in 0..copies {
                data.extend(fields.iter().map(|&f| value(r, f) as f32));
            }
        }
    }
    Ok(())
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

    /// A binary PLY of `verts` vertices (double positions, float normals, ushort uvs, a
    /// custom 3-channel attribute) and `faces` polygons of `sides` corners (`mixed`: every
    /// third a triangle), with an element of another name between them and a per-face
    /// value; `bad_index` makes one index negative.
    fn binary_ply(be: bool, verts: usize, faces: usize, sides: usize, mixed: bool, bad_index: bool) -> Vec<u8> {
        let fmt = if be { "binary_big_endian" } else { "binary_little_endian" };
        let mut b = format!(
            "ply\nformat {fmt} 1.0\nelement vertex {verts}\nproperty double x\nproperty double y\nproperty double z\n\
             property float nx\nproperty float ny\nproperty float nz\nproperty ushort u\nproperty ushort v\n\
             property float wind_x\nproperty float wind_y\nproperty float wind_z\n\
             element extra 2\nproperty int a\nproperty list uchar short b\n\
             element face {faces}\nproperty list uchar int vertex_indices\nproperty char weight_x\nend_header\n"
        )
        .into_bytes();
        macro_rules! push {
            ($b:expr, $v:expr) => {
                $b.extend(if be { $v.to_be_bytes().to_vec() } else { $v.to_le_bytes().to_vec() })
            };
        }
        for i in 0..verts {
            let f = i as f64;
            for v in [f.sin(), (f * 0.3).cos(), f * 0.01] {
                push!(b, v);
            }
            for v in [0.0f32, (f as f32).sin(), 1.0] {
                push!(b, v);
            }
            push!(b, (i * 7 % 65536) as u16);
            push!(b, (i * 13 % 65536) as u16);
            for v in [f as f32, -(f as f32), 0.5] {
                push!(b, v);
            }
        }
        for k in 0..2i32 {
            push!(b, k);
            b.push(2);
            push!(b, -3i16);
            push!(b, 4i16);
        }
        for i in 0..faces {
            let n = if mixed && i % 3 == 0 { 3 } else { sides };
            b.push(n as u8);
            for j in 0..n {
                let v = ((i * 5 + j * 11) % verts) as i32;
                push!(b, if bad_index && i == faces / 2 && j == 1 { -1 } else { v });
            }
            b.push((i % 100) as u8);
        }
        b
    }

    #[test]
    fn fixed_layouts_decode_in_parallel_to_the_same_mesh_as_record_by_record() {
        let same = |a: &Mesh, b: &Mesh| {
            assert_eq!(a.positions, b.positions);
            assert_eq!(a.normals, b.normals);
            assert_eq!(a.uvs, b.uvs);
            assert_eq!(a.indices, b.indices);
            assert_eq!(a.attributes.len(), b.attributes.len());
            for (x, y) in a.attributes.iter().zip(&b.attributes) {
                assert_eq!((&x.name, x.per_face, x.channels, &x.data), (&y.name, y.per_face, y.channels, &y.data));
            }
        };
        for be in [false, true] {
            // More records than a parallel piece, so that the pieces are joined.
            for (sides, mixed) in [(3, false), (4, false), (5, true)] {
                let bytes = binary_ply(be, 9000, 20000, sides, mixed, false);
                let (fast, fixed) = parse_with(&bytes, true).unwrap();
                let (slow, none) = parse_with(&bytes, false).unwrap();
                same(&fast, &slow);
                // Vertices and the other element always; faces when all have one length.
                assert_eq!((fixed, none), (if mixed { 2 } else { 3 }, 0));
                // Faces 0, 3, 6, ... are the triangles of a mixed file.
                let triangles = if mixed { 20000usize.div_ceil(3) } else { 0 };
                let fans = triangles + (20000 - triangles) * (sides - 2);
                assert_eq!(fast.indices.len(), fans, "{sides} sides, mixed {mixed}");
                assert_eq!(
                    fast.attributes.iter().map(|a| a.name.as_str()).collect::<Vec<_>>(),
                    ["vertex_wind", "face_weight"]
                );
                assert_eq!(fast.attributes[1].data.len(), fans, "a face's value on each triangle of its fan");
                assert!(fast.normals.is_some() && fast.uvs.is_some());
                // Every value read as stored: a vertex's position and uv, a face's corners.
                assert_eq!(fast.positions[10], Vec3::new(10f64.sin() as f32, 3f64.cos() as f32, 0.1));
                assert_eq!(fast.uvs.as_ref().unwrap()[10], Vec2::new(70.0, 130.0));
                if !mixed {
                    assert_eq!(fast.indices[(sides - 2) * 7], [35, 46, 57], "face 7's first triangle");
                }
            }
            let bad = binary_ply(be, 9000, 20000, 3, false, true);
            for fixed in [true, false] {
                assert_eq!(parse_with(&bad, fixed).err().unwrap(), "negative vertex index");
            }
            // Cut short: the layout no longer fits the file, and the record loop says so.
            let whole = binary_ply(be, 9000, 20000, 3, false, false);
            assert_eq!(parse_with(&whole[..whole.len() - 5], true).err().unwrap(), "unexpected end of file");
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
