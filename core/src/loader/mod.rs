//! Building a [`Scene`] from the XML tree with Mitsuba 3's object model, parameter
//! names and defaults.
//!
//! One file per plugin family, each with a [`Registry`] from XML type name to
//! constructor: `shapes`, `bsdfs`, `emitters`, `textures`, `sensors` (sensors, films,
//! filters, samplers) and `integrator`. A constructor lives beside its plugin
//! (`bsdf/roughconductor.rs` reads `type="roughconductor"`), so adding a plugin is its
//! file plus one table line; "kestrel has: ..." in errors comes from the table.
//!
//! The object model: any object may be declared with an `id` (at the top level or
//! nested) and used by `<ref id>` anywhere, before or after its declaration; an object
//! referenced twice is built once.

pub mod bsdfs;
pub mod common;
pub mod emitters;
pub mod integrator;
pub mod media;
pub mod sensors;
pub mod shapes;
pub mod textures;

use crate::bsdf::Bsdf;
use crate::emitter::Emitter;
use crate::error::{Error, Result};
use crate::resolver::Resolver;
use crate::sampler::SamplerKind;
use crate::scene::Scene;
use crate::shape::{Geometry, Shape};
use crate::texture::Texture;
use crate::xml::props::{Ids, Plugin, TexSource};
use crate::xml::{self, Node, Params};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use integrator::INTEGRATORS;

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

/// A family's table from XML type name to constructor (`F` is the constructor's type).
pub struct Registry<F: 'static> {
    /// As errors name it: "unknown {family} type".
    pub family: &'static str,
    pub entries: &'static [(&'static str, F)],
}

impl<F: Copy> Registry<F> {
    /// The constructor for the plugin's `type`, or an error that lists what kestrel has.
    pub fn lookup(&self, p: &Plugin) -> Result<F> {
        let ty = p.ty()?;
        self.entries.iter().find(|(name, _)| *name == ty).map(|(_, f)| *f).ok_or_else(|| {
            let names: Vec<&str> = self.entries.iter().map(|(n, _)| *n).collect();
            p.err(format!("unknown {} type '{ty}' (kestrel has: {})", self.family, names.join(", ")))
        })
    }
}

/// Everything built so far, shared by the families' constructors.
pub struct Builder<'a> {
    pub ids: &'a Ids<'a>,
    pub resolver: &'a Resolver,
    pub bsdfs: Vec<Bsdf>,
    pub emitters: Vec<Emitter>,
    pub shapes: Vec<Shape>,
    /// Index into `emitters` of the environment light, if any.
    pub environment: Option<u32>,
    /// Objects already built, by the node that declares them (so a `<ref>` used twice
    /// builds once).
    bsdf_cache: HashMap<usize, u32>,
    /// Emitters already attached (Mitsuba allows one shape per emitter).
    attached_emitters: std::collections::HashSet<usize>,
    texture_cache: HashMap<usize, Texture>,
    pub images: HashMap<(PathBuf, bool, bool), Arc<crate::imageio::RgbImage>>,
    /// Shape groups by their node, each built once for all its instances.
    groups: HashMap<usize, Arc<Geometry>>,
    /// The shared default BSDFs (black for emitters, grey otherwise).
    default_bsdfs: [Option<u32>; 2],
    /// Files that several objects read (one `.serialized` file holds many meshes).
    shared_files: HashMap<PathBuf, Arc<[u8]>>,
    /// Participating media, and which node built each.
    pub media: Vec<crate::medium::Medium>,
    medium_cache: HashMap<usize, u32>,
    /// The medium around the camera (the sensor's `<medium>`).
    pub camera_medium: Option<u32>,
}

/// Identity of a node in the tree, for the caches.
pub fn node_key(n: &Node) -> usize {
    n as *const Node as usize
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

/// Ids that some `<ref>` in the tree points at.
fn collect_refs<'a>(n: &'a Node, out: &mut std::collections::HashSet<&'a str>) {
    if n.tag == "ref" {
        if let Some(id) = n.attr("id") {
            out.insert(id);
        }
    }
    for c in &n.children {
        collect_refs(c, out);
    }
}

