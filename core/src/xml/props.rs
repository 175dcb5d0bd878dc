//! Typed, tracked access to a plugin's properties. Every property or nested object
//! that no plugin reads is an error at `finish`, as in Mitsuba, except the
//! display-only names in [`IGNORED`].

use super::Node;
use crate::error::{Error, Loc, Result};
use crate::math::{DMat4, DVec3, Spectrum, Vec3};
use std::cell::Cell;
use std::collections::HashMap;

pub const PROPERTY_TAGS: &[&str] =
    &["float", "integer", "boolean", "string", "rgb", "spectrum", "point", "vector", "transform"];
pub const OBJECT_TAGS: &[&str] =
    &["bsdf", "emitter", "shape", "texture", "sensor", "film", "rfilter", "sampler", "integrator", "ref"];

/// Properties that only affect how Mitsuba stores or shows files, read and ignored.
pub const IGNORED: &[(&str, &str)] = &[
    ("film", "file_format"),
    ("film", "component_format"),
    ("film", "banner"),
    ("film", "high_quality_edges"),
    ("sensor", "shutter_open"),
    ("sensor", "shutter_close"),
];

/// Map from `id` to the element that declares it.
pub type Ids<'a> = HashMap<String, &'a Node>;

pub struct Plugin<'a> {
    pub node: &'a Node,
    ids: &'a Ids<'a>,
    used: Vec<Cell<bool>>,
}

/// Where a texture-valued parameter comes from.
pub enum TexSource<'a> {
    Constant(Spectrum, Loc),
    Node(&'a Node),
}

pub fn parse_floats(s: &str, loc: &Loc, what: &str) -> Result<Vec<f64>> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            let v: f64 = t.parse().map_err(|_| Error::at(loc, format!("{what}: '{t}' is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::at(loc, format!("{what}: {t} is not a finite number")))
            }
        })
        .collect()
}

