//! BSDF checks, for every plugin with roughness from 1e-4 to 1 and directions down
//! to grazing:
//! - chi-square: `sample` draws directions with the density `pdf` says (binned on the
//!   sphere, expected counts by adaptive integration of `pdf`, incidence down to
//!   cos 0.02); lobes of alpha 1e-4 are binned around their own centre, in units of alpha;
//! - consistency: a sampled direction's pdf equals `pdf()`, its weight equals
//!   eval / pdf;
//! - energy: the mean sample weight (the directional albedo) is at most 1 when every
//!   reflectance is 1, and stays finite at grazing incidence;
//! - reciprocity of reflection: f(wi, wo) = f(wo, wi).

mod common;
use common::chi2_pvalue;
use kestrel_core::bsdf::{Bsdf, ShadingCtx};
use kestrel_core::math::{Spectrum, Vec2, Vec3};
use kestrel_core::sampler::SampleStream;
use kestrel_core::{load_str, LoadOptions};
use std::path::Path;

fn bsdf(xml: &str) -> Bsdf {
    let scene = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="2"/><integer name="height" value="2"/></film></sensor>
        <shape type="sphere">{xml}</shape></scene>"#
    );
    let s = load_str(&scene, Path::new("bsdf.xml"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    s.bsdfs[s.geometry.shapes[0].bsdf as usize].clone()
}

const CTX: ShadingCtx = ShadingCtx::at_uv(Vec2::new(0.3, 0.6));

fn dir(cos_theta: f32, phi: f32) -> Vec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), cos_theta)
}

