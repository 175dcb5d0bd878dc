//! Estimators that must agree in expectation.
//!
//! With max_depth 2 the path tracer computes direct light only, so `path` (MIS of light
//! and BSDF sampling), `direct` (light sampling only) and `direct_bsdf` (BSDF sampling
//! only) estimate the same image: if the MIS weights of `path` did not sum to one, or a
//! pdf were off, they would disagree. `direct_bsdf` cannot hit a point light (a delta
//! light), so it is compared on the same scene without one.

mod common;
use common::*;
use kestrel_core::film::Rect;
use kestrel_core::integrator::{Counters, Integrator};
use kestrel_core::math::Spectrum;
use kestrel_core::render::render_tile;

fn multi_light_scene(point_light: bool) -> String {
    let point = if point_light {
        r#"<emitter type="point"><point name="position" x="1.5" y="2.5" z="1"/><rgb name="intensity" value="3, 2.5, 2"/></emitter>
           <emitter type="spot"><transform name="to_world"><lookat origin="-1.5, 3, 1" target="0, 0, 0" up="0, 1, 0"/></transform>
             <rgb name="intensity" value="6"/><float name="cutoff_angle" value="30"/></emitter>"#
    } else {
        ""
    };
    format!(
        r#"<scene version="3.0.0">
        <integrator type="path"><integer name="max_depth" value="2"/></integrator>
        <sensor type="perspective"><float name="fov" value="45"/>
          <transform name="to_world"><lookat origin="0, 2.5, 5" target="0, 0.3, 0" up="0, 1, 0"/></transform>
          <film type="hdrfilm"><integer name="width" value="48"/><integer name="height" value="36"/><rfilter type="box"/></film></sensor>
        <emitter type="envmap"><string name="filename" value="{sky}"/><float name="scale" value="0.5"/></emitter>
        {point}
        <shape type="rectangle"><transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
          <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></shape>
        <shape type="sphere"><point name="center" x="-0.8" y="0.5" z="0"/><float name="radius" value="0.5"/>
          <bsdf type="roughconductor"><float name="alpha" value="0.3"/><string name="material" value="Cu"/></bsdf></shape>
        <shape type="sphere"><point name="center" x="0.8" y="0.5" z="0"/><float name="radius" value="0.5"/>
          <bsdf type="roughplastic"><float name="alpha" value="0.2"/><rgb name="diffuse_reflectance" value="0.2, 0.5, 0.3"/></bsdf></shape>
        <shape type="rectangle"><transform name="to_world"><scale x="0.6" y="0.3"/><rotate x="1" angle="60"/><translate y="2.2" z="-0.5"/></transform>
          <emitter type="area"><rgb name="radiance" value="8, 7, 6"/></emitter></shape>
        <shape type="sphere"><point name="center" x="1.8" y="1.4" z="-1"/><float name="radius" value="0.2"/>
          <emitter type="area"><rgb name="radiance" value="20, 15, 8"/></emitter></shape>
        </scene>"#,
        sky = workspace().join("data/scenes/materials/sky.exr").display()
    )
}

/// The comparisons below can see a 3% bias at the sizes and spp they use.
#[test]
fn comparison_is_calibrated_for_these_scenes() {
    calibrate(&multi_light_scene(true), Some("path"), 64, 1.0);
    calibrate(&multi_light_scene(false), Some("direct_bsdf"), 256, 1.0);
    let cornell =
        std::fs::read_to_string(workspace().join("data/scenes/cornell/cornell.xml")).unwrap().replace("$res", "48");
    // At 16 spp (what the Sobol test below once used) a 3% bias went unseen (global z
    // 2.5 of 4.5), and at 64 it was seen by luck of the seeds (z 4.75 with one sampler
    // stream, 3.79 with another): that test now renders 128.
    calibrate(&cornell, None, 128, 9.0);
}

#[test]
fn path_direct_and_direct_bsdf_agree_with_max_depth_2() {
    let runs = 8;
    // Each estimator renders from its own seed stream: shared samples would correlate
    // the two images and hide differences.
    let with_points = multi_light_scene(true);
    let p = runs_str(&with_points, Some("path"), 64, runs, 1);
    let d = runs_str(&with_points, Some("direct"), 64, runs, 2);
    let cmp = compare_runs(&p, &d, 0.01, 1.0);
    println!("path vs direct: {cmp}");
    assert!(cmp.passed(), "path vs direct: {cmp}");

    let area_only = multi_light_scene(false);
    let p = runs_str(&area_only, Some("path"), 64, runs, 3);
    let b = runs_str(&area_only, Some("direct_bsdf"), 256, runs, 4);
    let cmp = compare_runs(&p, &b, 0.01, 1.0);
    println!("path vs direct_bsdf: {cmp}");
    assert!(cmp.passed(), "path vs direct_bsdf: {cmp}");
    // And the test can tell them apart when they differ: with point lights, direct_bsdf
    // misses them.
    let b2 = runs_str(&with_points, Some("direct_bsdf"), 64, runs, 5);
    let d2 = runs_str(&with_points, Some("direct"), 64, runs, 6);
    assert!(!compare_runs(&d2, &b2, 0.01, 1.0).passed());
}

