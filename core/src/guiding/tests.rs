use super::*;
use crate::math::{Vec2, Vec3, PI};
use crate::sampler::SampleStream;

/// A radiance distribution to learn: a bright cap around `axis` over a dim floor.
fn radiance(d: Vec3) -> f64 {
    let axis = Vec3::new(0.3, -0.5, 0.81).normalize();
    if d.dot(axis) > 0.95 {
        20.0
    } else if d.z < -0.5 {
        0.0
    } else {
        1.0
    }
}

/// Rounds of learning `radiance` at one point from directions drawn by the guide
/// itself (uniformly while it knows nothing), as the integrator records them.
fn learned(rounds: u32, per_round: u64) -> Guide {
    let mut guide = Guide::initial(Vec3::ZERO, Vec3::ONE);
    for round in 0..rounds {
        let rec = Recorder::new(&guide);
        let leaf = guide.leaf_of(Vec3::splat(0.5), Vec3::Z);
        for i in 0..per_round {
            let mut s = SampleStream::new(round as u64, 0, i);
            let (d, at) = guide.sample(leaf, s.next_2d());
            rec.record(&guide, leaf, at.slot, (radiance(d) / at.pdf as f64) as f32);
        }
        guide = guide.next(&rec.stats());
    }
    guide
}

#[test]
fn the_square_maps_to_the_sphere_and_back() {
    for i in 0..1000 {
        let mut s = SampleStream::new(1, 0, i);
        let p = s.next_2d() * 0.998 + Vec2::splat(0.001);
        let d = dtree::from_square(p);
        assert!((d.length() - 1.0).abs() < 1e-5);
        let q = dtree::to_square(d);
        assert!((p - q).abs().max_element() < 1e-4, "{p} -> {d} -> {q}");
    }
}

#[test]
fn the_learned_distribution_integrates_to_one_and_follows_the_radiance() {
    let guide = learned(6, 20_000);
    let leaf = guide.leaf_of(Vec3::splat(0.5), Vec3::Z);
    let t = guide.dtree(leaf);
    assert!(t.learned() && t.slots() > 16, "it refined: {} slots", t.slots());
    // Integral over the sphere by a fine grid of the square (4pi per unit area).
    let n = 512;
    let mut integral = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let p = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            integral += t.pdf(dtree::from_square(p)) as f64 * 4.0 * PI as f64 / (n * n) as f64;
        }
    }
    assert!((integral - 1.0).abs() < 2e-3, "integral {integral}");
    // Brighter where the radiance is: the cap's density over the dim part's is near
    // their radiance ratio of 20 (blurred by the leaves' size and the uniform share).
    let axis = Vec3::new(0.3, -0.5, 0.81).normalize();
    let cap = t.pdf(axis);
    let dim = t.pdf(Vec3::new(-0.6, 0.5, 0.2).normalize());
    let dark = t.pdf(Vec3::new(0.1, 0.2, -0.97).normalize());
    assert!(cap / dim > 8.0 && cap / dim < 30.0, "cap {cap} dim {dim}");
    // Below, only the uniform share (and what leaves straddling z = -0.5 spread).
    let floor = dtree::UNIFORM_SHARE * crate::math::INV_FOUR_PI;
    assert!(dark < 1.5 * floor && dark < 0.2 * dim, "dark {dark} dim {dim}");
}

