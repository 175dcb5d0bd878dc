//! kestrel against committed Mitsuba 3 references, by a noise-aware z-test.
//! References: data/references/README.md says how each was made.

mod common;
use common::*;

#[test]
fn shared_cornell_box_matches_mitsuba() {
    let Some(shared) = shared_dir() else { return };
    let scene = shared.join("scenes/cornell-box/scene.xml");
    let params = [("integrator", "path"), ("resx", "128"), ("resy", "128")];
    assert_matches_reference(&scene, &params, 64, "cornell-box_128.exr");
}

#[test]
fn own_cornell_box_matches_mitsuba_and_a_wrong_image_does_not() {
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let (mean, var) = assert_matches_reference(&scene, &[("res", "128")], 64, "cornell_128.exr");
    let reference = workspace().join("data/references/cornell_128.exr");
    // The test has teeth: the same render mirrored left-right, or 3% too dark, fails.
    let mut mirrored = mean.clone();
    for y in 0..mean.height {
        for x in 0..mean.width {
            mirrored.data[y * mean.width + x] = mean.data[y * mean.width + (mean.width - 1 - x)];
        }
    }
    assert!(!against_reference(&mirrored, &var, 8, &reference).passed());
    let mut darker = mean.clone();
    darker.data.iter_mut().for_each(|p| *p *= 0.97);
    let cmp = against_reference(&darker, &var, 8, &reference);
    assert!(!cmp.passed(), "a 3% bias must be caught: {cmp}");
}

/// Thin lens, crop window, gaussian filter, bitmap and checkerboard uv conventions,
/// obj/rectangle/disk/sphere shapes, point, constant and area lights, a spectrum list.
#[test]
fn features_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/features/features.xml");
    assert_matches_reference(&scene, &[], 64, "features.exr");
}

#[test]
fn shared_veach_mis_matches_mitsuba() {
    let Some(shared) = shared_dir() else { return };
    let scene = shared.join("scenes/veach-mis/scene.xml");
    let params = [("integrator", "path"), ("resx", "192"), ("resy", "108")];
    assert_matches_reference(&scene, &params, 64, "veach-mis_192x108.exr");
}

#[test]
fn shared_veach_bidir_matches_mitsuba() {
    let Some(shared) = shared_dir() else { return };
    let scene = shared.join("scenes/veach-bidir/scene.xml");
    let params = [("integrator", "path"), ("resx", "128"), ("resy", "128")];
    // Ruled by rare paths through the lamp's glass: compared on 2 x 2 blocks.
    assert_matches_reference_in_blocks(&scene, &params, None, 128, "veach-bidir_128.exr", 2);
}

/// Every BSDF and emitter plugin at once: conductor, roughconductor (isotropic and
/// anisotropic), dielectric, roughdielectric, thindielectric, plastic, roughplastic;
/// envmap (rotated, scaled), spot and directional lights.
#[test]
fn materials_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/materials.xml");
    assert_matches_reference(&scene, &[], 128, "materials.exr");
}

#[test]
fn own_veach_mi_matches_mitsuba() {
    let scene = workspace().join("data/scenes/veach_mi/mi.xml");
    assert_matches_reference(&scene, &[("resx", "192"), ("resy", "108")], 64, "veach_mi_192x108.exr");
}

/// `blendbsdf`: float and textured weights, blends of smooth and delta lobes, and a
/// blend nested in `twosided`.
#[test]
fn blend_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/blend.xml");
    assert_matches_reference(&scene, &[], 64, "blend.exr");
}

/// `principled` (textured base colour with sheen, anisotropic tinted metal,
/// transmission with clearcoat, clearcoated paint, fake subsurface with some
/// transmission) and a back-lit `principledthin` leaf.
#[test]
fn principled_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/principled.xml");
    assert_matches_reference(&scene, &[], 64, "principled.exr");
}

/// Participating media with `volpath`: the camera in thin chromatic fog (HG), a glass
/// sphere of scattering juice (Rayleigh, chromatic), a smoke grid from a `.vol` file in
/// an index-matched cube, all lit by an area light inside the fog.
#[test]
fn media_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/media/media.xml");
    assert_matches_reference(&scene, &[], 64, "media.exr");
}

/// A file as Blender's Mitsuba exporter writes one: principled materials with every
/// parameter spelled out (zeros included), twosided and normalmap around them.
#[test]
fn exporter_style_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/exporter_style.xml");
    assert_matches_reference(&scene, &[], 64, "exporter_style.exr");
}

