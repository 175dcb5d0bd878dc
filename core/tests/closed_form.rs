//! Renders checked against closed forms.
//!
//! Bounds: each render is the mean of 8 independent runs, with the per-pixel variance
//! of that mean estimated from the runs; `compare` holds all pixels together to a 1%
//! false-alarm rate (Sidak) and the image-wide mean to 4.5 standard errors. The
//! closed-form reference has no noise, so only kestrel's own noise enters the test.

mod common;
use common::*;
use kestrel_core::compare::{compare, constant_image};
use kestrel_core::imageio::RgbImage;
use kestrel_core::math::Spectrum;

fn furnace_scene(integrator: &str, shape: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
        <integrator type="{integrator}"/>
        <sensor type="perspective"><float name="fov" value="40"/>
          <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
          <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/><rfilter type="box"/></film></sensor>
        <emitter type="constant"><rgb name="radiance" value="0.8, 1.0, 1.3"/></emitter>
        {shape}
        </scene>"#
    )
}

/// White furnace: albedo-1 diffuse objects inside a uniform environment of radiance L
/// look exactly like the environment (every pixel equals L), whatever the estimator.
#[test]
fn white_furnace_every_integrator() {
    let env = Spectrum::new(0.8, 1.0, 1.3);
    let reference = constant_image(32, 32, env);
    let zero = constant_image(32, 32, Spectrum::ZERO);
    let sphere = r#"<shape type="sphere"><bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf></shape>"#;
    let cube = r#"<shape type="cube"><transform name="to_world"><rotate y="1" angle="30"/><rotate x="1" angle="20"/></transform>
                  <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf></bsdf></shape>"#;
    for shape in [sphere, cube] {
        for integ in ["path", "guided", "direct", "direct_bsdf"] {
            let (m, v) = render_runs_str(&furnace_scene(integ, shape), None, 16, 8);
            let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
            println!("furnace {integ}: {cmp}");
            assert!(cmp.passed(), "furnace {integ}: {cmp}");
        }
    }
    // ...and the test can fail: albedo 0.9 is not a furnace.
    let grey = sphere.replace("value=\"1\"", "value=\"0.9\"");
    let (m, v) = render_runs_str(&furnace_scene("path", &grey), None, 16, 8);
    assert!(!compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0).passed());
}

/// A diffuse plane z = 0 (albedo rho) under a point light of intensity I at height h:
/// L(x) = rho / pi * I * h / r^3. The camera looks straight down; each pixel of a box
/// filter is the average of L over its footprint, integrated here by a 24 x 24
/// midpoint rule (error below 1e-5 relative, far under the noise).
/// The scene of [`point_light_irradiance_on_a_plane`] with the plane's BSDF given, and
/// the closed form for a diffuse plane of albedo 0.6.
fn plane_under_point_light(bsdf: &str) -> (String, RgbImage) {
    let (rho, intensity, h) = (0.6f64, 5.0f64, 1.5f64);
    let res = 24usize;
    let fov = 60.0f64;
    let cam_z = 3.0f64;
    let xml = format!(
        r#"<scene version="3.0.0">
        <sensor type="perspective"><float name="fov" value="{fov}"/>
          <transform name="to_world"><lookat origin="0, 0, {cam_z}" target="0, 0, 0" up="0, 1, 0"/></transform>
          <film type="hdrfilm"><integer name="width" value="{res}"/><integer name="height" value="{res}"/><rfilter type="box"/></film></sensor>
        <emitter type="point"><point name="position" x="0.3" y="-0.2" z="{h}"/><rgb name="intensity" value="{intensity}"/></emitter>
        <shape type="rectangle"><transform name="to_world"><scale value="10"/></transform>
          {bsdf}</shape>
        </scene>"#
    );
    let tan = (fov.to_radians() / 2.0).tan();
    let mut reference = RgbImage::new(res, res);
    let n = 24;
    for py in 0..res {
        for px in 0..res {
            let mut acc = 0.0;
            for j in 0..n {
                for i in 0..n {
                    let sx = (px as f64 + (i as f64 + 0.5) / n as f64) / res as f64;
                    let sy = (py as f64 + (j as f64 + 0.5) / n as f64) / res as f64;
                    // Camera x is image-left; looking down -z with up +y, image-left is world -x.
                    let wx = -(1.0 - 2.0 * sx) * tan * cam_z;
                    let wy = (1.0 - 2.0 * sy) * tan * cam_z;
                    let (dx, dy) = (wx - 0.3, wy + 0.2);
                    let r = (dx * dx + dy * dy + h * h).sqrt();
                    acc += rho / std::f64::consts::PI * intensity * h / (r * r * r);
                }
            }
            reference.data[py * res + px] = Spectrum::splat((acc / (n * n) as f64) as f32);
        }
    }
    (xml, reference)
}

