//! Numerical extremes. Each test states the bound it checks and why it is right.
//! Statistical comparisons use `compare` (per-pixel Welch t-test, Sidak-corrected to a 1%
//! family-wise false alarm, plus the image-wide mean within 4.5 standard errors); their
//! noise comes from independent runs (`compare_runs` refuses renders that share a seed),
//! so a failure means a real difference in expectation.

mod common;
use common::*;
use kestrel_core::compare::{compare, constant_image};
use kestrel_core::film::{Block, Rect};
use kestrel_core::math::Spectrum;
use kestrel_core::render::{render_image, render_tile};
use kestrel_core::{integrator, load_str, LoadOptions};
use std::path::Path;

/// A small box room whose every length is multiplied by `s`.
fn room(s: f64) -> String {
    format!(
        r#"<scene version="3.0.0">
        <integrator type="path"><integer name="max_depth" value="5"/></integrator>
        <sensor type="perspective"><float name="fov" value="50"/><float name="near_clip" value="{near}"/><float name="far_clip" value="{far}"/>
          <transform name="to_world"><lookat origin="0, 1, 3.2" target="0, 0.9, 0" up="0, 1, 0"/><scale value="{s}"/></transform>
          <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/><rfilter type="box"/></film></sensor>
        <bsdf type="twosided" id="w"><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></bsdf>
        <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><scale value="{s}"/></transform><ref id="w"/></shape>
        <shape type="rectangle"><transform name="to_world"><translate y="1" z="-1"/><scale value="{s}"/></transform><ref id="w"/></shape>
        <shape type="rectangle"><transform name="to_world"><rotate y="1" angle="90"/><translate x="-1" y="1"/><scale value="{s}"/></transform><ref id="w"/></shape>
        <shape type="cube"><transform name="to_world"><scale value="0.3"/><rotate y="1" angle="25"/><translate x="0.3" y="0.3"/><scale value="{s}"/></transform><ref id="w"/></shape>
        <shape type="sphere"><point name="center" x="-0.4" y="0.25" z="0.4"/><float name="radius" value="0.25"/>
          <transform name="to_world"><scale value="{s}"/></transform><ref id="w"/></shape>
        <shape type="rectangle"><transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate y="1.9"/><scale value="{s}"/></transform>
          <emitter type="area"><rgb name="radiance" value="12"/></emitter></shape>
        </scene>"#,
        // Clip distances are in the camera's local units (Mitsuba's meaning), so the
        // camera's scaled to_world scales them along with the room.
        near = 1e-3,
        far = 1e3,
    )
}

/// Eight renders from seed stream `stream`.
fn runs_of(xml: &str, spp: u32, stream: u64) -> Runs {
    runs_str(xml, None, spp, 8, stream)
}

/// The comparisons below can see a 3% bias at the sizes and spp they use.
#[test]
fn comparison_is_calibrated_for_the_room() {
    calibrate(&room(1.0), None, 32, 1.0);
    calibrate(&room(1.0), None, 16, 1.0);
}

/// Scale: radiance does not depend on the unit of length, so the room scaled by 1e-4 ..
/// 1e7 must give the scale-1 image in expectation. Self-intersection acne would darken
/// it (shadow rays blocked by their own surface), light leaks would brighten it.
#[test]
fn scale_invariance_from_1e_minus_4_to_1e7() {
    let base = runs_of(&room(1.0), 32, 0);
    for (i, s) in [1e-4, 1e-2, 1e2, 1e4, 1e7].into_iter().enumerate() {
        let scaled = runs_of(&room(s), 32, 1 + i as u64);
        let cmp = compare_runs(&scaled, &base, 0.01, 1.0);
        println!("scale {s:e}: {cmp}");
        assert!(cmp.passed(), "scale {s:e}: {cmp}");
    }
}