/// `mask` (bitmap opacity as luminance, float opacity over the void, checkerboard
/// opacity casting a shadow) and `null` (blocks shadow rays, crossing counts as a bounce).
#[test]
fn mask_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/mask.xml");
    assert_matches_reference(&scene, &[], 64, "mask.exr");
}

/// The cut-outs of `mask.xml` written as blends holding null and mask: a drawn null
/// lobe is weighed by the blend's rule for delta lobes and still crosses the surface.
#[test]
fn blends_of_null_and_mask_match_mitsuba() {
    let scene = workspace().join("data/scenes/materials/blend_null.xml");
    assert_matches_reference(&scene, &[], 64, "blend_null.exr");
}

/// `bumpmap` (bitmap height fields on spheres, with and without the shadowing term) and
/// `normalmap` (an 8-bit raw normal map on a rough-plastic floor and under an anisotropic
/// rough metal in `twosided`).
#[test]
fn bumps_scene_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/bumps.xml");
    assert_matches_reference(&scene, &[], 64, "bumps.exr");
}

/// Textured roughness: bitmap `alpha_u`/`alpha_v` on roughconductor (one a colour image,
/// read as its luminance: reading it as the channel mean, as kestrel once did, fails this
/// test by 1-1.5%) and a bitmap `alpha` on roughdielectric and roughconductor.
#[test]
fn textured_roughness_matches_mitsuba() {
    let scene = workspace().join("data/scenes/materials/rough_textured.xml");
    assert_matches_reference(&scene, &[], 64, "rough_textured.exr");
}

/// One bright light and eighteen dim ones: kestrel picks area lights by power, Mitsuba
/// uniformly; the expected image is the same.
#[test]
fn many_lights_by_power_match_mitsuba() {
    let scene = workspace().join("data/scenes/lights/one_bright_many_dim.xml");
    assert_matches_reference(&scene, &[], 32, "one_bright_many_dim.exr");
}

/// Point, spot and area lights around glass and rough metal, with `path` (every point
/// light sampled at every vertex) and with `guided` (one light among all, by power).
#[test]
fn lights_of_several_kinds_match_mitsuba() {
    let scene = workspace().join("data/scenes/lights/several_kinds.xml");
    let params = [("res", "48")];
    assert_matches_reference_with(&scene, &params, None, 64, "several_kinds_48.exr");
    assert_matches_reference_with(&scene, &params, Some("guided"), 64, "several_kinds_48.exr");
}

/// The same with `hide_emitters`: camera rays pass through the lights, as in Mitsuba
/// 3.9.1 (an earlier kestrel showed them black).
#[test]
fn hidden_emitters_are_passed_through_as_mitsuba_does() {
    let scene = workspace().join("data/scenes/lights/one_bright_many_dim.xml");
    assert_matches_reference(&scene, &[("hide", "true")], 32, "one_bright_many_dim_hidden.exr");
}

/// A `projector` (bitmap irradiance, scale, fov) and a `spot` with a projected
/// `texture`, under a dim constant environment.
#[test]
fn projector_and_textured_spot_match_mitsuba() {
    let scene = workspace().join("data/scenes/lights/projector.xml");
    assert_matches_reference(&scene, &[], 64, "projector.exr");
}

/// Textured area radiance: a panel whose radiance is a PNG (nearest filtering, seen
/// directly) and a sphere light with a checkerboard radiance.
#[test]
fn textured_area_lights_match_mitsuba() {
    let scene = workspace().join("data/scenes/lights/textured_area.xml");
    assert_matches_reference(&scene, &[], 64, "textured_area.exr");
}

/// An area light whose radiance is its PLY's vertex colours (`mesh_attribute`),
/// rendered with light and BSDF sampling (MIS) against Mitsuba's BSDF sampling alone
/// (its light sampling of such a light crashes; see the scene).
#[test]
fn vertex_coloured_area_light_matches_mitsuba() {
    let scene = workspace().join("data/scenes/lights/vertex_colors.xml");
    assert_matches_reference(&scene, &[("es", "1")], 64, "vertex_colors.exr");
}

/// A panel showing a sky with a small bright sun as its only light, sampled by its
/// radiance times area: the sampling changes the noise, not the image.
#[test]
fn sky_panel_light_matches_mitsuba() {
    let scene = workspace().join("data/scenes/lights/sky_panel.xml");
    assert_matches_reference(&scene, &[], 64, "sky_panel.exr");
}
