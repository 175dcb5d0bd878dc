//! Caustics through glass spheres, found by light sampling (`guided`'s `caustics`).
//!
//! Light that reaches a diffuse point x from an area light through a smooth glass
//! sphere (refracted in, refracted out) is found by BSDF sampling alone in `path`: a
//! small image of the light seen through the sphere, whose place changes from point to
//! point, so it comes back as fireflies. Here it is also found from the light's side,
//! as manifold next-event estimation does (Hanika et al. 2015): pick a point y on an
//! area light, find every entry direction at x whose refractions end at y, and connect
//! through them; each such path is weighed against BSDF sampling finding it (power
//! heuristic), so the expected image is unchanged.
//!
//! A sphere makes the search one-dimensional and exact. Reflection and refraction keep
//! a ray in the plane through the sphere's centre c, so the chain lies in the plane of
//! x, c and y. In that plane, a ray leaving x at angle phi to the line towards c has
//! impact parameter b = D sin phi (D = |x - c|); it enters at incidence alpha (sin
//! alpha = b / R), refracts to beta (sin beta = sin alpha / eta), and leaves turned by
//! rho = 2 (alpha - beta) + k (pi - 2 beta) after k reflections inside (k = -1 is a
//! reflection off the outside), on a line at the same signed distance b from c (the
//! chain is symmetric about a line through c). So y lies on the exit line where
//!
//!   g = D sin phi + sin psi y_u - cos psi y_v = 0,   psi = phi - rho,
//!
//! with (y_u, y_v) y's coordinates about c along and across the axis. Parameterised by
//! t = sin alpha, g is algebraic (three square roots). Its roots are bracketed on a
//! fixed grid of t and refined by Newton's method (g' is closed form). The change of
//! measure from x's solid angle to y's area is closed form too: the exit line moves
//! |dg/d phi| d(phi) across itself, and turning the plane about the axis by d(theta)
//! moves y by y_v d(theta) while x's direction turns by |sin phi| d(theta), so
//!
//!   d(omega_x) / dA_y = |cos theta_y| |sin phi| / (|dg/d phi| y_v).
//!
//! The grid can miss two roots closer than its step (near a caustic's fold); that
//! costs no bias, because BSDF sampling's weight for a path is computed by the same
//! search from the path's own ends: a path the search does not find keeps weight 1
//! there. Spheres are the glass of many real scenes (and of the room with several
//! lights whose noise this answers, see the README); meshes of glass are left to BSDF
//! sampling.

use crate::bsdf::Bsdf;
use crate::emitter::Emitter;
use crate::scene::Scene;
use crate::shape::ShapeGeom;
use glam::DVec3;

/// A smooth dielectric sphere caustics pass through.
#[derive(Debug, Clone)]
pub struct GlassSphere {
    pub shape: u32,
    pub center: DVec3,
    pub radius: f64,
    /// Interior over exterior index of refraction.
    pub eta: f64,
}

/// The scene's glass spheres (shape index -> position in `spheres`).
#[derive(Debug, Clone, Default)]
pub struct GlassSpheres {
    pub spheres: Vec<GlassSphere>,
    index: Vec<u32>,
}

/// Grid points over the entry angles on which the roots of g are bracketed.
const GRID: usize = 8;
/// Most chains one pair of end points has (more are left to BSDF sampling).
pub const MAX_CHAINS: usize = 4;

/// How a chain meets its sphere: reflected off it (-1), or refracted in and out with
/// `k` = 0 or 1 reflections inside. Glass spheres reflect a few per cent and more at
/// grazing angles, so the light's image in them is a caustic of its own.
pub const KINDS: [i8; 3] = [-1, 0, 1];

/// The steps of a chain of `kind` at its sphere, in order: whether each meets the
/// surface from outside, and whether it crosses it (else it is reflected).
pub fn steps(kind: i8) -> &'static [(bool, bool)] {
    match kind {
        -1 => &[(true, false)],
        0 => &[(true, true), (false, true)],
        _ => &[(true, true), (false, false), (false, true)],
    }
}

