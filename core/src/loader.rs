//! Building a [`Scene`] from the XML tree, plugin by plugin, with Mitsuba 3's
//! parameter names and defaults.

use crate::bsdf::fresnel::{lookup_conductor, lookup_ior};
use crate::bsdf::microfacet::{Microfacet, MicrofacetType};
use crate::bsdf::{
    Bsdf, Conductor, Dielectric, Diffuse, Plastic, RoughConductor, RoughDielectric, RoughPlastic, ThinDielectric,
    TwoSided,
};
use crate::camera::{fov_x_degrees, Camera};
use crate::emitter::{AreaLight, ConstantLight, DirectionalLight, Emitter, Envmap, PointLight, SpotLight};
use crate::error::{Error, Result};
use crate::film::{Filter, Rect};
use crate::math::{DMat4, Mat3, Spectrum, Vec3};
use crate::resolver::Resolver;
use crate::sampler::SamplerKind;
use crate::scene::{FilmSpec, IntegratorKind, IntegratorSpec, Scene};
use crate::shape::{cube, disk::Disk, obj, ply, rectangle, sphere::Sphere, Geometry, Shape, ShapeGeom};
use crate::texture::{bitmap::Wrap, Bitmap, Checkerboard, Texture};
use crate::xml::props::{Ids, Plugin, TexSource};
use crate::xml::{self, Node, Params};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// What the command line (or a job) may override.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// `-D key=value`.
    pub params: Params,
    /// `-i NAME`: replaces the type of the scene's integrator.
    pub integrator: Option<String>,
    /// `-s N`: replaces the sampler's sample_count.
    pub spp: Option<u32>,
    /// `--seed N`: replaces the sampler's seed.
    pub seed: Option<u64>,
    /// `--sampler NAME`: replaces the kind of the scene's sampler.
    pub sampler: Option<SamplerKind>,
}

/// A sampler named on the command line: `independent` or `sobol`.
pub fn parse_sampler(name: &str) -> Result<SamplerKind> {
    match name {
        "independent" => Ok(SamplerKind::Independent),
        "sobol" => Ok(SamplerKind::Sobol),
        o => Err(Error::Params(format!("unknown sampler '{o}' (independent or sobol)"))),
    }
}

pub const INTEGRATORS: &[&str] = &["path", "direct", "direct_bsdf"];
const MAX_DEPTH_CAP: u32 = 64;

pub fn load_file(path: &Path, opts: &LoadOptions) -> Result<Scene> {
    let mut resolver = Resolver::for_scene(path);
    let root = xml::parse_file(path, &opts.params, &mut resolver)?;
    build(&root, &resolver, opts)
}

/// Load scene text as if it were the file at `path` (tests, farm bundles).
pub fn load_str(text: &str, path: &Path, opts: &LoadOptions) -> Result<Scene> {
    let mut resolver = Resolver::for_scene(path);
    let root = xml::parse_str(text, path, &opts.params, &mut resolver)?;
    build(&root, &resolver, opts)
}

fn collect_ids<'a>(n: &'a Node, ids: &mut Ids<'a>) -> Result<()> {
    if n.tag != "ref" {
        if let Some(id) = n.attr("id") {
            if let Some(prev) = ids.insert(id.to_string(), n) {
                return Err(Error::at(&n.loc, format!("id '{id}' is already used at {}", prev.loc)));
            }
        }
    }
    for c in &n.children {
        collect_ids(c, ids)?;
    }
    Ok(())
}

struct Builder<'a> {
    ids: &'a Ids<'a>,
    resolver: &'a Resolver,
    bsdfs: Vec<Bsdf>,
    bsdf_cache: HashMap<usize, u32>,
    images: HashMap<(std::path::PathBuf, bool), Arc<crate::imageio::RgbImage>>,
    emitters: Vec<Emitter>,
    shapes: Vec<Shape>,
    environment: Option<u32>,
}

fn node_key(n: &Node) -> usize {
    n as *const Node as usize
}

