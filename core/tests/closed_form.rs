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
        for integ in ["path", "direct", "direct_bsdf"] {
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
#[test]
fn point_light_irradiance_on_a_plane() {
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
          <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf></shape>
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
    let zero = constant_image(res, res, Spectrum::ZERO);
    for integ in ["path", "direct"] {
        let (m, v) = render_runs_str(&xml, Some(integ), 32, 8);
        let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
        println!("point light {integ}: {cmp}");
        assert!(cmp.passed(), "{integ}: {cmp}");
    }
}
