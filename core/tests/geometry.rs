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

/// `mesh_attribute`: PLY vertex colours interpolated, face weights and face colours,
/// 8-bit colours used as stored (0-255) as Mitsuba does, against Mitsuba 3.9.1.
#[test]
fn mesh_attributes_match_mitsuba() {
    check_reference("geometry/attributes.xml", "attributes.exr", 64);
}

fn attrs(ply: &str) -> Vec<(String, bool, usize, Vec<f32>)> {
    let m = kestrel_core::shape::ply::decode(ply.as_bytes(), Path::new("a.ply")).unwrap();
    let mut v: Vec<_> = m.attributes.into_iter().map(|a| (a.name, a.per_face, a.channels, a.data)).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// PLY properties become attributes by Mitsuba 3.9.1's rules; the expected names and
/// values are what Mitsuba's `attribute_buffer` returned for the same files.
#[test]
fn ply_attributes_are_named_as_mitsuba_names_them() {
    let a = attrs(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float quality\nproperty float u\nproperty float v\n\
         element face 1\nproperty list uchar int vertex_indices\nproperty float temperature\nproperty uchar r\nproperty uchar g\nproperty uchar b\n\
         end_header\n0 0 0 255 128 0 0.25 0 0\n1 0 0 64 32 16 0.5 1 0\n0 1 0 0 0 255 0.75 0 1\n3 0 1 2 7.5 10 20 30\n",
    );
    assert_eq!(
        a,
        vec![
            ("face_color".into(), true, 3, vec![10.0, 20.0, 30.0]),
            ("vertex_color".into(), false, 3, vec![255.0, 128.0, 0.0, 64.0, 32.0, 16.0, 0.0, 0.0, 255.0]),
        ]
    );
    let props = ["a_x", "b_x", "b_y", "b_z", "c_r", "c_g", "c_b", "d_0", "e_u", "e_v", "f_1", "f_2", "f_3", "s_w"];
    let mut ply =
        String::from("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n");
    props.iter().for_each(|p| ply += &format!("property float {p}\n"));
    ply += "element face 1\nproperty list uchar int vertex_indices\nproperty float q_x\nend_header\n";
    for (i, xyz) in ["0 0 0", "1 0 0", "0 1 0"].iter().enumerate() {
        let vals: Vec<String> = (0..props.len()).map(|k| (i * 100 + k).to_string()).collect();
        ply += &format!("{xyz} {}\n", vals.join(" "));
    }
    ply += "3 0 1 2 7.5\n";
    let names: Vec<(String, usize)> = attrs(&ply).into_iter().map(|a| (a.0, a.2)).collect();
    let want =
        [("face_q", 1), ("vertex_a", 1), ("vertex_b", 3), ("vertex_c_color", 3), ("vertex_d", 1), ("vertex_f", 3)];
    assert_eq!(names, want.map(|(n, c)| (n.to_string(), c)).to_vec());
    let vb = attrs(&ply).into_iter().find(|a| a.0 == "vertex_b").unwrap().3;
    assert_eq!(vb, vec![1.0, 2.0, 3.0, 101.0, 102.0, 103.0, 201.0, 202.0, 203.0]);
    // A quad face's value goes to both its triangles.
    let q = attrs(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\n\
         property list uchar int vertex_indices\nproperty float k_x\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 0.5\n",
    );
    assert_eq!(q, vec![("face_k".into(), true, 1, vec![0.5, 0.5])]);
}

/// Values at a point, as Mitsuba 3.9.1's `mesh_attribute` (scale 2) gave them at
/// barycentrics (0.25, 0.25) of this triangle.
#[test]
fn mesh_attribute_values_match_mitsuba() {
    let m = kestrel_core::shape::ply::decode(
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
          property float r\nproperty float g\nproperty float b\nproperty float w_x\nelement face 1\n\
          property list uchar int vertex_indices\nproperty float f_x\nproperty float c_x\nproperty float c_y\nproperty float c_z\n\
          end_header\n0 0 0 0.9 0.1 0.1 0.2\n1 0 0 0.1 0.9 0.1 0.5\n0 1 0 0.1 0.1 0.9 0.8\n3 0 1 2 0.3 0.6 0.2 0.1\n",
        Path::new("a.ply"),
    )
    .unwrap();
    let at = |name: &str| {
        m.attributes.iter().find(|a| a.name == name).unwrap().at(0, m.indices[0], Vec2::new(0.25, 0.25)) * 2.0
    };
    for (name, want) in
        [("vertex_color", [1.0, 0.6, 0.6]), ("vertex_w", [0.85; 3]), ("face_f", [0.6; 3]), ("face_c", [1.2, 0.4, 0.2])]
    {
        assert!((at(name) - Vec3::from(want)).abs().max_element() < 1e-5, "{name}: {}", at(name));
    }
}

#[test]
fn mesh_attribute_errors_name_the_shape() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("t.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float w_x\n\
         element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 1\n1 0 0 1\n0 1 0 1\n3 0 1 2\n",
    )
    .unwrap();
    let scene = |bsdf: &str| {
        format!(
            r#"<scene version="3.0.0"><shape type="ply"><string name="filename" value="t.ply"/>{bsdf}</shape>
            <shape type="sphere">{bsdf}</shape></scene>"#
        )
    };
    let load = |xml: String| {
        std::fs::write(dir.path().join("s.xml"), xml).unwrap();
        kestrel_core::load_file(&dir.path().join("s.xml"), &Default::default())
    };
    let tex = |n: &str| {
        format!(r#"<texture name="reflectance" type="mesh_attribute"><string name="name" value="{n}"/></texture>"#)
    };
    // The PLY has vertex_w; the sphere has no attributes at all.
    let e = load(scene(&format!(r#"<bsdf type="diffuse">{}</bsdf>"#, tex("vertex_w")))).unwrap_err().to_string();
    assert!(e.contains("s.xml:2:") && e.contains("'vertex_w'") && e.contains("has: none"), "{e}");
    let e = load(scene(&format!(r#"<bsdf type="diffuse">{}</bsdf>"#, tex("vertex_color")))).unwrap_err().to_string();
    assert!(e.contains("s.xml:1:") && e.contains("has: vertex_w"), "{e}");
    let e = load(scene(&format!(r#"<bsdf type="diffuse">{}</bsdf>"#, tex("color")))).unwrap_err().to_string();
    assert!(e.contains("must start with vertex_ or face_"), "{e}");
    let e = load(scene(&format!(
        r#"<bsdf type="plastic">{}</bsdf>"#,
        tex("vertex_w").replace("reflectance", "diffuse_reflectance")
    )))
    .unwrap_err()
    .to_string();
    assert!(e.contains("needs the texture's mean"), "{e}");
}

/// `luminance`, `luminance_alpha`, `xyz`, `xyza` films write Mitsuba's channels (Y; Y A;
/// X Y Z; X Y Z A), with Mitsuba's conversion: its render of a constant (0.2, 0.5, 0.9)
/// environment gave Y 0.46506628 and XYZ (0.42366132, 0.46506628, 0.9186677).
#[test]
fn luminance_and_xyz_films_write_mitsubas_channels() {
    use kestrel_core::imageio::{exr_channel_names, read_exr, write_image_as, Channels, RgbImage};
    let dir = tempfile::tempdir().unwrap();
    for (pf, channels, alpha) in [
        ("rgb", Channels::Rgb, false),
        ("luminance", Channels::Luminance, false),
        ("luminance_alpha", Channels::Luminance, true),
        ("xyz", Channels::Xyz, false),
        ("xyza", Channels::Xyz, true),
    ] {
        let xml = format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/>
            <integer name="height" value="4"/><string name="pixel_format" value="{pf}"/></film></sensor></scene>"#
        );
        let s = kestrel_core::load_str(&xml, Path::new("f.xml"), &Default::default()).unwrap();
        assert_eq!((s.film.channels, s.film.alpha), (channels, alpha), "{pf}");
    }
    let mut img = RgbImage::new(3, 2);
    img.data.iter_mut().for_each(|p| *p = Vec3::new(0.2, 0.5, 0.9));
    img.data[4] = Vec3::new(2.0, 0.0, 0.25);
    img.alpha = Some(vec![1.0, 0.5, 0.25, 0.0, 1.0, 1.0]);
    let y = dir.path().join("y.exr");
    write_image_as(&y, &img, Channels::Luminance).unwrap();
    assert_eq!(exr_channel_names(&y).unwrap(), ["A", "Y"]);
    let back = read_exr(&y).unwrap();
    assert!((back.data[0] - Vec3::splat(0.46506628)).abs().max_element() < 1e-6, "{}", back.data[0]);
    assert_eq!(back.alpha, img.alpha);
    let xyz = dir.path().join("xyz.exr");
    let opaque = RgbImage { alpha: None, ..img.clone() };
    write_image_as(&xyz, &opaque, Channels::Xyz).unwrap();
    assert_eq!(exr_channel_names(&xyz).unwrap(), ["X", "Y", "Z"]);
    // Read back as sRGB: the round trip through XYZ returns the colours.
    let back = read_exr(&xyz).unwrap();
    for (a, b) in back.data.iter().zip(&opaque.data) {
        assert!((*a - *b).abs().max_element() < 1e-5, "{a} vs {b}");
    }
    let x = kestrel_core::imageio::srgb_to_xyz(Vec3::new(0.2, 0.5, 0.9));
    assert!((x - Vec3::new(0.42366132, 0.46506628, 0.9186677)).abs().max_element() < 1e-6, "{x}");
    // A PNG is for display: luminance as grey.
    let png = dir.path().join("y.png");
    write_image_as(&png, &opaque, Channels::Luminance).unwrap();
    let grey = kestrel_core::imageio::decode(&std::fs::read(&png).unwrap(), &png, true).unwrap();
    assert!(grey.data.iter().all(|p| p.x == p.y && p.y == p.z));
}

/// A ray whose direction has a negative zero component (what a null crossing of an
/// axis-aligned ray keeps) meets what the same ray with +0 meets: obvhs's traversal
/// lost such rays, which `volpath` then saw as never leaving a medium.
#[test]
fn rays_with_negative_zero_directions_hit() {
    let xml = r#"<scene version="3.0.0"><sensor type="perspective"/><shape type="cube"><transform name="to_world"><scale x="4" y="4" z="0.5"/></transform></shape></scene>"#;
    let s = kestrel_core::load_str(xml, std::path::Path::new("t.xml"), &Default::default()).unwrap();
    for d in [glam::Vec3::new(0.0, -0.0, -1.0), glam::Vec3::new(-0.0, -0.0, -1.0), glam::Vec3::new(-0.0, 0.0, 1.0)] {
        for o in
            [glam::Vec3::new(-1.06, -1.08, 0.3), glam::Vec3::new(1.06, 1.08, 0.0), glam::Vec3::new(0.5, -2.0, -0.2)]
        {
            let h = s.geometry.intersect(&kestrel_core::shape::Ray::new(o, d));
            let want = 0.5 - o.z * d.z.signum();
            assert!(h.is_some_and(|h| (h.t - want).abs() < 1e-4), "{o} {d}: {:?}", h.map(|h| h.t));
        }
    }
}

/// Rays aimed at the shared edges and vertices of a tilted triangle grid, from both
/// sides and at grazing angles, all hit it where they were aimed (and rays at the
/// triangles' insides too). Möller-Trumbore, kestrel's triangle test before the
/// watertight one, lost 284 of these 4,840 rays, none of them aimed inside.
#[test]
fn rays_through_shared_edges_and_vertices_hit() {
    use kestrel_core::shape::{mesh::Mesh, Geometry, Ray, Shape, ShapeGeom};
    let n = 12u32;
    let rot = glam::Mat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1);
    let at =
        |i: u32, j: u32| rot * Vec3::new(i as f32 * 0.37 - 2.0, j as f32 * 0.29 - 1.5, 0.0) + Vec3::new(0.1, 0.2, 3.0);
    let positions: Vec<Vec3> = (0..=n).flat_map(|j| (0..=n).map(move |i| (i, j))).map(|(i, j)| at(i, j)).collect();
    let v = |i: u32, j: u32| j * (n + 1) + i;
    let mut indices = Vec::new();
    for j in 0..n {
        for i in 0..n {
            // Alternating diagonals, so that edges meet in fans of four and of eight.
            if (i + j) % 2 == 0 {
                indices.extend([[v(i, j), v(i + 1, j), v(i + 1, j + 1)], [v(i, j), v(i + 1, j + 1), v(i, j + 1)]]);
            } else {
                indices.extend([[v(i, j), v(i + 1, j), v(i, j + 1)], [v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)]]);
            }
        }
    }
    let mesh = Mesh { positions, normals: None, uvs: None, indices, attributes: Vec::new() };
    let geometry = Geometry::build(vec![Shape::new(ShapeGeom::Mesh(mesh), 0, None)]);
    let normal = rot * Vec3::Z;
    let mut state = 7u64;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 40) as f32) / (1u64 << 24) as f32
    };
    let (mut rays, mut missed) = (0, Vec::new());
    for j in 1..n {
        for i in 1..n {
            // The vertex, points on the edges leaving it (along the grid lines and the
            // diagonals) as the interpolation of two vertices, and a point inside.
            let p = at(i, j);
            let targets = [
                p,
                p.lerp(at(i + 1, j), 0.5),
                p.lerp(at(i, j + 1), 0.3),
                p.lerp(at(i + 1, j + 1), 0.7),
                (p + at(i + 1, j) + at(i, j + 1) * 0.9 + at(i + 1, j + 1) * 1.1) * 0.25,
            ];
            for (kind, target) in targets.into_iter().enumerate() {
                for k in 0..8 {
                    let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                    // Steep to grazing (cosine down to ~0.05).
                    let tilt = 0.05 + 0.95 * next();
                    let tangent = rot * Vec3::new(next() - 0.5, next() - 0.5, 0.0).normalize_or(Vec3::X);
                    let dir = (tangent * (1.0 - tilt * tilt).sqrt() + normal * tilt * side).normalize();
                    let o = target + dir * (1.0 + 4.0 * next());
                    let ray = Ray::new(o, -dir);
                    rays += 1;
                    match geometry.intersect(&ray) {
                        Some(h) if (h.p - target).length() < 1e-4 => {}
                        h => missed.push((kind, target, dir, h.map(|h| h.p))),
                    }
                }
            }
        }
    }
    let kinds: Vec<usize> = (0..5).map(|k| missed.iter().filter(|m| m.0 == k).count()).collect();
    assert!(
        missed.is_empty(),
        "{} of {rays} rays lost (by target: vertex, three edges, inside: {kinds:?}): {:?}",
        missed.len(),
        &missed[..missed.len().min(4)]
    );
}