/// Pearson's chi-square of the guide's samples against its own density, over a grid
/// of the square (bins with a small expectation pooled). The density is integrated
/// per bin on a finer grid.
#[test]
fn the_learned_distribution_samples_its_own_density() {
    let guide = learned(5, 20_000);
    let t = guide.dtree(guide.leaf_of(Vec3::splat(0.5), Vec3::Z));
    let (bx, by, sub) = (32usize, 64usize, 8usize);
    let samples = 400_000u64;
    let mut observed = vec![0f64; bx * by];
    let mut mismatched = 0;
    for i in 0..samples {
        let mut s = SampleStream::new(99, 1, i);
        let (d, at) = t.sample(s.next_2d());
        let pdf = at.pdf;
        // The density a sample reports is the density at its direction, but for points
        // within rounding of a leaf's edge (the direction's f32 trigonometry).
        if (pdf - t.pdf(d)).abs() > 1e-3 * pdf || at.slot != t.locate(d).slot {
            mismatched += 1;
        }
        let p = dtree::to_square(d);
        let (x, y) = (((p.x * bx as f32) as usize).min(bx - 1), ((p.y * by as f32) as usize).min(by - 1));
        observed[y * bx + x] += 1.0;
    }
    let mut expected = vec![0f64; bx * by];
    for (k, e) in expected.iter_mut().enumerate() {
        let (x, y) = (k % bx, k / bx);
        for i in 0..sub {
            for j in 0..sub {
                let p = Vec2::new(
                    (x as f32 + (i as f32 + 0.5) / sub as f32) / bx as f32,
                    (y as f32 + (j as f32 + 0.5) / sub as f32) / by as f32,
                );
                *e += t.pdf(dtree::from_square(p)) as f64;
            }
        }
        *e *= 4.0 * PI as f64 / (bx * by * sub * sub) as f64 * samples as f64;
    }
    let (mut chi2, mut dof, mut pool_o, mut pool_e) = (0.0, 0usize, 0.0, 0.0);
    for (o, e) in observed.iter().zip(&expected) {
        if *e < 5.0 {
            pool_o += o;
            pool_e += e;
            continue;
        }
        chi2 += (o - e) * (o - e) / e;
        dof += 1;
    }
    if pool_e >= 5.0 {
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    }
    assert!(mismatched < samples / 1000, "{mismatched} samples' densities differ from pdf()");
    let dof = (dof - 1) as f64;
    // Wilson-Hilferty: the 1e-4 upper quantile of chi-square(dof).
    let z = 3.719;
    let limit = dof * (1.0 - 2.0 / (9.0 * dof) + z * (2.0 / (9.0 * dof)).sqrt()).powi(3);
    assert!(chi2 < limit, "chi-square {chi2:.1} over {dof} degrees of freedom (limit {limit:.1})");
    // And a wrong density fails it: the same counts against the uniform one.
    let uniform = samples as f64 / (bx * by) as f64;
    let wrong: f64 = observed.iter().map(|o| (o - uniform) * (o - uniform) / uniform).sum();
    assert!(wrong > 10.0 * limit, "a uniform density must fail: {wrong}");
}

#[test]
fn records_sum_exactly_in_any_order_and_split() {
    let guide = learned(3, 5_000);
    let values: Vec<(Vec3, f32)> = (0..20_000)
        .map(|i| {
            let mut s = SampleStream::new(5, 2, i);
            let v = if i % 97 == 0 { 3.0e9 } else { s.next_1d() * 10.0 };
            (dtree::from_square(s.next_2d()), v)
        })
        .collect();
    let leaf = guide.leaf_of(Vec3::splat(0.5), Vec3::Z);
    let one = Recorder::new(&guide);
    let slot = |d: Vec3| guide.dtree(leaf).locate(d).slot;
    for &(d, v) in &values {
        one.record(&guide, leaf, slot(d), v);
    }
    // Two halves in reverse order, on four threads, merged.
    let (a, b) = (Recorder::new(&guide), Recorder::new(&guide));
    std::thread::scope(|sc| {
        for part in values.chunks(values.len() / 4) {
            let r = if part.as_ptr() < values[values.len() / 2..].as_ptr() { &a } else { &b };
            let g = &guide;
            let slot = &slot;
            sc.spawn(move || part.iter().rev().for_each(|&(d, v)| r.record(g, leaf, slot(d), v)));
        }
    });
    let mut merged = a.stats();
    merged.merge(&b.stats());
    assert_eq!(merged, one.stats());
    assert_eq!(guide.next(&merged).dtree(leaf).slots(), guide.next(&one.stats()).dtree(leaf).slots());
    // The low words wrapped (3e9 in 2^-32 units is above 2^63), so the carries counted.
    assert!(one.stats().sums.iter().any(|&s| s > u64::MAX as u128));
}

/// One round of records at two far points, each seeing light (`scale` x 10, against
/// `scale` x 0.1 elsewhere) from its own side: +x at (0.2, 0.2, 0.2), -x at 1.8.
fn two_points_learned(guide: &Guide, stream: u64, scale: f32) -> Guide {
    let rec = Recorder::new(guide);
    for i in 0..40_000u64 {
        let mut s = SampleStream::new(stream, 3, i);
        let d = dtree::from_square(s.next_2d());
        let (p, bright) = if i % 2 == 0 { (Vec3::splat(0.2), d.x > 0.5) } else { (Vec3::splat(1.8), d.x < -0.5) };
        let leaf = guide.leaf_of(p, Vec3::Z);
        rec.record(guide, leaf, guide.dtree(leaf).locate(d).slot, (if bright { 10.0 } else { 0.1 }) * scale);
    }
    guide.next(&rec.stats())
}