/// The kinds `guided` samples. A reflection off the sphere exists for nearly every pair
/// of points, so connecting through it costs two more rays a vertex for a few per cent
/// of the light: measured on the room with several lights, it did not pay (see the
/// README); BSDF sampling alone finds those.
pub const SAMPLED: &[i8] = &[0];

/// One path from x through a sphere to y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// Unit direction leaving x, world space.
    pub d0: DVec3,
    /// d(omega at x) / d(area at y): the density of y per unit solid angle at x.
    pub jacobian: f64,
    /// Where it meets the sphere, in order (the first `hits` of them).
    pub at: [DVec3; 3],
    pub hits: usize,
    /// The cosine of its incidence at entry (and of the reflection off the outside).
    pub cos_in: f64,
}

/// The plane of x, c, y: axis u from x towards c, v across it towards y.
struct Plane {
    u: DVec3,
    v: DVec3,
    d: f64,
    yu: f64,
    yv: f64,
    r: f64,
    eta: f64,
    r_over_d: f64,
    inv_eta: f64,
    /// The chain's kind (see [`KINDS`]).
    k: f64,
}

/// The angles of the chain entering at sin alpha = t, as sines and cosines.
struct Angles {
    s_phi: f64,
    c_phi: f64,
    sa: f64,
    ca: f64,
    cb: f64,
    /// The chain's turn rho (psi = phi - rho): 2 (alpha - beta) + k (pi - 2 beta).
    s_rho: f64,
    c_rho: f64,
    /// pi - 2 beta, the turn about the centre along one chord.
    s_chord: f64,
    c_chord: f64,
}

impl Plane {
    fn new(x: DVec3, y: DVec3, s: &GlassSphere, kind: i8) -> Option<Plane> {
        let axis = s.center - x;
        let d = axis.length();
        let w = y - s.center;
        if !(d > s.radius * (1.0 + 1e-9)) || !(w.length() > s.radius) {
            return None; // an end inside the sphere
        }
        let u = axis / d;
        let yu = w.dot(u);
        let across = w - u * yu;
        let yv = across.length();
        // On the axis (a measure-zero set) the plane is undefined.
        if !(yv > 1e-9 * (d + w.length())) {
            return None;
        }
        let (r, eta) = (s.radius, s.eta);
        let k = kind as f64;
        Some(Plane { u, v: across / yv, d, yu, yv, r, eta, r_over_d: r / d, inv_eta: 1.0 / eta, k })
    }

    /// The largest |sin alpha| the chain can enter with (a reflection: any; through
    /// the sphere, for eta < 1, not totally reflected at entry).
    fn t_max(&self) -> f64 {
        if self.k < 0.0 {
            1.0
        } else {
            self.eta.min(1.0)
        }
    }

    /// Parameterised by sin alpha rather than phi, every sine and cosine the chain needs
    /// is algebraic (three square roots, no transcendental function).
    #[inline(always)]
    fn angles(&self, t: f64) -> Angles {
        let s_phi = self.r_over_d * t;
        let c_phi = (1.0 - s_phi * s_phi).max(0.0).sqrt();
        let sb = t * self.inv_eta;
        let (ca, cb) = ((1.0 - t * t).max(0.0).sqrt(), (1.0 - sb * sb).max(0.0).sqrt());
        let (s_chord, c_chord) = (2.0 * sb * cb, sb * sb - cb * cb);
        let (s_rho, c_rho) = if self.k < 0.0 {
            // 2 alpha - pi.
            (-2.0 * t * ca, 2.0 * t * t - 1.0)
        } else {
            let (s_delta, c_delta) = (t * cb - ca * sb, ca * cb + t * sb);
            let (s2, c2) = (2.0 * s_delta * c_delta, c_delta * c_delta - s_delta * s_delta);
            if self.k > 0.0 {
                (s2 * c_chord + c2 * s_chord, c2 * c_chord - s2 * s_chord)
            } else {
                (s2, c2)
            }
        };
        Angles { s_phi, c_phi, sa: t, ca, cb, s_rho, c_rho, s_chord, c_chord }
    }

