//! `/metrics`: a [`Snapshot`] in Prometheus's text exposition format (0.0.4).

use crate::metrics::{Snapshot, JOB_STATES, WORKER_STATES};
use std::fmt::Write;

/// One metric's HELP and TYPE lines, then its samples.
fn family(out: &mut String, name: &str, kind: &str, help: &str, samples: &[(String, f64)]) {
    let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}");
    for (labels, v) in samples {
        let _ = writeln!(out, "{name}{labels} {v}");
    }
}

fn one(v: impl Into<f64>) -> Vec<(String, f64)> {
    vec![(String::new(), v.into())]
}

fn by_state<const N: usize>(states: [&str; N], counts: &[u64; N]) -> Vec<(String, f64)> {
    states.iter().zip(counts).map(|(s, &n)| (format!("{{state=\"{s}\"}}"), n as f64)).collect()
}

pub fn encode(m: &Snapshot) -> String {
    let (g, c) = (&m.gauges, &m.counters);
    let mut out = String::new();
    family(&mut out, "kestrel_jobs", "gauge", "Jobs by state.", &by_state(JOB_STATES, &g.jobs));
    family(
        &mut out,
        "kestrel_units_queued",
        "gauge",
        "Units of live jobs waiting for a worker.",
        &one(g.units_queued as f64),
    );
    family(&mut out, "kestrel_units_leased", "gauge", "Units out on lease.", &one(g.units_leased as f64));
    family(&mut out, "kestrel_workers", "gauge", "Workers by state.", &by_state(WORKER_STATES, &g.workers));
    family(
        &mut out,
        "kestrel_worker_threads",
        "gauge",
        "Render threads of the workers not lost.",
        &one(g.worker_threads as f64),
    );
    family(
        &mut out,
        "kestrel_samples_per_second",
        "gauge",
        "Samples committed per second over the last seconds.",
        &one(m.samples_per_second),
    );
    for (name, help, v) in [
        ("kestrel_units_committed_total", "Units committed.", c.units_committed),
        ("kestrel_samples_committed_total", "Samples of committed units.", c.samples_committed),
        ("kestrel_partial_bytes_received_total", "Bytes of partials received.", m.partial_bytes_received),
        ("kestrel_leases_granted_total", "Leases handed out.", c.leases_granted),
        ("kestrel_lease_expiries_total", "Leases whose deadline passed without a heartbeat.", c.leases_expired),
        (
            "kestrel_leases_dropped_total",
            "Leases given back because their worker's connection broke.",
            c.leases_dropped,
        ),
        ("kestrel_unit_retries_total", "Units queued again after a failed attempt.", c.units_retried),
        ("kestrel_partials_rejected_total", "Partials refused as invalid.", c.partials_rejected),
        ("kestrel_quarantines_total", "Workers quarantined after repeated failures.", c.quarantines),
    ] {
        family(&mut out, name, "counter", help, &one(v as f64));
    }
    let h = &m.commit_seconds;
    let mut buckets = Vec::new();
    let mut cumulative = 0;
    for (b, n) in h.bounds.iter().zip(&h.counts) {
        cumulative += n;
        buckets.push((format!("_bucket{{le=\"{b}\"}}"), cumulative as f64));
    }
    buckets.push(("_bucket{le=\"+Inf\"}".into(), h.count as f64));
    buckets.push(("_sum".into(), h.sum));
    buckets.push(("_count".into(), h.count as f64));
    family(
        &mut out,
        "kestrel_commit_seconds",
        "histogram",
        "Seconds from a partial's arrival to its unit counting.",
        &buckets,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::*;

    #[test]
    fn the_text_format_holds_every_family_once_with_cumulative_buckets() {
        let mut h = Histogram::new(COMMIT_SECONDS_BOUNDS);
        for v in [0.0005, 0.003, 0.003, 100.0] {
            h.observe(v);
        }
        let mut gauges = Gauges { units_queued: 7, ..Default::default() };
        gauges.jobs[1] = 2;
        let text = encode(&Snapshot {
            gauges,
            counters: Counters { quarantines: 3, ..Default::default() },
            samples_per_second: 1.5,
            partial_bytes_received: 99,
            commit_seconds: h,
        });
        let value = |series: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(series).and_then(|v| v.strip_prefix(' ')))
                .map(|v| v.parse::<f64>().unwrap())
        };
        assert_eq!(value("kestrel_jobs{state=\"running\"}"), Some(2.0));
        assert_eq!(value("kestrel_units_queued"), Some(7.0));
        assert_eq!(value("kestrel_quarantines_total"), Some(3.0));
        assert_eq!(value("kestrel_partial_bytes_received_total"), Some(99.0));
        assert_eq!(value("kestrel_commit_seconds_bucket{le=\"0.001\"}"), Some(1.0));
        assert_eq!(value("kestrel_commit_seconds_bucket{le=\"0.005\"}"), Some(3.0));
        assert_eq!(value("kestrel_commit_seconds_bucket{le=\"10\"}"), Some(3.0));
        assert_eq!(value("kestrel_commit_seconds_bucket{le=\"+Inf\"}"), Some(4.0));
        assert_eq!(value("kestrel_commit_seconds_count"), Some(4.0));
        // Every family declared once, and every sample belongs to a declared family.
        let types: Vec<&str> =
            text.lines().filter_map(|l| l.strip_prefix("# TYPE ")).map(|l| l.split(' ').next().unwrap()).collect();
        let mut unique = types.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), types.len());
        for l in text.lines().filter(|l| !l.starts_with('#')) {
            let name = l.split(['{', ' ']).next().unwrap();
            let base = name.trim_end_matches("_bucket").trim_end_matches("_sum").trim_end_matches("_count");
            assert!(types.contains(&name) || types.contains(&base), "{l}");
        }
    }
}