#[test]
fn a_busy_region_splits_in_space_and_each_half_keeps_what_was_learned() {
    let pdf = |g: &Guide, leaf: u32, d: Vec3| g.dtree(leaf).pdf(d);
    let next = two_points_learned(&Guide::initial(Vec3::ZERO, Vec3::splat(2.0)), 3, 1.0);
    assert!(next.leaves() >= 8, "{} leaves", next.leaves());
    let (a, b) = (next.leaf_of(Vec3::splat(0.2), Vec3::Z), next.leaf_of(Vec3::splat(1.8), Vec3::Z));
    assert_ne!(a, b);
    // Both learned from the one leaf they came from: the same tree.
    let (x, mx) = (Vec3::X, -Vec3::X);
    assert_eq!(pdf(&next, a, x), pdf(&next, b, x));
    assert!(pdf(&next, a, x) > 0.0);
    // The round after (its records drawn uniformly: over 1 / 4pi), each half learns its
    // own side.
    let third = two_points_learned(&next, 4, 4.0 * PI);
    let (a, b) = (third.leaf_of(Vec3::splat(0.2), Vec3::Z), third.leaf_of(Vec3::splat(1.8), Vec3::Z));
    assert!(pdf(&third, a, x) > 20.0 * pdf(&third, a, mx), "{} {}", pdf(&third, a, x), pdf(&third, a, mx));
    assert!(pdf(&third, b, mx) > 20.0 * pdf(&third, b, x), "{} {}", pdf(&third, b, mx), pdf(&third, b, x));
}

/// Statistics of a learned guide, as a round of records fills them.
fn some_stats(guide: &Guide) -> GuideStats {
    let rec = Recorder::new(guide);
    for i in 0..500u64 {
        let mut s = SampleStream::new(9, 0, i);
        let p = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d());
        let leaf = guide.leaf_of(p, Vec3::Z);
        let (d, at) = guide.sample(leaf, s.next_2d());
        rec.record(guide, leaf, at.slot, (radiance(d) / at.pdf as f64) as f32);
    }
    rec.stats()
}

#[test]
fn guide_statistics_survive_their_wire_form_exactly() {
    let guide = learned(4, 4000);
    let stats = some_stats(&guide);
    let bytes = wire::encode(&stats);
    assert_eq!(wire::decode(&bytes, &guide).unwrap(), stats);
    assert!(bytes.len() as u64 <= wire::max_bytes(&guide));
    // Sparse: far fewer bytes than the guide's slots would take densely.
    let empty = GuideStats::empty(&guide);
    assert_eq!(wire::decode(&wire::encode(&empty), &guide).unwrap(), empty);
    assert!(wire::encode(&empty).len() == 20);
    assert!(wire::check_plausible(&stats, &guide, 500).is_ok());
    let err = wire::check_plausible(&stats, &guide, 1).unwrap_err().to_string();
    assert!(err.contains("records from 1 samples"), "{err}");
}

#[test]
fn broken_guide_statistics_are_refused_never_a_panic() {
    let guide = learned(3, 3000);
    let bytes = wire::encode(&some_stats(&guide));
    for n in 0..bytes.len() {
        let err = wire::decode(&bytes[..n], &guide).unwrap_err().to_string();
        assert!(err.contains("truncated") || err.contains("magic"), "{n}: {err}");
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(wire::decode(&longer, &guide).unwrap_err().to_string().contains("after the end"));
    // Another round's guide: its sizes differ.
    let other = Guide::initial(Vec3::ZERO, Vec3::ONE);
    assert!(other.slots() != guide.slots());
    assert!(wire::decode(&bytes, &other).unwrap_err().to_string().contains("this round's has"));
    // Every byte flipped in turn: a clear error or statistics of the guide's shape.
    for i in 0..bytes.len() {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut b = bytes.clone();
            b[i] ^= flip;
            if let Ok(s) = wire::decode(&b, &guide) {
                assert!(s.fits(&guide));
            }
        }
    }
    // Indices out of order or out of range, and zeros (an encoding is unique).
    let mut s = GuideStats::empty(&guide);
    s.counts[1] = 2;
    s.sums[3] = 7;
    let good = wire::encode(&s);
    let mut swapped = good.clone();
    swapped[16..20].copy_from_slice(&(guide.leaves() as u32).to_le_bytes());
    assert!(wire::decode(&swapped, &guide).is_err());
    let mut zero = good.clone();
    zero[20..28].copy_from_slice(&0u64.to_le_bytes());
    assert!(wire::decode(&zero, &guide).unwrap_err().to_string().contains("zero"));
}
