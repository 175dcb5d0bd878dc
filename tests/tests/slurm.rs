//! Workers on a real Slurm cluster: a one-node cluster on this machine (Debian's
//! `slurm-wlm` and `munge`, which `.ci/run` installs), a coordinator, workers started
//! by `sbatch --array` with the shipped `deploy/slurm/workers.sbatch`; one array task
//! is `scancel`led mid-job and the image is still `kestrel`'s, bit for bit, with every
//! sample counted once. Needs root (munge's key, the daemons); skipped with a message
//! otherwise, or when Slurm is not installed.

use kestrel_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The daemons of a one-node cluster, stopped when dropped.
struct Cluster {
    conf: PathBuf,
    pids: Vec<PathBuf>,
    /// A pattern of the workers' command lines (their cache folder), to stop any left.
    workers: String,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Cancel what runs, wait for the steps to end, then stop the daemons (slurmd
        // first, so that no step outlives them), and any straggling step.
        let _ = Command::new("scancel").args(["--user", "root"]).env("SLURM_CONF", &self.conf).status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(15) {
            let out = Command::new("squeue").args(["-h"]).env("SLURM_CONF", &self.conf).output();
            if out.is_ok_and(|o| o.stdout.is_empty()) {
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        for p in self.pids.iter().rev() {
            if let Ok(pid) = std::fs::read_to_string(p) {
                let _ = Command::new("kill").arg(pid.trim()).status();
            }
        }
        let _ = Command::new("pkill").args(["-9", "slurmstepd"]).status();
        let _ = Command::new("pkill").args(["-f", &self.workers]).status();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn have(cmd: &str) -> bool {
    Command::new("sh").args(["-c", &format!("command -v {cmd}")]).output().is_ok_and(|o| o.status.success())
}

fn sh(cmd: &str, conf: &Path) -> (bool, String) {
    let out = Command::new("sh").args(["-c", cmd]).env("SLURM_CONF", conf).output().unwrap();
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

fn start_cluster(dir: &Path) -> Option<Cluster> {
    let is_root = Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !is_root || !["slurmctld", "slurmd", "sbatch", "munged"].iter().all(|c| have(c)) {
        println!("skipped: needs root and Debian's slurm-wlm and munge (.ci/run installs them)");
        return None;
    }
    // munge: a key owned by munge, mode 400, and the daemon (it may already run).
    let key = Path::new("/etc/munge/munge.key");
    if !key.exists() {
        let (ok, out) = sh(
            "mkdir -p /etc/munge && dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null && \
             chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key",
            Path::new("/dev/null"),
        );
        assert!(ok, "munge key: {out}");
    }
    let _ = sh(
        "mkdir -p /run/munge && chown munge:munge /run/munge; pgrep munged || munged --force",
        Path::new("/dev/null"),
    );
    let host = String::from_utf8(Command::new("hostname").output().unwrap().stdout).unwrap().trim().to_string();
    let d = dir.display();
    for sub in ["state", "spool", "log"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let conf = dir.join("slurm.conf");
    std::fs::write(
        &conf,
        format!(
            "ClusterName=kestrel\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nMpiDefault=none\nReturnToService=2\n\
             StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldLogFile={d}/log/slurmctld.log\n\
             SlurmdLogFile={d}/log/slurmd.log\nSlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
             SlurmctldPort={}\nSlurmdPort={}\nKillWait=30\n\
             NodeName={host} CPUs=2 RealMemory=4000 State=UNKNOWN\nPartitionName=main Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            free_port(),
            free_port()
        ),
    )
    .unwrap();
    let cluster = Cluster {
        conf: conf.clone(),
        pids: vec![dir.join("slurmctld.pid"), dir.join("slurmd.pid")],
        workers: format!("{}/kestrel-cache-slurm-", dir.parent().unwrap().display()),
    };
    let (ok, out) = sh("slurmctld -c && slurmd -c", &conf);
    assert!(ok, "starting the daemons: {out}");
    let t0 = Instant::now();
    loop {
        let (_, out) = sh("sinfo -h -o %t", &conf);
        if out.trim() == "idle" {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "the node never came up idle: {out}");
        std::thread::sleep(Duration::from_millis(300));
    }
    Some(cluster)
}

#[test]
fn workers_on_slurm_render_bit_identically_and_survive_scancel() {
    let dir = tempfile::tempdir().unwrap();
    let Some(cluster) = start_cluster(&dir.path().join("slurm")) else { return };
    let conf = cluster.conf.clone();
    let log = dir.path().join("coord.log");
    let (_coord, url) = start_coordinator_at(&dir.path().join("coord"), "127.0.0.1:0", &[], Some(&log));
    let token_file = dir.path().join("coord/token");
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let args = ["-s", "192", "-D", "res=96", "--seed", "11"];
    let out = dir.path().join("farm.exr");
    let submit = spawn_submit(&scene, &out, &[&args[..], &["--tile", "48", "--spp-per-unit", "48"]].concat(), &url);
    let sbatch = format!(
        "cd {} && KESTREL_COORDINATOR={url} KESTREL_TOKEN_FILE={} KESTREL_WORKER={} KESTREL_CACHE_ROOT={} \
         sbatch --parsable --array=1-2 --cpus-per-task=1 {}",
        dir.path().display(),
        token_file.display(),
        bin_dir().join("kestrel-worker").display(),
        dir.path().display(),
        workspace().join("deploy/slurm/workers.sbatch").display()
    );
    let (ok, job) = sh(&sbatch, &conf);
    assert!(ok, "sbatch: {job}");
    let job = job.trim().to_string();
    // Wait until both array tasks' workers hold units, then cancel the first task.
    let t0 = Instant::now();
    loop {
        let status = run_ok(bin("kestrel-coord").args(["status", "--coordinator", &url]));
        let workers = status.lines().filter(|l| l.contains(&format!("slurm-{job}-"))).count();
        if workers == 2 && std::fs::read_to_string(&log).unwrap_or_default().matches("unit leased").count() >= 2 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(90), "the array's workers never both worked:\n{status}");
        std::thread::sleep(Duration::from_millis(200));
    }
    let (ok, msg) = sh(&format!("scancel {job}_1"), &conf);
    assert!(ok, "scancel: {msg}");
    let (ok, err) = finish_submit(submit);
    assert!(ok, "{err}");
    let reference = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(args));
    same_pixels(&out, &reference).unwrap();
    // Every sample counted once: samples done = samples received = the image's.
    let status = run_ok(bin("kestrel-coord").args(["status", "--coordinator", &url]));
    let row: Vec<&str> = status.lines().nth(1).unwrap().split_whitespace().collect();
    let image = (96u64 * 96 * 192).to_string();
    assert_eq!((row[3], row[4]), (image.as_str(), image.as_str()), "{status}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains(&format!("slurm-{job}-1")), "the cancelled task's worker was seen:\n{text}");
}
