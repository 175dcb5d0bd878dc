//! Fuzzing on stable Rust: real files from `data/`, mutated at random (bytes flipped,
//! spans cut, duplicated or replaced by junk, digits blown up into huge numbers, files
//! cut short), fed to every decoder a user's or a worker's file reaches: the XML parser
//! and the whole scene loader, OBJ, PLY (ASCII and binary), `serialized`, images, and a
//! partial's wire form. Each must return a value or an error, never panic or allocate
//! without bound. Case counts are fixed below (shrinking off: a failure prints its input).

mod common;

use common::workspace;
use kestrel_core::film::{wire, Block, Rect};
use proptest::prelude::*;
use proptest::test_runner::Config;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
enum Mutation {
    Flip {
        at: f64,
        bit: u8,
    },
    Cut {
        at: f64,
        len: usize,
    },
    Duplicate {
        at: f64,
        len: usize,
    },
    Junk {
        at: f64,
        bytes: Vec<u8>,
    },
    /// A digit becomes a run of nines: sizes, counts and indices out of range.
    Huge {
        at: f64,
        nines: usize,
    },
    Truncate {
        at: f64,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = 0.0..1.0f64;
    prop_oneof![
        (at.clone(), 0..8u8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        (at.clone(), 1..64usize).prop_map(|(at, len)| Mutation::Cut { at, len }),
        (at.clone(), 1..256usize).prop_map(|(at, len)| Mutation::Duplicate { at, len }),
        (at.clone(), prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(at, bytes)| Mutation::Junk { at, bytes }),
        (at.clone(), 1..24usize).prop_map(|(at, nines)| Mutation::Huge { at, nines }),
        at.prop_map(|at| Mutation::Truncate { at }),
    ]
}

fn mutate(mut b: Vec<u8>, muts: &[Mutation]) -> Vec<u8> {
    for m in muts {
        let pos = |at: f64, len: usize| ((at * len as f64) as usize).min(len);
        let n = b.len();
        match m {
            Mutation::Flip { at, bit } if n > 0 => {
                let i = pos(*at, n - 1);
                b[i] ^= 1 << bit;
            }
            Mutation::Cut { at, len } => {
                let i = pos(*at, n);
                b.drain(i..(i + len).min(n));
            }
            Mutation::Duplicate { at, len } => {
                let i = pos(*at, n);
                let piece = b[i..(i + len).min(n)].to_vec();
                b.splice(i..i, piece);
            }
            Mutation::Junk { at, bytes } => {
                let i = pos(*at, n);
                b.splice(i..i, bytes.iter().copied());
            }
            Mutation::Huge { at, nines } => {
                let start = pos(*at, n);
                if let Some(i) = (start..n).chain(0..start).find(|&i| b[i].is_ascii_digit()) {
                    b.splice(i..i + 1, std::iter::repeat_n(b'9', *nines));
                }
            }
            Mutation::Truncate { at } => b.truncate(pos(*at, n)),
            _ => {}
        }
    }
    b
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..4)
}

fn read(rel: &str) -> (PathBuf, Vec<u8>) {
    let p = workspace().join(rel);
    let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (p, bytes)
}

const SCENES: &[&str] = &[
    "data/scenes/cornell/cornell.xml",
    "data/scenes/veach_mi/mi.xml",
    "data/scenes/materials/materials.xml",
    "data/scenes/features/features.xml",
    "data/scenes/geometry/geometry.xml",
    "data/scenes/geometry/instances.xml",
    "data/scenes/geometry/alpha.xml",
    "data/scenes/geometry/orthographic.xml",
    "data/scenes/geometry/sample_border.xml",
];

/// A fixed seed, so CI runs the same cases every time (`KESTREL_FUZZ_SEED` explores others).
fn config(cases: u32) -> Config {
    let seed = std::env::var("KESTREL_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x6b65_7374);
    Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 0,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..Config::default()
    }
}

/// A small render resolution, so that mutated scenes load quickly.
fn small() -> kestrel_core::LoadOptions {
    kestrel_core::LoadOptions { params: vec![("res".into(), "16".into())], spp: Some(1), ..Default::default() }
}

proptest! {
    #![proptest_config(config(20000))]

    #[test]
    fn mutated_scene_files_parse_or_fail_cleanly(scene in 0..SCENES.len(), muts in mutations()) {
        let (path, bytes) = read(SCENES[scene]);
        let text = String::from_utf8_lossy(&mutate(bytes, &muts)).into_owned();
        let mut resolver = kestrel_core::resolver::Resolver::for_scene(&path);
        let _ = kestrel_core::xml::parse_str(&text, &path, &Vec::new(), &mut resolver);
    }

    #[test]
    fn mutated_meshes_and_partials_decode_or_fail_cleanly(which in 0..5usize, muts in mutations()) {
        let name = Path::new("fuzzed");
        match which {
            0 => { let _ = kestrel_core::shape::obj::decode(&mutate(read("data/scenes/features/obj_quad.obj").1, &muts), name); }
            1 => { let _ = kestrel_core::shape::ply::decode(&mutate(read("data/scenes/geometry/quad.ply").1, &muts), name); }
            2 => { let _ = kestrel_core::shape::ply::decode(&mutate(binary_ply(), &muts), name); }
            3 => {
                let file = ["data/scenes/geometry/meshes_v4.serialized", "data/scenes/geometry/meshes_v3_double.serialized"][muts.len() % 2];
                let bytes = mutate(read(file).1, &muts);
                for index in 0..3 {
                    let _ = kestrel_core::shape::serialized::decode(&bytes, index, name);
                }
            }
            _ => {
                let r = Rect { x0: 2, y0: 3, w: 5, h: 4 };
                let mut b = Block::with_alpha(r, muts.len() % 2 == 0);
                for (i, px) in b.data.iter_mut().enumerate() {
                    *px = [i as i128; 7];
                }
                let bytes = mutate(wire::encode(&b), &muts);
                if let Ok(d) = wire::decode(r, &bytes) {
                    let bounds = wire::PartialBounds { samples: bytes.len() as u64, filter_margin: muts.len() as u32, alpha: false };
                    let _ = d.check_plausible(&bounds);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(config(4000))]

    /// The whole loader (meshes, textures, BVH) on mutated scenes.
    #[test]
    fn mutated_scenes_load_or_fail_cleanly(scene in 0..SCENES.len(), muts in mutations()) {
        let (path, bytes) = read(SCENES[scene]);
        let text = String::from_utf8_lossy(&mutate(bytes, &muts)).into_owned();
        let _ = kestrel_core::load_str(&text, &path, &small());
    }

    #[test]
    fn mutated_images_decode_or_fail_cleanly(exr in any::<bool>(), muts in mutations()) {
        let (path, bytes) =
            if exr { read("data/scenes/materials/sky.exr") } else { read("data/scenes/features/gradient.png") };
        let _ = kestrel_core::imageio::decode(&mutate(bytes, &muts), &path, false);
    }
}

/// A binary little-endian PLY of two triangles with normals and uvs.
fn binary_ply() -> Vec<u8> {
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
property float nx\nproperty float ny\nproperty float nz\nproperty float u\nproperty float v\n\
element face 2\nproperty list uchar int vertex_indices\nend_header\n"
        .to_vec();
    for (x, y) in [(0.0f32, 0.0f32), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
        for v in [x, y, 0.0, 0.0, 0.0, 1.0, x, y] {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    for f in [[0i32, 1, 2], [0, 2, 3]] {
        b.push(3);
        for i in f {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
    b
}

#[test]
fn the_unmutated_files_load() {
    // The fuzzing starts from files that work: a mutation is what breaks them.
    for s in SCENES {
        let (path, bytes) = read(s);
        kestrel_core::load_str(std::str::from_utf8(&bytes).unwrap(), &path, &small()).unwrap();
    }
    let mesh = kestrel_core::shape::ply::decode(&binary_ply(), Path::new("b.ply")).unwrap();
    assert_eq!(mesh.indices.len(), 2);
}
