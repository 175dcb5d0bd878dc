//! Participating media: what fills the space inside (or outside) a shape, or around
//! the camera.
//!
//! # Contract
//! - `coefficients(p)` gives the extinction sigma_t and scattering sigma_s (per channel,
//!   per unit length, `scale` applied) at world point `p`; sigma_s <= sigma_t.
//! - `majorant()` bounds sigma_t everywhere in every channel (one number: kestrel
//!   tracks all channels with one free-flight distance, see `integrator::volpath`).
//! - `range(o, d, tmax)` is the part of the ray where the medium may be non-zero (a
//!   heterogeneous medium lives in its grid's box).
//! - `homogeneous` media have a constant sigma_t, so transmittance is exp(-sigma_t d).

pub mod heterogeneous;
pub mod homogeneous;

use crate::math::{Spectrum, Vec3};
use crate::phase::PhaseFunction;
use crate::volume::Volume;

#[derive(Debug, Clone)]
pub struct Medium {
    pub sigma_t: Volume,
    pub albedo: Volume,
    pub scale: f32,
    pub phase: PhaseFunction,
    /// Mitsuba's `sample_emitters`: light samples at scattering points (else the phase
    /// function's samples only, which then count emitters they reach with weight 1).
    pub sample_emitters: bool,
    pub homogeneous: bool,
    majorant: f32,
}

impl Medium {
    pub fn new(
        sigma_t: Volume,
        albedo: Volume,
        scale: f32,
        phase: PhaseFunction,
        sample_emitters: bool,
        homogeneous: bool,
    ) -> Self {
        let majorant = sigma_t.max().max_element() * scale;
        Medium { sigma_t, albedo, scale, phase, sample_emitters, homogeneous, majorant }
    }

    #[inline]
    pub fn majorant(&self) -> f32 {
        self.majorant
    }

    /// (sigma_t, sigma_s) at `p`.
    #[inline]
    pub fn coefficients(&self, p: Vec3) -> (Spectrum, Spectrum) {
        let st = self.sigma_t.eval(p) * self.scale;
        let albedo = self.albedo.eval(p).clamp(Spectrum::ZERO, Spectrum::ONE);
        (st, st * albedo)
    }

    /// The interval of the ray (origin `o`, unit direction `d`, up to `tmax`) where
    /// the medium may be non-zero, if any.
    pub fn range(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<(f32, f32)> {
        let Some((lo, hi)) = (if self.homogeneous { None } else { self.sigma_t.bounds() }) else {
            return Some((0.0, tmax));
        };
        let inv = d.recip();
        let t0 = (lo - o) * inv;
        let t1 = (hi - o) * inv;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element().min(tmax);
        (near < far).then_some((near, far))
    }

    /// Transmittance along `o + t d`, t in [0, tmax]: exact for homogeneous media, by
    /// ratio tracking against the majorant otherwise (unbiased, in [0, 1]).
    pub fn transmittance(&self, o: Vec3, d: Vec3, tmax: f32, s: &mut crate::sampler::SampleStream) -> Spectrum {
        let Some((t0, t1)) = self.range(o, d, tmax) else { return Spectrum::ONE };
        if self.homogeneous {
            let st = self.sigma_t.eval(o) * self.scale;
            return (-st * (t1 - t0)).exp();
        }
        let m = self.majorant;
        if !(m > 0.0) {
            return Spectrum::ONE;
        }
        let mut tr = Spectrum::ONE;
        let mut t = t0;
        // Bounded: a path through an optically thick grid stops contributing long before.
        for _ in 0..100_000 {
            t -= (1.0 - s.next_1d()).ln() / m;
            if t >= t1 {
                break;
            }
            let st = self.sigma_t.eval(o + d * t) * self.scale;
            tr *= (Spectrum::ONE - st / m).max(Spectrum::ZERO);
            if tr.max_element() < 1e-4 {
                // Russian roulette on a faint estimate keeps it unbiased and short.
                let q = 0.5;
                if s.next_1d() >= q {
                    return Spectrum::ZERO;
                }
                tr /= q;
            }
        }
        tr
    }
}