fn build(root: &Node, resolver: &Resolver, opts: &LoadOptions) -> Result<Scene> {
    let mut ids = Ids::new();
    collect_ids(root, &mut ids)?;
    let mut b = Builder {
        ids: &ids,
        resolver,
        bsdfs: Vec::new(),
        bsdf_cache: HashMap::new(),
        images: HashMap::new(),
        emitters: Vec::new(),
        shapes: Vec::new(),
        environment: None,
    };
    let mut integrator_node = None;
    let mut sensor_node = None;
    for c in &root.children {
        match c.tag.as_str() {
            "integrator" => {
                if integrator_node.replace(c).is_some() {
                    return Err(Error::at(&c.loc, "more than one <integrator>"));
                }
            }
            "sensor" => {
                if sensor_node.is_some() {
                    tracing::warn!(at = %c.loc, "more than one sensor: rendering the first, as Mitsuba does");
                } else {
                    sensor_node = Some(c);
                }
            }
            "shape" => b.shape(c)?,
            "bsdf" => {
                b.bsdf(c)?;
            }
            "texture" => {
                b.texture(TexSource::Node(c), false)?;
            }
            "emitter" => b.emitter(c, None)?,
            "medium" | "phase" | "volume" => {
                return Err(Error::at(&c.loc, format!("{}: participating media are not supported", c.describe())))
            }
            t if xml::props::PROPERTY_TAGS.contains(&t) => {
                return Err(Error::at(&c.loc, format!("<{t}> cannot stand directly inside <scene>")))
            }
            t => return Err(Error::at(&c.loc, format!("unknown element <{t}>"))),
        }
    }
    let sensor_node = sensor_node.ok_or_else(|| Error::at(&root.loc, "the scene has no <sensor>"))?;
    let (camera, film, mut spp, mut seed, mut sampler) = b.sensor(sensor_node)?;
    if let Some(k) = opts.sampler {
        sampler = k;
    }
    if let Some(s) = opts.spp {
        spp = s;
    }
    if let Some(s) = opts.seed {
        seed = s;
    }
    if spp == 0 {
        return Err(Error::Params("sample count must be at least 1".into()));
    }
    let integrator = integrator_spec(integrator_node, &ids, opts.integrator.as_deref(), &root.loc)?;

    let mut area_lights = Vec::new();
    let mut delta_lights = Vec::new();
    for (i, e) in b.emitters.iter().enumerate() {
        match e {
            Emitter::Area(a) if b.shapes[a.shape as usize].area > 0.0 => area_lights.push(i as u32),
            e if e.is_delta() => delta_lights.push(i as u32),
            _ => {}
        }
    }
    let t = std::time::Instant::now();
    let geometry = Geometry::build(std::mem::take(&mut b.shapes));
    let bvh_seconds = t.elapsed().as_secs_f64();
    Ok(Scene {
        geometry,
        bsdfs: b.bsdfs,
        emitters: b.emitters,
        area_lights,
        delta_lights,
        environment: b.environment,
        camera,
        film,
        spp,
        seed,
        sampler,
        integrator,
        files: resolver.accessed(),
        bvh_seconds,
    })
}

/// A light placed by a vector property or by `to_world` (what `from_world` makes of it).
fn vector_or_to_world(
    p: &Plugin,
    name: &str,
    from_world: impl Fn(&DMat4) -> glam::DVec3,
    default: Vec3,
) -> Result<Vec3> {
    match (p.point(name)?, p.transform("to_world")?) {
        (Some(_), Some(_)) => Err(p.err(format!("give either '{name}' or 'to_world', not both"))),
        (Some(v), None) => Ok(v),
        (None, Some(m)) => Ok(from_world(&m).as_vec3()),
        (None, None) => Ok(default),
    }
}

/// An index of refraction: a number or one of Mitsuba's names.
fn ior(p: &Plugin, name: &str, default: &str) -> Result<f32> {
    let v = match p.string(name) {
        Ok(Some((s, loc))) => lookup_ior(s).ok_or_else(|| {
            Error::at(loc, format!("unknown {name} '{s}' (a number, or a name such as bk7, water, air)"))
        })?,
        Ok(None) => p.float(name)?.unwrap_or_else(|| lookup_ior(default).unwrap()),
        Err(_) => p.float(name)?.unwrap(),
    };
    if !(v > 0.0) {
        return Err(p.err(format!("{name} must be positive, got {v}")));
    }
    Ok(v)
}

/// A conductor's complex IOR: `material` or `eta` + `k` (default "none", F = 1).
fn conductor_ior(p: &Plugin) -> Result<(Spectrum, Spectrum)> {
    let material = p.string("material")?;
    let eta = p.color("eta")?;
    let k = p.color("k")?;
    match (material, eta, k) {
        (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
            Err(p.err("give either 'material' or 'eta' and 'k', not both"))
        }
        (Some((m, loc)), None, None) => lookup_conductor(m)
            .ok_or_else(|| Error::at(loc, format!("unknown conductor material '{m}' (e.g. Ag, Al, Au, Cu, Cr, none)"))),
        (None, None, None) => Ok(lookup_conductor("none").unwrap()),
        (None, e, k) => Ok((e.unwrap_or(Spectrum::ZERO), k.unwrap_or(Spectrum::ONE))),
    }
}