    /// g and the exit direction psi (as sine, cosine) for the chain `a`.
    #[inline(always)]
    fn g_of(&self, a: &Angles) -> (f64, f64, f64) {
        let s_psi = a.s_phi * a.c_rho - a.c_phi * a.s_rho;
        let c_psi = a.c_phi * a.c_rho + a.s_phi * a.s_rho;
        (self.d * a.s_phi + s_psi * self.yu - c_psi * self.yv, s_psi, c_psi)
    }

    /// g alone (the grid's scan needs no more).
    #[inline]
    fn g(&self, t: f64) -> f64 {
        self.g_of(&self.angles(t)).0
    }

    /// The chain entering at incidence sin alpha = `t`: g, its derivatives and angles.
    fn eval(&self, t: f64) -> Eval {
        let a = self.angles(t);
        let (g, s_psi, c_psi) = self.g_of(&a);
        // d alpha / d phi and d beta / d phi; psi' = 1 - 2 alpha' + 2 (1 + k) beta'.
        let da = self.d * a.c_phi / (self.r * a.ca);
        // (A reflection has no beta, which past eta < 1's critical angle is undefined.)
        let db = if self.k < 0.0 { 0.0 } else { self.d * a.c_phi * self.inv_eta / (self.r * a.cb) };
        let dpsi = 1.0 - 2.0 * da + 2.0 * (1.0 + self.k) * db;
        let dg_dphi = self.d * a.c_phi + dpsi * (c_psi * self.yu + s_psi * self.yv);
        Eval { g, dg_dphi, dg_dt: dg_dphi * self.r / (self.d * a.c_phi), s_psi, c_psi, a }
    }

    /// Whether y can lie ahead of a chain of this kind at all: a cheap test before the
    /// search, for chains through glass (kind 0, eta > 1). Such a chain leaves at an angle
    /// to the axis of at most asin(R / D) + 2 delta_max (the turn alpha - beta grows with
    /// the incidence, to delta_max = pi / 2 - asin(1 / eta) at grazing), from a point on
    /// the sphere, so y, at distance rho from the centre, lies within a further asin(R /
    /// rho) of that. Summed as cosines: two square roots, no inverse sine.
    fn may_reach(&self) -> bool {
        if self.k != 0.0 || !(self.eta > 1.0) {
            return true;
        }
        let rho2 = self.yu * self.yu + self.yv * self.yv;
        let (s1, s2) = (self.r_over_d, self.r / rho2.sqrt());
        let (c1, c2) = ((1.0 - s1 * s1).max(0.0).sqrt(), (1.0 - s2 * s2).max(0.0).sqrt());
        let (cos_a, sin_a) = (c1 * c2 - s1 * s2, s1 * c2 + c1 * s2);
        // cos and sin of 2 delta_max = pi - 2 asin(1 / eta).
        let ie = self.inv_eta;
        let (cos_m, sin_m) = (2.0 * ie * ie - 1.0, 2.0 * ie * (1.0 - ie * ie).max(0.0).sqrt());
        if cos_a <= -cos_m {
            return true; // the bound reaches past pi: every direction
        }
        let cos_bound = cos_a * cos_m - sin_a * sin_m;
        // cos(theta_y) >= cos(bound), with cos(theta_y) = y_u / rho.
        self.yu >= cos_bound * rho2.sqrt() * (1.0 - 1e-12)
    }

