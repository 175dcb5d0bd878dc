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
    let scene = workspace().join("data/scenes").join(scene);
    let (mean, var) = render_runs(&scene, &[], None, spp, 8);
    let reference = workspace().join("data/references").join(reference);
    let cmp = against_reference(&mean, &var, 8, &reference);
    println!("{cmp}");
    assert!(cmp.passed(), "{cmp}");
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