/// An integrator that returns NaN or infinity for some samples.
struct Poisoned;
impl Integrator for Poisoned {
    fn li(
        &self,
        _: &kestrel_core::Scene,
        ray: kestrel_core::shape::Ray,
        s: &mut kestrel_core::sampler::SampleStream,
        _: &mut Counters,
    ) -> Spectrum {
        let u = s.next_1d();
        if u < 0.1 {
            Spectrum::new(f32::NAN, 1.0, 1.0)
        } else if u < 0.2 {
            Spectrum::splat(f32::INFINITY)
        } else {
            Spectrum::splat(ray.d.y.abs())
        }
    }
}

#[test]
fn non_finite_samples_are_counted_and_left_out() {
    let scene =
        kestrel_core::load_str(&multi_light_scene(false), std::path::Path::new("t.xml"), &Default::default()).unwrap();
    let tile = Rect { x0: 0, y0: 0, w: 48, h: 36 };
    let (block, stats) = render_tile(&scene, &Poisoned, tile, 0..16, 1);
    assert_eq!(stats.samples, 48 * 36 * 16);
    let frac = stats.nonfinite as f64 / stats.samples as f64;
    assert!((frac - 0.2).abs() < 0.01, "{frac}");
    let img = block.develop();
    assert!(img.data.iter().all(|p| p.is_finite() && p.min_element() >= 0.0 && p.max_element() <= 1.0));
}