/// The BSDFs under test; `true` for those with refraction.
fn catalogue() -> Vec<(String, bool)> {
    let mut v: Vec<(String, bool)> = vec![
        (r#"<bsdf type="diffuse"/>"#.into(), false),
        (r#"<bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.8"/></bsdf>"#.into(), false),
        (r#"<bsdf type="plastic"><boolean name="nonlinear" value="true"/><float name="int_ior" value="1.9"/></bsdf>"#.into(), false),
        (r#"<bsdf type="blendbsdf"><float name="weight" value="0.3"/><bsdf type="diffuse"/><bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf></bsdf>"#.into(), false),
        (r#"<bsdf type="normalmap"><rgb name="normalmap" value="0.7, 0.4, 0.85"/><bsdf type="roughconductor"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.3"/></bsdf></bsdf>"#.into(), false),
        (r#"<bsdf type="mask"><float name="opacity" value="0.35"/><bsdf type="roughconductor"><float name="alpha" value="0.3"/></bsdf></bsdf>"#.into(), false),
        (r#"<bsdf type="blendbsdf"><float name="weight" value="0.6"/><bsdf type="diffuse"/><bsdf type="roughdielectric"><float name="alpha" value="0.3"/></bsdf></bsdf>"#.into(), true),
        (r#"<bsdf type="blendbsdf"><float name="weight" value="0.3"/><bsdf type="diffuse"/><bsdf type="conductor"/></bsdf>"#.into(), false),
        (r#"<bsdf type="principled"/>"#.into(), false),
        (r#"<bsdf type="pplastic"><float name="alpha" value="0.2"/></bsdf>"#.into(), false),
        (r#"<bsdf type="pplastic"><string name="distribution" value="ggx"/><float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.4"/><boolean name="sample_visible" value="false"/></bsdf>"#.into(), false),
        (r#"<bsdf type="principled"><rgb name="base_color" value="0.9, 0.5, 0.3"/><float name="roughness" value="0.3"/><float name="anisotropic" value="0.6"/><float name="metallic" value="0.7"/><float name="spec_tint" value="0.5"/><float name="sheen" value="0.5"/><float name="flatness" value="0.5"/></bsdf>"#.into(), false),
        (r#"<bsdf type="principled"><float name="roughness" value="0.4"/><float name="spec_trans" value="0.8"/><float name="clearcoat" value="0.8"/><float name="clearcoat_gloss" value="0.5"/><float name="eta" value="1.4"/></bsdf>"#.into(), true),
        (r#"<bsdf type="principledthin"><float name="roughness" value="0.3"/><float name="spec_trans" value="0.5"/><float name="diff_trans" value="0.7"/><float name="sheen" value="0.4"/><float name="spec_tint" value="0.3"/></bsdf>"#.into(), true),
    ];
    for dist in ["beckmann", "ggx"] {
        for alpha in ["0.05", "0.3", "1.0"] {
            v.push((format!(r#"<bsdf type="roughconductor"><string name="distribution" value="{dist}"/><float name="alpha" value="{alpha}"/></bsdf>"#), false));
            v.push((format!(r#"<bsdf type="roughdielectric"><string name="distribution" value="{dist}"/><float name="alpha" value="{alpha}"/></bsdf>"#), true));
            v.push((format!(r#"<bsdf type="roughplastic"><string name="distribution" value="{dist}"/><float name="alpha" value="{alpha}"/></bsdf>"#), false));
        }
        v.push((format!(r#"<bsdf type="roughconductor"><string name="distribution" value="{dist}"/><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.4"/><string name="material" value="Au"/></bsdf>"#), false));
        v.push((format!(r#"<bsdf type="roughconductor"><string name="distribution" value="{dist}"/><float name="alpha" value="0.3"/><boolean name="sample_visible" value="false"/></bsdf>"#), false));
        v.push((format!(r#"<bsdf type="roughdielectric"><string name="distribution" value="{dist}"/><float name="alpha" value="0.3"/><boolean name="sample_visible" value="false"/><float name="int_ior" value="1.33"/></bsdf>"#), true));
    }
    v
}

/// Directions over the whole sphere: bins uniform in cos theta and phi.
const NZ: usize = 12;
const NPHI: usize = 24;

fn bin_of(w: Vec3) -> usize {
    let z = ((w.z.clamp(-1.0, 1.0) + 1.0) * 0.5 * NZ as f32) as usize;
    let mut phi = w.y.atan2(w.x);
    if phi < 0.0 {
        phi += std::f32::consts::TAU;
    }
    let p = (phi / std::f32::consts::TAU * NPHI as f32) as usize;
    z.min(NZ - 1) * NPHI + p.min(NPHI - 1)
}

/// Integral of the pdf over a (z, phi) cell, 4x4 midpoint rule.
fn cell(b: &Bsdf, wi: Vec3, (z0, z1, p0, p1): (f64, f64, f64, f64)) -> f64 {
    let mut acc = 0.0;
    for i in 0..4 {
        let z = z0 + (i as f64 + 0.5) / 4.0 * (z1 - z0);
        for j in 0..4 {
            let phi = p0 + (j as f64 + 0.5) / 4.0 * (p1 - p0);
            acc += b.pdf(&CTX, wi, dir(z as f32, phi as f32)) as f64;
        }
    }
    acc / 16.0 * (z1 - z0) * (p1 - p0)
}

/// Adaptive integration: split a cell in four while that changes the answer. Refraction
/// lobes have an integrable singularity at the edge of the reachable cone, and narrow
/// lobes a sharp peak; a fixed grid misses both.
fn adaptive(b: &Bsdf, wi: Vec3, (z0, z1, p0, p1): (f64, f64, f64, f64), coarse: f64, depth: u32) -> f64 {
    let (zm, pm) = (0.5 * (z0 + z1), 0.5 * (p0 + p1));
    let parts = [(z0, zm, p0, pm), (zm, z1, p0, pm), (z0, zm, pm, p1), (zm, z1, pm, p1)];
    let vals: Vec<f64> = parts.iter().map(|&c| cell(b, wi, c)).collect();
    let fine: f64 = vals.iter().sum();
    // At least 32 x 32 points per bin before two estimates may agree on a thin sliver.
    if depth >= 7 || (depth >= 2 && (fine - coarse).abs() <= 1e-6 + 1e-4 * fine) {
        return fine;
    }
    parts.iter().zip(&vals).map(|(&c, &v)| adaptive(b, wi, c, v, depth + 1)).sum()
}

fn expected_fractions(b: &Bsdf, wi: Vec3) -> Vec<f64> {
    let mut e = vec![0.0f64; NZ * NPHI];
    for iz in 0..NZ {
        let (z0, z1) = (-1.0 + 2.0 * iz as f64 / NZ as f64, -1.0 + 2.0 * (iz + 1) as f64 / NZ as f64);
        for ip in 0..NPHI {
            let tau = std::f64::consts::TAU;
            let (p0, p1) = (tau * ip as f64 / NPHI as f64, tau * (ip + 1) as f64 / NPHI as f64);
            let c = cell(b, wi, (z0, z1, p0, p1));
            e[iz * NPHI + ip] = adaptive(b, wi, (z0, z1, p0, p1), c, 0);
        }
    }
    e
}

#[test]
fn chi_square_without_enough_bins_fails_instead_of_passing() {
    // One bin, or bins so thin they all pool into one: nothing to compare, so it must
    // not come out as p = 1.
    assert!(chi2_pvalue(&[1000.0], &[1000.0]).is_err());
    assert!(chi2_pvalue(&[3.0, 1.0], &[2.0, 2.0]).is_err());
    // Two well-filled bins that disagree give a tiny p; two that agree a large one.
    assert!(chi2_pvalue(&[700.0, 300.0], &[500.0, 500.0]).unwrap() < 1e-6);
    assert!(chi2_pvalue(&[505.0, 495.0], &[500.0, 500.0]).unwrap() > 0.5);
}

#[test]
fn sampling_matches_pdf_chi_square() {
    let n = 200_000u64;
    let mut failures = Vec::new();
    let cases = catalogue();
    let tests = cases.len() * 4 + 8;
    // All tests together at a 1% false-alarm rate (Sidak).
    let alpha = 1.0 - 0.99f64.powf(1.0 / tests as f64);
    for (k, (xml, refracts)) in cases.iter().enumerate() {
        let b = bsdf(xml);
        for (j, cos_i) in [0.9f32, 0.45, 0.12, 0.02].into_iter().enumerate() {
            let wi = dir(if *refracts && j == 1 { -cos_i } else { cos_i }, 0.7);
            let mut counts = vec![0.0f64; NZ * NPHI];
            let mut smooth = 0u64;
            for i in 0..n {
                let mut s = SampleStream::new(k as u64 * 10 + j as u64, 0, i);
                let u1 = s.next_1d();
                let u2 = s.next_2d();
                if let Some(bs) = b.sample(&CTX, wi, u1, u2) {
                    if !bs.delta {
                        counts[bin_of(bs.wo)] += 1.0;
                        smooth += 1;
                    }
                }
            }
            let expected: Vec<f64> = expected_fractions(&b, wi).into_iter().map(|f| f * n as f64).collect();
            let total_e: f64 = expected.iter().sum();
            // The pdf integrates to the probability of the non-delta lobes (1 if none is delta).
            if (total_e - smooth as f64).abs() > 5.0 * (n as f64).sqrt() + 0.01 * n as f64 {
                failures.push(format!(
                    "{xml} cos {cos_i}: pdf integrates to {} but {} samples",
                    total_e / n as f64,
                    smooth as f64 / n as f64
                ));
                continue;
            }
            // A BSDF with only delta lobes has nothing for the chi-square to bin (the
            // integral check above holds it to zero samples).
            if smooth == 0 && total_e < 1.0 {
                continue;
            }
            match chi2_pvalue(&counts, &expected) {
                Ok(p) if p < alpha => failures.push(format!("{xml} cos {cos_i}: chi-square p = {p:.2e} < {alpha:.1e}")),
                Ok(_) => {}
                Err(e) => failures.push(format!("{xml} cos {cos_i}: {e}")),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn sample_pdf_eval_are_consistent_and_finite() {
    let mut cases = catalogue();
    for t in ["roughconductor", "roughdielectric", "roughplastic"] {
        for a in ["0.0001", "1.0"] {
            cases.push((
                format!(r#"<bsdf type="{t}"><float name="alpha" value="{a}"/></bsdf>"#),
                t == "roughdielectric",
            ));
        }
    }
    for (xml, refracts) in &cases {
        let b = bsdf(xml);
        // A direction known to f32 (~1e-7 rad) moves ln D by ~2e-7 * 2 tan(theta) / alpha^2, about
        // 2e-7 * 2 / alpha near the peak: 0.4% at alpha = 1e-4, nothing for wider lobes.
        let rel = if xml.contains("0.0001") { 1e-2 } else { 2e-3 };
        for cos_i in [1.0f32, 0.7, 0.2, 1e-3, 1e-7] {
            for side in if *refracts { [1.0f32, -1.0] } else { [1.0, 1.0] } {
                let wi = dir(cos_i * side, 1.3);
                let mut albedo = 0.0f64;
                let (mut mismatches, mut last) = (0u64, String::new());
                let n = 20_000;
                for i in 0..n {
                    let mut s = SampleStream::new(99, cos_i.to_bits() as u64, i);
                    let u1 = s.next_1d();
                    let u2 = s.next_2d();
                    let Some(bs) = b.sample(&CTX, wi, u1, u2) else { continue };
                    assert!(
                        bs.weight.is_finite() && bs.weight.min_element() >= 0.0,
                        "{xml}: weight {:?} at cos {cos_i}",
                        bs.weight
                    );
                    assert!(bs.pdf.is_finite() && bs.pdf > 0.0, "{xml}: pdf {} at cos {cos_i}", bs.pdf);
                    assert!((bs.wo.length() - 1.0).abs() < 1e-3, "{xml}: |wo| = {}", bs.wo.length());
                    if !bs.delta {
                        let pdf = b.pdf(&CTX, wi, bs.wo);
                        let w = b.eval(&CTX, wi, bs.wo) / pdf;
                        let close = |a: f32, b: f32| (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-6;
                        if !close(pdf, bs.pdf) || !close(w.x, bs.weight.x) {
                            mismatches += 1;
                            last = format!(
                                "sample pdf {} vs pdf() {pdf}, weight {:?} vs eval/pdf {w:?}",
                                bs.pdf, bs.weight
                            );
                        }
                    }
                    // Radiance scaling makes light leaving a denser medium look brighter; energy
                    // is checked from the outside only.
                    if side > 0.0 {
                        albedo += bs.weight.max_element() as f64 / n as f64;
                    }
                }
                assert!(albedo <= 1.0 + 0.02, "{xml}: albedo {albedo} > 1 at cos {cos_i}");
                // At grazing incidence, retro-reflected samples (wo close to -wi) have a tiny
                // wi.m that f32 cannot recover from wo; allow 0.5% of them there, none elsewhere.
                let allowed = if cos_i >= 0.01 { 0 } else { n / 200 };
                // With alpha = 1e-4 at grazing incidence, wi + wo cancels to ~cos_i of its parts and
                // f32 cannot place the half vector inside the lobe at all: there only finiteness
                // and energy (above) are checked.
                let narrow_grazing = xml.contains("0.0001") && cos_i < 0.01;
                assert!(
                    narrow_grazing || mismatches <= allowed,
                    "{xml} cos {cos_i}: {mismatches} inconsistent samples, e.g. {last}"
                );
            }
        }
    }
}

/// (Normal maps are not: as in Mitsuba, their normal flips by `wi` and their
/// shadowing term weighs `wo` only.)
#[test]
fn reflection_is_reciprocal() {
    for (xml, _) in catalogue().into_iter().filter(|(x, _)| !x.contains("normalmap")) {
        let b = bsdf(&xml);
        for (a, b2) in [((0.9, 0.1), (0.3, 2.5)), ((0.2, 1.0), (0.6, 4.0)), ((0.05, 0.0), (0.95, 3.0))] {
            let wi = dir(a.0, a.1);
            let wo = dir(b2.0, b2.1);
            let f1 = b.eval(&CTX, wi, wo) / wo.z;
            let f2 = b.eval(&CTX, wo, wi) / wi.z;
            assert!((f1 - f2).abs().max_element() <= 1e-3 * f1.max_element().max(1e-3), "{xml}: {f1:?} vs {f2:?}");
        }
    }
}

/// White furnace per BSDF, where the answer is known: a Lambertian of albedo 1 and a
/// conductor with F = 1 at alpha -> 0 reflect everything; a smooth dielectric splits
/// energy into R + T = 1.
#[test]
fn known_albedos() {
    let albedo = |xml: &str, cos_i: f32| -> f64 {
        let b = bsdf(xml);
        let wi = dir(cos_i, 0.2);
        let n = 100_000;
        (0..n)
            .filter_map(|i| {
                let mut s = SampleStream::new(5, 0, i);
                let u1 = s.next_1d();
                let u2 = s.next_2d();
                b.sample(&CTX, wi, u1, u2).map(|bs| bs.weight.x as f64)
            })
            .sum::<f64>()
            / n as f64
    };
    assert!((albedo(r#"<bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf>"#, 0.5) - 1.0).abs() < 1e-6);
    assert!(
        (albedo(r#"<bsdf type="roughconductor"><float name="alpha" value="0.001"/></bsdf>"#, 0.5) - 1.0).abs() < 2e-3
    );
    assert!((albedo(r#"<bsdf type="conductor"/>"#, 0.3) - 1.0).abs() < 1e-6);
    // Dielectric from outside: R * 1 + T * (1/eta)^2; check R + T by undoing the scaling.
    let eta: f64 = 1.5046 / 1.000277;
    let a = albedo(r#"<bsdf type="dielectric"/>"#, 0.6);
    let f = kestrel_core::bsdf::fresnel::fresnel_dielectric(0.6, eta as f32).0 as f64;
    assert!((a - (f + (1.0 - f) / (eta * eta))).abs() < 5e-3, "{a}");
    // A rough conductor loses energy to multiple scattering, more with roughness.
    let a1 = albedo(r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf>"#, 0.5);
    let a2 = albedo(r#"<bsdf type="roughconductor"><float name="alpha" value="1.0"/></bsdf>"#, 0.5);
    assert!(a1 < 1.0 && a2 < a1 && a2 > 0.5, "{a1} {a2}");
    // A blend's albedo is the blend of its parts' (the same samples would not tell:
    // each sample is one part's, picked with the blend's weight).
    let blend = albedo(
        r#"<bsdf type="blendbsdf"><float name="weight" value="0.3"/><bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf><bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf></bsdf>"#,
        0.5,
    );
    assert!((blend - (0.7 + 0.3 * a1)).abs() < 5e-3, "{blend} vs {}", 0.7 + 0.3 * a1);
}

/// A blend holding a null is the mask of its other BSDF (Mitsuba's rule for a drawn
/// delta lobe gives the null crossing weight 1): the same eval and pdf everywhere, the
/// same share of null crossings, each with the mask's weight and pdf.
#[test]
fn a_blend_with_null_is_a_mask() {
    let diffuse = r#"<bsdf type="roughplastic"><float name="alpha" value="0.3"/></bsdf>"#;
    let blend = bsdf(&format!(
        r#"<bsdf type="blendbsdf"><float name="weight" value="0.7"/><bsdf type="null"/>{diffuse}</bsdf>"#
    ));
    let mask = bsdf(&format!(r#"<bsdf type="mask"><float name="opacity" value="0.7"/>{diffuse}</bsdf>"#));
    for (ci, co, phi) in [(0.9, 0.4, 1.0), (0.3, 0.8, 2.5), (0.6, -0.5, 0.3)] {
        let (wi, wo) = (dir(ci, 0.2), dir(co, phi));
        let (a, b) = (blend.eval(&CTX, wi, wo), mask.eval(&CTX, wi, wo));
        assert!((a - b).abs().max_element() < 1e-6 * (1.0 + b.max_element()), "{a} vs {b}");
        assert!((blend.pdf(&CTX, wi, wo) - mask.pdf(&CTX, wi, wo)).abs() < 1e-5);
    }
    let wi = dir(0.6, 1.1);
    let (mut crossed, n) = (0, 10_000);
    for i in 0..n {
        let mut s = SampleStream::new(98, 0, i);
        // (A rough plastic's sample can miss the hemisphere: then there is none.)
        let Some(bs) = blend.sample(&CTX, wi, s.next_1d(), s.next_2d()) else { continue };
        if bs.null {
            crossed += 1;
            assert!(
                bs.wo == -wi && (bs.weight - Spectrum::ONE).abs().max_element() < 1e-6 && (bs.pdf - 0.3).abs() < 1e-5
            );
        }
    }
    assert!((crossed as f64 / n as f64 - 0.3).abs() < 0.02, "{crossed}");
}

#[test]
fn twosided_refuses_transmitting_bsdfs_as_mitsuba_does() {
    for inner in ["dielectric", "thindielectric", "roughdielectric", "null"] {
        let scene = format!(
            r#"<scene version="3.0.0"><shape type="sphere"><bsdf type="twosided"><bsdf type="{inner}"/></bsdf></shape></scene>"#
        );
        let err = load_str(&scene, Path::new("t.xml"), &LoadOptions::default()).unwrap_err().to_string();
        assert!(err.contains("t.xml:1:") && err.contains("without transmission") && err.contains(inner), "{err}");
    }
}

/// A mask crosses with probability 1 - opacity, unchanged and as a null lobe; `null`
/// always does.
#[test]
fn null_lobes_cross_unchanged() {
    let m = bsdf(r#"<bsdf type="mask"><float name="opacity" value="0.25"/><bsdf type="diffuse"/></bsdf>"#);
    let wi = dir(0.6, 1.1);
    let (mut crossed, n) = (0, 10_000);
    for i in 0..n {
        let mut s = SampleStream::new(99, 0, i);
        let (u1, u2) = (s.next_1d(), s.next_2d());
        let bs = m.sample(&CTX, wi, u1, u2).expect("a mask always samples from the front");
        if bs.null {
            crossed += 1;
            assert!(bs.delta && bs.wo == -wi && bs.weight == Spectrum::ONE && (bs.pdf - 0.75).abs() < 1e-6);
        } else {
            assert!(bs.wo.z > 0.0 && !bs.delta);
        }
    }
    assert!((crossed as f64 / n as f64 - 0.75).abs() < 0.02, "{crossed}");
    let null = bsdf(r#"<bsdf type="null"/>"#);
    let bs = null.sample(&CTX, wi, 0.5, Vec2::splat(0.5)).unwrap();
    assert!(bs.null && bs.wo == -wi && !null.has_smooth() && null.eval(&CTX, wi, -wi) == Spectrum::ZERO);
}

/// Chi-square for lobes far narrower than any sphere grid (alpha = 1e-4): directions are
/// binned around the lobe's centre (the mirror direction), in angle measured in units
/// of alpha, with one bin for everything beyond 12 alpha.
#[test]
fn narrow_lobes_chi_square() {
    let n = 200_000u64;
    let alpha_test = 1.0 - 0.99f64.powf(1.0 / 8.0);
    let mut failures = Vec::new();
    for dist in ["beckmann", "ggx"] {
        for cos_i in [0.8f32, 0.3] {
            let xml = format!(
                r#"<bsdf type="roughconductor"><string name="distribution" value="{dist}"/><float name="alpha" value="0.0001"/></bsdf>"#
            );
            let b = bsdf(&xml);
            let a = 1e-4f64;
            let wi = dir(cos_i, 0.4);
            let centre = Vec3::new(-wi.x, -wi.y, wi.z);
            let frame = kestrel_core::math::Frame::from_normal(centre);
            const NR: usize = 12;
            const NP: usize = 8;
            let bin = |w: Vec3| -> usize {
                let l = frame.to_local(w).as_dvec3();
                // atan2, not acos: near the axis acos loses the angle to rounding.
                let theta = (l.x * l.x + l.y * l.y).sqrt().atan2(l.z) / a;
                if theta >= NR as f64 {
                    return NR * NP;
                }
                let mut phi = l.y.atan2(l.x);
                if phi < 0.0 {
                    phi += std::f64::consts::TAU;
                }
                (theta as usize) * NP + ((phi / std::f64::consts::TAU * NP as f64) as usize).min(NP - 1)
            };
            let mut counts = vec![0.0f64; NR * NP + 1];
            for i in 0..n {
                let mut s = SampleStream::new(77, cos_i.to_bits() as u64, i);
                let u1 = s.next_1d();
                let u2 = s.next_2d();
                if let Some(bs) = b.sample(&CTX, wi, u1, u2) {
                    counts[bin(bs.wo)] += 1.0;
                }
            }
            // Expected counts: integrate the pdf over each (theta, phi) cell around the centre,
            // in f64 directions, with the solid-angle element sin(theta) dtheta dphi.
            let mut expected = vec![0.0f64; NR * NP + 1];
            let sub = 16;
            for r in 0..NR * sub {
                let th = (r as f64 + 0.5) / sub as f64 * a;
                for q in 0..NP * sub {
                    let ph = (q as f64 + 0.5) / (NP * sub) as f64 * std::f64::consts::TAU;
                    let l = glam::DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                    let w = (frame.s.as_dvec3() * l.x + frame.t.as_dvec3() * l.y + frame.n.as_dvec3() * l.z).as_vec3();
                    let d_omega = th.sin() * (a / sub as f64) * (std::f64::consts::TAU / (NP * sub) as f64);
                    expected[(r / sub) * NP + q / sub] += b.pdf(&CTX, wi, w) as f64 * d_omega * n as f64;
                }
            }
            let inside: f64 = expected.iter().sum();
            expected[NR * NP] = (n as f64 - inside).max(0.0);
            match chi2_pvalue(&counts, &expected) {
                Ok(p) if p < alpha_test => failures.push(format!("{xml} cos {cos_i}: chi-square p = {p:.2e}")),
                Ok(_) => {}
                Err(e) => failures.push(format!("{xml} cos {cos_i}: {e}")),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Mitsuba 3.9.1's `bumpmap` and `normalmap` (over a diffuse and an anisotropic rough
/// conductor, with and without `flip_invalid_normals` and `use_shadowing_function`)
/// evaluated at fixed surface points: kestrel's eval and pdf agree to 1e-4. The table
/// is printed by `scripts/mitsuba_adapter_probe.py`, from the same images the test
/// writes; per row: shading normal, dp/du, dp/dv and geometric normal (world), uv,
/// local wi and wo, Mitsuba's eval and pdf.
#[test]
fn bump_and_normal_maps_match_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (6usize, 5usize);
    let mut height = kestrel_core::imageio::RgbImage::new(w, h);
    let mut normals = kestrel_core::imageio::RgbImage::new(w, h);
    for j in 0..h {
        for i in 0..w {
            height.data[j * w + i] = Spectrum::splat(((i * 7 + j * 13) % 10) as f32 / 10.0);
            let (fi, fj) = (i as f32, j as f32);
            normals.data[j * w + i] =
                Spectrum::new(0.5 + 0.3 * (fi + 2.0 * fj).sin(), 0.5 + 0.3 * (3.0 * fi - fj).cos(), 0.9);
        }
    }
    let (hp, np) = (dir.path().join("height.exr"), dir.path().join("normals.exr"));
    kestrel_core::imageio::write_exr(&hp, &height).unwrap();
    kestrel_core::imageio::write_exr(&np, &normals).unwrap();
    let nested = [
        r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf>"#,
        r#"<bsdf type="roughconductor"><float name="alpha_u" value="0.08"/><float name="alpha_v" value="0.35"/><string name="distribution" value="ggx"/></bsdf>"#,
    ];
    let off =
        r#"<boolean name="flip_invalid_normals" value="false"/><boolean name="use_shadowing_function" value="false"/>"#;
    let mut adapters = Vec::new();
    for n in nested {
        for opts in ["", off] {
            adapters.push(format!(
                r#"<bsdf type="bumpmap"><texture type="bitmap"><string name="filename" value="{}"/><boolean name="raw" value="true"/></texture><float name="scale" value="0.25"/>{opts}{n}</bsdf>"#,
                hp.display()
            ));
            adapters.push(format!(
                r#"<bsdf type="normalmap"><texture name="normalmap" type="bitmap"><string name="filename" value="{}"/><boolean name="raw" value="true"/></texture>{opts}{n}</bsdf>"#,
                np.display()
            ));
        }
    }
    type R = ([f32; 3], [f32; 3], [f32; 3], [f32; 3], [f32; 2], [f32; 3], [f32; 3], f32, f32);
    #[rustfmt::skip]
    let table: [R; 48] = [
        ([0.0007023315, 0.1705628, 0.9853466], [0.0601436, 1.340215, -0.4922065], [-0.6204749, 0.4898421, 0.356887], [-0.1557415, 0.1199674, 0.9804858], [0.2793826, 0.4505687], [-0.04115894, 0.9783303, 0.2029179], [-0.2314886, -0.9617489, 0.146465], 0.0, 0.0),
        ([0.0007023315, 0.1705628, 0.9853466], [0.0601436, 1.340215, -0.4922065], [-0.6204749, 0.4898421, 0.356887], [-0.1557415, 0.1199674, 0.9804858], [0.2793826, 0.4505687], [-0.04115894, 0.9783303, 0.2029179], [-0.9818178, -0.1253257, 0.1425741], 0.03607162, 0.04998831),
        ([0.1474312, 0.08519364, 0.9853964], [0.113309, -1.530136, -0.4777533], [-0.9785191, -0.8088372, 1.060899], [-0.2289773, 0.004368619, 0.9734219], [0.3825827, 0.05336082], [0.5822479, -0.3842199, 0.7164932], [0.4270134, 0.2465567, 0.8699824], 0.2418192, 0.3025495),
        ([0.1474312, 0.08519364, 0.9853964], [0.113309, -1.530136, -0.4777533], [-0.9785191, -0.8088372, 1.060899], [-0.2289773, 0.004368619, 0.9734219], [0.3825827, 0.05336082], [0.5822479, -0.3842199, 0.7164932], [0.05190831, 0.9263726, 0.3730138], 0.08809076, 0.1120155),
        ([0.533132, 0.0740432, 0.8427858], [0.07451623, 0.5766896, -0.1887821], [0.6829103, -0.06651732, 0.6672476], [0.770576, 0.1742244, 0.613073], [0.5809925, 0.5945506], [0.1430142, -0.3261791, 0.9344272], [-0.7677521, -0.3746311, 0.5198156], 0.1092018, 0.1995498),
        ([0.533132, 0.0740432, 0.8427858], [0.07451623, 0.5766896, -0.1887821], [0.6829103, -0.06651732, 0.6672476], [0.770576, 0.1742244, 0.613073], [0.5809925, 0.5945506], [0.1430142, -0.3261791, 0.9344272], [0.6026708, 0.7679346, 0.2169432], 0.0, 0.0),
        ([-0.7754923, 0.6313137, 0.00739754], [0.6894039, -0.3272134, -0.3685759], [-0.2501954, 1.523529, -0.4280249], [-0.7939269, 0.5794673, 0.1841133], [0.5470938, 0.2124972], [-0.4894226, -0.799495, 0.3482432], [-0.005210717, -0.2006147, 0.9796564], 0.2454995, 0.3069212),
        ([-0.7754923, 0.6313137, 0.00739754], [0.6894039, -0.3272134, -0.3685759], [-0.2501954, 1.523529, -0.4280249], [-0.7939269, 0.5794673, 0.1841133], [0.5470938, 0.2124972], [-0.4894226, -0.799495, 0.3482432], [0.3644842, -0.01347439, 0.9311121], 0.1998859, 0.2499967),
        ([-0.1490296, 0.4613475, 0.8746135], [-1.688204, -2.035329, -0.3044769], [-0.8999276, 0.1640528, 2.244757], [-0.06365639, 0.2770002, 0.958759], [0.3597896, 0.5812619], [0.1779074, 0.4270158, 0.88657], [-0.1220687, 0.4163969, 0.9009511], 0.2021409, 0.2527553),
        ([-0.1490296, 0.4613475, 0.8746135], [-1.688204, -2.035329, -0.3044769], [-0.8999276, 0.1640528, 2.244757], [-0.06365639, 0.2770002, 0.958759], [0.3597896, 0.5812619], [0.1779074, 0.4270158, 0.88657], [-0.7055234, -0.05404428, 0.7066229], 0.171782, 0.2150184),
        ([-0.6690971, 0.1648745, 0.7246554], [-0.5910284, -0.1186098, -1.997746], [-1.131407, 0.3628398, -2.128567], [-0.565558, 0.2094403, 0.7976709], [0.2114654, 0.3614553], [0.3317266, -0.3706352, 0.8675177], [0.04801653, -0.5635189, 0.8247065], 0.213145, 0.2664421),
        ([-0.6690971, 0.1648745, 0.7246554], [-0.5910284, -0.1186098, -1.997746], [-1.131407, 0.3628398, -2.128567], [-0.565558, 0.2094403, 0.7976709], [0.2114654, 0.3614553], [0.3317266, -0.3706352, 0.8675177], [0.8923862, -0.04073184, 0.4494305], 0.1044132, 0.1305609),
        ([-0.04915444, -0.2998309, 0.9527252], [-0.6260731, -1.277725, 1.257069], [-0.1540876, 0.9659216, 0.0133246], [-0.1453925, -0.3423706, 0.9282475], [0.7754352, 0.6588241], [-0.5618891, 0.007982655, 0.827174], [-0.2106216, -0.9681113, 0.1356435], 0.0, 0.0),
        ([-0.04915444, -0.2998309, 0.9527252], [-0.6260731, -1.277725, 1.257069], [-0.1540876, 0.9659216, 0.0133246], [-0.1453925, -0.3423706, 0.9282475], [0.7754352, 0.6588241], [-0.5618891, 0.007982655, 0.827174], [0.9261835, -0.3758546, 0.03028962], 0.09383121, 0.117289),
        ([0.2180936, 0.9098522, 0.352993], [0.7349267, -0.02344392, 0.07144184], [-0.7523115, 0.4547842, -0.5392973], [0.2221648, 0.9692682, 0.1056505], [0.7376271, 0.7836996], [-0.6286087, 0.6903421, 0.3581605], [0.4620323, -0.05352528, 0.8852464], 0.1190848, 0.148856),
        ([0.2180936, 0.9098522, 0.352993], [0.7349267, -0.02344392, 0.07144184], [-0.7523115, 0.4547842, -0.5392973], [0.2221648, 0.9692682, 0.1056505], [0.7376271, 0.7836996], [-0.6286087, 0.6903421, 0.3581605], [-0.4752454, 0.5895018, 0.6531688], 0.2469242, 0.3086552),
        ([-0.04762088, 0.006987485, 0.998841], [-1.381969, 0.9495299, 0.9664471], [-0.1407084, 0.5418838, 0.7814431], [0.05930804, 0.07011387, 0.9957744], [0.5345567, 0.7804287], [-0.2878758, 0.9572151, 0.02943919], [0.4063563, 0.2329199, 0.8835286], 0.2001059, 0.2501324),
        ([-0.04762088, 0.006987485, 0.998841], [-1.381969, 0.9495299, 0.9664471], [-0.1407084, 0.5418838, 0.7814431], [0.05930804, 0.07011387, 0.9957744], [0.5345567, 0.7804287], [-0.2878758, 0.9572151, 0.02943919], [0.7832379, 0.61877, 0.06051493], 0.1650739, 0.2063423),
        ([-0.7970115, 0.3855516, 0.4648899], [-2.10998, 0.259299, 0.04438589], [-0.2458031, 0.03853476, -0.8605156], [-0.8207046, 0.5254897, 0.2242868], [0.5662771, 0.624875], [-0.3795449, -0.6419361, 0.666231], [-0.1492873, 0.9884512, 0.02602875], 0.1049225, 0.1311531),
        ([-0.7970115, 0.3855516, 0.4648899], [-2.10998, 0.259299, 0.04438589], [-0.2458031, 0.03853476, -0.8605156], [-0.8207046, 0.5254897, 0.2242868], [0.5662771, 0.624875], [-0.3795449, -0.6419361, 0.666231], [-0.5476264, -0.8313882, 0.09433489], 0.0, 0.0),
        ([0.07846327, -0.3143923, 0.9460449], [0.8879024, -0.08948796, -0.01402973], [-1.449864, -0.4601938, 0.7431973], [0.1729198, -0.01418635, 0.9848337], [0.3925263, 0.1703491], [-0.1735359, 0.6891911, 0.703492], [-0.8795079, -0.276622, 0.3872288], 0.01006063, 0.01257579),
        ([0.07846327, -0.3143923, 0.9460449], [0.8879024, -0.08948796, -0.01402973], [-1.449864, -0.4601938, 0.7431973], [0.1729198, -0.01418635, 0.9848337], [0.3925263, 0.1703491], [-0.1735359, 0.6891911, 0.703492], [-0.8053847, -0.1313101, 0.5780252], 0.07143267, 0.08929083),
        ([0.02980601, -0.7417016, 0.6700674], [-0.05346179, 0.03840026, 0.8054056], [0.5525673, 0.2157047, -1.042868], [0.1980111, -0.7130633, 0.6725566], [0.7995149, 0.6079311], [0.5510213, -0.6402878, 0.5351701], [-0.002430733, -0.4375828, 0.8991748], 0.250016, 0.31252),
        ([0.02980601, -0.7417016, 0.6700674], [-0.05346179, 0.03840026, 0.8054056], [0.5525673, 0.2157047, -1.042868], [0.1980111, -0.7130633, 0.6725566], [0.7995149, 0.6079311], [0.5510213, -0.6402878, 0.5351701], [0.6234742, -0.1979123, 0.75638], 0.2002145, 0.2502681),
        ([0.10914, -0.753266, 0.6485976], [-0.269347, -0.1782588, 1.188094], [0.3344271, -0.00555503, 1.52897], [0.1120162, -0.8303091, 0.5459296], [0.7695833, 0.6300695], [-0.5620824, 0.4854627, 0.6696187], [0.5775067, 0.4213275, 0.6992633], 0.006862805, 0.007298462),
        ([0.10914, -0.753266, 0.6485976], [-0.269347, -0.1782588, 1.188094], [0.3344271, -0.00555503, 1.52897], [0.1120162, -0.8303091, 0.5459296], [0.7695833, 0.6300695], [-0.5620824, 0.4854627, 0.6696187], [0.2497938, -0.2921248, 0.9231826], 0.0004647776, 0.0004907313),
        ([0.01828485, 0.5090561, 0.8605391], [1.602705, 0.5066873, 0.06755056], [-0.3461818, -1.109053, -0.06686156], [0.01088704, 0.4829774, 0.8755652], [0.7975766, 0.877517], [-0.1686505, -0.164043, 0.9719295], [-0.9852383, -0.1455881, 0.09005282], 0.00670003, 0.01199558),
        ([0.01828485, 0.5090561, 0.8605391], [1.602705, 0.5066873, 0.06755056], [-0.3461818, -1.109053, -0.06686156], [0.01088704, 0.4829774, 0.8755652], [0.7975766, 0.877517], [-0.1686505, -0.164043, 0.9719295], [0.4500444, -0.3920523, 0.8023435], 0.001348761, 0.001383084),
        ([0.728584, -0.149879, 0.6683574], [0.4609194, 2.015516, -0.258112], [-0.2028762, -1.044932, 0.3190885], [0.8139025, -0.1614087, 0.5581308], [0.3324296, 0.3310076], [0.4623027, -0.3271111, 0.8241812], [0.6954855, 0.1183172, 0.7087319], 0.0004901127, 0.0008323644),
        ([0.728584, -0.149879, 0.6683574], [0.4609194, 2.015516, -0.258112], [-0.2028762, -1.044932, 0.3190885], [0.8139025, -0.1614087, 0.5581308], [0.3324296, 0.3310076], [0.4623027, -0.3271111, 0.8241812], [0.9742239, -0.09817258, 0.2031007], 0.0, 0.0),
        ([-0.3624773, 0.01117168, 0.9319256], [-0.5041712, 0.2922681, -0.2053114], [0.2144539, 0.2967394, -0.2987736], [-0.2592656, -0.1543958, 0.9533852], [0.6156802, 0.5325873], [-0.02697376, 0.161747, 0.9864635], [0.6520148, 0.0614713, 0.7557102], 0.6849848, 0.6916483),
        ([-0.3624773, 0.01117168, 0.9319256], [-0.5041712, 0.2922681, -0.2053114], [0.2144539, 0.2967394, -0.2987736], [-0.2592656, -0.1543958, 0.9533852], [0.6156802, 0.5325873], [-0.02697376, 0.161747, 0.9864635], [0.1914262, -0.9605323, 0.2018261], 0.0, 0.0),
        ([0.3962484, 0.3274417, 0.8577698], [0.6368407, 2.257731, 0.2169305], [-0.7793111, -1.170552, -0.05609428], [0.1713884, 0.333267, 0.9271241], [0.7348636, 0.7960824], [0.04500579, -0.4451692, 0.8943147], [0.6612527, 0.6750052, 0.3272812], 0.0, 0.0),
        ([0.3962484, 0.3274417, 0.8577698], [0.6368407, 2.257731, 0.2169305], [-0.7793111, -1.170552, -0.05609428], [0.1713884, 0.333267, 0.9271241], [0.7348636, 0.7960824], [0.04500579, -0.4451692, 0.8943147], [0.6353924, -0.1630955, 0.754769], 0.0006520039, 0.0006595093),
        ([-0.2332804, -0.8940055, 0.3825368], [1.00171, -1.733132, -0.7841301], [0.1753348, 0.3920948, -0.3770745], [-0.1120996, -0.9062509, 0.4076063], [0.6825578, 0.6293133], [-0.4811172, -0.3690564, 0.7951878], [0.1518245, -0.6216139, 0.7684695], 0.01331448, 0.01347572),
        ([-0.2332804, -0.8940055, 0.3825368], [1.00171, -1.733132, -0.7841301], [0.1753348, 0.3920948, -0.3770745], [-0.1120996, -0.9062509, 0.4076063], [0.6825578, 0.6293133], [-0.4811172, -0.3690564, 0.7951878], [0.3750856, 0.8425515, 0.3865459], 0.03426738, 0.04092947),
        ([-0.06313081, -0.2404892, 0.9685966], [0.1638412, -1.671352, -0.3828671], [0.9837549, -1.251744, 1.072228], [-0.1021008, -0.002692911, 0.9947704], [0.5522978, 0.8889025], [-0.3753366, -0.3435109, 0.8608848], [-0.4444083, -0.6857368, 0.5764254], 0.2550978, 0.260434),
        ([-0.06313081, -0.2404892, 0.9685966], [0.1638412, -1.671352, -0.3828671], [0.9837549, -1.251744, 1.072228], [-0.1021008, -0.002692911, 0.9947704], [0.5522978, 0.8889025], [-0.3753366, -0.3435109, 0.8608848], [-0.5394718, -0.6774468, 0.5000361], 0.1898226, 0.196203),
        ([0.3305813, -0.5726542, 0.7501887], [-0.5181697, 1.498302, -0.7798394], [0.386502, -0.227283, -0.7540218], [0.2011428, -0.6206549, 0.757845], [0.5524911, 0.4064744], [0.9796493, -0.07680418, 0.1854411], [-0.05202812, 0.0264833, 0.9982944], 0.0, 0.0),
        ([0.3305813, -0.5726542, 0.7501887], [-0.5181697, 1.498302, -0.7798394], [0.386502, -0.227283, -0.7540218], [0.2011428, -0.6206549, 0.757845], [0.5524911, 0.4064744], [0.9796493, -0.07680418, 0.1854411], [-0.7817373, -0.03392548, 0.6226844], 0.0, 0.0),
        ([0.510047, -0.8466816, 0.1515991], [-1.088036, -0.7432749, -1.129497], [0.3794279, -0.8073674, -0.7215147], [0.5903685, -0.8020119, -0.09078554], [0.3133778, 0.31363], [0.4069389, -0.9133841, 0.01141373], [-0.6795631, 0.6890982, 0.2516697], 0.0, 0.0),
        ([0.510047, -0.8466816, 0.1515991], [-1.088036, -0.7432749, -1.129497], [0.3794279, -0.8073674, -0.7215147], [0.5903685, -0.8020119, -0.09078554], [0.3133778, 0.31363], [0.4069389, -0.9133841, 0.01141373], [0.2057225, -0.02618577, 0.97826], 0.0, 0.0),
        ([0.02324891, 0.8928781, 0.449698], [0.7469621, 0.8203782, -0.9613155], [-1.390436, -0.3547967, 1.391124], [-0.2597943, 0.9151925, 0.3081065], [0.3860207, 0.5413001], [-0.7164516, 0.6928831, 0.08130249], [-0.1861509, -0.9824092, 0.01483264], 0.0, 0.0),
        ([0.02324891, 0.8928781, 0.449698], [0.7469621, 0.8203782, -0.9613155], [-1.390436, -0.3547967, 1.391124], [-0.2597943, 0.9151925, 0.3081065], [0.3860207, 0.5413001], [-0.7164516, 0.6928831, 0.08130249], [0.806607, 0.4776056, 0.3482501], 0.0, 0.0),
        ([-0.3306933, -0.7197072, 0.6104617], [-1.12181, -0.06627389, -0.03867338], [1.290562, 1.866733, -0.136989], [-0.3345909, -0.7307038, 0.5950806], [0.3254181, 0.2806811], [-0.4075251, -0.4979424, 0.7654911], [-0.6941775, 0.4032818, 0.5962226], 0.001605684, 0.001631629),
        ([-0.3306933, -0.7197072, 0.6104617], [-1.12181, -0.06627389, -0.03867338], [1.290562, 1.866733, -0.136989], [-0.3345909, -0.7307038, 0.5950806], [0.3254181, 0.2806811], [-0.4075251, -0.4979424, 0.7654911], [0.6057158, -0.443224, 0.6608032], 0.03419595, 0.03467852),
        ([-0.5418218, -0.135619, 0.8294797], [0.0671213, -1.34286, -0.6164776], [-0.2943536, -2.075273, 0.09150745], [-0.6208649, -0.1669778, 0.7659277], [0.1721431, 0.1742341], [-0.697989, -0.6145666, 0.3675858], [-0.2152515, -0.441047, 0.8712889], 0.00254007, 0.002565752),
        ([-0.5418218, -0.135619, 0.8294797], [0.0671213, -1.34286, -0.6164776], [-0.2943536, -2.075273, 0.09150745], [-0.6208649, -0.1669778, 0.7659277], [0.1721431, 0.1742341], [-0.697989, -0.6145666, 0.3675858], [-0.7180213, 0.1404813, 0.6816967], 0.0008161861, 0.0008262587),
    ];
    let mut failures = Vec::new();
    for (k, (ns, dpdu, dpdv, ng, uv, wi, wo, e, p)) in table.into_iter().enumerate() {
        let b = bsdf(&adapters[k / 6]);
        let frame = kestrel_core::math::Frame::from_normal_tangent(Vec3::from(ns), Vec3::from(dpdu));
        let ctx = ShadingCtx {
            uv: Vec2::from(uv),
            frame,
            dpdu: Vec3::from(dpdu),
            dpdv: Vec3::from(dpdv),
            ng: Vec3::from(ng),
            ..ShadingCtx::at_uv(Vec2::from(uv))
        };
        let (wi, wo) = (Vec3::from(wi), Vec3::from(wo));
        let (ke, kp) = (b.eval(&ctx, wi, wo).x, b.pdf(&ctx, wi, wo));
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-4 * b.abs().max(1.0);
        if !close(ke, e) || !close(kp, p) {
            failures.push(format!("row {k} ({}): eval {ke} vs {e}, pdf {kp} vs {p}", &adapters[k / 6][..40]));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn bumpmap_refuses_a_texture_without_gradient() {
    let scene = r#"<scene version="3.0.0"><shape type="sphere"><bsdf type="bumpmap"><texture type="checkerboard"/><bsdf type="diffuse"/></bsdf></shape></scene>"#;
    let err = load_str(scene, Path::new("b.xml"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("b.xml:1:") && err.contains("must be a bitmap"), "{err}");
}

/// Mitsuba 3.9.1's `principled` and `principledthin` (every lobe, both sides, a
/// textured roughness), `pplastic` (both distributions, anisotropic, a textured
/// alpha), blends of delta lobes (nested, a textured weight) and conductors with
/// textured eta and k at fixed directions: kestrel's eval and pdf agree, and sampling with the same
/// random numbers gives the same direction, weight and density. The table is
/// `core/tests/data/bsdf_probe.txt`, printed by `scripts/mitsuba_bsdf_probe.py`.
#[test]
fn bsdfs_match_mitsuba_point_by_point() {
    let table = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/bsdf_probe.txt")).unwrap();
    let nums = |s: &str| -> Vec<f32> { s.split_whitespace().map(|x| x.parse().unwrap()).collect() };
    let close = |a: f32, b: f32| (a - b).abs() <= 2e-3 * a.abs().max(b.abs()) + 1e-5;
    let (mut b, mut xml) = (None, String::new());
    let (mut failures, mut rows, mut sampled) = (Vec::new(), 0, 0);
    for line in table.lines().filter(|l| !l.starts_with('#')) {
        let (kind, rest) = line.split_once(' ').unwrap();
        if kind == "bsdf" {
            xml = rest.to_string();
            b = Some(bsdf(rest));
            continue;
        }
        let b = b.as_ref().unwrap();
        let v = nums(rest);
        let wi = Vec3::new(v[0], v[1], v[2]);
        rows += 1;
        if kind == "eval" {
            let wo = Vec3::new(v[3], v[4], v[5]);
            let (e, p) = (b.eval(&CTX, wi, wo), b.pdf(&CTX, wi, wo));
            let want = Vec3::new(v[6], v[7], v[8]);
            if !(0..3).all(|c| close(e[c], want[c])) || !close(p, v[9]) {
                failures.push(format!("{xml}\n  eval wi {wi} wo {wo}: {e} pdf {p}, Mitsuba {want} pdf {}", v[9]));
            }
        } else {
            let (u1, u2) = (v[3], Vec2::new(v[4], v[5]));
            let want_wo = Vec3::new(v[6], v[7], v[8]);
            let want_w = Vec3::new(v[9], v[10], v[11]);
            // The same direction (to f32 rounding, which moves narrow lobes' values),
            // and at Mitsuba's direction the same weight and density.
            let (e, p) = (b.eval(&CTX, wi, want_wo), b.pdf(&CTX, wi, want_wo));
            match b.sample(&CTX, wi, u1, u2) {
                // Mitsuba sometimes returns a direction below the surface with zero weight.
                None if want_wo == Vec3::ZERO || want_w == Vec3::ZERO => {}
                // A delta lobe: its own weight and probability, compared as they are.
                Some(s)
                    if s.delta
                        && (s.wo - want_wo).length() < 1e-3
                        && (0..3).all(|c| close(s.weight[c], want_w[c]))
                        && close(s.pdf, v[12]) =>
                {
                    sampled += 1
                }
                Some(s)
                    if want_wo != Vec3::ZERO
                        && (s.wo - want_wo).length() < 1e-3
                        && (0..3).all(|c| close(e[c] / p, want_w[c]))
                        && close(p, v[12]) =>
                {
                    sampled += 1
                }
                got => failures.push(format!(
                    "{xml}\n  sample wi {wi} u {u1} {u2}: {:?}, Mitsuba wo {want_wo} weight {want_w} pdf {}",
                    got.map(|s| (s.wo, s.weight, s.pdf)),
                    v[12]
                )),
            }
        }
    }
    assert!(rows > 500 && sampled > 200, "{rows} rows, {sampled} samples");
    assert!(failures.is_empty(), "{} of {rows} rows differ:\n{}", failures.len(), failures.join("\n"));
}