fn integrator_spec(
    node: Option<&Node>,
    ids: &Ids,
    cli: Option<&str>,
    root_loc: &crate::error::Loc,
) -> Result<IntegratorSpec> {
    let file_type = node.map(|n| n.req_attr("type")).transpose()?;
    let name = cli.or(file_type).unwrap_or("path").to_string();
    let loc = node.map(|n| &n.loc).unwrap_or(root_loc);
    if !INTEGRATORS.contains(&name.as_str()) {
        let msg = format!("unknown integrator '{name}' (kestrel has: {})", INTEGRATORS.join(", "));
        return Err(match cli {
            Some(_) => Error::Params(msg),
            None => Error::at(loc, msg),
        });
    }
    let empty = Node { tag: "integrator".into(), attrs: vec![], children: vec![], loc: loc.clone() };
    let node = node.unwrap_or(&empty);
    let p = Plugin::new(node, ids);
    let hide_emitters = p.bool_or("hide_emitters", false)?;
    let count = |v: i64, what: &str| -> Result<u32> {
        u32::try_from(v).map_err(|_| p.err(format!("'{what}' must be >= 0, got {v}")))
    };
    let mut spec = IntegratorSpec {
        kind: IntegratorKind::Path,
        max_depth: MAX_DEPTH_CAP,
        rr_depth: 3,
        hide_emitters,
        emitter_samples: 1,
        bsdf_samples: 0,
        name: name.clone(),
    };
    match name.as_str() {
        "path" => {
            let md = p.int_or("max_depth", -1)?;
            if md < -1 {
                return Err(p.err(format!("max_depth must be -1 (unlimited) or >= 0, got {md}")));
            }
            spec.max_depth = if md == -1 { MAX_DEPTH_CAP } else { (md as u32).min(MAX_DEPTH_CAP) };
            let rr = p.int_or("rr_depth", 3)?;
            if rr < 1 {
                return Err(p.err(format!("rr_depth must be >= 1, got {rr}")));
            }
            spec.rr_depth = rr as u32;
        }
        _ => {
            spec.kind = IntegratorKind::Direct;
            let shading = p.int("shading_samples")?;
            let mut em = count(p.int_or("emitter_samples", shading.unwrap_or(1))?, "emitter_samples")?;
            let mut bs = count(
                p.int_or("bsdf_samples", shading.unwrap_or(if name == "direct_bsdf" { 1 } else { 0 }))?,
                "bsdf_samples",
            )?;
            // On the command line the two names always mean the two single strategies.
            match (cli, name.as_str()) {
                (Some(_), "direct") => {
                    em = em.max(1);
                    bs = 0;
                }
                (_, "direct_bsdf") => {
                    bs = bs.max(1);
                    em = 0;
                }
                _ => {}
            }
            if em == 0 && bs == 0 {
                return Err(p.err("emitter_samples and bsdf_samples are both 0: nothing to estimate"));
            }
            spec.emitter_samples = em;
            spec.bsdf_samples = bs;
        }
    }
    if cli.is_some() && file_type != Some(name.as_str()) {
        // Parameters of the file's integrator that this one does not understand.
        let mut dropped = Vec::new();
        let finish = p.finish();
        if finish.is_err() {
            for c in &node.children {
                if let Some(n) = c.attr("name") {
                    let known = match name.as_str() {
                        "path" => ["max_depth", "rr_depth", "hide_emitters"].contains(&n),
                        _ => ["emitter_samples", "bsdf_samples", "shading_samples", "hide_emitters"].contains(&n),
                    };
                    if !known {
                        dropped.push(n.to_string());
                    }
                }
            }
            tracing::warn!(integrator = %name, dropped = ?dropped, "integrator parameters not understood by the chosen integrator were dropped");
        }
    } else {
        p.finish()?;
    }
    Ok(spec)
}

impl<'a> Builder<'a> {
    fn read_asset(&self, p: &Plugin<'a>, key: &str) -> Result<(std::path::PathBuf, Vec<u8>)> {
        let (name, loc) = p.string(key)?.ok_or_else(|| p.err(format!("needs <string name=\"{key}\">")))?;
        let path = self.resolver.resolve(name).map_err(|e| e.within(loc))?;
        let bytes = self.resolver.read(&path).map_err(|e| e.within(loc))?;
        Ok((path, bytes))
    }