fn build(root: &Node, resolver: &Resolver, opts: &LoadOptions) -> Result<Scene> {
    let mut ids = Ids::new();
    collect_ids(root, &mut ids)?;
    let mut referenced = std::collections::HashSet::new();
    collect_refs(root, &mut referenced);
    let mut b = Builder {
        ids: &ids,
        resolver,
        bsdfs: Vec::new(),
        emitters: Vec::new(),
        shapes: Vec::new(),
        environment: None,
        bsdf_cache: HashMap::new(),
        attached_emitters: Default::default(),
        texture_cache: HashMap::new(),
        images: HashMap::new(),
        shared_files: HashMap::new(),
        groups: HashMap::new(),
        default_bsdfs: [None; 2],
        media: Vec::new(),
        medium_cache: HashMap::new(),
        camera_medium: None,
    };
    let mut integrator_node = None;
    let mut sensor_node = None;
    // Declared at the top level and used by reference from inside the sensor, a shape...
    let is_declaration = |c: &Node| c.attr("id").is_some_and(|id| referenced.contains(id));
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
            // An area emitter declared here belongs to the shape that references it.
            "emitter" if c.attr("type") == Some("area") && is_declaration(c) => {}
            "emitter" => {
                b.emitter(c, None)?;
            }
            // Built where the sensor references them; one that nothing references is
            // still checked, as Mitsuba instantiates it.
            "sampler" | "film" | "rfilter" => {
                if !is_declaration(c) {
                    tracing::warn!(at = %c.loc, "{} outside a <sensor> is not used", c.describe());
                }
                sensors::check_declaration(&mut b, c)?;
            }
            "medium" => {
                b.medium(c)?;
            }
            // Phase functions and volumes belong to the media that nest or reference them.
            "phase" | "volume" if is_declaration(c) => {}
            "phase" | "volume" => {
                return Err(Error::at(&c.loc, format!("{} outside a <medium> is not used", c.describe())))
            }
            t if xml::props::PROPERTY_TAGS.contains(&t) => {
                return Err(Error::at(&c.loc, format!("<{t}> cannot stand directly inside <scene>")))
            }
            t => return Err(Error::at(&c.loc, format!("unknown element <{t}>"))),
        }
    }
    let sensor_node = sensor_node.ok_or_else(|| Error::at(&root.loc, "the scene has no <sensor>"))?;
    let sensors::SensorParts { camera, film, mut spp, mut seed, mut sampler } = b.sensor(sensor_node)?;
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
    let integrator = integrator::spec(integrator_node, &ids, opts.integrator.as_deref(), &root.loc)?;
    if !b.media.is_empty() && integrator.kind != crate::scene::IntegratorKind::VolPath {
        tracing::warn!(
            integrator = %integrator.name,
            "the scene has participating media, which only volpath renders (as in Mitsuba, the others ignore them)"
        );
    }

    for e in b.emitters.iter_mut() {
        if let Emitter::Area(a) = e {
            a.prepare(&b.shapes[a.shape as usize]);
        }
    }
    let delta_lights = (0..b.emitters.len() as u32).filter(|&e| b.emitters[e as usize].is_delta()).collect();
    let t = std::time::Instant::now();
    let geometry = Geometry::build(std::mem::take(&mut b.shapes));
    let bvh_seconds = t.elapsed().as_secs_f64();
    let radius = 0.5 * (geometry.bounds_max - geometry.bounds_min).length();
    let (area_lights, all_lights) = Scene::light_pickers(
        &b.emitters,
        |s| geometry.shapes[s as usize].area,
        |s| geometry.shapes[s as usize].geom.bounding_sphere(),
        radius,
        integrator.light_selection,
    );
    Ok(Scene {
        geometry,
        bsdfs: b.bsdfs,
        emitters: b.emitters,
        area_lights,
        all_lights,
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
        media: b.media,
        camera_medium: b.camera_medium,
    })
}

impl<'a> Builder<'a> {
    /// Read the file a string property names (resolved on the scene's search path).
    pub fn read_asset(&self, p: &Plugin<'a>, key: &str) -> Result<(PathBuf, Vec<u8>)> {
        let (path, loc) = self.asset_path(p, key)?;
        let bytes = self.resolver.read(&path).map_err(|e| e.within(loc))?;
        Ok((path, bytes))
    }