impl<'a> Plugin<'a> {
    pub fn new(node: &'a Node, ids: &'a Ids<'a>) -> Self {
        let used = node.children.iter().map(|_| Cell::new(false)).collect();
        Plugin { node, ids, used }
    }
    pub fn loc(&self) -> &Loc {
        &self.node.loc
    }
    pub fn ty(&self) -> Result<&'a str> {
        self.node.req_attr("type")
    }
    pub fn err(&self, msg: impl Into<String>) -> Error {
        Error::at(&self.node.loc, format!("{}: {}", self.node.describe(), msg.into()))
    }

    fn find(&self, name: &str) -> Result<Option<&'a Node>> {
        let mut found: Option<&'a Node> = None;
        for (i, c) in self.node.children.iter().enumerate() {
            if c.attr("name") == Some(name) {
                if found.is_some() {
                    return Err(Error::at(&c.loc, format!("property '{name}' is given twice")));
                }
                self.used[i].set(true);
                found = Some(c);
            }
        }
        Ok(found)
    }

    fn value_of<'n>(&self, node: &'n Node) -> Result<&'n str> {
        node.req_attr("value")
    }

    fn expect_tag(node: &Node, tags: &[&str], name: &str) -> Result<()> {
        if tags.contains(&node.tag.as_str()) {
            Ok(())
        } else {
            Err(Error::at(&node.loc, format!("property '{name}' must be <{}>, not <{}>", tags[0], node.tag)))
        }
    }

    pub fn float(&self, name: &str) -> Result<Option<f32>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        Self::expect_tag(n, &["float", "integer"], name)?;
        if n.tag == "integer" {
            return self.int(name).map(|v| v.map(|i| i as f32));
        }
        let v = parse_floats(self.value_of(n)?, &n.loc, name)?;
        if v.len() != 1 {
            return Err(Error::at(&n.loc, format!("'{name}' needs one number")));
        }
        Ok(Some(v[0] as f32))
    }
    pub fn float_or(&self, name: &str, default: f32) -> Result<f32> {
        Ok(self.float(name)?.unwrap_or(default))
    }
    pub fn int(&self, name: &str) -> Result<Option<i64>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        Self::expect_tag(n, &["integer"], name)?;
        let s = self.value_of(n)?.trim();
        s.parse::<i64>().map(Some).map_err(|_| Error::at(&n.loc, format!("'{name}': '{s}' is not an integer")))
    }
    pub fn int_or(&self, name: &str, default: i64) -> Result<i64> {
        Ok(self.int(name)?.unwrap_or(default))
    }
    pub fn bool_or(&self, name: &str, default: bool) -> Result<bool> {
        let Some(n) = self.find(name)? else { return Ok(default) };
        Self::expect_tag(n, &["boolean"], name)?;
        match self.value_of(n)?.trim() {
            "true" | "1" => Ok(true),
            "false" | "0" => Ok(false),
            s => Err(Error::at(&n.loc, format!("'{name}': '{s}' is not true or false"))),
        }
    }
    pub fn string(&self, name: &str) -> Result<Option<(&'a str, &'a Loc)>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        Self::expect_tag(n, &["string"], name)?;
        Ok(Some((n.req_attr("value")?, &n.loc)))
    }
    pub fn string_or(&self, name: &str, default: &'a str) -> Result<&'a str> {
        Ok(self.string(name)?.map(|(s, _)| s).unwrap_or(default))
    }
    pub fn point(&self, name: &str) -> Result<Option<Vec3>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        Self::expect_tag(n, &["point", "vector"], name)?;
        Ok(Some(xyz_of(n, 0.0)?.as_vec3()))
    }
    /// A colour: `<rgb>`, `<spectrum>` (uniform or wavelength:value list) or `<float>`.
    pub fn color(&self, name: &str) -> Result<Option<Spectrum>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        color_of(n, name, self.node.tag == "emitter").map(Some)
    }
    pub fn transform(&self, name: &str) -> Result<Option<DMat4>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        Self::expect_tag(n, &["transform"], name)?;
        parse_transform(n).map(Some)
    }
    /// A texture-valued parameter: a colour property, a nested `<texture>`, or a `<ref>`.
    pub fn texture(&self, name: &str) -> Result<Option<TexSource<'a>>> {
        let Some(n) = self.find(name)? else { return Ok(None) };
        match n.tag.as_str() {
            "texture" => Ok(Some(TexSource::Node(n))),
            "ref" => {
                let target = self.resolve_ref(n)?;
                if target.tag != "texture" {
                    return Err(Error::at(&n.loc, format!("'{name}' refers to a <{}>, not a texture", target.tag)));
                }
                Ok(Some(TexSource::Node(target)))
            }
            _ => Ok(Some(TexSource::Constant(color_of(n, name, self.node.tag == "emitter")?, n.loc.clone()))),
        }
    }

    /// The child named `name` (a property or a nested object), a `<ref>` resolved to
    /// what it names, marked as read.
    pub fn named(&self, name: &str) -> Result<Option<&'a Node>> {
        match self.find(name)? {
            Some(n) if n.tag == "ref" => self.resolve_ref(n).map(Some),
            other => Ok(other),
        }
    }

    pub fn resolve_ref(&self, n: &'a Node) -> Result<&'a Node> {
        let id = n.req_attr("id")?;
        self.ids.get(id).copied().ok_or_else(|| Error::at(&n.loc, format!("<ref id=\"{id}\">: no object has this id")))
    }

    /// Unnamed nested objects of the given kind (inline or by `<ref>`), marked as read.
    pub fn objects(&self, tag: &str) -> Result<Vec<&'a Node>> {
        let mut out = Vec::new();
        for (i, c) in self.node.children.iter().enumerate() {
            // Nested objects may carry a name (Mitsuba ignores it for these slots).
            if c.tag == tag && (c.attr("name").is_none() || tag != "texture") {
                self.used[i].set(true);
                out.push(c);
            } else if c.tag == "ref" && (c.attr("name").is_none() || tag != "texture") {
                let target = self.resolve_ref(c)?;
                if target.tag == tag {
                    self.used[i].set(true);
                    out.push(target);
                }
            }
        }
        Ok(out)
    }
    /// At most one nested object of a kind.
    pub fn object(&self, tag: &str) -> Result<Option<&'a Node>> {
        let v = self.objects(tag)?;
        if v.len() > 1 {
            return Err(Error::at(&v[1].loc, format!("{} takes one <{tag}>, found {}", self.node.describe(), v.len())));
        }
        Ok(v.into_iter().next())
    }

    /// Error on the first child that nothing read.
    pub fn finish(self) -> Result<()> {
        for (i, c) in self.node.children.iter().enumerate() {
            if self.used[i].get() {
                continue;
            }
            let name = c.attr("name").unwrap_or("");
            if IGNORED.iter().any(|(t, n)| *t == self.node.tag && *n == name) {
                continue;
            }
            let what = if PROPERTY_TAGS.contains(&c.tag.as_str()) {
                format!("property '{name}' (<{}>) is not used by {}", c.tag, self.node.describe())
            } else if OBJECT_TAGS.contains(&c.tag.as_str()) {
                format!("{} is not supported inside {}", c.describe(), self.node.describe())
            } else {
                format!("unknown element <{}> inside {}", c.tag, self.node.describe())
            };
            return Err(Error::at(&c.loc, what));
        }
        Ok(())
    }
}

