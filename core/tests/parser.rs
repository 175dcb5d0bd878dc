//! Scene parsing: every feature, and every error naming file:line:col.

use kestrel_core::shape::ShapeGeom;
use kestrel_core::{load_file, load_str, LoadOptions, Scene};
use std::path::Path;

const SENSOR: &str = r#"<sensor type="perspective"><float name="fov" value="45"/>
  <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="6"/></film></sensor>"#;

fn scene(body: &str) -> String {
    format!("<scene version=\"3.0.0\">\n{SENSOR}\n{body}\n</scene>")
}

fn load(xml: &str) -> kestrel_core::Result<Scene> {
    load_str(xml, Path::new("t.xml"), &LoadOptions::default())
}

fn load_with(xml: &str, params: &[(&str, &str)]) -> kestrel_core::Result<Scene> {
    let opts = LoadOptions {
        params: params.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        ..Default::default()
    };
    load_str(xml, Path::new("t.xml"), &opts)
}

fn err(xml: &str) -> String {
    match load(xml) {
        Ok(_) => panic!("expected an error for:\n{xml}"),
        Err(e) => e.to_string(),
    }
}

fn sphere(s: &Scene, i: usize) -> (glam::Vec3, f32) {
    match &s.geometry.shapes[i].geom {
        ShapeGeom::Sphere(sp) => (sp.center, sp.radius),
        other => panic!("not a sphere: {other:?}"),
    }
}

#[test]
fn defaults_substitution_and_overrides() {
    let xml = r#"<scene version="3.0.0">
    <default name="spp" value="7"/>
    <default name="w" value="9"/>
    <sensor type="perspective"><float name="fov" value="45"/>
      <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
      <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="3"/></film></sensor>
    </scene>"#;
    let s = load(xml).unwrap();
    assert_eq!((s.spp, s.film.width), (7, 9));
    let s = load_with(xml, &[("spp", "11")]).unwrap();
    assert_eq!((s.spp, s.film.width), (11, 9));
}