    fn shape(&mut self, n: &'a Node) -> Result<()> {
        let p = Plugin::new(n, self.ids);
        let ty = p.ty()?;
        let to_world = p.transform("to_world")?.unwrap_or(DMat4::IDENTITY);
        let flip = p.bool_or("flip_normals", false)?;
        let geom = match ty {
            "obj" | "ply" => {
                let (path, bytes) = self.read_asset(&p, "filename")?;
                let face_normals = p.bool_or("face_normals", false)?;
                let mut mesh = if ty == "obj" { obj::load(&bytes, &path) } else { ply::load(&bytes, &path) }
                    .map_err(|e| e.within(p.loc()))?;
                if face_normals {
                    mesh.normals = None;
                }
                let dropped = mesh.drop_degenerate();
                if dropped > 0 {
                    tracing::warn!(at = %n.loc, file = %path.display(), dropped, "dropped degenerate or non-finite triangles");
                }
                if !face_normals && mesh.normals.is_none() {
                    mesh.recompute_vertex_normals();
                }
                mesh.transform(&to_world);
                if flip {
                    mesh.flip_normals();
                }
                ShapeGeom::Mesh(mesh)
            }
            "rectangle" | "cube" => {
                let mut mesh = if ty == "rectangle" { rectangle::mesh() } else { cube::mesh() };
                mesh.transform(&to_world);
                if flip {
                    mesh.flip_normals();
                }
                if mesh.drop_degenerate() > 0 {
                    return Err(p.err("to_world collapses the shape (zero area or not finite)"));
                }
                ShapeGeom::Mesh(mesh)
            }
            "sphere" => {
                let center = p.point("center")?.unwrap_or(Vec3::ZERO);
                let radius = p.float_or("radius", 1.0)?;
                if !(radius > 0.0) {
                    return Err(p.err(format!("radius must be positive, got {radius}")));
                }
                let c = to_world.transform_point3(center.as_dvec3());
                let sx = to_world.x_axis.truncate().length();
                let sy = to_world.y_axis.truncate().length();
                let sz = to_world.z_axis.truncate().length();
                if (sx - sy).abs() > 1e-4 * sx || (sx - sz).abs() > 1e-4 * sx {
                    return Err(p.err("to_world of a sphere may only scale uniformly"));
                }
                ShapeGeom::Sphere(Sphere { center: c.as_vec3(), radius: (radius as f64 * sx) as f32, flip })
            }
            "disk" => {
                let d = Disk::new(to_world.as_mat4(), flip);
                if !(d.area > 0.0) || !d.normal.is_finite() {
                    return Err(p.err("to_world collapses the disk (zero area or not finite)"));
                }
                ShapeGeom::Disk(d)
            }
            other => {
                return Err(p.err(format!(
                    "unknown shape type '{other}' (kestrel has: obj, ply, rectangle, cube, sphere, disk)"
                )))
            }
        };
        let shape_index = self.shapes.len() as u32;
        let emitter_node = p.object("emitter")?;
        let bsdf = match p.object("bsdf")? {
            Some(bn) => self.bsdf(bn)?,
            None => {
                // Mitsuba's default: diffuse 0.5, but black on emitters.
                let albedo = if emitter_node.is_some() { 0.0 } else { 0.5 };
                self.bsdfs.push(Bsdf::Diffuse(Diffuse { reflectance: Texture::Constant(Spectrum::splat(albedo)) }));
                (self.bsdfs.len() - 1) as u32
            }
        };
        p.finish()?;
        let emitter = match emitter_node {
            Some(en) => {
                self.emitter(en, Some(shape_index))?;
                Some((self.emitters.len() - 1) as u32)
            }
            None => None,
        };
        let mut shape = Shape::new(geom, bsdf, emitter);
        shape.id = n.attr("id").map(str::to_string);
        self.shapes.push(shape);
        Ok(())
    }

