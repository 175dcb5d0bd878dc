//! Geometry, sensors and filters against Mitsuba 3.9.1: serialized meshes, PLY uvs,
//! turned spheres and cylinders, unnormalized rotation axes, cylinder lights, the
//! orthographic camera and filters with negative lobes. References and their
//! commands: data/references/README.md.

mod common;
use common::*;
use kestrel_core::math::{Vec2, Vec3};
use kestrel_core::shape::serialized;
use std::path::Path;

#[allow(dead_code)]
#[path = "../examples/geometry_assets.rs"]
mod assets;

fn check_reference(scene: &str, reference: &str, spp: u32) {
    let (mean, var) = assert_matches_reference(&workspace().join("data/scenes").join(scene), &[], spp, reference);
    let reference = workspace().join("data/references").join(reference);
    // Teeth: the same render mirrored top to bottom fails.
    let mut flipped = mean.clone();
    for y in 0..mean.height {
        for x in 0..mean.width {
            flipped.data[y * mean.width + x] = mean.data[(mean.height - 1 - y) * mean.width + x];
        }
    }
    assert!(!against_reference(&flipped, &var, 8, &reference).passed());
}

#[test]
fn geometry_scene_matches_mitsuba() {
    check_reference("geometry/geometry.xml", "geometry.exr", 64);
}

#[test]
fn orthographic_scene_matches_mitsuba() {
    check_reference("geometry/orthographic.xml", "orthographic.exr", 64);
}

#[test]
fn instanced_scene_matches_mitsuba() {
    check_reference("geometry/instances.xml", "instances.exr", 64);
}

/// The committed `.serialized` files are what kestrel's writer makes of the meshes in
/// `examples/geometry_assets.rs`, and read back to exactly those meshes.
#[test]
fn committed_serialized_files_hold_the_generated_meshes() {
    let dir = workspace().join("data/scenes/geometry");
    for (file, version, double) in [("meshes_v4.serialized", 4, false), ("meshes_v3_double.serialized", 3, true)] {
        let bytes = std::fs::read(dir.join(file)).unwrap();
        let fresh = serialized::write(&assets::meshes(), version, double);
        for (i, want) in assets::meshes().iter().enumerate() {
            let m = serialized::decode(&bytes, i as u32, Path::new(file)).unwrap();
            assert_eq!(m.indices, serialized::decode(&fresh, i as u32, Path::new(file)).unwrap().indices);
            let p: Vec<Vec3> =
                want.positions.iter().map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)).collect();
            assert_eq!(m.positions, p, "{file} mesh {i}");
            assert_eq!(m.indices, want.triangles.to_vec());
            let uv = want.uvs.map(|u| u.iter().map(|u| Vec2::new(u[0] as f32, u[1] as f32)).collect::<Vec<_>>());
            assert_eq!(m.uvs, uv, "{file} mesh {i}: uvs as stored");
            assert_eq!(m.normals.is_some(), want.normals.is_some());
        }
    }
}

type V3 = [f32; 3];

