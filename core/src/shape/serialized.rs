//! Mitsuba's native compressed meshes (`.serialized`, format versions 3 and 4).
//!
//! ```xml
//! <shape type="serialized">
//!     <string name="filename" value="meshes.serialized"/>
//!     <integer name="shape_index" value="0"/>         <!-- which mesh of the file; default 0 -->
//!     <boolean name="face_normals" value="false"/>
//!     <boolean name="flip_normals" value="false"/>
//!     <transform name="to_world"> ... </transform>
//! </shape>
//! ```
//!
//! A file is a sequence of meshes, each a little-endian `u16` 0x041C and `u16` version
//! followed by a zlib stream: `u32` flags (0x1 normals, 0x2 uvs, 0x8 colours, 0x1000
//! single, 0x2000 double precision), in version 4 a NUL-terminated name, `u64` vertex
//! and triangle counts, positions, then the optional normals, uvs and colours, then
//! the triangles (`u32` indices, `u64` past 2^32 vertices). The file ends with the
//! offset of every mesh (`u64` in version 4, `u32` in version 3) and a `u32` mesh count,
//! so one mesh is found without decoding the others. Texture coordinates are used as
//! stored (Mitsuba flips v for OBJ only); vertex colours are read past, as Mitsuba
//! 3.9.1 does (its serialized meshes have no `vertex_color` attribute).

use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::math::{Vec2, Vec3};
use std::io::Read;
use std::path::Path;

const MAGIC: u16 = 0x041C;
const HAS_NORMALS: u32 = 0x0001;
const HAS_UVS: u32 = 0x0002;
const HAS_COLORS: u32 = 0x0008;
const DOUBLE: u32 = 0x2000;

/// zlib expands at most ~1032:1; counts promising more data than that are refused
/// before anything is allocated.
const MAX_EXPANSION: u64 = 1100;

/// Mesh `index` of a `.serialized` file.
pub fn decode(bytes: &[u8], index: u32, path: &Path) -> Result<Mesh> {
    parse(bytes, index).map_err(|msg| Error::file(path, format!("cannot read serialized mesh {index}: {msg}")))
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// The file's version (from its first header) and the offset of mesh `index`.
fn locate(b: &[u8], index: u32) -> std::result::Result<(u16, usize), String> {
    let magic = u16_at(b, 0).ok_or("file too short")?;
    if magic != MAGIC {
        return Err(format!("not a serialized mesh file (magic 0x{magic:04x}, expected 0x041c)"));
    }
    let version = u16_at(b, 2).ok_or("file too short")?;
    if version != 3 && version != 4 {
        return Err(format!("unsupported format version {version} (3 and 4 are known)"));
    }
    let count = u32_at(b, b.len().checked_sub(4).ok_or("file too short")?).ok_or("file too short")?;
    if index >= count {
        return Err(format!("shape_index {index} is out of range: the file holds {count} meshes"));
    }
    let entry = if version == 4 { 8 } else { 4 };
    let table = (count as usize).checked_mul(entry).and_then(|t| t.checked_add(4)).ok_or("mesh count too large")?;
    let table_start = b.len().checked_sub(table).ok_or("the offset table is longer than the file")?;
    let at = table_start + index as usize * entry;
    let offset = if version == 4 {
        u64_at(b, at).ok_or("bad offset table")?
    } else {
        u32_at(b, at).ok_or("bad offset table")? as u64
    };
    let offset = usize::try_from(offset).map_err(|_| "offset out of range")?;
    if offset.checked_add(4).is_none_or(|end| end > table_start) {
        return Err(format!("mesh offset {offset} lies outside the file"));
    }
    if u16_at(b, offset) != Some(MAGIC) || u16_at(b, offset + 2) != Some(version) {
        return Err(format!("no mesh header at offset {offset}"));
    }
    Ok((version, offset))
}

struct Stream<R: Read> {
    r: R,
}

impl<R: Read> Stream<R> {
    fn bytes(&mut self, n: usize) -> std::result::Result<Vec<u8>, String> {
        let mut v = vec![0u8; n];
        self.r.read_exact(&mut v).map_err(|e| format!("truncated or corrupt data: {e}"))?;
        Ok(v)
    }
    fn u32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(self.bytes(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(self.bytes(8)?.try_into().unwrap()))
    }
    /// `n` reals (f32 or f64 in the file) as f32.
    fn reals(&mut self, n: usize, double: bool) -> std::result::Result<Vec<f32>, String> {
        let size = if double { 8 } else { 4 };
        let raw = self.bytes(n * size)?;
        Ok(if double {
            raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap()) as f32).collect()
        } else {
            raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
        })
    }
}