    fn emitter(&mut self, n: &'a Node, shape: Option<u32>) -> Result<()> {
        let p = Plugin::new(n, self.ids);
        let ty = p.ty()?;
        let check = |s: Spectrum, what: &str| -> Result<Spectrum> {
            if s.min_element() < 0.0 {
                Err(p.err(format!("'{what}' must not be negative")))
            } else {
                Ok(s)
            }
        };
        let e = match (ty, shape) {
            ("area", Some(shape)) => {
                let radiance = match p.texture("radiance")? {
                    Some(TexSource::Constant(c, _)) => c,
                    Some(TexSource::Node(t)) => {
                        return Err(Error::at(&t.loc, "textured area light radiance is not supported; give a colour"))
                    }
                    None => return Err(p.err("needs a 'radiance'")),
                };
                Emitter::Area(AreaLight { shape, radiance: check(radiance, "radiance")? })
            }
            ("area", None) => return Err(p.err("an area emitter must be placed inside a <shape>")),
            (_, Some(_)) => return Err(p.err("only type=\"area\" emitters can be attached to a shape")),
            ("point", None) => {
                let intensity = check(p.color("intensity")?.unwrap_or(Spectrum::ONE), "intensity")?;
                let position =
                    vector_or_to_world(&p, "position", |m| m.transform_point3(glam::DVec3::ZERO), Vec3::ZERO)?;
                Emitter::Point(PointLight { position, intensity })
            }
            ("constant", None) => {
                let radiance = check(p.color("radiance")?.unwrap_or(Spectrum::ONE), "radiance")?;
                Emitter::Constant(ConstantLight { radiance })
            }
            ("spot", None) => {
                let intensity = check(p.color("intensity")?.unwrap_or(Spectrum::ONE), "intensity")?;
                let cutoff = p.float_or("cutoff_angle", 20.0)?;
                let beam = p.float_or("beam_width", cutoff * 0.75)?;
                if !(cutoff > 0.0 && cutoff <= 180.0 && beam >= 0.0 && beam <= cutoff) {
                    return Err(p.err(format!("need 0 <= beam_width <= cutoff_angle <= 180, got {beam} and {cutoff}")));
                }
                let tw = p.transform("to_world")?.unwrap_or(DMat4::IDENTITY);
                Emitter::Spot(SpotLight::new(tw.as_mat4(), intensity, cutoff, beam))
            }
            ("directional", None) => {
                let irradiance = check(p.color("irradiance")?.unwrap_or(Spectrum::ONE), "irradiance")?;
                let d = vector_or_to_world(&p, "direction", |m| m.transform_vector3(glam::DVec3::Z), Vec3::Z)?;
                let direction = d.try_normalize().ok_or_else(|| p.err("the direction must not be zero"))?;
                Emitter::Directional(DirectionalLight { direction, irradiance })
            }
            ("envmap", None) => {
                let (path, bytes) = self.read_asset(&p, "filename")?;
                let img = crate::imageio::decode(&bytes, &path, false).map_err(|e| e.within(p.loc()))?;
                if img.width < 2 || img.height < 3 {
                    return Err(p.err("the environment map must be at least 2 x 3 pixels"));
                }
                if img.data.iter().any(|c| !c.is_finite() || c.min_element() < 0.0) {
                    return Err(
                        p.err(format!("{}: the environment map has negative or non-finite pixels", path.display()))
                    );
                }
                let scale = p.float_or("scale", 1.0)?;
                if !(scale >= 0.0) {
                    return Err(p.err("scale must not be negative"));
                }
                let tw = p.transform("to_world")?.unwrap_or(DMat4::IDENTITY);
                Emitter::Envmap(Box::new(Envmap::new(Arc::new(img), scale, tw.as_mat4())))
            }
            (other, None) => {
                return Err(p.err(format!(
                    "unknown emitter type '{other}' (kestrel has: area, point, spot, directional, constant, envmap)"
                )))
            }
        };
        p.finish()?;
        if e.is_environment() {
            if self.environment.is_some() {
                return Err(Error::at(&n.loc, "only one environment emitter (constant or envmap) per scene"));
            }
            self.environment = Some(self.emitters.len() as u32);
        }
        self.emitters.push(e);
        Ok(())
    }

    fn bsdf(&mut self, n: &'a Node) -> Result<u32> {
        if let Some(&i) = self.bsdf_cache.get(&node_key(n)) {
            return Ok(i);
        }
        let b = self.bsdf_value(n)?;
        self.bsdfs.push(b);
        let i = (self.bsdfs.len() - 1) as u32;
        self.bsdf_cache.insert(node_key(n), i);
        Ok(i)
    }