/// uv, dp/du, dp/dv and normals of every shape kind at the same points as Mitsuba 3.9.1's
/// `scene.ray_intersect` (values printed by Mitsuba, an independent expectation):
/// textures and, later, bump and normal maps depend on them.
#[test]
fn surface_parameterization_of_every_shape_matches_mitsuba() {
    let xml = r#"<scene version="3.0.0"><sensor type="perspective"/>
      <shape type="cube"><transform name="to_world"><translate z="-12"/></transform></shape>
      <shape type="sphere"><transform name="to_world"><scale value="0.9"/><rotate z="1" angle="35"/><rotate x="1" angle="70"/><translate z="-20"/></transform></shape>
      <shape type="cylinder"><point name="p0" x="0" y="0" z="0"/><point name="p1" x="0.3" y="1.6" z="0.2"/><float name="radius" value="0.45"/>
        <transform name="to_world"><rotate y="1" angle="30"/><translate z="-30"/></transform></shape>
      <shape type="rectangle"><transform name="to_world"><translate z="-5"/></transform></shape>
      <shape type="disk"><transform name="to_world"><translate z="-8"/></transform></shape>
    </scene>"#;
    let s = kestrel_core::load_str(xml, Path::new("t.xml"), &Default::default()).unwrap();
    // (origin, direction) -> (uv, dp/du, n, dp/dv), from Mitsuba.
    #[rustfmt::skip]
    let cases: [(V3, V3, [f32; 2], V3, V3, V3); 7] = [
        ([0.2, 0.3, -10.0], [0.0, 0.0, -1.0], [0.65, 0.6], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0], [2.0, 0.0, 0.0]),
        ([-1.5, 0.3, -11.5], [1.0, 0.0, 0.0], [0.65, 0.75], [0.0, 2.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 2.0]),
        ([0.2, -1.7, -11.6], [0.0, 1.0, 0.0], [0.7, 0.6], [0.0, 0.0, 2.0], [0.0, -1.0, 0.0], [2.0, 0.0, 0.0]),
        ([0.3, 0.2, -15.0], [0.0, 0.0, -1.0], [0.0983807, 0.466658], [-5.29857, 0.644694, 1.77128], [0.333333, 0.222222, 0.916246], [0.0990831, 2.73761, -0.700014]),
        ([0.05, 0.6, -25.0], [0.0, 0.0, -1.0], [0.609255, 0.367454], [2.70976, -0.61692, 0.520553], [-0.182691, 0.0268298, 0.982804], [0.359808, 1.6, 0.0232051]),
        ([0.2, 0.3, -4.0], [0.0, 0.0, -1.0], [0.6, 0.65], [2.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 2.0, 0.0]),
        ([0.5, 0.3, -7.0], [0.0, 0.0, -1.0], [0.583095, 0.0860105], [0.857493, 0.514496, 0.0], [0.0, 0.0, 1.0], [-1.88496, std::f32::consts::PI, 0.0]),
    ];
    for (o, d, uv, dpdu, n, dpdv) in cases {
        let ray = kestrel_core::shape::Ray::new(Vec3::from(o), Vec3::from(d));
        let h = s.intersect(&ray).expect("a hit");
        let what = format!("ray {o:?} {d:?}: uv {:?} dpdu {:?} n {:?} dpdv {:?}", h.uv, h.dpdu, h.ns, h.dpdv);
        assert!((h.uv - Vec2::from(uv)).abs().max_element() < 1e-4, "uv: {what}");
        assert!((h.ns - Vec3::from(n)).abs().max_element() < 1e-4, "normal: {what}");
        assert!((h.dpdu - Vec3::from(dpdu)).abs().max_element() < 1e-3 * Vec3::from(dpdu).length(), "dp/du: {what}");
        assert!((h.dpdv - Vec3::from(dpdv)).abs().max_element() < 1e-3 * Vec3::from(dpdv).length(), "dp/dv: {what}");
    }
}

/// An RGBA film: the colour matches Mitsuba's like any reference, and the alpha channel
/// (coverage of the shapes, filtered, ringing below 0 and above 1 with the mitchell
/// filter's negative lobes) matches Mitsuba's alpha by the same noise-aware test.
#[test]
fn alpha_channel_matches_mitsuba() {
    use kestrel_core::compare::{compare, mean_and_variance};
    use kestrel_core::imageio::{read_exr, RgbImage};
    let scene = workspace().join("data/scenes/geometry/alpha.xml");
    assert_matches_reference(&scene, &[], 64, "alpha.exr");
    let grey = |img: &RgbImage| {
        let a = img.alpha.as_ref().expect("an alpha channel");
        RgbImage { data: a.iter().map(|&v| Vec3::splat(v)).collect(), alpha: None, ..img.clone() }
    };
    let runs: Vec<RgbImage> = (1..=8u64)
        .map(|seed| {
            let s = kestrel_core::load_file(&scene, &opts(&[], None, 64, seed * 7919)).unwrap();
            grey(&render_scene(&s))
        })
        .collect();
    let (mean, var) = mean_and_variance(&runs);
    let refs = workspace().join("data/references");
    let (rm, rv) =
        (grey(&read_exr(&refs.join("alpha.exr")).unwrap()), grey(&read_exr(&refs.join("alpha_var.exr")).unwrap()));
    let cmp = compare((&mean, &var, 8), (&rm, &rv, 8), 0.01, 9.0);
    println!("alpha: {cmp}");
    assert!(cmp.passed(), "alpha: {cmp}");
    assert!(mean.data.iter().any(|p| p.x < -0.005) && mean.data.iter().any(|p| p.x > 1.005), "the lobes ring");
    // Teeth: coverage without the filter's lobes (clamped to [0, 1]) fails.
    let mut clamped = mean.clone();
    clamped.data.iter_mut().for_each(|p| *p = p.clamp(Vec3::ZERO, Vec3::ONE));
    assert!(!compare((&clamped, &var, 8), (&rm, &rv, 8), 0.01, 9.0).passed());
}

/// `sample_border`: edge pixels get the splats of samples beyond the image, as in
/// Mitsuba; the same scene rendered without it differs at the edges and fails.
#[test]
fn sample_border_matches_mitsuba() {
    let scene = workspace().join("data/scenes/geometry/sample_border.xml");
    assert_matches_reference(&scene, &[], 64, "sample_border.exr");
    let (mean, var) = render_runs(&scene, &[("border", "false")], None, 64, 8);
    let cmp = against_reference(&mean, &var, 8, &workspace().join("data/references/sample_border.exr"));
    assert!(!cmp.passed(), "without sample_border the edges must differ: {cmp}");
}