    /// The file a string property names, resolved on the scene's search path, and where
    /// the property stands (for errors).
    fn asset_path(&self, p: &Plugin<'a>, key: &str) -> Result<(PathBuf, &'a crate::error::Loc)> {
        let (name, loc) = p.string(key)?.ok_or_else(|| p.err(format!("needs <string name=\"{key}\">")))?;
        Ok((self.resolver.resolve(name).map_err(|e| e.within(loc))?, loc))
    }

    /// As [`Self::read_asset`], for files that several objects read: read once.
    pub fn read_asset_shared(&mut self, p: &Plugin<'a>, key: &str) -> Result<(PathBuf, Arc<[u8]>)> {
        let (path, loc) = self.asset_path(p, key)?;
        if let Some(bytes) = self.shared_files.get(&path) {
            return Ok((path, bytes.clone()));
        }
        let bytes: Arc<[u8]> = self.resolver.read(&path).map_err(|e| e.within(loc))?.into();
        self.shared_files.insert(path.clone(), bytes.clone());
        Ok((path, bytes))
    }

    /// A BSDF by its node, built once however often it is referenced.
    pub fn bsdf(&mut self, n: &'a Node) -> Result<u32> {
        if let Some(&i) = self.bsdf_cache.get(&node_key(n)) {
            return Ok(i);
        }
        if n.tag != "bsdf" {
            return Err(Error::at(&n.loc, format!("expected a <bsdf>, found <{}>", n.tag)));
        }
        let p = Plugin::new(n, self.ids);
        let b = (bsdfs::BSDFS.lookup(&p)?)(self, &p)?;
        p.finish()?;
        self.bsdfs.push(b);
        let i = (self.bsdfs.len() - 1) as u32;
        self.bsdf_cache.insert(node_key(n), i);
        Ok(i)
    }

    /// An emitter, standing alone (`shape` None) or attached to shape index `shape`.
    pub fn emitter(&mut self, n: &'a Node, shape: Option<u32>) -> Result<Option<u32>> {
        if self.attached_emitters.contains(&node_key(n)) {
            // Mitsuba: "an endpoint can be only be attached to a single shape".
            return Err(Error::at(&n.loc, format!("{} is attached to more than one shape", n.describe())));
        }
        let p = Plugin::new(n, self.ids);
        let built = emitters::build(self, &p, shape)?;
        // Mitsuba picks lights in proportion to it; kestrel's integrators pick as their
        // contract says. Either way the expected image is the same.
        let w = p.float_or("sampling_weight", 1.0)?;
        if !(w >= 0.0 && w.is_finite()) {
            return Err(p.err(format!("sampling_weight must be finite and >= 0, got {w}")));
        }
        p.finish()?;
        self.attached_emitters.insert(node_key(n));
        let Some(e) = built else { return Ok(None) };
        if e.is_environment() {
            if self.environment.is_some() {
                return Err(Error::at(&n.loc, "only one environment emitter (constant or envmap) per scene"));
            }
            self.environment = Some(self.emitters.len() as u32);
        }
        self.emitters.push(e);
        Ok(Some((self.emitters.len() - 1) as u32))
    }

    /// A texture-valued parameter with a constant default. `bounded`: reflectance-like.
    pub fn texture_param(&mut self, p: &Plugin<'a>, name: &str, default: f32, bounded: bool) -> Result<Texture> {
        match p.texture(name)? {
            None => Ok(Texture::Constant(crate::math::Spectrum::splat(default))),
            Some(src) => self.texture(src, bounded),
        }
    }

    /// A constant or a `<texture>` (built once per node).
    pub fn texture(&mut self, src: TexSource<'a>, bounded: bool) -> Result<Texture> {
        let n = match src {
            TexSource::Constant(c, loc) => {
                if bounded && (c.min_element() < 0.0 || c.max_element() > 1.0) {
                    tracing::warn!(at = %loc, value = ?c, "reflectance outside [0, 1]: the material may create energy");
                }
                return Ok(Texture::Constant(c));
            }
            TexSource::Node(n) => n,
        };
        if let Some(t) = self.texture_cache.get(&node_key(n)) {
            return Ok(t.clone());
        }
        let p = Plugin::new(n, self.ids);
        let t = (textures::TEXTURES.lookup(&p)?)(self, &p, bounded)?;
        p.finish()?;
        self.texture_cache.insert(node_key(n), t.clone());
        Ok(t)
    }
}
