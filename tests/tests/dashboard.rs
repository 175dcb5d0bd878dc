//! The dashboard in a real headless browser (Debian's chromium through chromedriver,
//! driven over WebDriver), and `/metrics` scraped as Prometheus does, against a real
//! coordinator with real workers.
//!
//! `KESTREL_SCREENSHOTS=DIR` keeps the browser's screenshots there (the README's come
//! from `KESTREL_SCREENSHOTS=docs cargo test --release -p kestrel-tests --test dashboard`).

use fantoccini::{Client, ClientBuilder, Locator};
use kestrel_tests::*;
use std::time::{Duration, Instant};

/// Submit without waiting; returns the job id.
fn submit(url: &str, args: &[&str]) -> String {
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let out = run_ok(bin("kestrel-coord").arg("submit").arg(&scene).args(args).args(["--coordinator", url]));
    out.trim().to_string()
}

/// Every `name{labels} value` sample of a metrics page.
fn metric(text: &str, series: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(series).and_then(|v| v.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no {series} in\n{text}"))
        .parse()
        .unwrap()
}

#[test]
fn metrics_move_as_a_job_runs_and_need_the_token() {
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url, dashboard) = start_coordinator_with_dashboard(&dir.path().join("coord"), &[]);
    let base = dashboard.split("/?").next().unwrap().to_string();
    let bearer = format!("Authorization: Bearer {TOKEN}");
    let (code, _) = http_get(&base, "/metrics", &[]);
    assert_eq!(code, 401, "a scrape without the token is refused");
    let (code, _) = http_get(&base, "/metrics", &["Authorization: Bearer not-the-token-at-all"]);
    assert_eq!(code, 401, "so is one with a wrong token");
    let (code, before) = http_get(&base, "/metrics", &[&bearer]);
    assert_eq!(code, 200);
    assert_eq!(metric(&before, "kestrel_units_committed_total"), 0.0);
    assert_eq!(metric(&before, "kestrel_workers{state=\"idle\"}"), 0.0);

    // Queued with no worker: the queue depth an autoscaler reads.
    let job = submit(&url, &["-s", "16", "-D", "res=64", "--tile", "32", "--spp-per-unit", "4"]);
    let (_, queued) = http_get(&base, "/metrics", &[&bearer]);
    assert_eq!(metric(&queued, "kestrel_units_queued"), 16.0, "4 tiles x 4 sample ranges");
    assert_eq!(metric(&queued, "kestrel_jobs{state=\"queued\"}"), 1.0);

    let _worker = start_worker(&url, &dir.path().join("w"), "w");
    let status = |job: &str| run_ok(bin("kestrel-coord").args(["status", job, "--coordinator", &url]));
    let t0 = Instant::now();
    while !status(&job).contains("done") {
        assert!(t0.elapsed() < Duration::from_secs(60), "job not done: {}", status(&job));
        std::thread::sleep(Duration::from_millis(100));
    }
    let (_, after) = http_get(&base, "/metrics", &[&bearer]);
    assert_eq!(metric(&after, "kestrel_units_committed_total"), 16.0);
    assert_eq!(metric(&after, "kestrel_samples_committed_total"), (64 * 64 * 16) as f64);
    assert_eq!(metric(&after, "kestrel_commit_seconds_count"), 16.0);
    assert_eq!(metric(&after, "kestrel_commit_seconds_bucket{le=\"+Inf\"}"), 16.0);
    assert!(metric(&after, "kestrel_partial_bytes_received_total") > 0.0);
    assert!(metric(&after, "kestrel_leases_granted_total") >= 16.0);
    assert_eq!(metric(&after, "kestrel_units_queued"), 0.0);
    assert_eq!(metric(&after, "kestrel_units_leased"), 0.0);
    assert_eq!(metric(&after, "kestrel_jobs{state=\"done\"}"), 1.0);
    assert_eq!(metric(&after, "kestrel_workers{state=\"idle\"}"), 1.0);
    assert_eq!(metric(&after, "kestrel_worker_threads"), 1.0);
    assert_eq!(metric(&after, "kestrel_partials_rejected_total"), 0.0);
}

