//! Reproduces the Veach MIS comparison: renders data/scenes/veach_mi/mi.xml with
//! direct_bsdf, direct and path at 32 spp, a converged path reference at high spp,
//! writes the three PNGs (docs/images/) and prints each one's relative MSE against
//! the reference per plate, as a markdown table.
//!
//!     cargo run --release -p kestrel-core --example veach_table [-- REF_SPP]

use kestrel_core::imageio::{write_png, RgbImage};
use kestrel_core::{integrator, load_file, render, LoadOptions};
use std::path::Path;
use std::time::Instant;

/// Seeds: the 32-spp renders share seed 1; the reference has its own, so that it does
/// not contain the very samples it judges (which would bias their error low).
const SEED: u64 = 1;
const REFERENCE_SEED: u64 = 1_000_003;

fn render_with(path: &Path, integ: &str, spp: u32, seed: u64) -> (RgbImage, f64, kestrel_core::Scene) {
    let opts = LoadOptions { integrator: Some(integ.into()), spp: Some(spp), seed: Some(seed), ..Default::default() };
    let scene = load_file(path, &opts).expect("scene");
    let i = integrator::create(&scene);
    let t = Instant::now();
    let (block, _) = render::render_image(&scene, i.as_ref(), &|_| {});
    (block.develop(), t.elapsed().as_secs_f64(), scene)
}

fn main() {
    let ref_spp: u32 = std::env::args().nth(1).map(|s| s.parse().expect("REF_SPP")).unwrap_or(1024);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let scene_path = root.join("data/scenes/veach_mi/mi.xml");
    let (reference, ref_time, scene) = render_with(&scene_path, "path", ref_spp, REFERENCE_SEED);
    eprintln!("reference: path at {ref_spp} spp in {ref_time:.1} s");
    let mask = scene.shape_mask();
    let plates: Vec<(u32, String)> = scene
        .geometry
        .shapes
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.id.as_ref().filter(|id| id.starts_with("plate_")).map(|id| (i as u32, id.clone())))
        .collect();
    let mut header = String::from("| integrator (32 spp) | time (s) |");
    let mut rule = String::from("| --- | --- |");
    for (_, name) in &plates {
        header += &format!(" {} |", name.trim_start_matches("plate_"));
        rule += " --- |";
    }
    header += " whole image |";
    rule += " --- |";
    println!("{header}\n{rule}");
    let rel_mse = |img: &RgbImage, sel: &dyn Fn(usize) -> bool| {
        let (mut s, mut n) = (0.0f64, 0usize);
        for i in 0..img.data.len() {
            if !sel(i) {
                continue;
            }
            for c in 0..3 {
                let (a, r) = (img.data[i][c] as f64, reference.data[i][c] as f64);
                s += (a - r).powi(2) / (r * r + 1e-2);
                n += 1;
            }
        }
        s / n.max(1) as f64
    };
    for integ in ["direct_bsdf", "direct", "path"] {
        let (img, t, _) = render_with(&scene_path, integ, 32, SEED);
        write_png(&root.join(format!("docs/images/veach_{integ}.png")), &img).expect("png");
        let mut row = format!("| `{integ}` | {t:.2} |");
        for (id, _) in &plates {
            row += &format!(" {:.3} |", rel_mse(&img, &|i| mask[i] == Some(*id)));
        }
        row += &format!(" {:.3} |", rel_mse(&img, &|_| true));
        println!("{row}");
    }
}