    fn bsdf_value(&mut self, n: &'a Node) -> Result<Bsdf> {
        if n.tag != "bsdf" {
            return Err(Error::at(&n.loc, format!("expected a <bsdf>, found <{}>", n.tag)));
        }
        let p = Plugin::new(n, self.ids);
        let b = match p.ty()? {
            "diffuse" => Bsdf::Diffuse(Diffuse { reflectance: self.texture_param(&p, "reflectance", 0.5, true)? }),
            "twosided" => {
                let kids = p.objects("bsdf")?;
                let sides = match kids.as_slice() {
                    [a] => {
                        let a = self.bsdf(a)?;
                        [self.bsdfs[a as usize].clone(), self.bsdfs[a as usize].clone()]
                    }
                    [a, bk] => {
                        let a = self.bsdf(a)?;
                        let bk = self.bsdf(bk)?;
                        [self.bsdfs[a as usize].clone(), self.bsdfs[bk as usize].clone()]
                    }
                    _ => return Err(p.err(format!("needs one or two nested <bsdf>, found {}", kids.len()))),
                };
                if sides.iter().any(|s| matches!(s, Bsdf::TwoSided(_))) {
                    return Err(p.err("a twosided BSDF cannot nest another twosided BSDF"));
                }
                Bsdf::TwoSided(TwoSided { sides: Box::new(sides) })
            }
            "conductor" => {
                let (eta, k) = conductor_ior(&p)?;
                Bsdf::Conductor(Conductor {
                    eta,
                    k,
                    specular_reflectance: self.texture_param(&p, "specular_reflectance", 1.0, true)?,
                })
            }
            "roughconductor" => {
                let (kind, alpha_u, alpha_v, sample_visible) = self.microfacet_params(&p)?;
                let (eta, k) = conductor_ior(&p)?;
                let specular_reflectance = self.texture_param(&p, "specular_reflectance", 1.0, true)?;
                Bsdf::RoughConductor(RoughConductor {
                    kind,
                    alpha_u,
                    alpha_v,
                    sample_visible,
                    eta,
                    k,
                    specular_reflectance,
                })
            }
            "dielectric" | "thindielectric" | "roughdielectric" => {
                let eta = ior(&p, "int_ior", "bk7")? / ior(&p, "ext_ior", "air")?;
                let specular_reflectance = self.texture_param(&p, "specular_reflectance", 1.0, true)?;
                let specular_transmittance = self.texture_param(&p, "specular_transmittance", 1.0, true)?;
                match p.ty()? {
                    "dielectric" => Bsdf::Dielectric(Dielectric { eta, specular_reflectance, specular_transmittance }),
                    "thindielectric" => {
                        Bsdf::ThinDielectric(ThinDielectric { eta, specular_reflectance, specular_transmittance })
                    }
                    _ => {
                        let (kind, alpha_u, alpha_v, sample_visible) = self.microfacet_params(&p)?;
                        Bsdf::RoughDielectric(RoughDielectric {
                            kind,
                            alpha_u,
                            alpha_v,
                            sample_visible,
                            eta,
                            specular_reflectance,
                            specular_transmittance,
                        })
                    }
                }
            }
            "plastic" | "roughplastic" => {
                let eta = ior(&p, "int_ior", "polypropylene")? / ior(&p, "ext_ior", "air")?;
                let diffuse = self.texture_param(&p, "diffuse_reflectance", 0.5, true)?;
                let specular = self.texture_param(&p, "specular_reflectance", 1.0, true)?;
                let nonlinear = p.bool_or("nonlinear", false)?;
                if p.ty()? == "plastic" {
                    Bsdf::Plastic(Plastic::new(eta, diffuse, specular, nonlinear))
                } else {
                    let (kind, alpha_u, alpha_v, sample_visible) = self.microfacet_params(&p)?;
                    let (Texture::Constant(au), Texture::Constant(av)) = (&alpha_u, &alpha_v) else {
                        return Err(p.err("roughplastic takes a constant alpha (its tables are precomputed)"));
                    };
                    if au != av {
                        return Err(p.err("roughplastic is isotropic: give 'alpha', not alpha_u / alpha_v"));
                    }
                    let distr = Microfacet::new(kind, au.x, av.x, sample_visible);
                    Bsdf::RoughPlastic(Box::new(RoughPlastic::new(distr, eta, diffuse, specular, nonlinear)))
                }
            }
            other => {
                return Err(p.err(format!(
                "unknown BSDF type '{other}' (kestrel has: diffuse, twosided, conductor, roughconductor, dielectric, \
                 thindielectric, roughdielectric, plastic, roughplastic)"
            )))
            }
        };
        p.finish()?;
        Ok(b)
    }

    /// distribution, alpha (or alpha_u and alpha_v), sample_visible.
    fn microfacet_params(&mut self, p: &Plugin<'a>) -> Result<(MicrofacetType, Texture, Texture, bool)> {
        let kind = match p.string_or("distribution", "beckmann")? {
            "beckmann" => MicrofacetType::Beckmann,
            "ggx" => MicrofacetType::Ggx,
            o => return Err(p.err(format!("distribution '{o}' (use beckmann or ggx)"))),
        };
        let alpha = p.texture("alpha")?;
        let au = p.texture("alpha_u")?;
        let av = p.texture("alpha_v")?;
        let (au, av) = match (alpha, au, av) {
            (Some(a), None, None) => {
                let t = self.texture(a, false)?;
                (t.clone(), t)
            }
            (None, Some(u), Some(v)) => (self.texture(u, false)?, self.texture(v, false)?),
            (None, None, None) => (Texture::Constant(Spectrum::splat(0.1)), Texture::Constant(Spectrum::splat(0.1))),
            _ => return Err(p.err("give either 'alpha' or both 'alpha_u' and 'alpha_v'")),
        };
        for t in [&au, &av] {
            if let Texture::Constant(c) = t {
                if !(c.min_element() >= 0.0) {
                    return Err(p.err(format!("roughness must not be negative, got {}", c.x)));
                }
            }
        }
        Ok((kind, au, av, p.bool_or("sample_visible", true)?))
    }

    /// A texture-valued parameter with a constant default. `bounded`: reflectance-like.
    fn texture_param(&mut self, p: &Plugin<'a>, name: &str, default: f32, bounded: bool) -> Result<Texture> {
        match p.texture(name)? {
            None => Ok(Texture::Constant(Spectrum::splat(default))),
            Some(src) => self.texture(src, bounded),
        }
    }