    /// Where the chain `e` meets the sphere, in the plane's coordinates about the
    /// centre (the first `k + 2` points, at least one).
    fn points(&self, e: &Eval) -> ([(f64, f64); 3], usize) {
        let a = &e.a;
        // The entry point's angle about the centre is pi + phi - alpha (x at (-D, 0));
        // each chord inside turns it back by pi - 2 beta.
        let s_pa = a.s_phi * a.ca - a.c_phi * a.sa;
        let c_pa = a.c_phi * a.ca + a.s_phi * a.sa;
        let (mut s_t, mut c_t) = (-s_pa, -c_pa);
        let hits = (self.k as i32 + 2) as usize;
        let mut pts = [(self.r * c_t, self.r * s_t); 3];
        for p in pts.iter_mut().take(hits).skip(1) {
            (s_t, c_t) = (s_t * a.c_chord - c_t * a.s_chord, c_t * a.c_chord + s_t * a.s_chord);
            *p = (self.r * c_t, self.r * s_t);
        }
        (pts, hits)
    }

    /// Does y lie ahead of where the chain `e` leaves the sphere?
    fn ahead(&self, e: &Eval) -> bool {
        let (pts, hits) = self.points(e);
        let p = pts[hits - 1];
        (self.yu - p.0) * e.c_psi + (self.yv - p.1) * e.s_psi > 0.0
    }

    fn world(&self, c: DVec3, (pu, pv): (f64, f64)) -> DVec3 {
        c + self.u * pu + self.v * pv
    }
}

/// [`Plane::eval`]'s answer.
struct Eval {
    g: f64,
    dg_dphi: f64,
    dg_dt: f64,
    s_psi: f64,
    c_psi: f64,
    a: Angles,
}

impl GlassSpheres {
    /// The scene's spheres of smooth dielectric that are neither lights nor hold media,
    /// nor have their normals flipped.
    pub fn of(scene: &Scene) -> GlassSpheres {
        let mut out = GlassSpheres { spheres: Vec::new(), index: vec![u32::MAX; scene.geometry.shapes.len()] };
        if !scene.media.is_empty() {
            return out; // segments through media would need their transmittance
        }
        for (i, shape) in scene.geometry.shapes.iter().enumerate() {
            let (ShapeGeom::Sphere(s), Bsdf::Dielectric(d), None) =
                (&shape.geom, &scene.bsdfs[shape.bsdf as usize], shape.emitter)
            else {
                continue;
            };
            if s.flip || d.eta == 1.0 || !(s.radius > 0.0) {
                continue;
            }
            out.index[i] = out.spheres.len() as u32;
            out.spheres.push(GlassSphere {
                shape: i as u32,
                center: s.center.as_dvec3(),
                radius: s.radius as f64,
                eta: d.eta as f64,
            });
        }
        out
    }

    pub fn is_empty(&self) -> bool {
        self.spheres.is_empty()
    }

    /// The position in `spheres` of shape `shape`, if it is one.
    pub fn of_shape(&self, shape: u32) -> Option<u32> {
        self.index.get(shape as usize).copied().filter(|&k| k != u32::MAX)
    }
}