fn parse(b: &[u8], index: u32) -> std::result::Result<Mesh, String> {
    let (version, offset) = locate(b, index)?;
    let compressed = &b[offset + 4..];
    let mut s = Stream { r: flate2::read::ZlibDecoder::new(compressed) };
    let flags = s.u32()?;
    if version == 4 {
        // The mesh's name, NUL-terminated (bounded, so a corrupt stream cannot run on).
        let mut len = 0;
        while s.bytes(1)?[0] != 0 {
            len += 1;
            if len > 1 << 16 {
                return Err("mesh name longer than 64 KiB".into());
            }
        }
    }
    let nv = s.u64()?;
    let nf = s.u64()?;
    let real = if flags & DOUBLE != 0 { 8u64 } else { 4 };
    let per_vertex = real
        * (3 + if flags & HAS_NORMALS != 0 { 3 } else { 0 }
            + if flags & HAS_UVS != 0 { 2 } else { 0 }
            + if flags & HAS_COLORS != 0 { 3 } else { 0 });
    let index_size = if nv > u32::MAX as u64 { 8u64 } else { 4 };
    let promised = nv.checked_mul(per_vertex).zip(nf.checked_mul(3 * index_size)).and_then(|(a, c)| a.checked_add(c));
    match promised {
        Some(p) if p <= (compressed.len() as u64).saturating_mul(MAX_EXPANSION) => {}
        _ => return Err(format!("{nv} vertices and {nf} triangles are more than the file can hold")),
    }
    let (nv, nf) = (nv as usize, nf as usize);
    let double = flags & DOUBLE != 0;
    let to_vec3 = |v: Vec<f32>| v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect::<Vec<_>>();
    let positions = to_vec3(s.reals(nv * 3, double)?);
    let normals = if flags & HAS_NORMALS != 0 { Some(to_vec3(s.reals(nv * 3, double)?)) } else { None };
    let uvs = if flags & HAS_UVS != 0 {
        Some(s.reals(nv * 2, double)?.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect())
    } else {
        None
    };
    // Mitsuba 3.9.1 reads serialized colours past too (no `vertex_color` attribute).
    if flags & HAS_COLORS != 0 {
        s.reals(nv * 3, double)?;
    }
    let raw = s.bytes(nf * 3 * index_size as usize)?;
    let idx: Vec<u64> = if index_size == 8 {
        raw.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap())).collect()
    } else {
        raw.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap()) as u64).collect()
    };
    if let Some(bad) = idx.iter().find(|&&i| i >= nv as u64) {
        return Err(format!("a triangle refers to vertex {bad} of {nv}"));
    }
    if nf == 0 {
        return Err("the mesh has no triangles".into());
    }
    let indices = idx.chunks_exact(3).map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect();
    Ok(Mesh { positions, normals, uvs, indices, attributes: Vec::new() })
}

/// One mesh to write: what the format stores.
pub struct WriteMesh<'m> {
    pub name: &'m str,
    pub positions: &'m [[f64; 3]],
    pub normals: Option<&'m [[f64; 3]]>,
    pub uvs: Option<&'m [[f64; 2]]>,
    pub colors: Option<&'m [[f64; 3]]>,
    pub triangles: &'m [[u32; 3]],
}

/// Write meshes as a `.serialized` file of the given version (3 or 4), in single or
/// double precision: the format Mitsuba reads (tests and scene tools use it).
pub fn write(meshes: &[WriteMesh], version: u16, double: bool) -> Vec<u8> {
    use std::io::Write;
    assert!(version == 3 || version == 4);
    let mut out = Vec::new();
    let mut offsets = Vec::new();
    for m in meshes {
        offsets.push(out.len() as u64);
        out.extend_from_slice(&MAGIC.to_le_bytes());
        out.extend_from_slice(&version.to_le_bytes());
        let mut flags = if double { DOUBLE } else { 0x1000 };
        flags |= if m.normals.is_some() { HAS_NORMALS } else { 0 };
        flags |= if m.uvs.is_some() { HAS_UVS } else { 0 };
        flags |= if m.colors.is_some() { HAS_COLORS } else { 0 };
        let mut body = Vec::new();
        body.extend_from_slice(&flags.to_le_bytes());
        if version == 4 {
            body.extend_from_slice(m.name.as_bytes());
            body.push(0);
        }
        body.extend_from_slice(&(m.positions.len() as u64).to_le_bytes());
        body.extend_from_slice(&(m.triangles.len() as u64).to_le_bytes());
        let mut reals = |vals: &mut dyn Iterator<Item = f64>| {
            for v in vals {
                if double {
                    body.extend_from_slice(&v.to_le_bytes());
                } else {
                    body.extend_from_slice(&(v as f32).to_le_bytes());
                }
            }
        };
        reals(&mut m.positions.iter().flatten().copied());
        if let Some(n) = m.normals {
            reals(&mut n.iter().flatten().copied());
        }
        if let Some(uv) = m.uvs {
            reals(&mut uv.iter().flatten().copied());
        }
        if let Some(c) = m.colors {
            reals(&mut c.iter().flatten().copied());
        }
        for i in m.triangles.iter().flatten() {
            body.extend_from_slice(&i.to_le_bytes());
        }
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&body).unwrap();
        out.extend_from_slice(&z.finish().unwrap());
    }
    for o in &offsets {
        if version == 4 {
            out.extend_from_slice(&o.to_le_bytes());
        } else {
            out.extend_from_slice(&(*o as u32).to_le_bytes());
        }
    }
    out.extend_from_slice(&(meshes.len() as u32).to_le_bytes());
    out
}