#[test]
fn point_light_irradiance_on_a_plane() {
    let (xml, reference) =
        plane_under_point_light(r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>"#);
    let res = reference.width;
    let zero = constant_image(res, res, Spectrum::ZERO);
    for integ in ["path", "direct"] {
        let (m, v) = render_runs_str(&xml, Some(integ), 32, 8);
        let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
        println!("point light {integ}: {cmp}");
        assert!(cmp.passed(), "{integ}: {cmp}");
    }
}

/// A mask of opacity a over that plane, with nothing behind it: `direct` sees a times
/// the diffuse plane; `path`, as Mitsuba 3.9.1, a squared (a sample that crossed the
/// mask and met nothing is not valid, so its light sample at the mask is dropped).
/// And inside a uniform environment (every sample valid), `path` sees a times the plane.
#[test]
fn mask_over_the_void_shows_its_opacity_squared_in_path() {
    let a = 0.6f32;
    let mask = format!(
        r#"<bsdf type="mask"><float name="opacity" value="{a}"/><bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></bsdf>"#
    );
    let (xml, plane) = plane_under_point_light(&mask);
    let res = plane.width;
    let zero = constant_image(res, res, Spectrum::ZERO);
    for (integ, factor, wrong) in [("path", a * a, a), ("direct", a, a * a)] {
        let (m, v) = render_runs_str(&xml, Some(integ), 32, 8);
        let cmp = compare((&m, &v, 8), (&scaled(&plane, factor as f64), &zero, 1_000_000), 0.01, 1.0);
        println!("mask {integ}: {cmp}");
        assert!(cmp.passed(), "{integ}: {cmp}");
        assert!(!compare((&m, &v, 8), (&scaled(&plane, wrong as f64), &zero, 1_000_000), 0.01, 1.0).passed());
    }
    // A black environment makes every sample valid: a times the plane.
    let lit = xml.replace("</scene>", r#"<emitter type="constant"><rgb name="radiance" value="0"/></emitter></scene>"#);
    let (m, v) = render_runs_str(&lit, Some("path"), 32, 8);
    let cmp = compare((&m, &v, 8), (&scaled(&plane, a as f64), &zero, 1_000_000), 0.01, 1.0);
    assert!(cmp.passed(), "mask under a black environment: {cmp}");
}

/// A mask (of a twosided albedo-1 diffuse) and a null sphere in a uniform environment
/// conserve energy: the furnace holds for `path`, the null crossings counting as bounces.
#[test]
fn masks_and_nulls_pass_the_white_furnace() {
    let env = Spectrum::new(0.8, 1.0, 1.3);
    let reference = constant_image(32, 32, env);
    let zero = constant_image(32, 32, Spectrum::ZERO);
    let masked = r#"<shape type="sphere"><bsdf type="mask"><float name="opacity" value="0.4"/>
                    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf></bsdf></bsdf></shape>"#;
    let null = r#"<shape type="sphere"><bsdf type="null"/></shape>"#;
    for shape in [masked, null] {
        let (m, v) = render_runs_str(&furnace_scene("path", shape), None, 16, 8);
        let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
        assert!(cmp.passed(), "furnace {shape}: {cmp}");
    }
    // The test can fail: a mask of an albedo-0.8 diffuse is not a furnace.
    let grey = masked.replace("value=\"1\"", "value=\"0.8\"");
    let (m, v) = render_runs_str(&furnace_scene("path", &grey), None, 16, 8);
    assert!(!compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0).passed());
}

/// A scene of one emitter (`body`) reading `img.exr`, a `w` x `h` image with
/// `pixel(column, row)`, written beside it (and a sphere far away, so that it has a shape).
fn emitter_with_image(
    w: usize,
    h: usize,
    pixel: impl Fn(f32, f32) -> Spectrum,
    body: &str,
) -> (tempfile::TempDir, kestrel_core::Scene) {
    let dir = tempfile::tempdir().unwrap();
    let mut img = RgbImage::new(w, h);
    for j in 0..h {
        for i in 0..w {
            img.data[j * w + i] = pixel(i as f32, j as f32);
        }
    }
    kestrel_core::imageio::write_exr(&dir.path().join("img.exr"), &img).unwrap();
    let xml = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"/>{body}
        <shape type="sphere"><point name="center" x="0" y="0" z="-50"/></shape></scene>"#
    );
    std::fs::write(dir.path().join("s.xml"), xml).unwrap();
    let s = kestrel_core::load_file(&dir.path().join("s.xml"), &Default::default()).unwrap();
    (dir, s)
}