/// x/y/z attributes or `value="x, y, z"` (one value broadcasts for scale-like uses).
pub fn xyz_of(n: &Node, default: f64) -> Result<DVec3> {
    if let Some(v) = n.attr("value") {
        let f = parse_floats(v, &n.loc, &n.tag)?;
        return match f.len() {
            1 => Ok(DVec3::splat(f[0])),
            3 => Ok(DVec3::new(f[0], f[1], f[2])),
            k => Err(Error::at(&n.loc, format!("<{}> needs 3 values, got {k}", n.tag))),
        };
    }
    let get = |k: &str| -> Result<f64> {
        match n.attr(k) {
            None => Ok(default),
            Some(s) => {
                let f = parse_floats(s, &n.loc, k)?;
                if f.len() != 1 {
                    return Err(Error::at(&n.loc, format!("attribute '{k}' needs one number")));
                }
                Ok(f[0])
            }
        }
    };
    Ok(DVec3::new(get("x")?, get("y")?, get("z")?))
}

fn color_of(n: &Node, name: &str, emission: bool) -> Result<Spectrum> {
    match n.tag.as_str() {
        "rgb" => {
            let f = parse_floats(n.req_attr("value")?, &n.loc, name)?;
            match f.len() {
                1 => Ok(Spectrum::splat(f[0] as f32)),
                3 => Ok(Spectrum::new(f[0] as f32, f[1] as f32, f[2] as f32)),
                k => Err(Error::at(&n.loc, format!("'{name}': <rgb> needs 3 values, got {k}"))),
            }
        }
        "float" | "integer" => {
            let f = parse_floats(n.req_attr("value")?, &n.loc, name)?;
            if f.len() != 1 {
                return Err(Error::at(&n.loc, format!("'{name}' needs one number")));
            }
            Ok(Spectrum::splat(f[0] as f32))
        }
        "spectrum" if n.attr("type").is_some() => crate::spectrum::spectrum_plugin(n, emission),
        "spectrum" => crate::spectrum::parse_spectrum_in(n.req_attr("value")?, &n.loc, emission),
        other => {
            Err(Error::at(&n.loc, format!("'{name}' must be a colour (<rgb>, <spectrum> or <float>), not <{other}>")))
        }
    }
}

