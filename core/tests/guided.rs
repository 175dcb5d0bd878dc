//! The `guided` integrator: it renders the same expected image as `path` (it only
//! changes where directions are drawn, weighted by their density), its learning makes a
//! difference where light arrives from a narrow band of directions, and its image does
//! not depend on threads or tiling (learning is from exact sums, in rounds).

mod common;
use common::*;
use kestrel_core::compare::{compare, constant_image};
use kestrel_core::math::Spectrum;
use kestrel_core::{integrator, loader, render};
use std::path::Path;

fn scene_text(rel: &str, defines: &[(&str, &str)]) -> String {
    let mut xml = std::fs::read_to_string(workspace().join(rel)).unwrap();
    for (k, v) in defines {
        xml = xml.replace(&format!("${k}"), v);
    }
    xml
}

fn gap(res: u32) -> String {
    scene_text("data/scenes/guiding/gap.xml", &[("res", &res.to_string())])
}

/// Eight guided renders against eight path renders (independent seed streams), at
/// sample counts where guiding has learned for several rounds.
fn assert_guided_agrees_with_path(name: &str, xml: &str, spp: u32, footprint: f64, streams: (u64, u64)) {
    let p = runs_str(xml, Some("path"), spp, 8, streams.0);
    let g = runs_str(xml, Some("guided"), spp, 8, streams.1);
    let cmp = compare_runs(&p, &g, 0.01, footprint);
    println!("{name}, path vs guided: {cmp}");
    assert!(cmp.passed(), "{name}, path vs guided: {cmp}");
}

#[test]
fn the_comparison_sees_a_small_bias_of_guided_renders() {
    // 128 spp: at 64, with the pair-per-hash sampler's numbers, a 3% bias went unseen
    // (global z 3.5 against the limit of 4.5); it had passed with the old numbers.
    calibrate(&scene_text("data/scenes/cornell/cornell.xml", &[("res", "48")]), Some("guided"), 128, 9.0);
}

#[test]
fn guided_agrees_with_path_on_several_scenes() {
    assert_guided_agrees_with_path("gap", &gap(24), 64, 1.0, (200, 201));
    let cornell = scene_text("data/scenes/cornell/cornell.xml", &[("res", "48")]);
    assert_guided_agrees_with_path("cornell box", &cornell, 128, 9.0, (202, 203));
    // Glass, rough and smooth metal, plastic (a delta and a smooth lobe), textures.
    let materials = workspace().join("data/scenes/materials/materials.xml");
    let defines = [("resx", "48"), ("resy", "24")];
    let p = runs_file(&materials, &defines, Some("path"), 64, 8, 204);
    let g = runs_file(&materials, &defines, Some("guided"), 64, 8, 205);
    let cmp = compare_runs(&p, &g, 0.01, 9.0);
    println!("materials, path vs guided: {cmp}");
    assert!(cmp.passed(), "materials, path vs guided: {cmp}");
}

/// Lights of several kinds (point, spot, area), glass and rough metal: `guided`'s one
/// light sample among all lights by power, and `path`'s rule in `guided`
/// (`light_sampling="each"`), both agree with `path`.
#[test]
fn guided_light_sampling_agrees_with_path_on_lights_of_several_kinds() {
    let xml = scene_text("data/scenes/lights/several_kinds.xml", &[("res", "32"), ("max_depth", "5")]);
    let p = runs_str(&xml, Some("path"), 64, 8, 206);
    let one = runs_str(&xml, Some("guided"), 64, 8, 207);
    let cmp = compare_runs(&p, &one, 0.01, 9.0);
    println!("several kinds, path vs guided (one light sample): {cmp}");
    assert!(cmp.passed(), "several kinds, path vs guided (one light sample): {cmp}");
    let each_xml = xml.replace(
        r#"<integer name="max_depth" value="5"/>"#,
        r#"<integer name="max_depth" value="5"/><string name="light_sampling" value="each"/>"#,
    );
    assert_ne!(each_xml, xml);
    let each = runs_str(&each_xml, Some("guided"), 64, 8, 208);
    let cmp = compare_runs(&one, &each, 0.01, 9.0);
    println!("several kinds, guided one vs each: {cmp}");
    assert!(cmp.passed(), "several kinds, guided one vs each: {cmp}");
}

