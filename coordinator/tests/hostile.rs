//! A hostile or careless client, speaking raw `kestrel.v1` messages to a real
//! coordinator over gRPC (not `kestrel-coord`, which validates first): every message is
//! refused with a reason, fast, with nothing allocated from its numbers, and the
//! coordinator keeps serving.

use kestrel_coordinator::service::{serve, FarmService, Limits};
use kestrel_coordinator::state::FarmConfig;
use kestrel_proto::auth::Token;
use kestrel_proto::v1::*;
use kestrel_proto::{sha256_hex, FarmClient};

const TOKEN: &str = "hostile-test-token-0123456789";

async fn coordinator(dir: &std::path::Path) -> FarmClient {
    let service =
        FarmService::open(FarmConfig::default(), dir, Limits { max_bundle_bytes: 1 << 20, ..Default::default() })
            .await
            .unwrap();
    let token = Token::new(TOKEN).unwrap();
    let (addr, _task) = serve("127.0.0.1:0".parse().unwrap(), service, token.clone(), None).await.unwrap();
    kestrel_proto::connect(&format!("http://{addr}"), &token, None).await.unwrap()
}

const SCENE: &[u8] = b"<scene version=\"3.0.0\"/>";

/// A well-formed 64 x 64 job at 4 spp; each case breaks one thing.
fn job() -> JobSpec {
    JobSpec {
        scene_path: "s.xml".into(),
        width: 64,
        height: 64,
        filter_margin: 1,
        resolved_spp: 4,
        resolved_sampler: "independent".into(),
        variance_factor: 1.0,
        ..Default::default()
    }
}

fn files() -> Vec<BundleFile> {
    vec![BundleFile { path: "s.xml".into(), sha256: sha256_hex(SCENE), size: SCENE.len() as u64 }]
}

async fn submit(c: &mut FarmClient, job: JobSpec, files: Vec<BundleFile>) -> Result<SubmitResponse, tonic::Status> {
    let chunk = FileChunk { sha256: sha256_hex(SCENE), data: SCENE.to_vec() };
    let msgs = vec![
        SubmitRequest { part: Some(submit_request::Part::Header(SubmitHeader { job: Some(job), files })) },
        SubmitRequest { part: Some(submit_request::Part::Chunk(chunk)) },
    ];
    c.submit(futures::stream::iter(msgs)).await.map(|r| r.into_inner())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_submissions_are_refused_and_the_coordinator_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = coordinator(dir.path()).await;
    let adaptive = |target: f64, max_spp: u64| JobSpec { target_error: Some(target), max_spp, ..job() };
    let cases: Vec<(&str, JobSpec, &str)> = vec![
        (
            "6.5e9 one-pixel units",
            JobSpec { width: 256, height: 256, resolved_spp: 100_000, tile_size: 1, spp_per_unit: 1, ..job() },
            "work units",
        ),
        (
            "56 million adaptive units",
            JobSpec { width: 60_000, height: 60_000, spp_per_unit: 1, ..adaptive(0.01, 16) },
            "work units",
        ),
        ("a NaN target", adaptive(f64::NAN, 64), "target error"),
        ("an infinite budget", JobSpec { time_budget_seconds: Some(f64::INFINITY), ..job() }, "time budget"),
        ("a NaN variance factor", JobSpec { variance_factor: f64::NAN, ..adaptive(0.1, 64) }, "variance factor"),
        ("sums that would overflow", JobSpec { resolved_spp: u32::MAX, ..job() }, "exact sums can hold"),
        ("no size", JobSpec { width: 0, ..job() }, "no image size"),
        ("a huge margin", JobSpec { filter_margin: u32::MAX, ..job() }, "out of range"),
        ("an unknown sampler", JobSpec { resolved_sampler: "../x".into(), ..job() }, "no sampler"),
        ("a scene outside the bundle", JobSpec { scene_path: "other.xml".into(), ..job() }, "does not contain"),
    ];
    for (what, spec, why) in cases {
        let t = std::time::Instant::now();
        let err = submit(&mut c, spec, files()).await.unwrap_err();
        assert!(err.message().contains(why), "{what}: {}", err.message());
        assert!(t.elapsed().as_secs_f64() < 2.0, "{what}: refused only after {:?}", t.elapsed());
    }
    // Bundles: sizes that would wrap, a path out of the folder, a hash that is a path.
    let mut two = files();
    two.push(BundleFile { path: "big.bin".into(), sha256: "a".repeat(64), size: u64::MAX });
    let err = submit(&mut c, job(), two).await.unwrap_err();
    assert_eq!(err.code(), tonic::Code::ResourceExhausted, "{}", err.message());
    let escape = vec![BundleFile { path: "../../etc/passwd".into(), ..files()[0].clone() }];
    assert!(submit(&mut c, job(), escape).await.unwrap_err().message().contains("escapes"));
    let pathy = vec![BundleFile { sha256: "../../blobs/x".into(), ..files()[0].clone() }];
    assert!(submit(&mut c, job(), pathy).await.unwrap_err().message().contains("not a sha256"));
    // Other calls with impossible values.
    let s = c.status(StatusRequest { wait_seconds: f64::NAN, ..Default::default() }).await.unwrap_err();
    assert_eq!(s.code(), tonic::Code::InvalidArgument);
    let s = c.status(StatusRequest { state: "../x".into(), limit: u32::MAX, ..Default::default() }).await.unwrap_err();
    assert!(s.message().contains("no job state"), "{}", s.message());
    let d = c.delete(DeleteRequest { job_id: "job-9-nope".into() }).await.unwrap_err();
    assert_eq!(d.code(), tonic::Code::NotFound);
    let l = c.lease(LeaseRequest { worker_id: "worker-9-9".into() }).await.unwrap_err();
    assert_eq!(l.code(), tonic::Code::NotFound);
    let header =
        PartialHeader { lease_id: 7, payload_bytes: u64::MAX, block: Some(Rect::default()), ..Default::default() };
    let msgs = vec![CompleteRequest { part: Some(complete_request::Part::Header(header)) }];
    let r = c.complete(futures::stream::iter(msgs)).await.unwrap().into_inner();
    assert!(!r.accepted && r.reason.contains("not current"), "{}", r.reason);
    // After all that, a good job is still accepted.
    let ok = submit(&mut c, job(), files()).await.unwrap();
    assert!(ok.job_id.starts_with("job-1-") && ok.units == 1, "{ok:?}");
}
