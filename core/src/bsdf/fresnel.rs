//! Fresnel equations (Mitsuba 3's formulations) and the tables of named materials.

use crate::math::{safe_sqrt, Spectrum, Vec3};

/// Unpolarised Fresnel reflectance of a dielectric interface with relative IOR `eta`
/// (inside / outside), for `cos_i` measured on the side the light comes from (negative:
/// from inside). Returns (F, cos_theta_t, eta_it, eta_ti); cos_theta_t is signed
/// opposite to cos_i and 0 under total internal reflection (F = 1).
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, f32, f32, f32) {
    let outside = cos_i >= 0.0;
    let (eta_it, eta_ti) = if outside { (eta, 1.0 / eta) } else { (1.0 / eta, eta) };
    let cos_t2 = 1.0 - eta_ti * eta_ti * (1.0 - cos_i * cos_i);
    let ci = cos_i.abs();
    let ct = safe_sqrt(cos_t2);
    if eta == 1.0 {
        return (0.0, -cos_i, eta_it, eta_ti);
    }
    if ci == 0.0 {
        return (1.0, 0.0, eta_it, eta_ti);
    }
    if cos_t2 <= 0.0 {
        return (1.0, 0.0, eta_it, eta_ti);
    }
    let a_s = (eta_it * ct - ci) / (eta_it * ct + ci);
    let a_p = (eta_it * ci - ct) / (eta_it * ci + ct);
    let f = 0.5 * (a_s * a_s + a_p * a_p);
    (f, if outside { -ct } else { ct }, eta_it, eta_ti)
}

/// Fresnel reflectance of a conductor with complex IOR eta + i k, per channel.
pub fn fresnel_conductor(cos_i: f32, eta: Spectrum, k: Spectrum) -> Spectrum {
    let c2 = cos_i * cos_i;
    let s2 = 1.0 - c2;
    let s4 = s2 * s2;
    let f = |er: f32, ei: f32| -> f32 {
        let temp1 = er * er - ei * ei - s2;
        let a2pb2 = safe_sqrt(temp1 * temp1 + 4.0 * ei * ei * er * er);
        let a = safe_sqrt(0.5 * (a2pb2 + temp1));
        let term1 = a2pb2 + c2;
        let term2 = 2.0 * cos_i * a;
        let rs = (term1 - term2) / (term1 + term2);
        let term3 = a2pb2 * c2 + s4;
        let term4 = term2 * s2;
        let rp = rs * (term3 - term4) / (term3 + term4);
        let r = 0.5 * (rs + rp);
        if r.is_finite() {
            r.clamp(0.0, 1.0)
        } else {
            1.0
        }
    };
    Spectrum::new(f(eta.x, k.x), f(eta.y, k.y), f(eta.z, k.z))
}

/// Mitsuba's fits of the hemispherically averaged Fresnel reflectance: Egan and
/// Hilgeman (1973) for eta < 1, d'Eon and Irving (2011) for eta >= 1.
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    if eta < 1.0 {
        -1.4399 * (eta * eta) + 0.7099 * eta + 0.6681 + 0.0636 / eta
    } else {
        let ie = 1.0 / eta;
        let (ie2, ie3) = (ie * ie, ie * ie * ie);
        let (ie4, ie5) = (ie3 * ie, ie3 * ie * ie);
        0.919317 - 3.4793 * ie + 6.75335 * ie2 - 7.80989 * ie3 + 4.98554 * ie4 - 1.36881 * ie5
    }
}

/// Reflect about the local normal.
#[inline]
pub fn reflect_about(wi: Vec3, m: Vec3) -> Vec3 {
    m * (2.0 * wi.dot(m)) - wi
}

/// Refract `wi` through microfacet `m` given cos_theta_t and eta_ti from `fresnel_dielectric`.
#[inline]
pub fn refract_about(wi: Vec3, m: Vec3, cos_t: f32, eta_ti: f32) -> Vec3 {
    m * (wi.dot(m) * eta_ti + cos_t) - wi * eta_ti
}