/// Against Mitsuba 3's `path` (committed references): the shared veach-bidir scene,
/// whose light arrives by hard paths, and the project's Cornell box.
#[test]
fn guided_matches_mitsuba_references() {
    let cornell = workspace().join("data/scenes/cornell/cornell.xml");
    assert_matches_reference_with(&cornell, &[("res", "128")], Some("guided"), 64, "cornell_128.exr");
    let Some(shared) = shared_dir() else { return };
    let scene = shared.join("scenes/veach-bidir/scene.xml");
    let params = [("integrator", "path"), ("resx", "128"), ("resy", "128")];
    // Ruled by rare paths through the lamp's glass: compared on 2 x 2 blocks.
    assert_matches_reference_in_blocks(&scene, &params, Some("guided"), 128, "veach-bidir_128.exr", 2);
}

/// Inside a closed sphere that emits Le and reflects with albedo rho, the radiance is
/// Le / (1 - rho) everywhere: paths of every length, all of them guided.
#[test]
fn closed_emissive_furnace_is_le_over_one_minus_rho() {
    let xml = r#"<scene version="3.0.0">
        <integrator type="guided"/>
        <sensor type="perspective"><float name="fov" value="60"/>
          <transform name="to_world"><lookat origin="0.2, -0.1, 0.3" target="1, 0.4, 0" up="0, 0, 1"/></transform>
          <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film></sensor>
        <shape type="sphere"><boolean name="flip_normals" value="true"/>
          <bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf>
          <emitter type="area"><rgb name="radiance" value="0.2, 0.1, 0.3"/></emitter></shape>
        </scene>"#;
    let expected = Spectrum::new(0.2, 0.1, 0.3) / (1.0 - 0.8);
    let reference = constant_image(16, 16, expected);
    let zero = constant_image(16, 16, Spectrum::ZERO);
    let r = runs_str(xml, None, 32, 8, 210);
    let cmp = compare((&r.mean, &r.var, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
    println!("closed furnace: {cmp}");
    assert!(cmp.passed(), "{cmp}");
    let wrong = constant_image(16, 16, expected * 1.03);
    assert!(!compare((&r.mean, &r.var, 8), (&wrong, &zero, 1_000_000), 0.01, 1.0).passed(), "3% off must fail");
}

/// The median over pixels of the variance relative to the mean (over mean^2 + eps, eps
/// from the image's mean, as relMSE weighs error), with `reference`'s mean. The median,
/// since a rare firefly in one of the renders would rule a sum.
fn median_relative_variance(r: &Runs, reference: &Runs) -> f64 {
    let lum = |c: Spectrum| (c.x + c.y + c.z) as f64 / 3.0;
    let m = &reference.mean.data;
    let eps = (0.1 * m.iter().map(|&c| lum(c)).sum::<f64>() / m.len() as f64).powi(2);
    let mut v: Vec<f64> = r.var.data.iter().zip(m).map(|(&v, &m)| lum(v) / (lum(m).powi(2) + eps)).collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Where light arrives by paths BSDF sampling rarely finds, what guiding learned cuts
/// the variance of the typical pixel at the same sample count: the room lit through a
/// gap, and the shared veach-bidir (a lamp behind glass in a metal shade).
#[test]
fn guiding_cuts_the_variance_of_hard_indirect_light() {
    let ratio = |p: &Runs, g: &Runs| median_relative_variance(p, g) / median_relative_variance(g, g);
    let xml = gap(48);
    let (p, g) = (runs_str(&xml, Some("path"), 128, 8, 220), runs_str(&xml, Some("guided"), 128, 8, 221));
    let r = ratio(&p, &g);
    println!("gap: median relative variance, path / guided at 128 spp: {r:.2}");
    assert!(r > 1.5, "guiding should lower the variance here: path / guided = {r:.2}");
    let Some(shared) = shared_dir() else { return };
    let scene = shared.join("scenes/veach-bidir/scene.xml");
    let defines = [("resx", "64"), ("resy", "64"), ("integrator", "path")];
    let p = runs_file(&scene, &defines, Some("path"), 64, 8, 222);
    let g = runs_file(&scene, &defines, Some("guided"), 64, 8, 223);
    let r = ratio(&p, &g);
    println!("veach-bidir: median relative variance, path / guided at 64 spp: {r:.2}");
    assert!(r > 1.2, "guiding should lower the variance here: path / guided = {r:.2}");
}

/// Splitting: a camera sample's path splits where guiding learned brighter light than at
/// its first vertex (the room lit through a gap), so it shoots more rays than with
/// `splitting` off from the same seed, and its image still agrees with `path`'s, as
/// does the image with `splitting` off.
#[test]
fn guided_splitting_splits_and_agrees_with_path() {
    let with = |on: bool| {
        gap(24).replace(
            r#"<integrator type="$integrator"/>"#,
            &format!(r#"<integrator type="$integrator"><boolean name="splitting" value="{on}"/></integrator>"#),
        )
    };
    let rays = |xml: &str| {
        let scene = loader::load_str(xml, Path::new("gap.xml"), &opts(&[], Some("guided"), 64, 7)).unwrap();
        let stats = render::render_image(&scene, integrator::create(&scene).as_ref(), &|_| {}).1;
        stats.rays as f64 / stats.samples as f64
    };
    let (on, off) = (rays(&with(true)), rays(&with(false)));
    println!("gap, rays a sample: splitting {on:.3}, without {off:.3}");
    assert!(on > off * 1.01, "splitting should shoot more rays here: {on:.3} against {off:.3}");
    let p = runs_str(&gap(24), Some("path"), 64, 8, 230);
    let g = runs_str(&with(true), Some("guided"), 64, 8, 231);
    let cmp = compare_runs(&p, &g, 0.01, 1.0);
    println!("gap, path vs guided with splitting: {cmp}");
    assert!(cmp.passed(), "gap, path vs guided with splitting: {cmp}");
    // Splitting is the default, so the other tests render with it: the setting that
    // turns it off must agree too.
    let g = runs_str(&with(false), Some("guided"), 64, 8, 232);
    let cmp = compare_runs(&p, &g, 0.01, 1.0);
    println!("gap, path vs guided without splitting: {cmp}");
    assert!(cmp.passed(), "gap, path vs guided without splitting: {cmp}");
}

/// Caustic sampling through the glass sphere (`caustics`): with the room's ceiling
/// panel its only light (its point and spot lights and its lamp removed), so that the
/// panel's image through the sphere is much of the noise, `guided` with it agrees with
/// `path`, and leaves less variance than `guided` without it from the same samples per
/// pixel (its chains do find that light).
#[test]
fn guided_caustics_agree_with_path_and_lower_the_noise_through_glass() {
    let xml = scene_text("data/scenes/lights/several_kinds.xml", &[("res", "64"), ("max_depth", "6")])
        .replace("<!-- Point lights of different colours and strengths, and a spot light. -->", "<!--")
        .replace("</scene>", " --></scene>")
        .replace(r#"<emitter type="area"><rgb name="radiance" value="60, 40, 20"/></emitter>"#, "");
    let with = |on: bool| {
        xml.replace(
            r#"<integer name="max_depth" value="6"/>"#,
            &format!(r#"<integer name="max_depth" value="6"/><boolean name="caustics" value="{on}"/>"#),
        )
    };
    assert_ne!(with(true), xml);
    let p = runs_str(&xml, Some("path"), 64, 8, 240);
    let on = runs_str(&with(true), Some("guided"), 64, 8, 241);
    let off = runs_str(&with(false), Some("guided"), 64, 8, 242);
    let cmp = compare_runs(&p, &on, 0.01, 9.0);
    println!("panel through glass, path vs guided with caustics: {cmp}");
    assert!(cmp.passed(), "panel through glass, path vs guided with caustics: {cmp}");
    // The mean over pixels of the variance relative to path's image: fireflies are
    // what caustic sampling removes (the typical pixel it leaves as it was).
    let lum = |c: Spectrum| (c.x + c.y + c.z) as f64 / 3.0;
    let eps = (0.1 * p.mean.data.iter().map(|&c| lum(c)).sum::<f64>() / p.mean.data.len() as f64).powi(2);
    let relative = |r: &Runs| {
        r.var.data.iter().zip(&p.mean.data).map(|(&v, &m)| lum(v) / (lum(m).powi(2) + eps)).sum::<f64>()
            / r.var.data.len() as f64
    };
    let (v_on, v_off) = (relative(&on), relative(&off));
    println!("relative variance of the mean: with caustics {v_on:.4e}, without {v_off:.4e}");
    assert!(v_on < 0.8 * v_off, "caustic sampling should lower the variance: {v_on:.4e} against {v_off:.4e}");
}

/// The same bits on one thread and on three, and through the banded writer's path.
#[test]
fn a_guided_render_is_the_same_bits_on_any_number_of_threads() {
    let xml = gap(24);
    let scene = loader::load_str(&xml, Path::new("gap.xml"), &opts(&[], Some("guided"), 24, 5)).unwrap();
    let render_on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render::render_image(&scene, integrator::create(&scene).as_ref(), &|_| {}).0)
    };
    let one = render_on(1);
    let three = render_on(3);
    assert!(one.data == three.data, "1 and 3 threads differ");
    let integ = integrator::create(&scene);
    let mut banded = render::Banded::new(&scene, integ.as_ref(), &|_| {}, 64);
    let h = scene.film.crop.h;
    assert_eq!(banded.band_rows(), h, "a learning integrator renders one band");
    assert!(banded.rows(0, h).data == one.data, "banded differs");
    // ...and learning mattered: path's image from the same seed differs.
    let path = loader::load_str(&xml, Path::new("gap.xml"), &opts(&[], Some("path"), 24, 5)).unwrap();
    assert!(render::render_image(&path, integrator::create(&path).as_ref(), &|_| {}).0.data != one.data);
}

/// Adaptive rounds train the guide too, and the result is still the same bits on any
/// number of threads.
#[test]
fn a_guided_render_to_an_error_target_is_the_same_bits_on_any_number_of_threads() {
    let xml = gap(24);
    let scene = loader::load_str(&xml, Path::new("gap.xml"), &opts(&[], Some("guided"), 24, 6)).unwrap();
    let controls = kestrel_core::adaptive::Controls { target_error: Some(0.3), time_budget: None, max_spp: 256 };
    let render_on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let integ = integrator::create(&scene);
            kestrel_core::adaptive::render_adaptive(&scene, integ.as_ref(), 6, &controls, &|_| {})
        })
    };
    let (a, _, ra) = render_on(1);
    let (b, _, rb) = render_on(3);
    assert!(ra.rounds >= 3, "{} rounds", ra.rounds);
    assert_eq!(ra.rounds, rb.rounds);
    assert!(a.data == b.data, "1 and 3 threads differ");
    // With its sums in a file, rendered band by band (the guide learns from every unit
    // whatever the order): the same bits.
    use kestrel_core::adaptive::{render_adaptive_into, AdaptiveSums};
    let dir = tempfile::tempdir().unwrap();
    let scene = loader::load_str(&gap(72), Path::new("gap.xml"), &opts(&[], Some("guided"), 24, 6)).unwrap();
    let integ = integrator::create(&scene);
    let (a, _, ra) = kestrel_core::adaptive::render_adaptive(&scene, integ.as_ref(), 6, &controls, &|_| {});
    let mut sums = AdaptiveSums::in_file(&scene, &dir.path().join("sums"), 1).unwrap();
    assert!(scene.film.crop.h > sums.band_rows(), "several bands");
    let integ = integrator::create(&scene);
    let (_, rc) = render_adaptive_into(&scene, integ.as_ref(), 6, &controls, &mut sums, &|_| {}).unwrap();
    assert!(ra.rounds >= 3, "{} rounds", ra.rounds);
    assert_eq!(rc, ra);
    assert!(sums.rows(0, scene.film.crop.h).unwrap().data == a.data, "the file's sums differ");
}

/// What the farm does with a guided job, in one process: each round split into units
/// (tiles x sample ranges) rendered in a shuffled order, each unit by a fresh integrator
/// following the round's guide rebuilt from the job's bounds and the rounds' merged
/// statistics (through their wire form); the merged image is `render_image`'s bits.
#[test]
fn a_guided_render_split_as_the_farm_splits_it_is_the_same_bits() {
    use kestrel_core::film::{Block, Rect};
    use kestrel_core::guiding::{wire, GuideStats};
    let scene = loader::load_str(&gap(24), Path::new("gap.xml"), &opts(&[], Some("guided"), 13, 5)).unwrap();
    let base = integrator::create(&scene);
    let (whole, _) = render::render_image(&scene, base.as_ref(), &|_| {});
    let job = kestrel_core::job::JobSpec::resolve(&scene, "gap.xml".into(), Default::default(), Default::default());
    let mut guide = std::sync::Arc::new(job.initial_guide().expect("a guided job"));
    let image = Rect { x0: 0, y0: 0, w: 24, h: 24 };
    let mut merged = Block::with_alpha(image, scene.film.alpha);
    let rounds = render::learning_rounds(13);
    for (k, range) in rounds.iter().enumerate() {
        let mut units: Vec<(Rect, std::ops::Range<u64>)> = Vec::new();
        for t in render::tiles(image, 7) {
            let mut s = range.start;
            while s < range.end {
                units.push((t, s..(s + 3).min(range.end)));
                s += 3;
            }
        }
        units.reverse();
        let n = units.len();
        units.rotate_left(k % n);
        let mut stats = GuideStats::empty(&guide);
        for (tile, samples) in units {
            let integ = base.guided_by(guide.clone()).unwrap();
            let (block, _) = render::render_rect(&scene, integ.as_ref(), tile, samples, scene.seed, &|_| {});
            merged.merge(&block);
            let bytes = wire::encode(&integ.recorded().unwrap());
            stats.merge(&wire::decode(&bytes, &guide).unwrap());
        }
        let bytes = wire::encode(&stats);
        guide = std::sync::Arc::new(guide.next(&wire::decode(&bytes, &guide).unwrap()));
    }
    assert!(rounds.len() >= 3);
    assert!(merged.data == whole.data, "the farm's split changed the image");
}

#[test]
fn learning_rounds_double_and_cover_the_samples_once() {
    for spp in [1u64, 2, 3, 4, 7, 8, 64, 100, 1000] {
        let rounds = render::learning_rounds(spp);
        assert_eq!(rounds[0].start, 0);
        assert_eq!(rounds.last().unwrap().end, spp);
        for w in rounds.windows(2) {
            assert_eq!(w[0].end, w[1].start);
            let (a, b) = (w[0].end - w[0].start, w[1].end - w[1].start);
            assert!(b >= a && b < 4 * a, "{spp}: {:?}", rounds);
        }
    }
    assert_eq!(render::learning_rounds(64).len(), 6);
}

#[test]
fn bad_guided_parameters_are_refused_with_their_place() {
    for bad in ["0", "1.5", "nan"] {
        let xml = format!(
            r#"<scene version="3.0.0"><integrator type="guided"><float name="bsdf_fraction" value="{bad}"/></integrator>
            <sensor type="perspective"/><shape type="sphere"/></scene>"#
        );
        let err = loader::load_str(&xml, Path::new("g.xml"), &Default::default()).unwrap_err().to_string();
        assert!(err.contains("bsdf_fraction") && err.contains("g.xml:1:"), "{bad}: {err}");
    }
    let xml = r#"<scene version="3.0.0"><integrator type="guided"><string name="light_sampling" value="all"/></integrator>
        <sensor type="perspective"/><shape type="sphere"/></scene>"#;
    let err = loader::load_str(xml, Path::new("g.xml"), &Default::default()).unwrap_err().to_string();
    assert!(err.contains("light_sampling 'all'") && err.contains("g.xml:1:"), "{err}");
}

/// The defaults the README documents, also when `-i guided` replaces a scene's `path`
/// (whose file cannot name guided's parameters).
#[test]
fn guided_defaults_are_the_documented_ones() {
    let scene = |integrator: &str| {
        format!(r#"<scene version="3.0.0">{integrator}<sensor type="perspective"/><shape type="sphere"/></scene>"#)
    };
    let load = |xml: &str, override_with: Option<&str>| {
        let opts = loader::LoadOptions { integrator: override_with.map(String::from), ..Default::default() };
        loader::load_str(xml, Path::new("g.xml"), &opts).unwrap().integrator
    };
    for spec in [
        load(&scene(r#"<integrator type="guided"/>"#), None),
        load(&scene(r#"<integrator type="path"/>"#), Some("guided")),
    ] {
        assert_eq!((spec.bsdf_fraction, spec.one_light_sample, spec.splitting), (0.5, true, true));
    }
    let off = load(&scene(r#"<integrator type="guided"><boolean name="splitting" value="false"/></integrator>"#), None);
    assert!(!off.splitting);
}

/// What a guided vertex records is what its continuation added to the image: a small
/// lamp that next-event estimation finds is learned only through the continuation's
/// small MIS weight, while the same lamp behind a glass pane (light sampling cannot
/// see through it; a continuation reaches it after a delta vertex, at full weight) is
/// learned in full. So the guide spends its samples on light that light sampling
/// misses. Counting every emitter reached in full (the rule before) fails it: the
/// lamp in sight was then learned 2.4x as much as behind the pane (1.07 against 0.44).
#[test]
fn guided_records_what_light_sampling_misses() {
    let mean_record = |pane: bool| {
        let pane = if pane {
            r#"<shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="90"/>
               <translate y="0.8"/></transform><bsdf type="dielectric"/></shape>"#
        } else {
            ""
        };
        let xml = format!(
            r#"<scene version="3.0.0"><integrator type="guided"/>
            <sensor type="perspective"><float name="fov" value="50"/>
              <transform name="to_world"><lookat origin="0, 0.5, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
              <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/></film></sensor>
            <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
              <bsdf type="diffuse"/></shape>
            <shape type="sphere"><point name="center" x="0" y="1.2" z="0"/><float name="radius" value="0.1"/>
              <emitter type="area"><rgb name="radiance" value="50"/></emitter></shape>
            {pane}</scene>"#
        );
        let scene = loader::load_str(&xml, Path::new("lamp.xml"), &opts(&[], None, 16, 7)).unwrap();
        let integ = integrator::create(&scene);
        let image = kestrel_core::film::Rect { x0: 0, y0: 0, w: 32, h: 32 };
        render::render_rect(&scene, integ.as_ref(), image, 0..16, scene.seed, &|_| {});
        let stats = integ.recorded().unwrap();
        let sum: f64 = stats.sums.iter().map(|&s| s as f64 / 2f64.powi(32)).sum();
        (sum / stats.records() as f64, stats.records())
    };
    let ((open, n_open), (behind, n_behind)) = (mean_record(false), mean_record(true));
    println!("mean record: lamp in sight {open:.3e} ({n_open} records), behind glass {behind:.3e} ({n_behind})");
    assert!(n_open > 1000 && n_behind > 1000, "too few records: {n_open}, {n_behind}");
    assert!(open > 0.0, "the lamp in sight should still be learned a little");
    assert!(behind > 20.0 * open, "learned behind glass {behind:.3e} against in sight {open:.3e}");
}