/// The Sobol sampler (Mitsuba's `ldsampler`, `stratified`, ... map to it) estimates the
/// same image as the independent one, with less variance at equal spp.
#[test]
fn sobol_sampler_is_unbiased_and_converges_faster() {
    let cornell =
        std::fs::read_to_string(workspace().join("data/scenes/cornell/cornell.xml")).unwrap().replace("$res", "48");
    let sobol = cornell.replace(r#"<sampler type="independent">"#, r#"<sampler type="ldsampler">"#);
    assert_ne!(sobol, cornell);
    let independent = runs_str(&cornell, None, 128, 8, 1);
    let sobol = runs_str(&sobol, None, 128, 8, 2);
    let cmp = compare_runs(&sobol, &independent, 0.01, 9.0);
    println!("sobol vs independent: {cmp}");
    assert!(cmp.passed(), "{cmp}");
    let mean_var = |v: &kestrel_core::imageio::RgbImage| {
        v.data.iter().map(|p| p.as_dvec3().element_sum()).sum::<f64>() / v.data.len() as f64
    };
    let (var_i, var_s) = (mean_var(&independent.var), mean_var(&sobol.var));
    println!("mean per-pixel variance at 128 spp: independent {var_i:.3e}, sobol {var_s:.3e} ({:.2}x)", var_i / var_s);
    assert!(var_s < var_i, "sobol {var_s} vs independent {var_i}");
}

/// Picking area lights by power (the default) and uniformly (as Mitsuba) are both
/// unbiased: their renders agree. On one bright light among eighteen dim ones the
/// power rule's variance is far lower at the same samples (its error against time is
/// in the README, from `scripts/light_selection.sh`).
#[test]
fn light_selection_by_power_is_unbiased_and_less_noisy() {
    let path = workspace().join("data/scenes/lights/one_bright_many_dim.xml");
    let xml = std::fs::read_to_string(&path).unwrap().replace("$res", "48").replace("$spp", "16");
    let uniform_xml = xml.replace(
        r#"<integer name="max_depth" value="5"/>"#,
        r#"<integer name="max_depth" value="5"/><string name="light_selection" value="uniform"/>"#,
    );
    assert_ne!(xml, uniform_xml);
    let power = runs_str(&xml, None, 32, 8, 40);
    let uniform = runs_str(&uniform_xml, None, 32, 8, 41);
    let cmp = compare_runs(&power, &uniform, 0.01, 1.0);
    println!("power vs uniform selection: {cmp}");
    assert!(cmp.passed(), "{cmp}");
    // Relative variance (as relMSE weighs error), against the better-converged mean.
    let rel = |r: &Runs| -> f64 {
        r.var
            .data
            .iter()
            .zip(&power.mean.data)
            .map(|(v, m)| ((v.x + v.y + v.z) / (m.x + m.y + m.z + 0.03).powi(2)) as f64)
            .sum()
    };
    let ratio = rel(&uniform) / rel(&power);
    println!("relative variance, uniform / power selection: {ratio:.1}");
    assert!(ratio > 3.0, "power selection should cut the variance several times here: {ratio}");
}

/// A mesh whose vertex colours are its radiance (`mesh_attribute` on an area light):
/// light sampling by the attribute's bound per triangle, with the light picked by its
/// area-weighted mean among others, agrees with BSDF sampling, which only looks the
/// colours up where rays land. (The other light is large: BSDF sampling must hit it
/// often enough from every pixel for 8 runs to estimate the variance.)
fn vertex_coloured_light_scene() -> String {
    format!(
        r#"<scene version="3.0.0">
        <sensor type="perspective"><float name="fov" value="50"/>
          <transform name="to_world"><lookat origin="0, 1.2, 4" target="0, 0.4, 0" up="0, 1, 0"/></transform>
          <film type="hdrfilm"><integer name="width" value="40"/><integer name="height" value="30"/><rfilter type="box"/></film></sensor>
        <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
          <bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></shape>
        <shape type="ply"><string name="filename" value="{ply}"/>
          <transform name="to_world"><scale value="0.8"/><rotate x="1" angle="60"/><translate y="1.3" z="-0.6"/></transform>
          <emitter type="area"><texture name="radiance" type="mesh_attribute">
            <string name="name" value="vertex_color"/><float name="scale" value="6"/></texture></emitter></shape>
        <shape type="sphere"><point name="center" x="1.4" y="1.0" z="0.3"/><float name="radius" value="0.4"/>
          <emitter type="area"><rgb name="radiance" value="1, 1, 0.7"/></emitter></shape>
        </scene>"#,
        ply = workspace().join("data/scenes/geometry/colors.ply").display()
    )
}

/// Why a scene is refused (it must be).
fn refusal(xml: &str) -> String {
    match kestrel_core::loader::load_str(xml, std::path::Path::new("t.xml"), &opts(&[], None, 1, 0)) {
        Ok(_) => panic!("the scene should be refused"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn vertex_coloured_lights_agree_by_light_and_by_bsdf_sampling() {
    let xml = vertex_coloured_light_scene();
    let light = runs_str(&xml, Some("direct"), 64, 8, 31);
    // 4096 spp: at 1024, floor pixels at the image's edge, which BSDF sampling lights
    // by rare hits, failed for two of three seeds (their 8 runs all but missed).
    let bsdf = runs_str(&xml, Some("direct_bsdf"), 4096, 8, 32);
    let cmp = compare_runs(&light, &bsdf, 0.01, 1.0);
    println!("direct vs direct_bsdf: {cmp}");
    assert!(cmp.passed(), "{cmp}");
    // MIS (path at depth 2) needs the density of a light sample at any hit to be the
    // one it was drawn with.
    let depth_2 = r#"<integrator type="path"><integer name="max_depth" value="2"/></integrator><sensor"#;
    let mis = runs_str(&xml.replace("<sensor", depth_2), Some("path"), 64, 8, 33);
    let cmp = compare_runs(&light, &mis, 0.01, 1.0);
    println!("direct vs path: {cmp}");
    assert!(cmp.passed(), "{cmp}");
    // The light's power is its colours' mean (not the 0.5 a texture's mean stands for).
    let scene = kestrel_core::loader::load_str(&xml, std::path::Path::new("t.xml"), &opts(&[], None, 1, 0)).unwrap();
    let kestrel_core::emitter::Emitter::Area(a) = &scene.emitters[scene.geometry.shapes[1].emitter.unwrap() as usize]
    else {
        panic!()
    };
    // (red runs 0.1..0.9 across the grid, mean 0.5; blue is mostly 0.9 but for one
    // darker corner; 0.5 x 6 = 3 in every channel would be the placeholder.)
    assert!((a.radiance.x - 3.0).abs() < 0.05 && a.radiance.z > 3.9 && a.radiance.z < 5.4, "{}", a.radiance);
    // What cannot work is refused by name: an attribute the mesh lacks, a sphere, and a
    // texture holding an attribute.
    let ply = format!(
        r#"<shape type="ply"><string name="filename" value="{}"/>"#,
        workspace().join("data/scenes/geometry/colors.ply").display()
    );
    for (from, to, says) in [
        ("vertex_color\"/><float", "vertex_glow\"/><float", "lacks (it has: vertex_color"),
        (ply.as_str(), "<shape type=\"sphere\">", "lacks (it has: none)"),
    ] {
        assert!(xml.contains(from));
        let bad = xml.replace(from, to);
        let err = refusal(&bad);
        assert!(err.contains(says), "{err}");
    }
    let held = xml.replace(
        r#"<texture name="radiance" type="mesh_attribute">
            <string name="name" value="vertex_color"/><float name="scale" value="6"/></texture>"#,
        r#"<texture name="radiance" type="checkerboard"><texture name="color0" type="mesh_attribute">
            <string name="name" value="vertex_color"/></texture></texture>"#,
    );
    let err = refusal(&held);
    assert!(err.contains("not a texture holding one"), "{err}");
}