/// A sphere light of radius r and radiance L has intensity pi r^2 L in every direction;
/// at r = 1e-4 (a ten-thousandth of the distances in the room) it must light the room as
/// a point light of that intensity does. The sphere's own solid angle is below 1e-8 sr,
/// far under any pixel's noise.
#[test]
fn tiny_sphere_light_matches_its_point_light_limit() {
    let base = room(1.0).replace(
        r#"<shape type="rectangle"><transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate y="1.9"/><scale value="1"/></transform>
          <emitter type="area"><rgb name="radiance" value="12"/></emitter></shape>"#,
        "LIGHT",
    );
    assert!(base.contains("LIGHT"));
    let r = 1e-4f64;
    let intensity = 2.0f64;
    let radiance = intensity / (std::f64::consts::PI * r * r);
    let sphere = base.replace("LIGHT", &format!(r#"<shape type="sphere"><point name="center" x="0" y="1.6" z="0.2"/><float name="radius" value="{r}"/><emitter type="area"><rgb name="radiance" value="{radiance}"/></emitter></shape>"#));
    let point = base.replace("LIGHT", &format!(r#"<emitter type="point"><point name="position" x="0" y="1.6" z="0.2"/><rgb name="intensity" value="{intensity}"/></emitter>"#));
    let cmp = compare_runs(&runs_of(&sphere, 32, 1), &runs_of(&point, 32, 2), 0.01, 1.0);
    println!("tiny sphere vs point: {cmp}");
    assert!(cmp.passed(), "{cmp}");
}

/// Very bright (1e10) and very dim (1e-10) emitters: the image scales linearly with the
/// emitter, so image / k must equal the k = 1 image in expectation, and stay finite.
#[test]
fn very_bright_and_very_dim_emitters_scale_linearly() {
    let base = runs_of(&room(1.0), 16, 0);
    for (i, k) in [1e10f64, 1e-10].into_iter().enumerate() {
        let xml = room(1.0).replace(r#"value="12""#, &format!(r#"value="{}""#, 12.0 * k));
        let r = runs_of(&xml, 16, 1 + i as u64);
        assert!(r.mean.data.iter().all(|p| p.is_finite()), "k = {k:e}: non-finite pixels");
        let normalised = Runs { mean: scaled(&r.mean, 1.0 / k), var: scaled(&r.var, 1.0 / (k * k)), seeds: r.seeds };
        let cmp = compare_runs(&normalised, &base, 0.01, 1.0);
        println!("emitter x {k:e}: {cmp}");
        assert!(cmp.passed(), "k = {k:e}: {cmp}");
    }
}

/// A lossless dielectric object in a uniform environment is invisible in expectation:
/// every ray leaving the camera ends in the same radiance (the furnace). Checked for
/// smooth and thin dielectrics at IORs close to 1 and high. With eta = 4 light is
/// trapped by total internal reflection for many bounces, so the path is capped at 64
/// bounces; the energy lost past the cap is below 1e-4 of the image here, under the noise.
/// A rough dielectric loses energy to the multiple scattering its microfacet model leaves
/// out (as Mitsuba's does), so there the bound is one-sided: no energy gain, i.e. the
/// image-wide mean at most 1 + 4.5 standard errors.
#[test]
fn dielectric_furnace_from_ior_1_0001_to_4() {
    let reference = constant_image(24, 24, Spectrum::splat(1.0));
    let zero = constant_image(24, 24, Spectrum::ZERO);
    for (bsdf, ior) in [
        ("dielectric", 1.0001),
        ("dielectric", 1.5),
        ("dielectric", 4.0),
        ("roughdielectric", 1.5),
        ("roughdielectric", 1.0001),
        ("thindielectric", 1.5),
    ] {
        let extra = if bsdf == "roughdielectric" { r#"<float name="alpha" value="0.3"/>"# } else { "" };
        let xml = format!(
            r#"<scene version="3.0.0"><integrator type="path"/>
            <sensor type="perspective"><float name="fov" value="40"/>
              <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
              <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/><rfilter type="box"/></film></sensor>
            <emitter type="constant"/>
            <shape type="sphere"><bsdf type="{bsdf}"><float name="int_ior" value="{ior}"/><float name="ext_ior" value="1"/>{extra}</bsdf></shape>
            </scene>"#
        );
        let Runs { mean: m, var: v, .. } = runs_of(&xml, 16, 0);
        assert!(m.data.iter().all(|p| p.is_finite()));
        let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
        println!("{bsdf} eta {ior}: {cmp}");
        if bsdf == "roughdielectric" {
            assert!(cmp.global_z.iter().all(|z| *z <= cmp.global_z_limit), "{bsdf} eta {ior} gains energy: {cmp}");
        } else {
            assert!(cmp.passed(), "{bsdf} eta {ior}: {cmp}");
        }
    }
}

/// Accumulation: 10,000 partials (every pixel of a 10 x 10 image times 100 one-sample
/// ranges) merged in reverse order give exactly the bits of one render: the film's
/// fixed-point sums are associative, so the bound is equality.
#[test]
fn ten_thousand_partials_merge_to_one_render() {
    let xml = room(1.0)
        .replace(r#"name="width" value="32""#, r#"name="width" value="10""#)
        .replace(r#"name="height" value="32""#, r#"name="height" value="10""#);
    let opts = LoadOptions { spp: Some(100), ..Default::default() };
    let scene = load_str(&xml, Path::new("t.xml"), &opts).unwrap();
    let integ = integrator::create(&scene);
    let (whole, _) = render_image(&scene, integ.as_ref(), &|_| {});
    let mut merged = Block::new(Rect { x0: 0, y0: 0, w: 10, h: 10 });
    let mut parts = 0;
    for y in (0..10).rev() {
        for x in (0..10).rev() {
            for s in (0..100).rev() {
                let (b, _) =
                    render_tile(&scene, integ.as_ref(), Rect { x0: x, y0: y, w: 1, h: 1 }, s..s + 1, scene.seed);
                merged.merge(&b);
                parts += 1;
            }
        }
    }
    assert_eq!(parts, 10_000);
    assert_eq!(merged, whole);
    // 1 spp renders too, and every pixel is finite.
    let one = load_str(&xml, Path::new("t.xml"), &LoadOptions { spp: Some(1), ..Default::default() }).unwrap();
    let (b, st) = render_image(&one, integrator::create(&one).as_ref(), &|_| {});
    assert_eq!(st.samples, 100);
    assert!(b.develop().data.iter().all(|p| p.is_finite()));
}

/// Hostile geometry gives a clear error or a correct image, never a crash or NaN:
/// degenerate and zero-area triangles and NaN or huge vertices are dropped (with a
/// warning); a camera inside a closed object sees only its inside (lit if two-sided,
/// black if one-sided); a camera looking exactly along a plane sees it edge-on, covering
/// at most the horizon's row of pixels.
#[test]
fn hostile_geometry_renders_finite_images() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.obj"),
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv nan 0 0\nv 1e30 1e30 1e30\nv 0 0 1\nf 1 2 3\nf 1 1 4\nf 5 2 4\nf 1 2 6\nf 1 2 4\nf 1 4 7\n",
    )
    .unwrap();
    let scene = |body: &str, camera: &str| {
        format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="60"/>
              <transform name="to_world">{camera}</transform>
              <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>
            <emitter type="constant"/><emitter type="point"><point name="position" x="0.2" y="0.3" z="0.4"/></emitter>{body}</scene>"#
        )
    };
    let cases = [
        (
            scene(
                r#"<shape type="obj"><string name="filename" value="bad.obj"/></shape>"#,
                r#"<lookat origin="0.5, 0.5, 3" target="0.5, 0.5, 0" up="0, 1, 0"/>"#,
            ),
            "degenerate, NaN and huge vertices",
        ),
        (
            scene(
                r#"<shape type="cube"><bsdf type="twosided"><bsdf type="diffuse"/></bsdf></shape>"#,
                r#"<lookat origin="0, 0, 0" target="0, 0, -1" up="0, 1, 0"/>"#,
            ),
            "camera inside a cube",
        ),
        (
            scene(
                r#"<shape type="sphere"><float name="radius" value="2"/></shape>"#,
                r#"<lookat origin="0, 0, 0" target="0, 0, -1" up="0, 1, 0"/>"#,
            ),
            "camera inside a sphere",
        ),
        (
            scene(
                r#"<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/></transform></shape>"#,
                r#"<lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/>"#,
            ),
            "rays parallel to a plane",
        ),
    ];
    for (xml, what) in &cases {
        let path = dir.path().join("s.xml");
        std::fs::write(&path, xml).unwrap();
        let s = kestrel_core::load_file(&path, &LoadOptions { spp: Some(8), ..Default::default() })
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        let (b, st) = render_image(&s, integrator::create(&s).as_ref(), &|_| {});
        assert_eq!(st.nonfinite, 0, "{what}: non-finite samples");
        let img = b.develop();
        assert!(img.data.iter().all(|p| p.is_finite()), "{what}");
        let mask = s.shape_mask();
        let hits = mask.iter().filter(|m| m.is_some()).count();
        if what.starts_with("camera inside") {
            // It sees its inside: every pixel's ray meets the shape, none the sky. The
            // cube's two-sided inside is lit by the point light within it; the sphere's
            // default BSDF is one-sided, so its inside is black, as in Mitsuba.
            assert_eq!(hits, mask.len(), "{what}: some pixels see past the shape");
            if what.ends_with("cube") {
                assert!(img.data.iter().all(|p| p.min_element() > 0.0), "{what}: unlit pixels");
            } else {
                assert!(img.data.iter().all(|p| *p == Spectrum::ZERO), "{what}: a one-sided inside must be black");
            }
        } else if what.starts_with("rays parallel") {
            // Edge-on, the plane covers no area of the image: at most the row of pixels at
            // the horizon may meet it, every other pixel sees the sky (radiance 1).
            assert!(hits <= 16, "{what}: {hits} pixels hit an edge-on plane");
            let sky = img.data.iter().filter(|p| (p.x - 1.0).abs() < 1e-4).count();
            assert!(sky >= 16 * 14, "{what}: only {sky} pixels see the sky");
        }
    }
    // The degenerate mesh keeps its one good triangle ((0,0,0), (1,0,0), (0,1,0)) and the
    // right triangle (0,0,0), (0,1,0), (0,0,1).
    let path = dir.path().join("s.xml");
    std::fs::write(&path, &cases[0].0).unwrap();
    let s = kestrel_core::load_file(&path, &LoadOptions::default()).unwrap();
    assert_eq!(s.geometry.prim_count(), 2);
}
