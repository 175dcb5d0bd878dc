//! `kestrel-loadgen [--workers 1,10,100,...] [--seconds S] [--res N] [--tile N]`: how
//! many work units per second one coordinator can take in, by simulation.
//!
//! For each worker count it starts a real coordinator (SQLite state, partials made
//! durable on disk, the gRPC service on loopback) and that many simulated workers, each
//! with its own connection, that lease units and at once return real partials: blocks
//! rendered beforehand by the real renderer (the Cornell box at 1 spp, one block per
//! tile), so the coordinator decodes, validates, stores and merges exactly what a
//! worker would send. It prints units/s committed, payload MB/s and the latency from
//! lease to commit; where units/s stops growing with more workers, the coordinator is
//! saturated.

use anyhow::{Context, Result};
use clap::Parser;
use kestrel_coordinator::service::{serve, FarmService, Limits};
use kestrel_coordinator::state::FarmConfig;
use kestrel_core::film::wire::encode as encode_block;
use kestrel_core::film::Rect;
use kestrel_proto::v1::*;
use kestrel_proto::{sha256_hex, CHUNK_BYTES, PROTOCOL_VERSION};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(name = "kestrel-loadgen", about = "Simulated workers against one coordinator")]
struct Args {
    /// Simulated worker counts to measure, comma-separated.
    #[arg(long, default_value = "1,4,16,64,256", value_delimiter = ',')]
    workers: Vec<usize>,
    /// Seconds measured per worker count (after one second of warm-up).
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// Image resolution (square).
    #[arg(long, default_value_t = 1024)]
    res: u32,
    /// Tile edge of the units.
    #[arg(long, default_value_t = 64)]
    tile: u32,
}

/// Per tile: the block its partial covers and the encoded partial.
type Partials = HashMap<Rect, (Rect, Vec<u8>)>;

/// Real partials: every tile of the Cornell box rendered at 1 spp, encoded once.
fn real_partials(res: u32, tile: u32) -> Result<(Partials, u32)> {
    let ws = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    let opts =
        kestrel_core::LoadOptions { params: vec![("res".into(), res.to_string())], spp: Some(1), ..Default::default() };
    let scene = kestrel_core::load_file(&ws.join("data/scenes/cornell/cornell.xml"), &opts)?;
    let integ = kestrel_core::integrator::create(&scene);
    let image = Rect { x0: 0, y0: 0, w: res, h: res };
    let tiles = kestrel_core::render::tiles(image, tile);
    use rayon::prelude::*;
    let out = tiles
        .par_iter()
        .map(|t| {
            let (b, _) = kestrel_core::render::render_tile(&scene, integ.as_ref(), *t, 0..1, 1);
            (*t, (b.rect, encode_block(&b)))
        })
        .collect();
    Ok((out, scene.film.filter.margin()))
}

struct Counters {
    committed: AtomicU64,
    bytes: AtomicU64,
    latency_us: AtomicU64,
    measuring: AtomicBool,
    stop: AtomicBool,
}

async fn simulated_worker(
    url: String,
    token: kestrel_proto::auth::Token,
    partials: Arc<Partials>,
    c: Arc<Counters>,
) -> Result<()> {
    let mut client = kestrel_proto::connect(&url, &token, None).await?;
    let id = client
        .register(RegisterRequest { protocol_version: PROTOCOL_VERSION, name: "sim".into(), threads: 1 })
        .await?
        .into_inner()
        .worker_id;
    while !c.stop.load(Ordering::Relaxed) {
        let t = Instant::now();
        let Some(lease) = client.lease(LeaseRequest { worker_id: id.clone() }).await?.into_inner().lease else {
            tokio::time::sleep(Duration::from_millis(5)).await;
            continue;
        };
        let unit = lease.unit.context("lease without a unit")?;
        let tile: Rect = unit.tile.context("unit without a tile")?.into();
        let (rect, payload) = &partials[&tile];
        let header = PartialHeader {
            worker_id: id.clone(),
            lease_id: lease.lease_id,
            job_id: unit.job_id.clone(),
            unit_index: unit.unit_index,
            block: Some((*rect).into()),
            samples: tile.area() * (unit.sample_end - unit.sample_start),
            payload_bytes: payload.len() as u64,
            ..Default::default()
        };
        let mut msgs = vec![CompleteRequest { part: Some(complete_request::Part::Header(header)) }];
        for chunk in payload.chunks(CHUNK_BYTES) {
            msgs.push(CompleteRequest { part: Some(complete_request::Part::Data(chunk.to_vec())) });
        }
        let r = client.complete(futures::stream::iter(msgs)).await?.into_inner();
        anyhow::ensure!(r.accepted, "partial refused: {}", r.reason);
        if c.measuring.load(Ordering::Relaxed) {
            c.committed.fetch_add(1, Ordering::Relaxed);
            c.bytes.fetch_add(payload.len() as u64, Ordering::Relaxed);
            c.latency_us.fetch_add(t.elapsed().as_micros() as u64, Ordering::Relaxed);
        }
    }
    Ok(())
}

