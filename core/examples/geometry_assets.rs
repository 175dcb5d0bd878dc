//! Writes the mesh files of `data/scenes/geometry/` with kestrel's own writers, so the
//! Mitsuba reference and kestrel read the very same files:
//! `cargo run --release -p kestrel-core --example geometry_assets`.
//! `core/tests/geometry.rs` checks that the committed files decode to these meshes.

use kestrel_core::shape::serialized::{write, WriteMesh};
use std::path::Path;

/// A unit quad in z = 0 with asymmetric uvs (u along x, v along y) and +z normals.
pub const QUAD_P: [[f64; 3]; 4] = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]];
pub const QUAD_UV: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
pub const QUAD_N: [[f64; 3]; 4] = [[0.0, 0.0, 1.0]; 4];
pub const QUAD_T: [[u32; 3]; 2] = [[0, 1, 2], [0, 2, 3]];
/// A four-sided pyramid without normals (smooth ones are computed on load).
pub const PYRAMID_P: [[f64; 3]; 5] =
    [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.2]];
pub const PYRAMID_T: [[u32; 3]; 4] = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]];

pub fn meshes() -> [WriteMesh<'static>; 2] {
    [
        WriteMesh {
            name: "pyramid",
            positions: &PYRAMID_P,
            normals: None,
            uvs: None,
            colors: None,
            triangles: &PYRAMID_T,
        },
        WriteMesh {
            name: "quad",
            positions: &QUAD_P,
            normals: Some(&QUAD_N),
            uvs: Some(&QUAD_UV),
            colors: Some(&[[0.2, 0.4, 0.6]; 4]),
            triangles: &QUAD_T,
        },
    ]
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/scenes/geometry");
    std::fs::write(dir.join("meshes_v4.serialized"), write(&meshes(), 4, false)).unwrap();
    std::fs::write(dir.join("meshes_v3_double.serialized"), write(&meshes(), 3, true)).unwrap();
    // The same quad as PLY (uvs as stored: Mitsuba flips v for OBJ only).
    let mut ply = String::from(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
         property float u\nproperty float v\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n",
    );
    for (p, uv) in QUAD_P.iter().zip(QUAD_UV) {
        ply += &format!("{} {} {} {} {}\n", p[0], p[1], p[2], uv[0], uv[1]);
    }
    // Triangles: Mitsuba 3's PLY reader takes three indices per face.
    ply += "3 0 1 2\n3 0 2 3\n";
    std::fs::write(dir.join("quad.ply"), ply).unwrap();
    // A 4 x 4 grid of quads (as triangles) with a colour per vertex (float r g b) and a
    // weight per face (w_x): mesh attributes as the mesh_attribute texture reads them.
    let n = 5;
    let mut ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property float r\nproperty float g\nproperty float b\nelement face {}\n\
         property list uchar int vertex_indices\nproperty float w_x\nend_header\n",
        n * n,
        2 * (n - 1) * (n - 1)
    );
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64);
            ply += &format!(
                "{} {} 0 {} {} {}\n",
                2.0 * x - 1.0,
                2.0 * y - 1.0,
                0.1 + 0.8 * x,
                0.1 + 0.8 * y,
                0.9 - 0.8 * x * y
            );
        }
    }
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let v = |di: usize, dj: usize| (j + dj) * n + i + di;
            let w = ((i + 2 * j) % 4) as f64 / 3.0;
            ply += &format!("3 {} {} {} {w}\n3 {} {} {} {w}\n", v(0, 0), v(1, 0), v(1, 1), v(0, 0), v(1, 1), v(0, 1));
        }
    }
    std::fs::write(dir.join("colors.ply"), ply).unwrap();
    // The quad with 8-bit colours per vertex (red green blue, used as stored: 0-255, as
    // Mitsuba does) and a colour per face (tint_r tint_g tint_b: face_tint_color).
    let mut ply = String::from(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 2\n\
         property list uchar int vertex_indices\nproperty float tint_r\nproperty float tint_g\nproperty float tint_b\nend_header\n",
    );
    for (p, c) in QUAD_P.iter().zip([[230, 40, 40], [40, 230, 40], [40, 40, 230], [230, 230, 40]]) {
        ply += &format!("{} {} {} {} {} {}\n", p[0], p[1], p[2], c[0], c[1], c[2]);
    }
    ply += "3 0 1 2 0.9 0.6 0.2\n3 0 2 3 0.2 0.5 0.9\n";
    std::fs::write(dir.join("colors_uchar.ply"), ply).unwrap();
    // An asymmetric 4 x 4 texture: a flip in u or v, or a turn, changes the picture.
    let mut img = image::RgbImage::new(4, 4);
    for (x, y, px) in img.enumerate_pixels_mut() {
        *px = image::Rgb([(60 * x + 20) as u8, (60 * y + 20) as u8, if x == 0 && y == 0 { 255 } else { 30 }]);
    }
    img.save(dir.join("marker.png")).unwrap();
    println!("wrote {}", dir.display());
}