/// Indices of refraction by name, as Mitsuba's `lookup_ior`.
pub const IOR_TABLE: &[(&str, f32)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

pub fn lookup_ior(name: &str) -> Option<f32> {
    let n = name.to_ascii_lowercase();
    IOR_TABLE.iter().find(|(k, _)| *k == n).map(|(_, v)| *v)
}

/// Complex IOR (eta, k) of Mitsuba's named conductors, converted to RGB as its
/// scalar_rgb variant does (values printed by Mitsuba 3.9.1).
#[allow(clippy::excessive_precision)]
pub const CONDUCTORS: &[(&str, [f32; 3], [f32; 3])] = &[
    ("a-C", [2.94405, 2.22714, 1.96816], [0.887465, 0.799299, 0.81529]),
    ("Ag", [0.155276, 0.116728, 0.138388], [4.82835, 3.12222, 2.1469]),
    ("Al", [1.6575, 0.880405, 0.521244], [9.22381, 6.2695, 4.837]),
    ("AlAs", [3.6053, 3.23294, 2.21632], [0.000679, 0.0, 0.007513]),
    ("AlSb", [0.0, 4.13938, 4.66925], [0.0, 0.094009, 1.30057]),
    ("Au", [0.143036, 0.375307, 1.44205], [3.983, 2.38556, 1.60336]),
    ("Be", [4.18501, 3.18503, 2.78406], [3.83547, 3.01012, 2.86899]),
    ("Cr", [4.36967, 2.9165, 1.65491], [5.20655, 4.23131, 3.7547]),
    ("CsI", [2.1449, 1.70232, 1.66243], [0.0, 0.0, 0.0]),
    ("Cu", [0.201005, 0.92375, 1.10221], [3.91326, 2.45304, 2.14209]),
    ("Cu2O", [3.55177, 2.94987, 2.75188], [0.114207, 0.193897, 0.606134]),
    ("CuO", [3.24754, 2.4478, 2.21022], [0.52109, 0.570031, 0.722179]),
    ("d-C", [2.70872, 2.31883, 2.2289], [0.0, 0.0, 0.0]),
    ("Hg", [2.39894, 1.44003, 0.90957], [6.32759, 4.37193, 3.42176]),
    ("HgTe", [4.77904, 3.2312, 2.6599], [1.63161, 1.58081, 1.72929]),
    ("Ir", [3.0863, 2.08219, 1.61791], [5.59215, 4.06709, 3.26731]),
    ("K", [0.064043, 0.04641, 0.038185], [2.1042, 1.34894, 0.913126]),
    ("Li", [0.265791, 0.195618, 0.220949], [3.54015, 2.31112, 1.66861]),
    ("MgO", [2.08958, 1.65072, 1.59488], [0.0, 0.0, 0.0]),
    ("Mo", [4.48397, 3.52513, 2.77631], [4.11144, 3.42083, 3.15061]),
    ("Na_palik", [0.060269, 0.056141, 0.061988], [3.17927, 2.11249, 1.57904]),
    ("Nb", [3.42007, 2.79009, 2.39563], [3.44139, 2.73767, 2.57975]),
    ("Ni_palik", [2.3673, 1.66337, 1.46708], [4.49881, 3.05015, 2.34544]),
    ("Rh", [2.58579, 1.86022, 1.55426], [6.78226, 4.70299, 3.97607]),
    ("Se", [4.05831, 2.84294, 2.82085], [0.75405, 0.638444, 0.521808]),
    ("SiC", [3.17234, 2.52597, 2.47937], [1e-06, 0.0, 1e-05]),
    ("SnTe", [4.52425, 1.98165, 1.28159], [0.0, 0.0, 0.0]),
    ("Ta", [2.06272, 2.39294, 2.62793], [2.40836, 1.74149, 1.94703]),
    ("Te", [7.39023, 4.4821, 2.63711], [3.25602, 3.52706, 3.29205]),
    ("ThF4", [1.83071, 1.44223, 1.38765], [0.0, 0.0, 0.0]),
    ("TiC", [3.70053, 2.83742, 2.58229], [3.26564, 2.35159, 2.17279]),
    ("TiN", [1.64845, 1.15052, 1.37982], [3.36833, 1.9435, 1.10207]),
    ("TiO2", [3.45661, 2.80174, 2.90517], [0.000105, 0.0, 0.000653]),
    ("VC", [3.65757, 2.75274, 2.53267], [3.0683, 2.19869, 1.96319]),
    ("V_palik", [4.27758, 3.51295, 2.76107], [3.4913, 2.88945, 3.11152]),
    ("VN", [2.8656, 2.11919, 1.94009], [3.03224, 2.05612, 1.61631]),
    ("W", [4.37082, 3.30025, 2.99841], [3.50064, 2.60487, 2.27323]),
];

pub fn lookup_conductor(name: &str) -> Option<(Spectrum, Spectrum)> {
    if name == "none" {
        return Some((Spectrum::ZERO, Spectrum::ONE));
    }
    CONDUCTORS.iter().find(|(k, _, _)| *k == name).map(|(_, e, k)| (Spectrum::from(*e), Spectrum::from(*k)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_limits() {
        // Normal incidence: ((eta - 1) / (eta + 1))^2, from either side.
        let (f, ct, _, _) = fresnel_dielectric(1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6 && (ct + 1.0).abs() < 1e-6);
        let (f2, ct2, _, _) = fresnel_dielectric(-1.0, 1.5);
        assert!((f2 - 0.04).abs() < 1e-6 && (ct2 - 1.0).abs() < 1e-6);
        // Total internal reflection beyond the critical angle (inside glass).
        let (f3, _, _, _) = fresnel_dielectric(-0.5, 1.5);
        assert_eq!(f3, 1.0);
        assert_eq!(fresnel_dielectric(0.3, 1.0).0, 0.0);
        // Grazing incidence reflects everything.
        assert!(fresnel_dielectric(1e-7, 1.5).0 > 0.999);
    }

    #[test]
    fn conductor_limits_and_table() {
        let (eta, k) = lookup_conductor("none").unwrap();
        assert!((fresnel_conductor(0.3, eta, k) - Spectrum::ONE).abs().max_element() < 1e-6);
        let (eta, k) = lookup_conductor("Au").unwrap();
        let f = fresnel_conductor(1.0, eta, k);
        // Gold: red reflects more than blue.
        assert!(f.x > f.z && f.max_element() <= 1.0);
        // At normal incidence the conductor formula is |n - 1|^2 / |n + 1|^2.
        let n = |e: f32, kk: f32| ((e - 1.0).powi(2) + kk * kk) / ((e + 1.0).powi(2) + kk * kk);
        assert!((f.x - n(eta.x, k.x)).abs() < 1e-5, "{f} vs {}", n(eta.x, k.x));
        assert!(lookup_conductor("Unobtainium").is_none());
    }

    #[test]
    fn diffuse_reflectance_fit_is_close_to_the_integral() {
        for eta in [1.2f32, 1.5, 1.9, 1.0 / 1.5] {
            // 2 * int_0^1 F(mu) mu dmu by the midpoint rule.
            let n = 20000;
            let num: f64 = (0..n)
                .map(|i| {
                    let mu = (i as f64 + 0.5) / n as f64;
                    fresnel_dielectric(mu as f32, eta).0 as f64 * mu * 2.0 / n as f64
                })
                .sum();
            let fit = fresnel_diffuse_reflectance(eta) as f64;
            assert!((fit - num).abs() < 0.01 * num.max(0.05), "eta {eta}: fit {fit} vs {num}");
        }
    }
}