/// `type="serialized"`. The file is read once however many of its meshes the scene uses.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> Result<super::ShapeGeom> {
    let (path, bytes) = b.read_asset_shared(p, "filename")?;
    let index = p.int_or("shape_index", 0)?;
    let index = u32::try_from(index).map_err(|_| p.err(format!("shape_index must be >= 0, got {index}")))?;
    let mesh = decode(&bytes, index, &path).map_err(|e| e.within(p.loc()))?;
    crate::loader::shapes::finish_file_mesh(p, mesh, &path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(z: f64) -> ([[f64; 3]; 4], [[u32; 3]; 2]) {
        ([[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]], [[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn every_version_and_precision_round_trips_and_meshes_are_found_by_index() {
        let (p0, t0) = quad(0.0);
        let (p1, t1) = quad(2.5);
        let uv = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.25, 0.75]];
        let n = [[0.0, 0.0, 1.0]; 4];
        let c = [[0.5, 0.5, 0.5]; 4];
        for version in [3, 4] {
            for double in [false, true] {
                let bytes = write(
                    &[
                        WriteMesh { name: "a", positions: &p0, normals: None, uvs: None, colors: None, triangles: &t0 },
                        WriteMesh {
                            name: "b",
                            positions: &p1,
                            normals: Some(&n),
                            uvs: Some(&uv),
                            colors: Some(&c),
                            triangles: &t1,
                        },
                    ],
                    version,
                    double,
                );
                let a = decode(&bytes, 0, Path::new("x")).unwrap();
                assert_eq!((a.positions.len(), a.indices.len()), (4, 2));
                assert!(a.normals.is_none() && a.uvs.is_none());
                let m = decode(&bytes, 1, Path::new("x")).unwrap();
                assert_eq!(m.positions[2], Vec3::new(1.0, 1.0, 2.5));
                assert_eq!(m.uvs.as_ref().unwrap()[3], Vec2::new(0.25, 0.75), "uvs as stored");
                assert_eq!(m.normals.as_ref().unwrap()[0], Vec3::Z);
                assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
                let e = decode(&bytes, 2, Path::new("x")).unwrap_err().to_string();
                assert!(e.contains("out of range") && e.contains("2 meshes"), "{e}");
            }
        }
    }

    #[test]
    fn corrupt_files_are_errors_not_panics_or_huge_allocations() {
        let (p, t) = quad(0.0);
        let good = write(
            &[WriteMesh { name: "q", positions: &p, normals: None, uvs: None, colors: None, triangles: &t }],
            4,
            false,
        );
        // Every truncation and every single-byte change: an error or a mesh, never a panic.
        for cut in 0..good.len() {
            let _ = decode(&good[..cut], 0, Path::new("x"));
        }
        for i in 0..good.len() {
            for v in [0u8, 1, 0x7f, 0xff] {
                let mut b = good.clone();
                b[i] = v;
                let _ = decode(&b, 0, Path::new("x"));
            }
        }
        // Counts that promise terabytes are refused before anything is allocated.
        let mut body = Vec::new();
        body.extend_from_slice(&0x1000u32.to_le_bytes());
        body.push(0);
        body.extend_from_slice(&(1u64 << 40).to_le_bytes());
        body.extend_from_slice(&(1u64 << 40).to_le_bytes());
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        std::io::Write::write_all(&mut z, &body).unwrap();
        let mut f = vec![0x1c, 0x04, 4, 0];
        f.extend_from_slice(&z.finish().unwrap());
        f.extend_from_slice(&0u64.to_le_bytes());
        f.extend_from_slice(&1u32.to_le_bytes());
        let e = decode(&f, 0, Path::new("x")).unwrap_err().to_string();
        assert!(e.contains("more than the file can hold"), "{e}");
        let e = decode(b"PK\x03\x04rest", 0, Path::new("x")).unwrap_err().to_string();
        assert!(e.contains("not a serialized mesh file"), "{e}");
    }
}
