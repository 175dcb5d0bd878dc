//! Participating media and `volpath`: closed forms (slab transmittance, the white
//! furnace), phase-function sampling against its density, and the extremes of optical
//! thickness. (The Mitsuba references are in `mitsuba_reference.rs`.)

mod common;
use common::chi2_pvalue;
use common::*;
use kestrel_core::compare::{compare, constant_image};
use kestrel_core::math::{Spectrum, Vec2, Vec3};
use kestrel_core::phase::{hg::Hg, PhaseFunction};

/// A camera (orthographic: every ray parallel to -z, so that each crosses a slab
/// |z| < 0.5 over exactly 1; or perspective) looking at a uniform environment
/// (radiance `env`) through `body`.
fn through(body: &str, env: &str, camera: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
        <integrator type="volpath"><integer name="max_depth" value="-1"/></integrator>
        <sensor {camera}
          <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
          <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film></sensor>
        <emitter type="constant"><rgb name="radiance" value="{env}"/></emitter>
        {body}
        </scene>"#
    )
}

/// A slab |z| < 0.5 (a null-bounded cube wide enough to fill the view) of a medium that
/// only absorbs: every pixel is exp(-sigma_t) times the environment, per channel, for
/// a grey, a chromatic and a grid medium, optically thin to opaque (sigma_t 1e-4 to
/// 1e4), and also with the camera inside the medium (the sensor's medium).
#[test]
fn slab_transmittance_is_exp_of_minus_sigma_t_d() {
    let dir = tempfile::tempdir().unwrap();
    // A constant 2 x 2 x 2 grid of ones for the heterogeneous case.
    let mut vol = b"VOL\x03".to_vec();
    for v in [1i32, 2, 2, 2, 1] {
        vol.extend_from_slice(&v.to_le_bytes());
    }
    for v in [0.0f32, 0.0, 0.0, 1.0, 1.0, 1.0].into_iter().chain([1.0; 8]) {
        vol.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(dir.path().join("ones.vol"), vol).unwrap();
    let slab = |medium: &str| {
        format!(
            r#"<shape type="cube"><transform name="to_world"><scale x="4" y="4" z="0.5"/></transform>
            <bsdf type="null"/><medium type="{medium}</medium></shape>"#
        )
    };
    let grid = format!(
        r#"heterogeneous" name="interior"><volume type="gridvolume" name="sigma_t"><string name="filename" value="{}"/>
        <transform name="to_world"><translate x="-0.5" y="-0.5" z="-0.5"/><scale x="8" y="8" z="1"/></transform></volume>
        <float name="scale" value="1.5"/><float name="albedo" value="0"/>"#,
        dir.path().join("ones.vol").display()
    );
    let cases: Vec<(String, Spectrum)> = vec![
        (
            slab(r#"homogeneous" name="interior"><float name="sigma_t" value="1"/><float name="albedo" value="0"/>"#),
            Spectrum::splat(1.0),
        ),
        (
            slab(
                r#"homogeneous" name="interior"><rgb name="sigma_t" value="0.25, 0.5, 1"/><float name="scale" value="4"/><float name="albedo" value="0"/>"#,
            ),
            Spectrum::new(1.0, 2.0, 4.0),
        ),
        (slab(&grid), Spectrum::splat(1.5)),
        (
            slab(
                r#"homogeneous" name="interior"><float name="sigma_t" value="1e-4"/><float name="albedo" value="0"/>"#,
            ),
            Spectrum::splat(1e-4),
        ),
        (
            slab(
                r#"homogeneous" name="interior"><float name="sigma_t" value="1"/><float name="scale" value="1e4"/><float name="albedo" value="0"/>"#,
            ),
            Spectrum::splat(1e4),
        ),
    ];
    let zero = constant_image(8, 8, Spectrum::ZERO);
    for (body, sigma) in &cases {
        let env = glam::DVec3::new(0.5, 1.0, 2.0);
        let want = (-sigma.as_dvec3()).exp() * env;
        let (m, v) = render_runs_str(&through(body, "0.5, 1, 2", r#"type="orthographic">"#), None, 256, 8);
        // The image's mean against the closed form, within 5 standard errors (and one
        // sample's resolution: a thin slab absorbs almost no sample).
        let n = m.data.len() as f64;
        let mean = m.data.iter().map(|p| p.as_dvec3()).sum::<glam::DVec3>() / n;
        let se = (v.data.iter().map(|p| p.as_dvec3()).sum::<glam::DVec3>() / (n * n)).map(f64::sqrt);
        let tol = se * 5.0 + env * (3.0 / (n * 8.0 * 256.0));
        assert!(
            (mean - want).abs().cmple(tol).all() && m.data.iter().all(|p| p.is_finite()),
            "sigma_t {sigma}: mean {mean} against exp(-sigma_t) x env = {want} (tolerance {tol})"
        );
    }
    // The camera inside an absorbing medium, at the centre of a sphere of radius 2 that
    // glows inwards: every ray crosses exactly 2 units of it.
    let fill = r#"<medium type="homogeneous" id="m"><float name="sigma_t" value="0.7"/><float name="albedo" value="0"/></medium>"#;
    let glow = r#"<shape type="sphere"><point name="center" x="0" y="0" z="5"/><float name="radius" value="2"/>
        <boolean name="flip_normals" value="true"/><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>"#;
    let xml =
        through(&format!("{fill}{glow}"), "0", r#"type="perspective"><float name="fov" value="40"/><ref id="m"/>"#);
    let (m, v) = render_runs_str(&xml, None, 64, 8);
    let reference = constant_image(8, 8, Spectrum::splat((-1.4f32).exp()));
    let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
    assert!(cmp.passed(), "camera inside the medium: {cmp}");
}

/// White furnace: a non-absorbing medium (albedo 1, grey or chromatic extinction)
/// inside an index-matched sphere in a uniform environment looks exactly like the
/// environment, for each phase function; and albedo 0.9 is seen not to.
#[test]
fn albedo_one_media_pass_the_white_furnace() {
    let env = Spectrum::new(0.8, 1.0, 1.3);
    let reference = constant_image(8, 8, env);
    let zero = constant_image(8, 8, Spectrum::ZERO);
    let sphere = |sigma: &str, albedo: &str, phase: &str| {
        format!(
            r#"<shape type="sphere"><bsdf type="null"/><medium type="homogeneous" name="interior">
            <rgb name="sigma_t" value="{sigma}"/><float name="scale" value="2"/><float name="albedo" value="{albedo}"/>{phase}</medium></shape>"#
        )
    };
    let camera = r#"type="perspective"><float name="fov" value="30"/>"#;
    for phase in ["", r#"<phase type="hg"><float name="g" value="0.7"/></phase>"#, r#"<phase type="rayleigh"/>"#] {
        for sigma in ["1", "0.25, 0.5, 1"] {
            let (m, v) = render_runs_str(&through(&sphere(sigma, "1", phase), "0.8, 1, 1.3", camera), None, 64, 8);
            let cmp = compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0);
            assert!(cmp.passed(), "furnace {sigma} {phase}: {cmp}");
        }
    }
    let (m, v) = render_runs_str(&through(&sphere("1", "0.9", ""), "0.8, 1, 1.3", camera), None, 64, 8);
    assert!(!compare((&m, &v, 8), (&reference, &zero, 1_000_000), 0.01, 1.0).passed());
}

/// Each phase function's sampling draws directions with the density `eval` gives:
/// chi-square over bins of cos theta (about the direction of travel) times azimuth
/// (about an axis independent of the sampling frame), expected counts by integrating
/// `eval` numerically; and each integrates to 1.
#[test]
fn phase_function_sampling_matches_its_density_chi_square() {
    let d = Vec3::new(0.3, -0.5, 0.8).normalize();
    let x = (Vec3::X - d * d.x).normalize();
    let y = d.cross(x);
    let (nc, np) = (24usize, 6usize);
    let phases = [
        PhaseFunction::Isotropic,
        PhaseFunction::HenyeyGreenstein(Hg { g: 0.7 }),
        PhaseFunction::HenyeyGreenstein(Hg { g: -0.4 }),
        PhaseFunction::HenyeyGreenstein(Hg { g: 0.95 }),
        PhaseFunction::Rayleigh,
    ];
    let alpha = 1.0 - 0.99f64.powf(1.0 / phases.len() as f64);
    for ph in phases {
        let n = 200_000u64;
        let mut counts = vec![0.0f64; nc * np];
        for i in 0..n {
            let mut s = kestrel_core::sampler::SampleStream::new(17, 0, i);
            let (wo, pdf) = ph.sample(d, s.next_2d());
            assert!((wo.length() - 1.0).abs() < 1e-4 && pdf > 0.0 && pdf.is_finite());
            let e = ph.eval(d, wo);
            assert!((pdf - e).abs() <= 2e-3 * pdf, "{ph:?}: sampled pdf {pdf} vs eval {e}");
            let c = wo.dot(d).clamp(-1.0, 1.0);
            let phi = wo.dot(y).atan2(wo.dot(x)).rem_euclid(std::f32::consts::TAU);
            let bc = (((c + 1.0) / 2.0 * nc as f32) as usize).min(nc - 1);
            let bp = ((phi / std::f32::consts::TAU * np as f32) as usize).min(np - 1);
            counts[bc * np + bp] += 1.0;
        }
        // Expected: 2 pi / np times the integral of p(cos) over the cos bin (Simpson).
        let along = |c: f32| ph.eval(d, (d * c + x * (1.0 - c * c).max(0.0).sqrt()).normalize()) as f64;
        let mut expected = vec![0.0f64; nc * np];
        let mut total = 0.0;
        for bc in 0..nc {
            let (a, b) = (-1.0 + 2.0 * bc as f64 / nc as f64, -1.0 + 2.0 * (bc + 1) as f64 / nc as f64);
            let k = 2048;
            let h = (b - a) / k as f64;
            let mut integral = 0.0;
            for j in 0..=k {
                let w = if j == 0 || j == k {
                    1.0
                } else if j % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                integral += w * along((a + j as f64 * h) as f32);
            }
            integral *= h / 3.0 * std::f64::consts::TAU;
            total += integral;
            for bp in 0..np {
                expected[bc * np + bp] = integral / np as f64 * n as f64;
            }
        }
        assert!((total - 1.0).abs() < 1e-3, "{ph:?} integrates to {total}");
        let p = chi2_pvalue(&counts, &expected).unwrap();
        assert!(p > alpha, "{ph:?}: chi-square p = {p:.2e}");
    }
    let _ = Vec2::ZERO;
}

/// Optically thin to opaque scattering media (sigma_t 1e-4 to 1e4, albedo 0 to 1, each
/// phase function) render finite images that never exceed the environment they sit in
/// (energy is only lost, at absorption or at max_depth), and a thin one is nearly
/// invisible.
#[test]
fn extreme_media_stay_finite_and_never_create_energy() {
    let camera = r#"type="perspective"><float name="fov" value="30"/>"#;
    for sigma in ["1e-4", "1", "1e4"] {
        for albedo in ["0", "0.5", "1"] {
            for phase in ["", r#"<phase type="hg"><float name="g" value="-0.9"/></phase>"#] {
                let body = format!(
                    r#"<shape type="sphere"><bsdf type="null"/><medium type="homogeneous" name="interior">
                    <float name="sigma_t" value="{sigma}"/><float name="albedo" value="{albedo}"/>{phase}</medium></shape>"#
                );
                let (m, v) = render_runs_str(&through(&body, "1", camera), None, 16, 8);
                // (Albedo 1 is the white furnace, held to exactly 1 above.)
                let lossy = albedo != "1";
                for (p, var) in m.data.iter().zip(&v.data) {
                    assert!(p.is_finite() && p.min_element() >= 0.0, "sigma_t {sigma} albedo {albedo}: {p}");
                    let bound = 1.0 + 6.0 * (var.max_element() as f64).sqrt() + 1e-6;
                    assert!(!lossy || p.max_element() as f64 <= bound, "sigma_t {sigma} albedo {albedo}: {p}");
                }
                if sigma == "1e-4" {
                    let mean = m.data.iter().map(|p| p.x as f64).sum::<f64>() / m.data.len() as f64;
                    assert!(mean > 0.999, "a thin medium is nearly invisible: {mean}");
                }
            }
        }
    }
}