async fn measure(args: &Args, workers: usize, partials: Arc<Partials>, margin: u32) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let token = kestrel_proto::auth::Token::random();
    let service =
        FarmService::open(FarmConfig::default(), dir.path(), Limits::default()).await.map_err(anyhow::Error::msg)?;
    let (addr, server) = serve("127.0.0.1:0".parse().unwrap(), service, token.clone(), None).await?;
    let url = format!("http://{addr}");
    // One job with far more units than the run can take: 1 spp per unit.
    let scene = b"<scene version=\"3.0.0\"/>".to_vec();
    let file = BundleFile { path: "s.xml".into(), sha256: sha256_hex(&scene), size: scene.len() as u64 };
    let spec = JobSpec {
        scene_path: "s.xml".into(),
        width: args.res,
        height: args.res,
        filter_margin: margin,
        resolved_spp: 64,
        resolved_seed: 1,
        tile_size: args.tile,
        spp_per_unit: 1,
        ..Default::default()
    };
    let mut client = kestrel_proto::connect(&url, &token, None).await?;
    let header = SubmitHeader { job: Some(spec), files: vec![file.clone()] };
    let msgs = vec![
        SubmitRequest { part: Some(submit_request::Part::Header(header)) },
        SubmitRequest {
            part: Some(submit_request::Part::Chunk(FileChunk { sha256: file.sha256.clone(), data: scene })),
        },
    ];
    client.submit(futures::stream::iter(msgs)).await?;
    let c = Arc::new(Counters {
        committed: AtomicU64::new(0),
        bytes: AtomicU64::new(0),
        latency_us: AtomicU64::new(0),
        measuring: AtomicBool::new(false),
        stop: AtomicBool::new(false),
    });
    let tasks: Vec<_> = (0..workers)
        .map(|_| tokio::spawn(simulated_worker(url.clone(), token.clone(), partials.clone(), c.clone())))
        .collect();
    tokio::time::sleep(Duration::from_secs(1)).await;
    c.measuring.store(true, Ordering::Relaxed);
    let t = Instant::now();
    tokio::time::sleep(Duration::from_secs_f64(args.seconds)).await;
    c.measuring.store(false, Ordering::Relaxed);
    let secs = t.elapsed().as_secs_f64();
    c.stop.store(true, Ordering::Relaxed);
    for task in tasks {
        task.await??;
    }
    server.abort();
    let n = c.committed.load(Ordering::Relaxed);
    println!(
        "| {workers} | {:.0} | {:.1} | {:.1} |",
        n as f64 / secs,
        c.bytes.load(Ordering::Relaxed) as f64 / secs / 1e6,
        c.latency_us.load(Ordering::Relaxed) as f64 / n.max(1) as f64 / 1000.0
    );
    Ok(())
}

#[tokio::main]
async fn main() -> Result<()> {
    kestrel_cli::init_logging("warn");
    let args = Args::parse();
    let (partials, margin) = tokio::task::spawn_blocking({
        let (res, tile) = (args.res, args.tile);
        move || real_partials(res, tile)
    })
    .await??;
    let payload = partials.values().next().map_or(0, |p| p.1.len());
    println!(
        "{}x{} image, {}-pixel tiles (partials of {} KiB), {} s per row\n",
        args.res,
        args.res,
        args.tile,
        payload / 1024,
        args.seconds
    );
    println!("| simulated workers | units/s committed | payload MB/s | lease-to-commit ms |");
    println!("| --- | --- | --- | --- |");
    let partials = Arc::new(partials);
    for &w in &args.workers {
        measure(&args, w, partials.clone(), margin).await?;
    }
    Ok(())
}