/// chromedriver on a free port, stopped when dropped.
fn chromedriver() -> Option<(Proc, u16)> {
    let driver = ["chromedriver", "/usr/lib/chromium/chromedriver"]
        .into_iter()
        .find(|d| std::process::Command::new(d).arg("--version").output().is_ok_and(|o| o.status.success()))?;
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let child = std::process::Command::new(driver)
        .arg(format!("--port={port}"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .ok()?;
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t0.elapsed() < Duration::from_secs(20), "chromedriver did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    Some((Proc(child), port))
}

async fn browser(port: u16) -> Client {
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        serde_json::json!({
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1280,1000"],
        }),
    );
    let connector = hyper_util::client::legacy::connect::HttpConnector::new();
    ClientBuilder::new(connector)
        .capabilities(caps)
        .connect(&format!("http://127.0.0.1:{port}"))
        .await
        .expect("a WebDriver session")
}

/// Poll `f` until it gives Some, for at most `secs`.
async fn until<T, F: std::future::Future<Output = Option<T>>>(secs: u64, what: &str, mut f: impl FnMut() -> F) -> T {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f().await {
            return v;
        }
        assert!(t0.elapsed() < Duration::from_secs(secs), "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn js(c: &Client, script: &str) -> serde_json::Value {
    c.execute(script, vec![]).await.unwrap_or_else(|e| panic!("{script}: {e}"))
}

fn keep_screenshot(name: &str, png: &[u8], fallback: &std::path::Path) {
    let dir = std::env::var_os("KESTREL_SCREENSHOTS").map_or(fallback.to_path_buf(), |d| workspace().join(d));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(name), png).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_follows_a_farm_live_in_a_real_browser() {
    let Some((_driver, port)) = chromedriver() else {
        eprintln!("SKIPPED: chromedriver not found (apt-get install chromium chromium-driver, as .ci/run does)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url, dashboard) = start_coordinator_with_dashboard(&dir.path().join("coord"), &[]);
    let base = dashboard.split("/?").next().unwrap().to_string();
    let _workers: Vec<Proc> =
        (0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
    // A job long enough to watch, and a second behind it (lower priority) to cancel.
    let render = ["-s", "384", "-D", "res=192", "--seed", "5"];
    let first = submit(&url, &[&render[..], &["--tile", "32", "--spp-per-unit", "8"]].concat());
    let second = submit(&url, &["-s", "64", "-D", "res=64", "--priority", "-1"]);

    let c = browser(port).await;
    c.goto(&dashboard).await.unwrap();
    let address = c.current_url().await.unwrap();
    assert!(!address.as_str().contains("token"), "the token left the address bar: {address}");
    assert_eq!(address.path(), "/");
    assert_eq!(js(&c, "return document.cookie").await, "", "the session cookie is HttpOnly");
    js(&c, "window.notReloaded = true; return null").await;

    // The job appears and its progress moves, pushed, without a reload.
    let row = format!("tr[data-job=\"{first}\"]");
    let progress = format!("{row} td[data-progress]");
    let p0: f64 = until(30, "the first job's progress", || async {
        let e = c.find(Locator::Css(&progress)).await.ok()?;
        e.attr("data-progress").await.ok().flatten()?.parse().ok().filter(|&p: &f64| p > 0.0)
    })
    .await;
    let p1: f64 = until(30, "progress to move", || async {
        let e = c.find(Locator::Css(&progress)).await.ok()?;
        e.attr("data-progress").await.ok().flatten()?.parse().ok().filter(|&p: &f64| p > p0)
    })
    .await;
    assert!(p1 > p0);
    assert_eq!(js(&c, "return window.notReloaded === true").await, true, "the page was not reloaded");
    let workers = c.find_all(Locator::Css("#workers tbody tr")).await.unwrap();
    assert_eq!(workers.len(), 2);

    // Raise the second job's priority from its row, then cancel it there.
    let second_row = format!("tr[data-job=\"{second}\"]");
    c.find(Locator::Css(&format!("{second_row} button.priority-up"))).await.unwrap().click().await.unwrap();
    until(20, "the second job's new priority", || async {
        let p = c.find(Locator::Css(&format!("{second_row} .priority"))).await.ok()?.text().await.ok()?;
        (p == "0").then_some(())
    })
    .await;
    c.find(Locator::Css(&format!("{second_row} button.action"))).await.unwrap().click().await.unwrap();
    until(20, "the second job to show cancelled", || async {
        let e = c.find(Locator::Css(&second_row)).await.ok()?;
        (e.attr("data-state").await.ok().flatten()? == "cancelled").then_some(())
    })
    .await;
    keep_screenshot("dashboard-jobs.png", &c.screenshot().await.unwrap(), dir.path());

    // The job's page: the image updates as units land, tiles in flight are outlined.
    c.find(Locator::Css(&format!("{row} a"))).await.unwrap().click().await.unwrap();
    let src = || async {
        let v = js(&c, "const i = document.getElementById('preview'); return i.naturalWidth > 0 ? i.src : null").await;
        v.as_str().map(str::to_string)
    };
    let first_src = until(30, "the preview image", src).await;
    let tiles_seen = std::cell::Cell::new(0);
    let later_src = until(30, "the preview image to update", || async {
        let n = js(&c, "return Number(document.getElementById('tiles').dataset.tiles || 0)").await;
        tiles_seen.set(tiles_seen.get().max(n.as_u64().unwrap_or(0)));
        src().await.filter(|s| *s != first_src)
    })
    .await;
    assert_ne!(first_src, later_src);
    assert!(tiles_seen.get() >= 1, "no leased tile was outlined");
    keep_screenshot("dashboard-job-running.png", &c.screenshot().await.unwrap(), dir.path());
    // Its priority raised from the page.
    c.find(Locator::Id("priority-up")).await.unwrap().click().await.unwrap();
    until(20, "the new priority", || async {
        let p = c.find(Locator::Id("job-priority")).await.ok()?.text().await.ok()?;
        (p == "1").then_some(())
    })
    .await;

    // Finishes as done, on the page.
    until(120, "the first job to be done", || async {
        let s = c.find(Locator::Id("job-state")).await.ok()?.text().await.ok()?;
        (s == "done").then_some(())
    })
    .await;
    // The last partial's preview is on the page once it has loaded.
    tokio::time::sleep(Duration::from_millis(800)).await;
    keep_screenshot("dashboard-job-done.png", &c.screenshot().await.unwrap(), dir.path());

    // An adaptive job's page plots its estimated error against time.
    let adaptive = submit(&url, &["--target-error", "0.1", "-D", "res=64", "--seed", "1"]);
    c.goto(&format!("{base}/jobs/{adaptive}")).await.unwrap();
    let points = until(60, "the error plot", || async {
        let done = c.find(Locator::Id("job-state")).await.ok()?.text().await.ok()? == "done";
        let v =
            js(&c, "const l = document.querySelector('#error-plot polyline'); return l ? l.points.length : 0").await;
        v.as_u64().filter(|&n| done && n >= 2)
    })
    .await;
    assert!(points >= 2);
    keep_screenshot("dashboard-adaptive.png", &c.screenshot().await.unwrap(), dir.path());
    c.close().await.unwrap();

    // The farm's image is still kestrel's, bit for bit; no session, no page.
    let out = dir.path().join("farm.exr");
    run_ok(bin("kestrel-coord").args(["result", &first, "-o"]).arg(&out).args(["--coordinator", &url]));
    let single = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(workspace().join("data/scenes/cornell/cornell.xml")).arg("-o").arg(&single).args(render));
    same_pixels(&out, &single).unwrap();
    for path in ["/", &format!("/jobs/{first}"), "/api/events", &format!("/api/jobs/{first}/preview.png")] {
        assert_eq!(http_get(&base, path, &[]).0, 401, "{path} without a session");
        assert_eq!(http_get(&base, path, &["Cookie: kestrel_session=forged"]).0, 401, "{path} with a forged one");
    }
    let wrong = format!("/?token={}", "x".repeat(TOKEN.len()));
    assert_eq!(http_get(&base, &wrong, &[]).0, 401, "a wrong token signs nobody in");
}

#[test]
fn kestrel_preview_serves_the_render_live_and_changes_no_pixel() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let render = ["-s", "256", "-D", "res=160", "--seed", "2", "-t", "2"];
    let out = dir.path().join("preview.exr");
    let mut child = bin("kestrel")
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args(render)
        .args(["--preview", "127.0.0.1:0"])
        .env("KESTREL_LOG", "warn")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.starts_with("preview at ") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "kestrel ended without a preview address");
    }
    std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
    let page = line.trim().strip_prefix("preview at ").unwrap().to_string();
    let (base, rest) = page.split_at(page.find("/jobs/").expect("the job's page"));
    let job = rest.trim_start_matches("/jobs/").split('?').next().unwrap().to_string();
    // Signing in keeps the job's page and drops the token.
    let (code, head, _) = http_get_raw(base, rest, &[]);
    assert_eq!(code, 303);
    assert!(head.to_ascii_lowercase().contains(&format!("location: /jobs/{job}\r\n")), "{head}");
    let cookie = head
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .and_then(|c| c.split(';').next())
        .expect("a session cookie")
        .to_string();
    let cookie = format!("Cookie: {cookie}");
    let (code, html) = http_get(base, &format!("/jobs/{job}"), &[&cookie]);
    assert!(code == 200 && html.contains("id=\"preview\""), "{code} {html}");
    let t0 = Instant::now();
    loop {
        let (code, _, png) = http_get_raw(base, &format!("/api/jobs/{job}/preview.png?ev=1"), &[&cookie]);
        if code == 200 {
            assert!(png.starts_with(b"\x89PNG"));
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "no preview while rendering: {code}");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(child.wait().unwrap().success());
    let single = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&single).args(render));
    same_pixels(&out, &single).unwrap();
}
