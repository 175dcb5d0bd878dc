//! Rendering band by band (`render::Banded`, what `kestrel` does for images too large
//! to hold as sums) gives every row bit for bit as the whole-image render does: bands
//! whose filter margins overlap, an RGBA film, a filter with negative lobes.

mod common;

use common::{opts, workspace};
use kestrel_core::{integrator, loader, render};

fn check(scene_file: &str, params: &[(&str, &str)], band_pixels_per_row: u64) {
    let scene = loader::load_file(&workspace().join(scene_file), &opts(params, None, 3, 11)).expect("scene loads");
    let integ = integrator::create(&scene);
    let (whole, stats) = render::render_image(&scene, integ.as_ref(), &|_| {});
    let (w, h) = (scene.film.crop.w, scene.film.crop.h);
    let mut banded = render::Banded::new(&scene, integ.as_ref(), &|_| {}, band_pixels_per_row * w as u64);
    let rows = banded.band_rows();
    assert!(rows < h, "{scene_file}: more than one band");
    let mut y0 = 0;
    while y0 < h {
        // Hand-outs need not follow the bands: odd chunks test the rolling window.
        let y1 = (y0 + rows / 2 + 3).min(h);
        let part = banded.rows(y0, y1);
        assert_eq!(part, whole.rows(y0, y1), "{scene_file}: rows {y0}..{y1}");
        y0 = y1;
    }
    assert_eq!(banded.stats.samples, stats.samples);
    assert_eq!(banded.stats.rays, stats.rays);
}

#[test]
fn bands_give_the_whole_images_rows_bit_for_bit() {
    check("data/scenes/cornell/cornell.xml", &[("res", "200")], 70);
    // RGBA and a mitchell filter (margin 2, negative lobes).
    check("data/scenes/geometry/alpha.xml", &[], 64);
}