/// A `<transform>`: its operations applied in document order (each one after the last).
pub fn parse_transform(n: &Node) -> Result<DMat4> {
    let mut m = DMat4::IDENTITY;
    for op in &n.children {
        let t = match op.tag.as_str() {
            "translate" => {
                op.check_attrs(&["x", "y", "z", "value"])?;
                DMat4::from_translation(xyz_of(op, 0.0)?)
            }
            "scale" => {
                op.check_attrs(&["x", "y", "z", "value"])?;
                DMat4::from_scale(xyz_of(op, 1.0)?)
            }
            "rotate" => {
                op.check_attrs(&["x", "y", "z", "value", "angle"])?;
                let angle = op.req_attr("angle")?;
                let a = parse_floats(angle, &op.loc, "angle")?;
                if a.len() != 1 {
                    return Err(Error::at(&op.loc, "rotate needs one angle (degrees)"));
                }
                let axis = xyz_of(op, 0.0)?;
                if axis.length_squared() == 0.0 {
                    return Err(Error::at(&op.loc, "rotate needs a non-zero axis"));
                }
                if (axis.length() - 1.0).abs() > 1e-6 {
                    tracing::warn!(at = %op.loc, axis = ?axis, "rotate: the axis is not unit length; used as given, as Mitsuba 3 does (the matrix also scales and shears)");
                }
                mitsuba_rotate(axis, a[0].to_radians())
            }
            "matrix" => {
                op.check_attrs(&["value"])?;
                let f = parse_floats(op.req_attr("value")?, &op.loc, "matrix")?;
                match f.len() {
                    16 => DMat4::from_cols_array(&[
                        f[0], f[4], f[8], f[12], f[1], f[5], f[9], f[13], f[2], f[6], f[10], f[14], f[3], f[7], f[11],
                        f[15],
                    ]),
                    9 => DMat4::from_cols_array(&[
                        f[0], f[3], f[6], 0.0, f[1], f[4], f[7], 0.0, f[2], f[5], f[8], 0.0, 0.0, 0.0, 0.0, 1.0,
                    ]),
                    k => return Err(Error::at(&op.loc, format!("matrix needs 16 (or 9) values, got {k}"))),
                }
            }
            "lookat" => {
                op.check_attrs(&["origin", "target", "up"])?;
                let get = |k: &str| -> Result<DVec3> {
                    let f = parse_floats(op.req_attr(k)?, &op.loc, k)?;
                    if f.len() != 3 {
                        return Err(Error::at(&op.loc, format!("lookat '{k}' needs 3 values")));
                    }
                    Ok(DVec3::new(f[0], f[1], f[2]))
                };
                let origin = get("origin")?;
                let target = get("target")?;
                let up = op.attr("up").map(|_| get("up")).transpose()?.unwrap_or(DVec3::Y);
                look_at(origin, target, up).ok_or_else(|| {
                    Error::at(&op.loc, "lookat: origin equals target, or up is parallel to the view direction")
                })?
            }
            other => return Err(Error::at(&op.loc, format!("unknown transform operation <{other}>"))),
        };
        m = t * m;
    }
    if !m.is_finite() {
        return Err(Error::at(&n.loc, "transform is not finite"));
    }
    Ok(m)
}

/// Mitsuba 3's `Transform4f::rotate`: `c I + (1 - c) a a^T + s [a]x`, with the axis
/// as given. For a unit axis this is the rotation; for any other it is what Mitsuba's
/// renders show, so kestrel builds the same matrix.
pub fn mitsuba_rotate(a: DVec3, angle: f64) -> DMat4 {
    let (s, c) = angle.sin_cos();
    let k = 1.0 - c;
    DMat4::from_cols(
        glam::DVec4::new(k * a.x * a.x + c, k * a.x * a.y + s * a.z, k * a.x * a.z - s * a.y, 0.0),
        glam::DVec4::new(k * a.y * a.x - s * a.z, k * a.y * a.y + c, k * a.y * a.z + s * a.x, 0.0),
        glam::DVec4::new(k * a.z * a.x + s * a.y, k * a.z * a.y - s * a.x, k * a.z * a.z + c, 0.0),
        glam::DVec4::W,
    )
}

/// Mitsuba's `Transform4f::look_at`: columns left, up, forward, origin.
pub fn look_at(origin: DVec3, target: DVec3, up: DVec3) -> Option<DMat4> {
    let dir = (target - origin).try_normalize()?;
    let left = up.cross(dir).try_normalize()?;
    let new_up = dir.cross(left);
    Some(DMat4::from_cols(left.extend(0.0), new_up.extend(0.0), dir.extend(0.0), origin.extend(1.0)))
}