    fn texture(&mut self, src: TexSource<'a>, bounded: bool) -> Result<Texture> {
        let n = match src {
            TexSource::Constant(c, loc) => {
                if bounded && (c.min_element() < 0.0 || c.max_element() > 1.0) {
                    tracing::warn!(at = %loc, value = ?c, "reflectance outside [0, 1]: the material may create energy");
                }
                return Ok(Texture::Constant(c));
            }
            TexSource::Node(n) => n,
        };
        let p = Plugin::new(n, self.ids);
        let to_uv = match p.transform("to_uv")? {
            Some(m) => {
                let m = m.as_mat4();
                Mat3::from_cols(
                    glam::Vec3::new(m.x_axis.x, m.x_axis.y, 0.0),
                    glam::Vec3::new(m.y_axis.x, m.y_axis.y, 0.0),
                    glam::Vec3::new(m.w_axis.x, m.w_axis.y, 1.0),
                )
            }
            None => Mat3::IDENTITY,
        };
        let t = match p.ty()? {
            "bitmap" => {
                let raw = p.bool_or("raw", false)?;
                let (path, bytes) = self.read_asset(&p, "filename")?;
                let key = (path.clone(), raw);
                let image = match self.images.get(&key) {
                    Some(i) => i.clone(),
                    None => {
                        let img = Arc::new(crate::imageio::decode(&bytes, &path, raw).map_err(|e| e.within(p.loc()))?);
                        self.images.insert(key, img.clone());
                        img
                    }
                };
                let bilinear = match p.string_or("filter_type", "bilinear")? {
                    "bilinear" => true,
                    "nearest" => false,
                    o => return Err(p.err(format!("filter_type '{o}' (use bilinear or nearest)"))),
                };
                let wrap = match p.string_or("wrap_mode", "repeat")? {
                    "repeat" => Wrap::Repeat,
                    "mirror" => Wrap::Mirror,
                    "clamp" => Wrap::Clamp,
                    o => return Err(p.err(format!("wrap_mode '{o}' (use repeat, mirror or clamp)"))),
                };
                if image.width == 0 || image.height == 0 {
                    return Err(p.err("the image is empty"));
                }
                Texture::Bitmap(Bitmap { image, bilinear, wrap, to_uv })
            }
            "checkerboard" => {
                let color0 = self.texture_param(&p, "color0", 0.4, bounded)?;
                let color1 = self.texture_param(&p, "color1", 0.2, bounded)?;
                Texture::Checkerboard(Box::new(Checkerboard { color0, color1, to_uv }))
            }
            other => return Err(p.err(format!("unknown texture type '{other}' (kestrel has: bitmap, checkerboard)"))),
        };
        p.finish()?;
        Ok(t)
    }

    fn sensor(&mut self, n: &'a Node) -> Result<(Camera, FilmSpec, u32, u64, SamplerKind)> {
        let p = Plugin::new(n, self.ids);
        let ty = p.ty()?;
        if ty != "perspective" && ty != "thinlens" {
            return Err(p.err(format!("unknown sensor type '{ty}' (kestrel has: perspective, thinlens)")));
        }
        let film = match p.object("film")? {
            Some(f) => self.film(f)?,
            None => FilmSpec {
                width: 768,
                height: 576,
                crop: Rect { x0: 0, y0: 0, w: 768, h: 576 },
                filter: Filter::gaussian(0.5),
            },
        };
        let (spp, seed, sampler) = match p.object("sampler")? {
            Some(s) => self.sampler(s)?,
            None => (4, 0, SamplerKind::Independent),
        };
        let aspect = film.width as f32 / film.height as f32;
        let fov = p.float("fov")?;
        let focal = p.string("focal_length")?;
        let axis = p.string_or("fov_axis", "x")?;
        let fov_x = match (fov, focal) {
            (Some(_), Some(_)) => return Err(p.err("give either 'fov' or 'focal_length', not both")),
            (Some(f), None) => {
                if !(f > 0.0 && f < 180.0) {
                    return Err(p.err(format!("fov must be in (0, 180) degrees, got {f}")));
                }
                fov_x_degrees(f, axis, aspect)
                    .ok_or_else(|| p.err(format!("unknown fov_axis '{axis}' (x, y, diagonal, smaller, larger)")))?
            }
            (None, f) => {
                let s = f.map(|(s, _)| s).unwrap_or("50mm");
                let mm: f32 = s
                    .trim()
                    .trim_end_matches("mm")
                    .trim()
                    .parse()
                    .map_err(|_| p.err(format!("focal_length '{s}' is not like '50mm'")))?;
                if !(mm > 0.0) {
                    return Err(p.err("focal_length must be positive"));
                }
                let fov = (2.0 * ((36.0f32 * 36.0 + 24.0 * 24.0).sqrt() / (2.0 * mm)).atan()).to_degrees();
                fov_x_degrees(fov, "diagonal", aspect).unwrap()
            }
        };
        let near_clip = p.float_or("near_clip", 1e-2)?;
        let far_clip = p.float_or("far_clip", 1e4)?;
        if !(near_clip > 0.0 && far_clip > near_clip) {
            return Err(p.err(format!("need 0 < near_clip < far_clip, got {near_clip} and {far_clip}")));
        }
        let to_world = p.transform("to_world")?.unwrap_or(DMat4::IDENTITY);
        // Singular means columns nearly dependent, whatever the scene's unit of length.
        let cols = [to_world.x_axis.truncate(), to_world.y_axis.truncate(), to_world.z_axis.truncate()];
        let volume = cols.iter().map(|c| c.length()).product::<f64>();
        if !(to_world.determinant().abs() > 1e-9 * volume) {
            return Err(p.err("to_world is singular"));
        }
        let (aperture_radius, focus_distance) = if ty == "thinlens" {
            let a = p.float("aperture_radius")?.ok_or_else(|| p.err("thinlens needs 'aperture_radius'"))?;
            let f = p.float("focus_distance")?.ok_or_else(|| p.err("thinlens needs 'focus_distance'"))?;
            if !(a >= 0.0) || !(f > 0.0) {
                return Err(p.err("aperture_radius must be >= 0 and focus_distance > 0"));
            }
            (a, f)
        } else {
            (0.0, 1.0)
        };
        p.finish()?;
        let camera = Camera {
            to_world: to_world.as_mat4(),
            tan_half_x: (fov_x.to_radians() * 0.5).tan(),
            aspect,
            near_clip,
            far_clip,
            aperture_radius,
            focus_distance,
        };
        Ok((camera, film, spp, seed, sampler))
    }