#[test]
fn undefined_parameter_is_an_error_at_its_element() {
    let e = err(&scene(r#"<shape type="sphere"><float name="radius" value="$r"/></shape>"#));
    assert!(e.starts_with("t.xml:4:22:") && e.contains("$r is not defined"), "{e}");
}

#[test]
fn include_and_path() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("parts")).unwrap();
    std::fs::write(
        dir.path().join("parts/ball.xml"),
        r#"<scene version="3.0.0"><shape type="sphere"><float name="radius" value="$r"/></shape></scene>"#,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("main.xml"),
        scene(r#"<default name="r" value="2.5"/><path value="parts"/><include filename="ball.xml"/>"#),
    )
    .unwrap();
    let s = load_file(&dir.path().join("main.xml"), &LoadOptions::default()).unwrap();
    assert_eq!(sphere(&s, 0).1, 2.5);
    assert!(s.files.iter().any(|f| f.ends_with("parts/ball.xml")), "{:?}", s.files);
    // A missing include names the file and the element.
    std::fs::write(dir.path().join("bad.xml"), scene(r#"<include filename="nope.xml"/>"#)).unwrap();
    let e = load_file(&dir.path().join("bad.xml"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("bad.xml:4:1:") && e.contains("nope.xml") && e.contains("not found"), "{e}");
}

#[test]
fn include_cycle_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.xml"), r#"<scene version="3.0.0"><include filename="a.xml"/></scene>"#).unwrap();
    let e = load_file(&dir.path().join("a.xml"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("cycle"), "{e}");
}

#[test]
fn refs_named_unnamed_and_missing() {
    let s = load(&scene(
        r#"<bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.25"/></bsdf>
        <shape type="sphere"><ref id="grey"/></shape>
        <shape type="sphere"><ref name="bsdf" id="grey"/></shape>"#,
    ))
    .unwrap();
    assert_eq!(s.geometry.shapes[0].bsdf, s.geometry.shapes[1].bsdf, "a referenced BSDF is built once");
    let e = err(&scene(r#"<shape type="sphere"><ref id="nothing"/></shape>"#));
    assert!(e.starts_with("t.xml:4:22:") && e.contains("no object has this id"), "{e}");
    let e = err(&scene(r#"<bsdf type="diffuse" id="a"/><bsdf type="diffuse" id="a"/>"#));
    assert!(e.starts_with("t.xml:4:30:") && e.contains("already used at t.xml:4:1"), "{e}");
}

#[test]
fn unknown_things_are_errors_with_location() {
    let e = err(&scene(r#"<shape type="teapot"/>"#));
    assert!(e.starts_with("t.xml:4:1:") && e.contains("unknown shape type 'teapot'"), "{e}");
    let e = err(&scene("<shape type=\"sphere\">\n  <float name=\"radius\" value=\"1\"/>\n  <float name=\"radiuss\" value=\"2\"/>\n</shape>"));
    assert!(e.starts_with("t.xml:6:3:") && e.contains("'radiuss'") && e.contains("not used"), "{e}");
    let e = err(&scene(r#"<shape type="sphere"><bsdf type="velvet"/></shape>"#));
    assert!(e.starts_with("t.xml:4:22:") && e.contains("'velvet'"), "{e}");
    let e = err(&scene(r#"<medium type="fluffy"/>"#));
    assert!(e.starts_with("t.xml:4:1:") && e.contains("unknown medium type 'fluffy'"), "{e}");
    let e = err(&scene(r#"<medium type="homogeneous"><phase type="mie"/></medium>"#));
    assert!(e.starts_with("t.xml:4:28:") && e.contains("unknown phase function type 'mie'"), "{e}");
    let e = err(&scene(r#"<integrator type="volpathmis"/>"#));
    assert!(e.starts_with("t.xml:4:1:") && e.contains("'volpath' renders the same"), "{e}");
    let e = err(&scene(r#"<shape type="sphere"><blob/></shape>"#));
    assert!(e.starts_with("t.xml:4:22:") && e.contains("unknown element <blob>"), "{e}");
    let e = err(&scene(r#"<integrator type="bdpt"/>"#));
    assert!(e.starts_with("t.xml:4:1:") && e.contains("unknown integrator 'bdpt'"), "{e}");
}

#[test]
fn malformed_xml_reports_position() {
    let e = err("<scene version=\"3.0.0\">\n  <shape type=\"sphere\">\n</scene>");
    assert!(e.starts_with("t.xml:3:") && e.contains("malformed XML"), "{e}");
    let e = err("<scene version=\"3.0.0\">\n<shape type=\"sphere\"/>");
    assert!(e.starts_with("t.xml:1:1:") && e.contains("never closed"), "{e}");
    let e = err("<scene>\n</scene>");
    assert!(e.starts_with("t.xml:1:1:") && e.contains("version"), "{e}");
    let e = err("<scene version=\"3.0.0\">\nstray text\n</scene>");
    assert!(e.starts_with("t.xml:1:24:") && e.contains("unexpected text"), "{e}");
}

#[test]
fn bad_numbers_are_errors() {
    let e = err(&scene(r#"<shape type="sphere"><float name="radius" value="nan"/></shape>"#));
    assert!(e.starts_with("t.xml:4:22:") && e.contains("not a finite number"), "{e}");
    let e = err(&scene(r#"<shape type="sphere"><float name="radius" value="-1"/></shape>"#));
    assert!(e.starts_with("t.xml:4:1:") && e.contains("radius must be positive"), "{e}");
    let e = err(&scene(r#"<shape type="sphere"><integer name="radius" value="1.5"/></shape>"#));
    assert!(e.starts_with("t.xml:4:22:") && e.contains("not an integer"), "{e}");
    let e = err(&scene(r#"<shape type="sphere"><rgb name="radius" value="1"/></shape>"#));
    assert!(e.contains("must be <float>"), "{e}");
}

#[test]
fn property_types() {
    let s = load(&scene(
        r#"<shape type="sphere"><point name="center" x="1" y="2" z="3"/><float name="radius" value="0.5"/>
             <boolean name="flip_normals" value="true"/>
             <bsdf type="diffuse"><spectrum name="reflectance" value="0.3"/></bsdf></shape>
           <shape type="sphere"><point name="center" value="4, 5, 6"/><integer name="radius" value="2"/>
             <bsdf type="diffuse"><rgb name="reflectance" value="0.1 0.2 0.3"/></bsdf></shape>
           <emitter type="point"><vector name="position" value="0, 9, 0"/><spectrum name="intensity" value="400:1, 700:1"/></emitter>"#,
    ))
    .unwrap();
    assert_eq!(sphere(&s, 0), (glam::Vec3::new(1.0, 2.0, 3.0), 0.5));
    assert_eq!(sphere(&s, 1), (glam::Vec3::new(4.0, 5.0, 6.0), 2.0));
    let ShapeGeom::Sphere(sp) = &s.geometry.shapes[0].geom else { unreachable!() };
    assert!(sp.flip);
    let kestrel_core::emitter::Emitter::Point(p) = &s.emitters[0] else { panic!() };
    // Emission spectra are converted without D65 (Mitsuba 3.9.1: 1.19969, 0.949521, 0.903443).
    assert!((p.intensity - glam::Vec3::new(1.19969, 0.949521, 0.903443)).abs().max_element() < 2e-4);
}

#[test]
fn transforms_compose_in_document_order() {
    // translate, then scale: the centre moves to 1, then doubles to 2.
    let s = load(&scene(
        r#"<shape type="sphere"><transform name="to_world"><translate x="1"/><scale value="2"/></transform></shape>
           <shape type="sphere"><transform name="to_world"><scale value="2"/><translate x="1"/></transform></shape>
           <shape type="sphere"><transform name="to_world"><translate y="1"/><rotate z="1" angle="90"/></transform></shape>
           <shape type="sphere"><transform name="to_world"><matrix value="1 0 0 5  0 1 0 6  0 0 1 7  0 0 0 1"/></transform></shape>"#,
    ))
    .unwrap();
    let close = |a: glam::Vec3, b: [f32; 3]| (a - glam::Vec3::from(b)).abs().max_element() < 1e-6;
    assert!(close(sphere(&s, 0).0, [2.0, 0.0, 0.0]) && sphere(&s, 0).1 == 2.0);
    assert!(close(sphere(&s, 1).0, [1.0, 0.0, 0.0]));
    assert!(close(sphere(&s, 2).0, [-1.0, 0.0, 0.0]), "{:?}", sphere(&s, 2).0);
    assert!(close(sphere(&s, 3).0, [5.0, 6.0, 7.0]));
    let e =
        err(&scene(r#"<shape type="sphere"><transform name="to_world"><matrix value="1 2 3"/></transform></shape>"#));
    assert!(e.starts_with("t.xml:4:49:") && e.contains("16"), "{e}");
    let e = err(&scene(r#"<shape type="sphere"><transform name="to_world"><shear/></transform></shape>"#));
    assert!(e.contains("unknown transform operation <shear>"), "{e}");
}

#[test]
fn lookat_frames_like_mitsuba() {
    let s = load(
        r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor></scene>"#,
    )
    .unwrap();
    let centre = s.camera.sample_ray(glam::Vec2::splat(0.5), glam::Vec2::ZERO);
    assert!((centre.d - glam::Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
    // The left edge of the image looks towards -x (Mitsuba: camera +x is image-left).
    let left = s.camera.sample_ray(glam::Vec2::new(0.0, 0.5), glam::Vec2::ZERO);
    assert!(left.d.x < -0.7, "{:?}", left.d);
    let top = s.camera.sample_ray(glam::Vec2::new(0.5, 0.0), glam::Vec2::ZERO);
    assert!(top.d.y > 0.7, "{:?}", top.d);
}

#[test]
fn version_1_files_are_upgraded() {
    let xml = r#"<scene version="0.5.0">
      <integrator type="path"><integer name="maxDepth" value="5"/></integrator>
      <sensor type="perspective"><float name="fov" value="45"/>
        <transform name="toWorld"><lookAt origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sampleCount" value="3"/></sampler>
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
    </scene>"#;
    let s = load(xml).unwrap();
    assert_eq!((s.spp, s.integrator.max_depth), (3, 5));
    assert!((s.camera.to_world.w_axis.z - 5.0).abs() < 1e-6);
    // In a 3.x file the camelCase name is simply unknown.
    let e = err(&xml.replace("0.5.0", "3.0.0"));
    assert!(e.contains("'sampleCount'") && e.contains("not used"), "{e}");
    assert_eq!(kestrel_core::xml::to_snake_case("intIOR"), "int_ior");
    assert_eq!(kestrel_core::xml::to_snake_case("specularReflectance"), "specular_reflectance");
}

#[test]
fn sensor_and_film_parameters() {
    let s = load(
        r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="30"/><string name="fov_axis" value="y"/>
        <float name="near_clip" value="0.5"/>
        <film type="hdrfilm"><integer name="width" value="200"/><integer name="height" value="100"/>
          <integer name="crop_offset_x" value="10"/><integer name="crop_width" value="50"/>
          <string name="pixel_format" value="rgb"/><rfilter type="box"/></film></sensor></scene>"#,
    )
    .unwrap();
    assert_eq!((s.film.crop.x0, s.film.crop.w, s.film.crop.h), (10, 50, 100));
    // fov 30 along y with aspect 2: tan(x/2) = 2 tan(15 deg).
    assert!((s.camera.tan_half_x - 2.0 * 15f32.to_radians().tan()).abs() < 1e-5);
    assert_eq!(s.camera.near_clip, 0.5);
    let e = err(
        r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/>
        <integer name="crop_width" value="9"/></film></sensor></scene>"#,
    );
    assert!(e.contains("does not fit"), "{e}");
    let e = err(r#"<scene version="3.0.0"><sensor type="radiancemeter"/></scene>"#);
    assert!(e.starts_with("t.xml:1:24:") && e.contains("unknown sensor type 'radiancemeter'"), "{e}");
    assert!(e.contains("kestrel has: perspective, thinlens, orthographic"), "the list comes from the registry: {e}");
    let e = err(r#"<scene version="3.0.0"></scene>"#);
    assert!(e.contains("no <sensor>"), "{e}");
}

#[test]
fn integrator_override_keeps_understood_parameters() {
    let xml = scene(
        r#"<integrator type="path"><integer name="max_depth" value="3"/><integer name="rr_depth" value="2"/></integrator>"#,
    );
    let s = load(&xml).unwrap();
    assert_eq!((s.integrator.max_depth, s.integrator.rr_depth), (3, 2));
    let opts = LoadOptions { integrator: Some("direct".into()), ..Default::default() };
    let s = load_str(&xml, Path::new("t.xml"), &opts).unwrap();
    assert_eq!((s.integrator.emitter_samples, s.integrator.bsdf_samples), (1, 0));
    let opts = LoadOptions { integrator: Some("direct_bsdf".into()), ..Default::default() };
    let s = load_str(&xml, Path::new("t.xml"), &opts).unwrap();
    assert_eq!((s.integrator.emitter_samples, s.integrator.bsdf_samples), (0, 1));
    let opts = LoadOptions { integrator: Some("bogus".into()), ..Default::default() };
    assert!(load_str(&xml, Path::new("t.xml"), &opts).unwrap_err().to_string().contains("unknown integrator 'bogus'"));
    // Mitsuba's direct with both counts is the MIS-combined estimator.
    let s =
        load(&scene(r#"<integrator type="direct"><integer name="shading_samples" value="2"/></integrator>"#)).unwrap();
    assert_eq!((s.integrator.emitter_samples, s.integrator.bsdf_samples), (2, 2));
    let s = load(&scene(r#"<integrator type="path"/>"#)).unwrap();
    assert_eq!(s.integrator.max_depth, 64, "unlimited depth is capped at 64");
}

#[test]
fn meshes_from_files() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nf 1/1 2/2 4/4 3/3\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("s.xml"), scene(r#"<shape type="obj"><string name="filename" value="tri.obj"/><boolean name="face_normals" value="true"/></shape>
      <shape type="ply"><string name="filename" value="missing.ply"/></shape>"#)).unwrap();
    let e = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("s.xml:5:25:") && e.contains("missing.ply"), "{e}");
    std::fs::write(
        dir.path().join("s.xml"),
        scene(r#"<shape type="obj"><string name="filename" value="tri.obj"/></shape>"#),
    )
    .unwrap();
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    let ShapeGeom::Mesh(m) = &s.geometry.shapes[0].geom else { panic!() };
    assert_eq!(m.indices.len(), 2, "the quad is fanned into two triangles");
    // Its smooth normals (computed, as the file has none) repeat the flat quad's face
    // normal, so they are dropped (`Mesh::drop_flat_normals`); a bent mesh keeps them.
    assert!(m.normals.is_none(), "a flat quad's computed normals are its face normal's");
    assert_eq!(m.uvs.as_ref().unwrap()[0], glam::Vec2::new(0.0, 1.0), "v is flipped");
    std::fs::write(dir.path().join("bent.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0.5\nf 1 2 4 3\n").unwrap();
    std::fs::write(
        dir.path().join("s.xml"),
        scene(r#"<shape type="obj"><string name="filename" value="bent.obj"/></shape>"#),
    )
    .unwrap();
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    assert!(mesh(&s, 0).normals.is_some(), "smooth normals are computed when the file has none");
    std::fs::write(dir.path().join("bad.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    std::fs::write(
        dir.path().join("s.xml"),
        scene(r#"<shape type="obj"><string name="filename" value="bad.obj"/></shape>"#),
    )
    .unwrap();
    let e = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("s.xml:4:1:") && e.contains("bad.obj"), "{e}");
}

fn mesh(s: &Scene, i: usize) -> &kestrel_core::shape::mesh::Mesh {
    match &s.geometry.shapes[i].geom {
        ShapeGeom::Mesh(m) => m,
        other => panic!("not a mesh: {other:?}"),
    }
}

#[test]
fn ply_texture_coordinates_are_kept_as_stored_obj_ones_flipped() {
    let dir = tempfile::tempdir().unwrap();
    let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
               property float u\nproperty float v\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
               0 0 0 0.25 0.125\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n";
    std::fs::write(dir.path().join("t.ply"), ply).unwrap();
    std::fs::write(
        dir.path().join("t.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.125\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("s.xml"),
        scene(
            r#"<shape type="ply"><string name="filename" value="t.ply"/></shape>
               <shape type="obj"><string name="filename" value="t.obj"/></shape>"#,
        ),
    )
    .unwrap();
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    assert_eq!(mesh(&s, 0).uvs.as_ref().unwrap()[0], glam::Vec2::new(0.25, 0.125), "PLY: as stored");
    assert_eq!(mesh(&s, 1).uvs.as_ref().unwrap()[0], glam::Vec2::new(0.25, 0.875), "OBJ: v flipped");
    // Mitsuba's OBJ option to keep v as stored.
    std::fs::write(
        dir.path().join("s.xml"),
        scene(r#"<shape type="obj"><string name="filename" value="t.obj"/><boolean name="flip_tex_coords" value="false"/></shape>"#),
    )
    .unwrap();
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    assert_eq!(mesh(&s, 0).uvs.as_ref().unwrap()[0], glam::Vec2::new(0.25, 0.125), "OBJ with flip_tex_coords false");
    // And PLY's, default false (Mitsuba 3.9.1 flips with it set).
    std::fs::write(
        dir.path().join("s.xml"),
        scene(r#"<shape type="ply"><string name="filename" value="t.ply"/><boolean name="flip_tex_coords" value="true"/></shape>"#),
    )
    .unwrap();
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    assert_eq!(mesh(&s, 0).uvs.as_ref().unwrap()[0], glam::Vec2::new(0.25, 0.875), "PLY with flip_tex_coords true");
}

#[test]
fn properties_mitsuba_reads_without_effect_on_the_image_are_accepted() {
    load(&scene(
        r#"<shape type="sphere"><float name="silhouette_sampling_weight" value="2"/></shape>
           <emitter type="point"><float name="sampling_weight" value="3"/></emitter>"#,
    ))
    .unwrap();
    let e = err(&scene(r#"<emitter type="point"><float name="sampling_weight" value="-1"/></emitter>"#));
    assert!(e.contains("sampling_weight must be finite and >= 0"), "{e}");
}

#[test]
fn rotate_takes_the_axis_as_given_like_mitsuba() {
    // Mitsuba 3.9.1: mi.ScalarTransform4f().rotate([0, 1, 1], 15).matrix (rows), det 1.103344.
    let expected =
        [[0.9659258, -0.25881904, 0.25881904], [0.25881904, 1.0, 0.03407419], [-0.25881904, 0.03407419, 1.0]];
    let s = load(&scene(
        r#"<shape type="rectangle"><transform name="to_world"><rotate x="0" y="1" z="1" angle="15"/></transform></shape>"#,
    ))
    .unwrap();
    // The rectangle's corners are (+-1, +-1, 0): each maps to M (x, y, 0).
    for (p, local) in mesh(&s, 0).positions.iter().zip([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]) {
        for (r, row) in expected.iter().enumerate() {
            let want = row[0] * local.0 + row[1] * local.1;
            assert!((p[r] - want).abs() < 1e-5, "row {r}: {p:?} vs {want}");
        }
    }
    // A unit axis is a plain rotation.
    let m = kestrel_core::xml::props::mitsuba_rotate(glam::DVec3::Z, 90f64.to_radians());
    assert!((m.transform_vector3(glam::DVec3::X) - glam::DVec3::Y).length() < 1e-12);
}

#[test]
fn objects_declared_at_the_top_level_are_used_by_reference_before_or_after() {
    let xml = r#"<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/><float name="focus_distance" value="3"/>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="6"/><ref id="filt"/></film>
    <ref id="smp"/></sensor>
  <shape type="sphere"><ref id="light"/><ref id="mat"/></shape>
  <shape type="sphere"><point name="center" x="3" y="0" z="0"/><ref id="mat"/></shape>
  <emitter type="area" id="light"><rgb name="radiance" value="1, 2, 3"/></emitter>
  <sampler type="independent" id="smp"><integer name="sample_count" value="5"/></sampler>
  <rfilter type="box" id="filt"/>
  <bsdf type="diffuse" id="mat"/>
  <bsdf type="conductor" id="unused"/>
</scene>"#;
    let s = load(xml).unwrap();
    assert_eq!(s.spp, 5);
    assert_eq!(s.emitters.len(), 1, "the declared area emitter belongs to the shape, not the scene");
    assert_eq!(s.geometry.shapes[0].emitter, Some(0));
    assert_eq!(s.geometry.shapes[1].emitter, None);
    assert_eq!(s.film.filter.kind, kestrel_core::film::FilterKind::Box);
    assert_eq!(s.geometry.shapes[0].bsdf, s.geometry.shapes[1].bsdf, "a BSDF referenced twice is built once");
    // As in Mitsuba, one emitter cannot light two shapes.
    let twice = xml.replace(r#"<point name="center" x="3" y="0" z="0"/><ref id="mat"/>"#, r#"<ref id="light"/>"#);
    let e = err(&twice);
    assert!(e.starts_with("t.xml:7:3:") && e.contains("more than one shape"), "{e}");
    // Declarations are checked even where nothing uses them.
    let bad = xml.replace(
        r#"<bsdf type="conductor" id="unused"/>"#,
        r#"<sampler type="independent" id="other"><float name="x" value="1"/></sampler>"#,
    );
    let e = err(&bad);
    assert!(e.starts_with("t.xml:11:") && e.contains("'x'"), "{e}");
}

#[test]
fn shape_groups_are_built_once_and_refuse_what_mitsuba_refuses() {
    let group = |inner: &str| {
        scene(&format!(
            r#"<shape type="shapegroup" id="g">{inner}</shape>
  <shape type="instance"><ref id="g"/><transform name="to_world"><translate x="2"/></transform></shape>
  <shape type="instance"><ref id="g"/></shape>"#
        ))
    };
    let s = load(&group(r#"<shape type="sphere"/><shape type="cube"/>"#)).unwrap();
    assert_eq!(s.geometry.shapes.len(), 2, "two instances; the group itself is not a scene shape");
    let (ShapeGeom::Instance(a), ShapeGeom::Instance(b)) = (&s.geometry.shapes[0].geom, &s.geometry.shapes[1].geom)
    else {
        panic!()
    };
    assert!(std::sync::Arc::ptr_eq(&a.group, &b.group), "one group, shared");
    assert_eq!(a.group.prim_count(), 13);
    let e =
        err(&group(r#"<shape type="sphere"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>"#));
    assert!(e.contains("t.xml:4:54:") && e.contains("cannot hold emitters"), "{e}");
    let e = err(&group(r#"<shape type="instance"><ref id="g"/></shape>"#));
    assert!(e.contains("t.xml:4:33:") && e.contains("cannot be nested"), "{e}");
    let e = err(&group(""));
    assert!(e.contains("holds no shapes"), "{e}");
    let e = err(&scene(r#"<bsdf type="diffuse" id="d"/><shape type="instance"><ref id="d"/></shape>"#));
    assert!(e.contains("needs a <ref> to a shapegroup"), "{e}");
    let e = err(&scene(r#"<shape type="sphere" id="s"/><shape type="instance"><ref id="s"/></shape>"#));
    assert!(e.contains("needs a shapegroup"), "{e}");
}

#[test]
fn principal_point_offset_shifts_the_view_like_mitsuba_and_srf_is_refused() {
    // Mitsuba 3.9.1, fov 60 on a 200 x 100 film: sample_ray(...).d as (x/z, y/z).
    let cam = |extra: &str| {
        let xml = format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="60"/>{extra}
            <film type="hdrfilm"><integer name="width" value="200"/><integer name="height" value="100"/></film></sensor></scene>"#
        );
        load(&xml).unwrap().camera
    };
    let slope = |c: &kestrel_core::camera::Camera, x: f32, y: f32| {
        let d = c.sample_ray(glam::Vec2::new(x, y), glam::Vec2::splat(0.5)).d;
        (d.x / d.z, d.y / d.z)
    };
    let close = |a: (f32, f32), b: (f32, f32)| (a.0 - b.0).abs() < 1e-4 && (a.1 - b.1).abs() < 1e-4;
    let c = cam(r#"<float name="principal_point_offset_x" value="0.1"/>"#);
    assert!(close(slope(&c, 0.5, 0.5), (-0.11547, 0.0)) && close(slope(&c, 0.0, 0.0), (0.46188, 0.28868)));
    let c = cam(r#"<float name="principal_point_offset_y" value="0.2"/>"#);
    assert!(close(slope(&c, 0.5, 0.5), (0.0, -0.11547)) && close(slope(&c, 1.0, 1.0), (-0.57735, -0.40415)));
    let e =
        err(r#"<scene version="3.0.0"><sensor type="perspective"><spectrum name="srf" value="1"/></sensor></scene>"#);
    assert!(e.starts_with("t.xml:1:51:") && e.contains("spectral response"), "{e}");
}

#[test]
fn film_options_mitsuba_has() {
    let xml = |extra: &str| {
        format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/>{extra}</film></sensor></scene>"#
        )
    };
    for ok in [
        r#"<string name="pixel_format" value="rgb"/>"#,
        r#"<string name="pixel_format" value="rgba"/><boolean name="compensate" value="true"/>"#,
        r#"<string name="pixel_format" value="luminance"/><boolean name="sample_border" value="false"/>"#,
    ] {
        load(&xml(ok)).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
    let e = err(&xml(r#"<string name="pixel_format" value="cmyk"/>"#));
    assert!(e.contains("unknown pixel_format 'cmyk'"), "{e}");
    let s = load(&xml(r#"<boolean name="sample_border" value="true"/><string name="pixel_format" value="rgba"/>"#))
        .unwrap();
    assert!(s.film.sample_border && s.film.alpha);
    let s = load(&xml("")).unwrap();
    assert!(!s.film.sample_border && !s.film.alpha, "Mitsuba's default rgba is written as RGB unless asked");
}

/// The colour a `<spectrum>` gives as a diffuse reflectance and as an area light's
/// radiance.
fn spectrum_as_reflectance_and_radiance(spectrum: &str, dir: &Path) -> (glam::Vec3, glam::Vec3) {
    let refl = spectrum.replace("NAME", "reflectance");
    let rad = spectrum.replace("NAME", "radiance");
    let xml = scene(&format!(
        r#"<shape type="sphere"><bsdf type="diffuse">{refl}</bsdf></shape>
           <shape type="rectangle"><emitter type="area">{rad}</emitter></shape>"#
    ));
    std::fs::write(dir.join("s.xml"), xml).unwrap();
    let s = load_file(&dir.join("s.xml"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{spectrum}: {e}"));
    let kestrel_core::bsdf::Bsdf::Diffuse(d) = &s.bsdfs[s.geometry.shapes[0].bsdf as usize] else { panic!() };
    let kestrel_core::texture::Texture::Constant(r) = d.reflectance else { panic!() };
    let kestrel_core::emitter::Emitter::Area(a) = &s.emitters[0] else { panic!() };
    (r, a.radiance)
}

/// Every `<spectrum>` form. Expected values from Mitsuba 3.9.1: `scalar_rgb` for the
/// forms it converts (lists, files, uniform, d65), `scalar_spectral` renders of a
/// directly seen area light for those its RGB variants refuse (blackbody, regular,
/// irregular; 4096 spp, so 1% agreement).
#[test]
fn spectrum_plugins_and_files_convert_as_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("t.spd"), "# a comment\n400 0.1\n500 0.5\n\n600 0.9\n700 0.3\n").unwrap();
    let near = |a: glam::Vec3, b: [f32; 3], rel: f32| {
        (a - glam::Vec3::from(b)).abs().max_element() <= rel * glam::Vec3::from(b).max_element()
    };
    let list = r#"<spectrum name="NAME" value="400:0.1, 500:0.5, 600:0.9, 700:0.3"/>"#;
    let (lr, le) = spectrum_as_reflectance_and_radiance(list, dir.path());
    assert!(
        near(lr, [0.85479736, 0.6875398, 0.2650152], 1e-4) && near(le, [0.999234, 0.6596998, 0.22944438], 1e-4),
        "{lr} {le}"
    );
    let same_as_list = [
        r#"<spectrum name="NAME" filename="t.spd"/>"#,
        r#"<spectrum type="regular" name="NAME"><float name="wavelength_min" value="400"/><float name="wavelength_max" value="700"/><string name="values" value="0.1, 0.5, 0.9, 0.3"/></spectrum>"#,
        r#"<spectrum type="irregular" name="NAME"><string name="wavelengths" value="400, 500, 600, 700"/><string name="values" value="0.1, 0.5, 0.9, 0.3"/></spectrum>"#,
    ];
    for form in same_as_list {
        assert_eq!(spectrum_as_reflectance_and_radiance(form, dir.path()), (lr, le), "{form}");
    }
    // Mitsuba's scalar_spectral render of the list as radiance: within 1% of the RGB form.
    assert!(near(le, [1.0007148, 0.6604338, 0.23047635], 0.01));
    let (ur, ue) = spectrum_as_reflectance_and_radiance(
        r#"<spectrum type="uniform" name="NAME"><float name="value" value="0.6"/></spectrum>"#,
        dir.path(),
    );
    assert!(ur == glam::Vec3::splat(0.6) && ue == glam::Vec3::splat(0.6));
    let (dr, de) = spectrum_as_reflectance_and_radiance(
        r#"<spectrum type="d65" name="NAME"><float name="scale" value="2"/></spectrum>"#,
        dir.path(),
    );
    assert!(dr == glam::Vec3::splat(2.0) && de == glam::Vec3::splat(2.0));
    for (t, want) in [(3000, [733.517, 350.01105, 113.213585]), (6500, [43965.7, 41447.008, 43738.773])] {
        let bb =
            format!(r#"<spectrum type="blackbody" name="NAME"><float name="temperature" value="{t}"/></spectrum>"#);
        let (_, e) = spectrum_as_reflectance_and_radiance(&bb, dir.path());
        assert!(near(e, want, 0.01), "{t} K: {e} vs {want:?}");
    }
    // The spectrum file is one of the scene's files, so the farm ships it.
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    assert!(s.files.iter().all(|f| !f.ends_with("t.spd")));
    spectrum_as_reflectance_and_radiance(same_as_list[0], dir.path());
    let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap();
    assert!(s.files.iter().any(|f| f.ends_with("t.spd")), "{:?}", s.files);
}

#[test]
fn bad_spectra_are_errors_naming_where() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.spd"), "400 0.1\n500 oops\n").unwrap();
    std::fs::write(dir.path().join("s.xml"), scene(r#"<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" filename="bad.spd"/></bsdf></shape>"#)).unwrap();
    let e = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("bad.spd") && e.contains("line 2") && e.contains("s.xml:4:"), "{e}");
    for (body, what) in [
        (r#"<spectrum type="blackbody" name="radiance"/>"#, "needs <float name=\"temperature\">"),
        (r#"<spectrum type="blackbody" name="radiance"><float name="temperature" value="-5"/></spectrum>"#, "positive"),
        (r#"<spectrum type="rainbow" name="radiance"/>"#, "unknown spectrum type 'rainbow'"),
        (
            r#"<spectrum type="d65" name="radiance"><float name="temperature" value="3"/></spectrum>"#,
            "not a parameter of a d65",
        ),
        (
            r#"<spectrum type="irregular" name="radiance"><string name="wavelengths" value="500, 400"/><string name="values" value="1, 2"/></spectrum>"#,
            "increasing",
        ),
        (r#"<spectrum name="radiance" filename="missing.spd"/>"#, "missing.spd"),
    ] {
        let e = err(&scene(&format!(r#"<shape type="sphere"><emitter type="area">{body}</emitter></shape>"#)));
        assert!(e.contains("t.xml:4:") && e.contains(what), "{body}: {e}");
    }
}

/// `directionalarea` loads, adds no emitter (camera-side integrators never meet its one
/// direction, as in Mitsuba's `path`) and leaves its shape the black default BSDF of an
/// emitter's shape; its mistakes are errors naming where.
#[test]
fn directionalarea_loads_as_an_unseen_emitter() {
    let s = load(&scene(
        r#"<emitter type="point"><point name="position" x="0" y="2" z="0"/></emitter>
        <shape type="disk"><emitter type="directionalarea"><rgb name="radiance" value="5"/></emitter></shape>"#,
    ))
    .unwrap();
    assert_eq!(s.emitters.len(), 1, "only the point light");
    assert!(s.geometry.shapes[0].emitter.is_none());
    let bsdf = &s.bsdfs[s.geometry.shapes[0].bsdf as usize];
    let ctx = kestrel_core::bsdf::ShadingCtx::at_uv(glam::Vec2::ZERO);
    assert_eq!(bsdf.eval(&ctx, glam::Vec3::Z, glam::Vec3::Z), glam::Vec3::ZERO, "black, as an emitter's shape");
    for (body, want) in [
        (
            r#"<emitter type="directionalarea"><transform name="to_world"><translate x="1"/></transform></emitter>"#,
            "to_world",
        ),
        (r#"<emitter type="directionalarea"><rgb name="radiance" value="-1"/></emitter>"#, "negative"),
    ] {
        let err = load(&scene(&format!(r#"<shape type="disk">{body}</shape>"#))).unwrap_err().to_string();
        assert!(err.contains("t.xml:") && err.contains(want), "{err}");
    }
    let err = load(&scene(r#"<emitter type="directionalarea"/>"#)).unwrap_err().to_string();
    assert!(err.contains("inside a <shape>"), "{err}");
}

/// Bitmap `format` as Mitsuba 3.9.1 stores texels: float16 rounds them to half floats
/// (Mitsuba's lookups return 0.300048828125 for 0.3), auto and variant keep them,
/// uint8 on a float image is refused, an unknown format is an error; `accel` is read.
#[test]
fn bitmap_formats_store_texels_as_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = kestrel_core::imageio::RgbImage::new(1, 1);
    img.data[0] = glam::Vec3::splat(0.3);
    kestrel_core::imageio::write_exr(&dir.path().join("t.exr"), &img).unwrap();
    let lookup = |format: &str| -> kestrel_core::Result<f32> {
        let xml = scene(&format!(
            r#"<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">
            <string name="filename" value="t.exr"/><string name="format" value="{format}"/>
            <boolean name="accel" value="false"/></texture></bsdf></shape>"#
        ));
        std::fs::write(dir.path().join("s.xml"), xml).unwrap();
        let s = load_file(&dir.path().join("s.xml"), &LoadOptions::default())?;
        let b = &s.bsdfs[s.geometry.shapes[0].bsdf as usize];
        let kestrel_core::bsdf::Bsdf::Diffuse(d) = b else { panic!() };
        Ok(d.reflectance.eval(&kestrel_core::bsdf::ShadingCtx::at_uv(glam::Vec2::splat(0.5))).x)
    };
    assert_eq!(lookup("auto").unwrap(), 0.3);
    assert_eq!(lookup("variant").unwrap(), 0.3);
    assert_eq!(lookup("float16").unwrap(), 1229.0 / 4096.0, "0.300048828125, the half float nearest 0.3");
    for (bad, want) in [("uint8", "floating-point"), ("fp64", "use auto, variant, float16 or uint8")] {
        let err = lookup(bad).unwrap_err().to_string();
        assert!(err.contains("s.xml:") && err.contains(want), "{err}");
    }
}

/// Media: attached to shapes by name or reference, to the sensor, built once when
/// referenced twice; bad parameters and bad `.vol` files are errors naming where.
#[test]
fn media_load_and_their_mistakes_are_errors() {
    let s = load(&scene(
        r#"<medium type="homogeneous" id="fog"><rgb name="sigma_t" value="0.5"/><phase type="hg"><float name="g" value="0.3"/></phase></medium>
        <shape type="sphere"><ref name="interior" id="fog"/><medium type="heterogeneous" name="exterior"/></shape>
        <shape type="cube"><ref name="exterior" id="fog"/></shape>"#,
    ))
    .unwrap();
    assert_eq!(s.media.len(), 2, "fog is built once");
    assert_eq!(s.geometry.shapes[0].interior, Some(0));
    assert_eq!(s.geometry.shapes[0].exterior, Some(1));
    assert_eq!(s.geometry.shapes[1].exterior, Some(0));
    assert!(s.media[0].homogeneous && !s.media[1].homogeneous);
    let dir = tempfile::tempdir().unwrap();
    let mut truncated = b"VOL\x03".to_vec();
    for v in [1i32, 4, 4, 4, 1] {
        truncated.extend_from_slice(&v.to_le_bytes());
    }
    truncated.extend_from_slice(&[0u8; 24 + 16]);
    std::fs::write(dir.path().join("short.vol"), &truncated).unwrap();
    let mut huge = b"VOL\x03".to_vec();
    for v in [1i32, 100_000, 100_000, 100_000, 3] {
        huge.extend_from_slice(&v.to_le_bytes());
    }
    huge.extend_from_slice(&[0u8; 24]);
    std::fs::write(dir.path().join("huge.vol"), &huge).unwrap();
    std::fs::write(dir.path().join("text.vol"), b"hello, not a volume at all, clearly not").unwrap();
    for (body, want) in [
        (r#"<medium type="homogeneous"><float name="scale" value="-1"/></medium>"#, "scale"),
        (r#"<medium type="homogeneous"><float name="sigma_t" value="nan"/></medium>"#, "not a finite"),
        (
            r#"<medium type="homogeneous"><phase type="hg"><float name="g" value="1"/></phase></medium>"#,
            "between -1 and 1",
        ),
        (
            r#"<medium type="heterogeneous"><volume type="gridvolume" name="sigma_t"><string name="filename" value="short.vol"/></volume></medium>"#,
            "truncated",
        ),
        (
            r#"<medium type="heterogeneous"><volume type="gridvolume" name="sigma_t"><string name="filename" value="huge.vol"/></volume></medium>"#,
            "larger than kestrel accepts",
        ),
        (
            r#"<medium type="heterogeneous"><volume type="gridvolume" name="sigma_t"><string name="filename" value="text.vol"/></volume></medium>"#,
            "no VOL header",
        ),
        (
            r#"<medium type="homogeneous"><volume type="gridvolume" name="sigma_t"><string name="filename" value="short.vol"/></volume></medium>"#,
            "truncated",
        ),
    ] {
        std::fs::write(dir.path().join("s.xml"), scene(body)).unwrap();
        let e = load_file(&dir.path().join("s.xml"), &LoadOptions::default()).unwrap_err().to_string();
        assert!(e.contains("s.xml:") && e.contains(want), "{body}: {e}");
    }
}