/// Every chain of `kind` (see [`KINDS`]) from x by `sphere` to y (normal `ny`), as far
/// as the grid finds them: their number and the chains.
pub fn chains(x: DVec3, y: DVec3, ny: DVec3, sphere: &GlassSphere, kind: i8) -> (usize, [Chain; MAX_CHAINS]) {
    let none = Chain { d0: DVec3::ZERO, jacobian: 0.0, at: [DVec3::ZERO; 3], hits: 0, cos_in: 0.0 };
    let mut out = [none; MAX_CHAINS];
    let mut n = 0;
    let Some(plane) = Plane::new(x, y, sphere, kind) else { return (0, out) };
    if !plane.may_reach() {
        return (0, out);
    }
    // Just inside the edge: there g' is unbounded (and the Fresnel transmission 0).
    let lim = plane.t_max() * (1.0 - 1e-7);
    let step = 2.0 * lim / GRID as f64;
    let mut a = -lim;
    let mut ga = plane.g(a);
    for i in 1..=GRID {
        let b = if i == GRID { lim } else { -lim + step * i as f64 };
        let gb = plane.g(b);
        // A root where y lies behind the exit at both ends of its bracket lies behind
        // too, but for a bracket that crosses the exit point; skipping those (for BSDF
        // sampling's weight too) only leaves them to BSDF sampling.
        let crosses = (ga <= 0.0) != (gb <= 0.0);
        if crosses && (plane.ahead(&plane.eval(a)) || plane.ahead(&plane.eval(b))) {
            let e = plane.eval(refine(&plane, a, b, ga, gb));
            if plane.ahead(&e) && n < MAX_CHAINS {
                let d2 = plane.u * e.c_psi + plane.v * e.s_psi;
                let (s_phi, c_phi) = (e.a.s_phi, e.a.c_phi);
                let jacobian = ny.dot(d2).abs() * s_phi.abs() / (e.dg_dphi.abs() * plane.yv);
                if jacobian.is_finite() && jacobian > 0.0 {
                    let d0 = plane.u * c_phi + plane.v * s_phi;
                    let (pts, hits) = plane.points(&e);
                    let at = pts.map(|p| plane.world(sphere.center, p));
                    out[n] = Chain { d0, jacobian, at, hits, cos_in: e.a.ca };
                    n += 1;
                }
            }
        }
        (a, ga) = (b, gb);
    }
    (n, out)
}

/// The root of g in [a, b] (in sin alpha; g(a) = ga, of the other sign at b): Newton's
/// method kept in the shrinking bracket, bisecting where a step would leave it.
fn refine(plane: &Plane, mut a: f64, mut b: f64, ga: f64, gb: f64) -> f64 {
    let neg_at_a = ga <= 0.0;
    // g's rounding: below it, a Newton step is noise.
    let g_tol = 1e-14 * (plane.d + plane.yu.abs() + plane.yv);
    // From the secant's root: g is smooth, so that is already close.
    let mut t = a - ga * (b - a) / (gb - ga);
    for _ in 0..40 {
        let e = plane.eval(t);
        if e.g.abs() <= g_tol {
            return t;
        }
        if (e.g <= 0.0) == neg_at_a {
            a = t;
        } else {
            b = t;
        }
        let next = t - e.g / e.dg_dt;
        let next = if next > a.min(b) && next < a.max(b) { next } else { 0.5 * (a + b) };
        // Far finer than f32 tracing resolves, and the Jacobian is smooth in t.
        if (next - t).abs() <= 1e-11 || (b - a).abs() <= 1e-11 {
            return next;
        }
        t = next;
    }
    t
}

/// The chain among `found` that a path leaving x along `d0` took, if any: the same
/// entry direction within 1e-4 radians (far more than f32 tracing blurs it, far less
/// than chains lie apart).
pub fn matching(found: &[Chain], d0: DVec3) -> Option<&Chain> {
    let d0 = d0.normalize();
    found.iter().find(|c| c.d0.dot(d0) > 0.0 && c.d0.cross(d0).length() < 1e-4)
}