/// A spot light's projected `texture`, point by point against Mitsuba 3.9.1: intensity
/// 2, cutoff 30, beam 20 degrees, a 4 x 3 EXR; the values are Mitsuba's
/// `sample_direction` times the squared distance, towards each local direction.
#[test]
fn textured_spot_matches_mitsuba() {
    let body = r#"<emitter type="spot"><rgb name="intensity" value="2"/>
        <float name="cutoff_angle" value="30"/><float name="beam_width" value="20"/>
        <texture name="texture" type="bitmap"><string name="filename" value="img.exr"/></texture></emitter>"#;
    let (_dir, s) = emitter_with_image(4, 3, |i, j| Spectrum::new(0.1 + 0.25 * i, 0.1 + 0.4 * j, 0.5), body);
    let cases = [
        ([0.0, 0.0, 1.0], [0.95000005, 1.0, 1.0]),
        ([0.1, 0.05, 1.0], [1.1232054, 1.1039233, 1.0000002]),
        ([-0.2, 0.15, 1.0], [0.60358995, 1.3117695, 1.0000002]),
        ([0.3, -0.2, 1.0], [1.4696157, 0.5843079, 1.0000002]),
        ([0.05, 0.4, 1.0], [0.83394676, 1.3976028, 0.80450004]),
    ];
    for (d, want) in cases {
        let p = glam::Vec3::from(d).normalize() * 2.0;
        let ls = s.emitters[0].sample(&s.geometry, p, glam::Vec2::splat(0.5)).expect("inside the cone");
        let got = ls.value * (ls.dist * ls.dist);
        assert!((got - glam::Vec3::from(want)).abs().max_element() < 1e-4, "{d:?}: {got} vs {want:?}");
    }
}

/// A projector, point by point against Mitsuba 3.9.1's `sample_direction`: a 5 x 3
/// EXR, scale 3, fov 40, at the origin looking along +z; outside the frame or behind
/// it nothing arrives.
#[test]
fn projector_matches_mitsuba() {
    let body = r#"<emitter type="projector"><float name="scale" value="3"/><float name="fov" value="40"/>
        <texture name="irradiance" type="bitmap"><string name="filename" value="img.exr"/></texture>
        <transform name="to_world"><lookat origin="0, 0, 0" target="0, 0, 1" up="0, 1, 0"/></transform></emitter>"#;
    let (_dir, s) = emitter_with_image(5, 3, |i, j| Spectrum::new(0.1 + 0.2 * i, 0.1 + 0.4 * j, 0.7), body);
    assert!(s.emitters[0].is_delta());
    let cases = [
        ([0.0, 0.0, 2.0], Some([1.1780972, 1.1780972, 1.6493361])),
        ([0.3, 0.1, 2.0], Some([0.70118177, 0.8650321, 1.6698258])),
        ([-0.4, 0.2, 1.5], Some([3.7867265, 0.5842696, 3.0596974])),
        ([0.2, -0.25, 3.0], Some([0.43012235, 0.76769596, 0.7372007])),
        ([0.9, 0.0, 1.0], None),
        ([0.0, 0.0, -1.0], None),
    ];
    for (p, want) in cases {
        let ls = s.emitters[0].sample(&s.geometry, glam::Vec3::from(p), glam::Vec2::splat(0.5));
        match (ls, want) {
            (Some(ls), Some(w)) => {
                assert!(
                    (ls.value - glam::Vec3::from(w)).abs().max_element() < 1e-4 * 4.0,
                    "{p:?}: {} vs {w:?}",
                    ls.value
                )
            }
            (None, None) => {}
            (got, w) => panic!("{p:?}: {:?} vs {w:?}", got.map(|l| l.value)),
        }
    }
}