    fn film(&mut self, n: &'a Node) -> Result<FilmSpec> {
        let p = Plugin::new(n, self.ids);
        if p.ty()? != "hdrfilm" {
            return Err(p.err(format!("unknown film type '{}' (kestrel has: hdrfilm)", p.ty()?)));
        }
        let dim = |name: &str, default: i64| -> Result<u32> {
            let v = p.int_or(name, default)?;
            if !(1..=1 << 16).contains(&v) {
                return Err(p.err(format!("'{name}' must be in 1..=65536, got {v}")));
            }
            Ok(v as u32)
        };
        let width = dim("width", 768)?;
        let height = dim("height", 576)?;
        let cx = p.int_or("crop_offset_x", 0)?;
        let cy = p.int_or("crop_offset_y", 0)?;
        let cw = p.int_or("crop_width", width as i64 - cx)?;
        let ch = p.int_or("crop_height", height as i64 - cy)?;
        if cx < 0 || cy < 0 || cw < 1 || ch < 1 || cx + cw > width as i64 || cy + ch > height as i64 {
            return Err(p.err(format!("crop window {cw}x{ch}+{cx}+{cy} does not fit in the {width}x{height} film")));
        }
        let filter = match p.object("rfilter")? {
            Some(f) => {
                let fp = Plugin::new(f, self.ids);
                let filt = match fp.ty()? {
                    "box" => Filter::box_filter(),
                    "tent" => Filter::tent(fp.float_or("radius", 1.0)?),
                    "gaussian" => Filter::gaussian(fp.float_or("stddev", 0.5)?),
                    o => return Err(fp.err(format!("unknown rfilter '{o}' (kestrel has: box, tent, gaussian)"))),
                };
                if !(filt.radius() > 0.0 && filt.radius() <= 7.5) {
                    return Err(fp.err(format!("filter radius must be in (0, 7.5] pixels, got {}", filt.radius())));
                }
                fp.finish()?;
                filt
            }
            None => Filter::gaussian(0.5),
        };
        p.finish()?;
        Ok(FilmSpec { width, height, crop: Rect { x0: cx as u32, y0: cy as u32, w: cw as u32, h: ch as u32 }, filter })
    }

    fn sampler(&mut self, n: &'a Node) -> Result<(u32, u64, SamplerKind)> {
        let p = Plugin::new(n, self.ids);
        let ty = p.ty()?;
        // Mitsuba's stratified samplers map to kestrel's Owen-scrambled Sobol sampler: the
        // same expected image, stratified differently (README).
        let kind = match ty {
            "independent" => SamplerKind::Independent,
            "stratified" | "multijitter" => {
                p.bool_or("jitter", true)?;
                SamplerKind::Sobol
            }
            "orthogonal" => {
                p.bool_or("jitter", true)?;
                p.float("strength")?;
                SamplerKind::Sobol
            }
            "ldsampler" => SamplerKind::Sobol,
            o => return Err(p.err(format!("unknown sampler type '{o}'"))),
        };
        let spp = p.int_or("sample_count", 4)?;
        if !(1..=1 << 24).contains(&spp) {
            return Err(p.err(format!("sample_count must be in 1..=16777216, got {spp}")));
        }
        let seed = p.int_or("seed", 0)?;
        if seed < 0 {
            return Err(p.err("seed must be >= 0"));
        }
        p.finish()?;
        Ok((spp as u32, seed as u64, kind))
    }
}