/// The density per unit area with which caustic sampling picks a point on emitter
/// `e`'s shape (0 for lights it does not sample: textured ones and those without
/// area): the light's selection probability over its area, over the spheres.
pub fn light_area_pdf(scene: &Scene, spheres: &GlassSpheres, e: u32) -> f64 {
    let Emitter::Area(a) = &scene.emitters[e as usize] else { return 0.0 };
    let area = scene.geometry.shapes[a.shape as usize].area as f64;
    if a.texture.is_some() || !(area > 0.0) {
        return 0.0;
    }
    scene.area_lights.prob[e as usize] as f64 / area / spheres.spheres.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refract(d: DVec3, n: DVec3, eta: f64) -> Option<DVec3> {
        // n faces the incoming side; eta = n_transmitted / n_incident.
        let cos_i = -d.dot(n);
        let k = 1.0 - (1.0 - cos_i * cos_i) / (eta * eta);
        (k >= 0.0).then(|| d / eta + n * (cos_i / eta - k.sqrt()))
    }

    /// Trace a ray from x along d by the sphere as a chain of `kind` goes, by the laws
    /// of reflection and refraction: the exit point and direction.
    fn trace(x: DVec3, d: DVec3, s: &GlassSphere, kind: i8) -> Option<(DVec3, DVec3)> {
        let oc = x - s.center;
        let b = oc.dot(d);
        let disc = b * b - (oc.length_squared() - s.radius * s.radius);
        if disc <= 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        if t <= 0.0 {
            return None;
        }
        let mut p = x + d * t;
        let n1 = (p - s.center) / s.radius;
        if kind < 0 {
            return Some((p, d - n1 * (2.0 * d.dot(n1))));
        }
        let mut d = refract(d, n1, s.eta)?;
        for bounce in 0..=kind {
            p += d * (-2.0 * (p - s.center).dot(d));
            let n = (p - s.center) / s.radius;
            if bounce < kind {
                d -= n * (2.0 * d.dot(n));
            } else {
                d = refract(d, -n, 1.0 / s.eta)?;
            }
        }
        Some((p, d))
    }

    fn sphere(eta: f64) -> GlassSphere {
        GlassSphere { shape: 0, center: DVec3::new(0.3, -0.2, 0.5), radius: 0.7, eta }
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    fn random_point(state: &mut u64, s: &GlassSphere) -> DVec3 {
        loop {
            let p = DVec3::new(lcg(state), lcg(state), lcg(state)) * 8.0 - 4.0 + s.center;
            if (p - s.center).length() > s.radius * 1.05 {
                return p;
            }
        }
    }

    /// Every chain found, traced by Snell's law in 3D, leaves the sphere on a line
    /// through y, ahead of it; and a fine scan of g finds no root the grid missed
    /// except in close pairs (a fold), which are left to BSDF sampling.
    #[test]
    fn chains_refract_onto_the_end_point() {
        let mut st = 7u64;
        let (mut found, mut pairs, mut missed_single) = (0, 0, 0);
        let mut hist = [0usize; MAX_CHAINS + 1];
        let mut rejected = 0;
        for (eta, kind) in [1.5, 1.33, 2.4, 0.75].into_iter().flat_map(|e| KINDS.map(|k| (e, k))) {
            let s = sphere(eta);
            for _ in 0..1000 {
                let (x, y) = (random_point(&mut st, &s), random_point(&mut st, &s));
                let (n, cs) = chains(x, y, DVec3::Z, &s, kind);
                for c in &cs[..n] {
                    let (p2, d2) = trace(x, c.d0, &s, kind).expect("a found chain enters and leaves");
                    let to = y - p2;
                    let off = (to - d2 * to.dot(d2)).length();
                    assert!(to.dot(d2) > 0.0, "y behind the exit");
                    assert!(off < 1e-8 * (1.0 + to.length()), "exit line misses y by {off}");
                    let exit = c.at[c.hits - 1];
                    assert!((exit - p2).length() < 1e-9, "exit point {exit} against {p2} traced");
                }
                found += n;
                hist[n] += 1;
                // A fine scan of g: every sign change, and those ahead of the exit.
                let plane = Plane::new(x, y, &s, kind).unwrap();
                let lim = plane.t_max() * (1.0 - 1e-7);
                let m = 6000;
                let (mut ahead, mut all) = (vec![], vec![]);
                let mut prev = plane.g(-lim);
                for i in 1..=m {
                    let t = -lim + 2.0 * lim * i as f64 / m as f64;
                    let e = plane.eval(t);
                    if (e.g <= 0.0) != (prev <= 0.0) {
                        all.push(t);
                        if plane.ahead(&e) {
                            ahead.push((t, e.a.s_phi.atan2(e.a.c_phi)));
                        }
                    }
                    prev = e.g;
                }
                assert!(ahead.is_empty() || plane.may_reach(), "a reachable end point ruled out");
                rejected += (!plane.may_reach()) as usize;
                let cell = 2.0 * lim / GRID as f64;
                for &(t, phi) in &ahead {
                    // A fine step in t is at most this much in phi.
                    let tol = 4.0 * lim / m as f64 * plane.r / (plane.d * (1.0 - plane.r_over_d.powi(2)).sqrt());
                    let phi_of = |c: &Chain| c.d0.dot(plane.v).atan2(c.d0.dot(plane.u));
                    if !cs[..n].iter().any(|c| (phi_of(c) - phi).abs() < tol) {
                        // Missed: fine if another sign change of g is within a grid cell.
                        if all.iter().any(|&q| q != t && (q - t).abs() < cell) {
                            pairs += 1;
                        } else {
                            missed_single += 1;
                        }
                    }
                }
            }
        }
        assert!(found > 2000, "too few chains found ({found}) for the test to mean anything");
        println!("chains found {found} (per pair {hist:?}); missed beside another root {pairs}, alone {missed_single}; pairs ruled out at once {rejected}");
        // Alone, a root is missed only where the exit point lies between y and the
        // bracket's ends (see `chains`): rarely.
        assert!(missed_single * 1000 < found, "the grid missed {missed_single} lone roots against {found} found");
        assert!(pairs * 50 < found, "missed {pairs} roots in close pairs against {found} found");
    }

    /// The Jacobian against the ray bundle: directions around a chain's d0 spanning a
    /// small solid angle land (traced by Snell's law) on a patch of the plane through y
    /// whose area, over that solid angle, is 1 / jacobian (times the cosine at y).
    #[test]
    fn jacobian_is_the_area_a_solid_angle_lands_on() {
        let mut st = 11u64;
        let mut checked = 0;
        for (eta, kind) in [1.5, 1.33, 0.75].into_iter().flat_map(|e| KINDS.map(|k| (e, k))) {
            let s = sphere(eta);
            for _ in 0..500 {
                let (x, y) = (random_point(&mut st, &s), random_point(&mut st, &s));
                let ny = DVec3::new(lcg(&mut st) - 0.5, lcg(&mut st) - 0.5, lcg(&mut st) - 0.5).normalize();
                let (n, cs) = chains(x, y, ny, &s, kind);
                for c in &cs[..n] {
                    let h = 1e-6;
                    let a = c.d0.any_orthonormal_vector();
                    let b = c.d0.cross(a);
                    // Where a direction lands on the plane through y with normal ny.
                    let land = |d: DVec3| -> Option<DVec3> {
                        let (p2, d2) = trace(x, d.normalize(), &s, kind)?;
                        let t = (y - p2).dot(ny) / d2.dot(ny);
                        Some(p2 + d2 * t)
                    };
                    let (Some(pa0), Some(pa1), Some(pb0), Some(pb1)) =
                        (land(c.d0 - a * h), land(c.d0 + a * h), land(c.d0 - b * h), land(c.d0 + b * h))
                    else {
                        continue;
                    };
                    let area = (pa1 - pa0).cross(pb1 - pb0).length() / (4.0 * h * h);
                    let expect = 1.0 / c.jacobian;
                    let grazing = trace(x, c.d0, &s, kind).is_none_or(|(_, d2)| ny.dot(d2).abs() < 1e-3);
                    // Skip near-folds and grazing ends, where the finite difference itself
                    // is unreliable.
                    if !(expect < 1e4) || grazing {
                        continue;
                    }
                    let rel = (area - expect).abs() / expect;
                    assert!(rel < 1e-3, "area per solid angle {area} against 1/jacobian {expect}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "only {checked} chains checked");
    }
}
