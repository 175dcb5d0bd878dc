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

/// A PNG written band by band holds the pixels the whole-image writer writes, for RGB,
/// RGBA and luminance films (values past 1, negative and NaN included).
#[test]
fn a_png_written_band_by_band_is_the_whole_images_pixels() {
    use kestrel_core::imageio::{self, Channels, RgbImage};
    use kestrel_core::math::Spectrum;
    let (w, h) = (37usize, 23usize);
    let value = |i: usize, k: usize| match (i * 7 + k * 3) % 11 {
        0 => f32::NAN,
        1 => -0.5,
        2 => 3.0,
        n => n as f32 / 11.0,
    };
    let dir = tempfile::tempdir().unwrap();
    for (alpha, channels) in [(false, Channels::Rgb), (true, Channels::Rgb), (false, Channels::Luminance)] {
        let mut whole = RgbImage::new(w, h);
        for (i, c) in whole.data.iter_mut().enumerate() {
            *c = Spectrum::new(value(i, 0), value(i, 1), value(i, 2));
        }
        whole.alpha = alpha.then(|| (0..w * h).map(|i| value(i, 3)).collect());
        let (a, b) = (dir.path().join("whole.png"), dir.path().join("banded.png"));
        imageio::write_image_as(&a, &whole, channels).unwrap();
        let mut y0 = 0;
        imageio::write_png_banded(&b, w, h, alpha, channels, || {
            let y1 = (y0 + 5).min(h);
            let band = RgbImage {
                width: w,
                height: y1 - y0,
                data: whole.data[y0 * w..y1 * w].to_vec(),
                alpha: whole.alpha.as_ref().map(|a| a[y0 * w..y1 * w].to_vec()),
            };
            y0 = y1;
            band
        })
        .unwrap();
        assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "{channels:?} alpha {alpha}: bytes differ");
        // And they decode (by another decoder) to the sRGB bytes of the pixels.
        let pb = image::open(&b).unwrap();
        assert_eq!((pb.width(), pb.height()), (w as u32, h as u32));
        let expect = kestrel_core::imageio::linear_to_srgb(5.0 / 11.0);
        let first = (0..w * h).find(|&i| (i * 7) % 11 == 5).unwrap();
        if channels == Channels::Rgb {
            assert_eq!(pb.as_bytes()[first * if alpha { 4 } else { 3 }], (expect * 255.0 + 0.5) as u8);
        }
    }
    // A band that does not continue the image is an error, not a wrong file.
    let err =
        imageio::write_png_banded(&dir.path().join("bad.png"), 4, 4, false, Channels::Rgb, || RgbImage::new(3, 2))
            .unwrap_err()
            .to_string();
    assert!(err.contains("do not continue") || err.contains("does not continue"), "{err}");
}
