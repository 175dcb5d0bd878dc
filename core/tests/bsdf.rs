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

use kestrel_core::bsdf::{Bsdf, ShadingCtx};
use kestrel_core::math::{Spectrum, Vec2, Vec3};
use kestrel_core::sampler::SampleStream;
use kestrel_core::{load_str, LoadOptions};
use statrs::distribution::{ChiSquared, ContinuousCDF};
use std::path::Path;

fn bsdf(xml: &str) -> Bsdf {
    let scene = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="2"/><integer name="height" value="2"/></film></sensor>
        <shape type="sphere">{xml}</shape></scene>"#
    );
    let s = load_str(&scene, Path::new("bsdf.xml"), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    s.bsdfs[s.geometry.shapes[0].bsdf as usize].clone()
}

const CTX: ShadingCtx = ShadingCtx { uv: Vec2::new(0.3, 0.6) };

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
        (r#"<bsdf type="mask"><float name="opacity" value="0.35"/><bsdf type="roughconductor"><float name="alpha" value="0.3"/></bsdf></bsdf>"#.into(), false),
        (r#"<bsdf type="blendbsdf"><float name="weight" value="0.6"/><bsdf type="diffuse"/><bsdf type="roughdielectric"><float name="alpha" value="0.3"/></bsdf></bsdf>"#.into(), true),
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

/// The chi-square p-value, or an error when the binning leaves fewer than two bins to
/// compare (the test would have no power, so it must not pass by default).
fn chi2_pvalue(observed: &[f64], expected: &[f64]) -> Result<f64, String> {
    // Pool bins with small expectations, as usual for the chi-square approximation.
    let mut order: Vec<usize> = (0..expected.len()).collect();
    order.sort_by(|&a, &b| expected[a].partial_cmp(&expected[b]).unwrap());
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut po, mut pe) = (0.0, 0.0);
    for &i in &order {
        if expected[i] < 5.0 {
            po += observed[i];
            pe += expected[i];
            continue;
        }
        chi2 += (observed[i] - expected[i]).powi(2) / expected[i];
        dof += 1;
    }
    if pe > 0.0 {
        chi2 += (po - pe).powi(2) / pe.max(1e-9);
        dof += 1;
    }
    if dof < 2 {
        let (o, e) = (observed.iter().sum::<f64>(), expected.iter().sum::<f64>());
        return Err(format!("only {dof} bin(s) to compare ({o} samples, {e:.1} expected): refine the binning"));
    }
    Ok(ChiSquared::new((dof - 1) as f64).unwrap().sf(chi2))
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

#[test]
fn reflection_is_reciprocal() {
    for (xml, _) in catalogue() {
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

#[test]
fn blends_with_delta_lobes_are_refused_with_a_reason() {
    for delta in [
        r#"<bsdf type="dielectric"/>"#,
        r#"<bsdf type="conductor"/>"#,
        r#"<bsdf type="twosided"><bsdf type="plastic"/></bsdf>"#,
    ] {
        let scene = format!(
            r#"<scene version="3.0.0"><shape type="sphere"><bsdf type="blendbsdf"><bsdf type="diffuse"/>{delta}</bsdf></shape></scene>"#
        );
        let err = load_str(&scene, Path::new("b.xml"), &LoadOptions::default()).unwrap_err().to_string();
        assert!(err.contains("b.xml:1:") && err.contains("delta lobe"), "{err}");
    }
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