/// `hide_emitters` passes camera rays through an area light (as Mitsuba 3.9.1): direct
/// light on the wall behind a hidden light (max_depth 2) equals that behind a `null`
/// panel of the same shape, which blocks the same shadow rays (max_depth 3, since a null
/// crossing is a bounce). Showing the light black instead fails the comparison.
#[test]
fn hidden_area_light_shows_what_is_behind_it() {
    let scene = |panel: &str, depth: u32, hide: bool| {
        format!(
            r#"<scene version="3.0.0">
            <integrator type="path"><integer name="max_depth" value="{depth}"/><boolean name="hide_emitters" value="{hide}"/></integrator>
            <sensor type="perspective"><float name="fov" value="30"/>
              <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
              <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/><rfilter type="box"/></film></sensor>
            <emitter type="point"><point name="position" x="3" y="2" z="2"/><rgb name="intensity" value="20"/></emitter>
            <shape type="rectangle"><transform name="to_world"><scale value="3"/></transform><bsdf type="diffuse"/></shape>
            <shape type="rectangle"><transform name="to_world"><scale value="0.6"/><translate z="1"/></transform>{panel}</shape>
            </scene>"#
        )
    };
    let light = r#"<emitter type="area"><rgb name="radiance" value="5"/></emitter>"#;
    let hidden = runs_str(&scene(light, 2, true), None, 32, 8, 50);
    let null = runs_str(&scene(r#"<bsdf type="null"/>"#, 3, false), None, 32, 8, 51);
    let cmp = compare_runs(&hidden, &null, 0.01, 1.0);
    assert!(cmp.passed(), "hidden light vs null panel: {cmp}");
    // The centre pixel sees the lit wall, not a black light.
    assert!(hidden.mean.data[12 * 24 + 12].x > 0.05, "{}", hidden.mean.data[12 * 24 + 12]);
    let shown = runs_str(&scene(light, 2, false), None, 32, 8, 52);
    assert!(!compare_runs(&shown, &null, 0.01, 1.0).passed());
}

/// A textured area light sampled by its radiance times area, on a mesh and on each
/// analytic shape: the estimate of int L cos / d^2 dA from a point that sees it agrees
/// with sampling by area (and on the mesh with a quadrature of the same integral, so
/// no emitting point is missed, bilinear reach beside black texels and tiled uvs
/// included), its variance is far lower, and the density a sample reports is the one
/// `pdf_hit` finds at the point a ray meets.
#[test]
fn textured_lights_are_sampled_by_their_radiance() {
    use kestrel_core::shape::{Ray, ShapeGeom};
    let pixel = |i: f32, j: f32| {
        if (9.0..12.0).contains(&i) && (3.0..5.0).contains(&j) {
            Spectrum::new(50.0, 30.0, 10.0)
        } else if i < 4.0 || (6.0..9.0).contains(&i) {
            // Black texels, some beside the bright ones, where bilinear lookups still glow.
            Spectrum::ZERO
        } else {
            Spectrum::splat(0.02 * j)
        }
    };
    let tiled = r#"<transform name="to_uv"><scale x="2.3" y="1.7"/></transform>"#;
    let rectangle = r#"<shape type="rectangle"><transform name="to_world"><rotate z="1" angle="20"/></transform>"#;
    // Gain: how much lower the variance must be than by area. The sphere keeps sampling
    // its visible cap by solid angle (better than its texture over the whole sphere):
    // the same variance. Lights that are not flat sample half by area: seen from the
    // side of the bright texels (the cylinder) they still gain, seen from the side
    // away from them (the cube) they lose at most a factor two.
    let (front, away) = (glam::Vec3::new(1.6, 0.4, 1.3), glam::Vec3::new(-1.0, -1.5, 0.5));
    let cube = r#"<shape type="cube"><transform name="to_world"><scale value="0.5"/></transform>"#;
    let cases = [
        (rectangle, "bilinear", "", front, 3.0),
        (rectangle, "nearest", "", front, 3.0),
        (rectangle, "bilinear", tiled, front, 3.0),
        (
            r#"<shape type="sphere"><transform name="to_world"><rotate x="1" angle="30"/></transform>"#,
            "bilinear",
            "",
            front,
            1.0,
        ),
        (r#"<shape type="disk">"#, "nearest", tiled, front, 3.0),
        (r#"<shape type="cylinder">"#, "bilinear", "", away, 1.5),
        (cube, "bilinear", "", front, 0.5),
    ];
    for (shape_open, filter, to_uv, r, gain) in cases {
        let body = format!(
            r#"{shape_open}<emitter type="area"><texture name="radiance" type="bitmap"><string name="filename" value="img.exr"/>
            <string name="filter_type" value="{filter}"/>{to_uv}</texture></emitter></shape>"#
        );
        let what = format!("{shape_open} {filter} {to_uv}");
        let (_dir, s) = emitter_with_image(16, 12, pixel, &body);
        let shape = &s.geometry.shapes[0];
        let emitter = &s.emitters[shape.emitter.unwrap() as usize];
        let kestrel_core::emitter::Emitter::Area(light) = emitter else { panic!() };
        let texture = light.texture.as_ref().unwrap();
        let radiance =
            |uv: glam::Vec2| kestrel_core::math::luminance(texture.eval(&kestrel_core::bsdf::ShadingCtx::at_uv(uv)));
        let n = 400_000u64;
        let (mut sum, mut sum2, mut area_sum, mut area_sum2, mut mismatches) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0);
        for i in 0..n {
            let mut st = kestrel_core::sampler::SampleStream::new(3, 0, i);
            let u = st.next_2d();
            if let Some(ls) = emitter.sample(&s.geometry, r, u) {
                let v = kestrel_core::math::luminance(ls.value) as f64 / ls.pdf as f64;
                sum += v;
                sum2 += v * v;
                if i % 50 == 0 && v > 0.0 {
                    let hit = s.geometry.intersect(&Ray::new(r, ls.wi)).expect("the ray meets the light");
                    let pdf = emitter.pdf_hit(&s.geometry, r, &hit);
                    // 1%: the point a ray finds again on a curved light differs from the
                    // sampled one by float error (~1e-5 of the distance), which a grazing
                    // view turns into up to ~1% of the density.
                    if (pdf - ls.pdf).abs() > 1e-2 * ls.pdf {
                        mismatches += 1;
                    }
                }
            }
            if let Some((p, nl, pdf, uv)) = shape.sample_direction_uv(r, u) {
                if (p - r).dot(nl) < 0.0 {
                    let v = radiance(uv) as f64 / pdf as f64;
                    area_sum += v;
                    area_sum2 += v * v;
                }
            }
        }
        let nf = n as f64;
        let (mean, var) = (sum / nf, (sum2 / nf - (sum / nf).powi(2)) / nf);
        let (amean, avar) = (area_sum / nf, (area_sum2 / nf - (area_sum / nf).powi(2)) / nf);
        assert!(mean > 0.0, "{what}: nothing seen");
        assert!(
            (mean - amean).abs() < 4.0 * (var + avar).sqrt(),
            "{what}: {mean} +- {:.2e} against {amean} +- {:.2e} by area",
            var.sqrt(),
            avar.sqrt()
        );
        eprintln!("{what}: variance {:.1}x lower than by area", avar / var);
        assert!(var * gain <= avar, "{what}: variance {var:e} against {avar:e} by area");
        assert!(mismatches <= (n / 50) / 1000, "{what}: {mismatches} samples whose pdf differs from pdf_hit");
        // On the mesh, against a quadrature at the centroids of a fine grid on each triangle.
        let ShapeGeom::Mesh(mesh) = &shape.geom else { continue };
        let k = 800usize;
        let mut exact = 0.0f64;
        for t in 0..mesh.indices.len() {
            let da = mesh.tri_area(t) as f64 / (k * k) as f64;
            for j in 0..k {
                for i in 0..k - j {
                    for (di, dj) in [(1.0 / 3.0, 1.0 / 3.0), (2.0 / 3.0, 2.0 / 3.0)] {
                        if i + j + 1 == k && di > 0.5 {
                            continue;
                        }
                        let b = glam::Vec2::new((i as f32 + di) / k as f32, (j as f32 + dj) / k as f32);
                        let (p, nl, uv) = mesh.surface_at::<true>(t, b);
                        let to = p - r;
                        let d2 = to.length_squared();
                        if to.dot(nl) < 0.0 {
                            exact += (radiance(uv) * (to.dot(nl).abs() / d2.sqrt()) / d2) as f64 * da;
                        }
                    }
                }
            }
        }
        let tol = 4.0 * var.sqrt() + 2e-3 * exact;
        assert!((mean - exact).abs() < tol, "{what}: {mean} vs quadrature {exact} (tolerance {tol})");
    }
}
