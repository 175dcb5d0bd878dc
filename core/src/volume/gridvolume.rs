//! A voxel grid read from Mitsuba's binary `.vol` format.
//!
//! ```xml
//! <volume type="gridvolume" name="sigma_t">
//!     <string name="filename" value="smoke.vol"/>
//!     <string name="filter_type" value="trilinear"/>   <!-- or "nearest" -->
//!     <boolean name="use_grid_bbox" value="false"/>   <!-- true: the file's box -->
//!     <transform name="to_world"> ... </transform>    <!-- maps the unit cube -->
//! </volume>
//! ```
//! The file: `VOL`, version 3, encoding 1 (float32), x, y, z resolution and channel
//! count (1 or 3) as little-endian int32, the bounding box (six float32), then the
//! values with x fastest. Voxel values sit at voxel centres; lookups clamp at the
//! borders, and the grid is zero outside its box.

use crate::math::{Spectrum, Vec3};

#[derive(Debug)]
pub struct GridVolume {
    pub res: [usize; 3],
    pub channels: usize,
    pub data: Vec<f32>,
    /// World to the grid's unit cube.
    to_local: glam::Mat4,
    pub bounds: (Vec3, Vec3),
    pub max: Spectrum,
    trilinear: bool,
}

/// Largest grid accepted (voxels x channels), so that a hostile header cannot ask for
/// an unbounded allocation: 2^31 values, 8 GiB.
const MAX_VALUES: u64 = 1 << 31;

/// A parsed `.vol` file.
pub struct VolFile {
    pub res: [usize; 3],
    pub channels: usize,
    pub bbox: (Vec3, Vec3),
    pub data: Vec<f32>,
}

/// Parse a `.vol` file (every value checked finite and not negative).
pub fn parse(bytes: &[u8]) -> Result<VolFile, String> {
    if bytes.len() < 48 || &bytes[0..3] != b"VOL" {
        return Err("not a Mitsuba volume file (no VOL header)".into());
    }
    if bytes[3] != 3 {
        return Err(format!("volume file version {} (only version 3 is supported)", bytes[3]));
    }
    let int = |o: usize| i32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let float = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    if int(4) != 1 {
        return Err(format!("volume encoding {} (only 1, float32, is supported)", int(4)));
    }
    let (x, y, z, c) = (int(8), int(12), int(16), int(20));
    if x <= 0 || y <= 0 || z <= 0 || !(c == 1 || c == 3) {
        return Err(format!("bad volume shape {x} x {y} x {z} with {c} channels (1 or 3)"));
    }
    let count = x as u64 * y as u64 * z as u64 * c as u64;
    if count > MAX_VALUES {
        return Err(format!("volume of {count} values is larger than kestrel accepts ({MAX_VALUES})"));
    }
    let need = 48 + count as usize * 4;
    if bytes.len() < need {
        return Err(format!("volume file truncated: {} bytes, its header says {need}", bytes.len()));
    }
    let bmin = Vec3::new(float(24), float(28), float(32));
    let bmax = Vec3::new(float(36), float(40), float(44));
    let data: Vec<f32> = bytes[48..need].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
    if let Some(v) = data.iter().find(|v| !v.is_finite() || **v < 0.0) {
        return Err(format!("volume holds a value that is negative or not finite ({v})"));
    }
    Ok(VolFile { res: [x as usize, y as usize, z as usize], channels: c as usize, bbox: (bmin, bmax), data })
}

impl GridVolume {
    fn voxel(&self, x: usize, y: usize, z: usize) -> Spectrum {
        let i = ((z * self.res[1] + y) * self.res[0] + x) * self.channels;
        if self.channels == 1 {
            Spectrum::splat(self.data[i])
        } else {
            Spectrum::new(self.data[i], self.data[i + 1], self.data[i + 2])
        }
    }

    pub fn eval(&self, p: Vec3) -> Spectrum {
        let l = self.to_local.transform_point3(p);
        if !(l.cmpge(Vec3::ZERO).all() && l.cmple(Vec3::ONE).all()) {
            return Spectrum::ZERO;
        }
        let res = Vec3::new(self.res[0] as f32, self.res[1] as f32, self.res[2] as f32);
        let last = [self.res[0] - 1, self.res[1] - 1, self.res[2] - 1];
        if !self.trilinear {
            let q = (l * res).floor();
            let i = [0, 1, 2].map(|k| (q[k].max(0.0) as usize).min(last[k]));
            return self.voxel(i[0], i[1], i[2]);
        }
        let q = l * res - Vec3::splat(0.5);
        let f = q - q.floor();
        let base = q.floor();
        let idx = |k: usize, o: i64| ((base[k] as i64 + o).clamp(0, last[k] as i64)) as usize;
        let mut v = Spectrum::ZERO;
        for dz in 0..2 {
            for dy in 0..2 {
                for dx in 0..2 {
                    let w = (if dx == 1 { f.x } else { 1.0 - f.x })
                        * (if dy == 1 { f.y } else { 1.0 - f.y })
                        * (if dz == 1 { f.z } else { 1.0 - f.z });
                    if w > 0.0 {
                        v += self.voxel(idx(0, dx), idx(1, dy), idx(2, dz)) * w;
                    }
                }
            }
        }
        v
    }
}

/// `type="gridvolume"`; a file several volumes read is parsed for each (they may map
/// it differently).
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Volume> {
    let (path, bytes) = b.read_asset(p, "filename")?;
    let VolFile { res, channels, bbox, data } =
        parse(&bytes).map_err(|e| crate::Error::at(p.loc(), format!("{}: {e}", path.display())))?;
    let trilinear = match p.string_or("filter_type", "trilinear")? {
        "trilinear" => true,
        "nearest" => false,
        o => return Err(p.err(format!("filter_type '{o}' (use trilinear or nearest)"))),
    };
    let mut to_world = crate::loader::shapes::to_world(p)?.as_mat4();
    if p.bool_or("use_grid_bbox", false)? {
        let (lo, hi) = bbox;
        to_world = to_world * glam::Mat4::from_translation(lo) * glam::Mat4::from_scale(hi - lo);
    }
    if p.string("wrap_mode")?.is_some_and(|(w, _)| w != "clamp") {
        return Err(p.err("only wrap_mode 'clamp' is supported for volumes"));
    }
    p.bool_or("raw", false)?;
    if !to_world.is_finite() || to_world.determinant().abs() < 1e-30 {
        return Err(p.err("to_world collapses the volume (zero size or not finite)"));
    }
    let corners: Vec<Vec3> = (0..8)
        .map(|i| to_world.transform_point3(Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, (i >> 2) as f32)))
        .collect();
    let lo = corners.iter().fold(Vec3::splat(f32::INFINITY), |a, c| a.min(*c));
    let hi = corners.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, c| a.max(*c));
    let mut max = Spectrum::ZERO;
    for v in data.chunks_exact(channels) {
        max = max.max(if channels == 1 { Spectrum::splat(v[0]) } else { Spectrum::new(v[0], v[1], v[2]) });
    }
    Ok(super::Volume::Grid(std::sync::Arc::new(GridVolume {
        res,
        channels,
        data,
        to_local: to_world.inverse(),
        bounds: (lo, hi),
        max,
        trilinear,
    })))
}
