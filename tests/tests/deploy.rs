//! The Kubernetes manifests and the container build file, checked as far as this
//! machine allows (no cluster, no container runtime):
//! - every object parses into its typed Kubernetes API object (k8s-openapi, API 1.34)
//!   and back without losing a field, so no field is misspelt or misplaced; the KEDA
//!   and Prometheus Operator objects against their fields as documented;
//! - what the binaries read matches their flags: every flag in a container's args is
//!   one its binary's `--help` lists, `$(VAR)`s are defined, ports, probes, Secrets,
//!   mounts and names agree across objects, and the autoscaler's query names series a
//!   running coordinator's `/metrics` serves;
//! - the Dockerfile builds the three binaries cli/Cargo.toml declares, in two stages,
//!   onto a slim base, as the user the manifests run as.

use kestrel_tests::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};

fn k8s_dir() -> std::path::PathBuf {
    workspace().join("deploy/k8s")
}

/// Every object of every manifest, with the file it came from.
fn objects() -> Vec<(String, Value)> {
    let mut out = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(k8s_dir()).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    for path in files.iter().filter(|p| p.extension().is_some_and(|e| e == "yaml")) {
        let text = std::fs::read_to_string(path).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        for doc in serde_yaml::Deserializer::from_str(&text) {
            let v = Value::deserialize(doc).unwrap_or_else(|e| panic!("{name}: {e}"));
            if !v.is_null() {
                out.push((name.clone(), v));
            }
        }
    }
    out
}

/// Paths present in `a` but not in `b` (or with other scalar values).
fn lost(a: &Value, b: &Value, at: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) => lost(v, w, &format!("{at}.{k}"), out),
                    None => out.push(format!("{at}.{k}")),
                }
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                lost(v, w, &format!("{at}[{i}]"), out);
            }
        }
        // Numbers written as YAML numbers may come back as strings (quantities) or the
        // other way round; the value must be the same.
        (x, y) if x == y || x.to_string().trim_matches('"') == y.to_string().trim_matches('"') => {}
        _ => out.push(format!("{at}: {a} became {b}")),
    }
}

/// `v` read as `T` and written back holds every field it had.
fn round_trips<T: DeserializeOwned + Serialize>(file: &str, v: &Value) -> T {
    let typed: T = serde_json::from_value(v.clone()).unwrap_or_else(|e| panic!("{file}: {e}"));
    let back = serde_json::to_value(&typed).unwrap();
    let mut missing = Vec::new();
    lost(v, &back, "", &mut missing);
    assert!(missing.is_empty(), "{file}: fields the Kubernetes API does not have: {missing:?}");
    typed
}

// KEDA's ScaledObject (keda.sh/v1alpha1) and the Prometheus Operator's ServiceMonitor
// (monitoring.coreos.com/v1), the fields used here as their reference docs name them.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct ScaledObject {
    api_version: String,
    kind: String,
    metadata: Value,
    spec: ScaledObjectSpec,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct ScaledObjectSpec {
    scale_target_ref: ScaleTarget,
    min_replica_count: Option<u32>,
    max_replica_count: Option<u32>,
    polling_interval: Option<u32>,
    cooldown_period: Option<u32>,
    idle_replica_count: Option<u32>,
    triggers: Vec<Trigger>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct ScaleTarget {
    name: String,
    kind: Option<String>,
    api_version: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct Trigger {
    #[serde(rename = "type")]
    kind: String,
    /// KEDA's trigger metadata is a map of strings.
    metadata: BTreeMap<String, String>,
    name: Option<String>,
    metric_type: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct ServiceMonitor {
    api_version: String,
    kind: String,
    metadata: Value,
    spec: ServiceMonitorSpec,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct ServiceMonitorSpec {
    selector: k8s_openapi::apimachinery::pkg::apis::meta::v1::LabelSelector,
    endpoints: Vec<MonitorEndpoint>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct MonitorEndpoint {
    port: String,
    path: String,
    scheme: String,
    interval: String,
    authorization: MonitorAuthorization,
    tls_config: MonitorTls,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct MonitorAuthorization {
    #[serde(rename = "type")]
    kind: String,
    credentials: k8s_openapi::api::core::v1::SecretKeySelector,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct MonitorTls {
    ca: MonitorCa,
    server_name: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct MonitorCa {
    secret: k8s_openapi::api::core::v1::SecretKeySelector,
}

/// The long flags a binary's `--help` lists (for kestrel-coord, its own and `serve`'s).
fn flags_of(binary: &str) -> Vec<String> {
    let mut help = run_ok(bin(binary).arg("--help"));
    if binary == "kestrel-coord" {
        help += &run_ok(bin(binary).args(["serve", "--help"]));
    }
    help.split_whitespace()
        .filter_map(|w| w.strip_prefix("--"))
        .map(|w| w.trim_end_matches([',', '.', ')']).split(['=', '[', '<']).next().unwrap().to_string())
        .filter(|w| !w.is_empty())
        .collect()
}

/// The value after `flag` in `args`.
fn arg_after<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).map(String::as_str)
}

fn port_of(addr: &str) -> i32 {
    addr.rsplit(':').next().unwrap().parse().unwrap()
}

/// The checks every container of a pod template gets.
fn check_pod(file: &str, spec: &k8s_openapi::api::core::v1::PodSpec, secrets: &HashMap<String, Vec<String>>) {
    let volumes: HashMap<&str, &k8s_openapi::api::core::v1::Volume> =
        spec.volumes.iter().flatten().map(|v| (v.name.as_str(), v)).collect();
    for c in &spec.containers {
        let binary = c.command.as_ref().and_then(|c| c.first()).expect("a command").as_str();
        let known = flags_of(binary);
        let args = c.args.clone().unwrap_or_default();
        for a in args.iter().filter_map(|a| a.strip_prefix("--")) {
            assert!(known.iter().any(|k| k == a), "{file}: {binary} has no --{a} (it has {known:?})");
        }
        let env: Vec<&str> = c.env.iter().flatten().map(|e| e.name.as_str()).collect();
        for a in &args {
            if let Some(var) = a.strip_prefix("$(").and_then(|v| v.strip_suffix(')')) {
                assert!(env.contains(&var), "{file}: {a} is not in the container's env");
            }
        }
        // Ports: what the flags listen on is what the container declares, and probes
        // reach the --health port.
        let ports: HashMap<&str, i32> =
            c.ports.iter().flatten().map(|p| (p.name.as_deref().unwrap_or(""), p.container_port)).collect();
        for (flag, name) in [("--listen", "grpc"), ("--http", "dashboard"), ("--health", "health")] {
            if let Some(addr) = arg_after(&args, flag) {
                assert_eq!(ports.get(name), Some(&port_of(addr)), "{file}: {flag} {addr} and port {name}");
            }
        }
        for probe in [&c.liveness_probe, &c.readiness_probe] {
            let get = probe.as_ref().and_then(|p| p.http_get.as_ref()).expect("HTTP probes");
            let port = match &get.port {
                k8s_openapi::apimachinery::pkg::util::intstr::IntOrString::String(s) => ports[s.as_str()],
                k8s_openapi::apimachinery::pkg::util::intstr::IntOrString::Int(n) => *n,
            };
            assert_eq!(Some(port_of(arg_after(&args, "--health").unwrap())), Some(port), "{file}: probe port");
            assert!(["/healthz", "/readyz"].contains(&get.path.as_deref().unwrap()), "{file}: probe path");
        }
        // Files the flags name lie in a mounted volume; a Secret's carries the key.
        for flag in ["--token-file", "--tls-cert", "--tls-key", "--tls-ca", "--data-dir", "--cache-dir"] {
            let Some(path) = arg_after(&args, flag) else { continue };
            let mount = c
                .volume_mounts
                .iter()
                .flatten()
                .find(|m| path == m.mount_path || path.starts_with(&format!("{}/", m.mount_path)))
                .unwrap_or_else(|| panic!("{file}: {flag} {path} is in no mounted volume"));
            let key = path.strip_prefix(&format!("{}/", mount.mount_path));
            let volume = volumes.get(mount.name.as_str());
            if let (Some(key), Some(secret)) = (key, volume.and_then(|v| v.secret.as_ref())) {
                let name = secret.secret_name.as_deref().unwrap();
                let keys = secrets.get(name).unwrap_or_else(|| panic!("{file}: no Secret {name}"));
                let item = secret.items.iter().flatten().find(|i| i.path == key).map_or(key, |i| i.key.as_str());
                assert!(keys.iter().any(|k| k == item), "{file}: Secret {name} has no key {item}");
            } else if volume.is_none() {
                // A claim from the StatefulSet's volumeClaimTemplates.
                assert!(flag == "--data-dir", "{file}: {flag} on {}", mount.name);
            }
        }
        if let Some(drain) = arg_after(&args, "--drain-seconds") {
            let grace = spec.termination_grace_period_seconds.expect("a grace period for draining");
            assert!(grace as f64 > drain.parse::<f64>().unwrap(), "{file}: grace {grace} s must outlast the drain");
        }
    }
}

#[test]
fn kubernetes_manifests_are_valid_api_objects_that_match_the_binaries() {
    use k8s_openapi::api::apps::v1::{Deployment, StatefulSet};
    use k8s_openapi::api::core::v1::{Secret, Service};
    let objects = objects();
    let kinds: Vec<&str> = objects.iter().map(|(_, v)| v["kind"].as_str().unwrap()).collect();
    for kind in ["StatefulSet", "Service", "Deployment", "Secret", "ScaledObject", "ServiceMonitor"] {
        assert!(kinds.contains(&kind), "no {kind} among {kinds:?}");
    }
    let mut secrets = HashMap::new();
    for (file, v) in objects.iter().filter(|(_, v)| v["kind"] == "Secret") {
        let s: Secret = round_trips(file, v);
        let keys = s.string_data.unwrap_or_default().into_keys().collect();
        secrets.insert(s.metadata.name.unwrap(), keys);
    }
    let (mut services, mut deployments, mut stateful) = (Vec::new(), Vec::new(), Vec::new());
    for (file, v) in &objects {
        match v["kind"].as_str().unwrap() {
            "StatefulSet" => stateful.push(round_trips::<StatefulSet>(file, v)),
            "Deployment" => deployments.push(round_trips::<Deployment>(file, v)),
            "Service" => services.push(round_trips::<Service>(file, v)),
            "Secret" => {}
            "ScaledObject" | "ServiceMonitor" => {}
            other => panic!("{file}: unexpected kind {other}"),
        }
    }
    for s in &stateful {
        let spec = s.spec.as_ref().unwrap();
        check_pod("coordinator.yaml", spec.template.spec.as_ref().unwrap(), &secrets);
        // The data dir is the persistent claim.
        let claims: Vec<_> =
            spec.volume_claim_templates.iter().flatten().map(|c| c.metadata.name.clone().unwrap()).collect();
        let c = &spec.template.spec.as_ref().unwrap().containers[0];
        let data = arg_after(c.args.as_ref().unwrap(), "--data-dir").unwrap();
        let mount = c.volume_mounts.iter().flatten().find(|m| m.mount_path == data).expect("the data dir mounted");
        assert!(claims.contains(&mount.name), "the data dir must be on a persistent volume");
        // Its Service selects it and names the ports it declares.
        let labels = spec.template.metadata.as_ref().unwrap().labels.clone().unwrap();
        let svc = services.iter().find(|x| Some(&x.metadata.name) == Some(&Some(spec.service_name.clone().unwrap())));
        let svc = svc.expect("the StatefulSet's service").spec.as_ref().unwrap();
        assert!(svc.selector.as_ref().unwrap().iter().all(|(k, v)| labels.get(k) == Some(v)));
        let names: Vec<_> = c.ports.iter().flatten().filter_map(|p| p.name.clone()).collect();
        for p in svc.ports.iter().flatten() {
            let target = match p.target_port.as_ref().unwrap() {
                k8s_openapi::apimachinery::pkg::util::intstr::IntOrString::String(s) => s.clone(),
                other => panic!("named target ports only: {other:?}"),
            };
            assert!(names.contains(&target), "service port {target}");
        }
    }
    for d in &deployments {
        let spec = d.spec.as_ref().unwrap();
        let pod = spec.template.spec.as_ref().unwrap();
        check_pod("workers.yaml", pod, &secrets);
        // --threads comes from the container's own CPU request.
        let c = &pod.containers[0];
        assert_eq!(arg_after(c.args.as_ref().unwrap(), "--threads"), Some("$(KESTREL_THREADS)"));
        let from = c.env.iter().flatten().find(|e| e.name == "KESTREL_THREADS").unwrap();
        let field = from.value_from.as_ref().unwrap().resource_field_ref.as_ref().unwrap();
        assert_eq!((field.resource.as_str(), field.container_name.as_deref()), ("requests.cpu", Some(c.name.as_str())));
        assert!(c.resources.as_ref().unwrap().requests.as_ref().unwrap().contains_key("cpu"));
    }

    // The autoscaler scales the workers' Deployment on series the coordinator serves.
    let (file, v) = objects.iter().find(|(_, v)| v["kind"] == "ScaledObject").unwrap();
    let so: ScaledObject = serde_json::from_value(v.clone()).unwrap_or_else(|e| panic!("{file}: {e}"));
    assert_eq!((so.api_version.as_str(), so.kind.as_str()), ("keda.sh/v1alpha1", "ScaledObject"));
    assert!(so.metadata["name"].is_string());
    let spec = &so.spec;
    assert!(deployments.iter().any(|d| d.metadata.name.as_deref() == Some(spec.scale_target_ref.name.as_str())));
    assert!(spec.scale_target_ref.kind.is_none() && spec.scale_target_ref.api_version.is_none());
    assert_eq!(spec.min_replica_count, Some(0), "scales to zero when the queue is empty");
    assert!(spec.max_replica_count.unwrap() > 0 && spec.polling_interval.is_some() && spec.cooldown_period.is_some());
    assert!(spec.idle_replica_count.is_none());
    let t = &spec.triggers[0];
    assert!(t.kind == "prometheus" && t.name.is_none() && t.metric_type.is_none());
    for key in t.metadata.keys() {
        assert!(["serverAddress", "query", "threshold", "activationThreshold"].contains(&key.as_str()), "{key}");
    }
    assert!(t.metadata["threshold"].parse::<f64>().unwrap() > 0.0);
    let dir = tempfile::tempdir().unwrap();
    let (_coord, _url, dashboard) = start_coordinator_with_dashboard(&dir.path().join("c"), &[]);
    let base = dashboard.split("/?").next().unwrap();
    let (_, metrics) = http_get(base, "/metrics", &[&format!("Authorization: Bearer {TOKEN}")]);
    let query = &t.metadata["query"];
    let series: Vec<&str> =
        query.split(|c: char| !(c.is_alphanumeric() || c == '_')).filter(|w| w.starts_with("kestrel_")).collect();
    assert!(!series.is_empty(), "{query}");
    for s in series {
        assert!(metrics.lines().any(|l| l.starts_with(&format!("{s} "))), "{s} is not a gauge /metrics serves");
    }

    // Prometheus scrapes the dashboard port with the token and the farm's CA.
    let (file, v) = objects.iter().find(|(_, v)| v["kind"] == "ServiceMonitor").unwrap();
    let sm: ServiceMonitor = serde_json::from_value(v.clone()).unwrap_or_else(|e| panic!("{file}: {e}"));
    assert_eq!((sm.api_version.as_str(), sm.kind.as_str()), ("monitoring.coreos.com/v1", "ServiceMonitor"));
    assert!(sm.metadata["name"].is_string());
    let svc = services.iter().find(|s| {
        let sel = sm.spec.selector.match_labels.as_ref().unwrap();
        s.metadata.labels.as_ref().is_some_and(|l| sel.iter().all(|(k, v)| l.get(k) == Some(v)))
    });
    let svc = svc.expect("the ServiceMonitor selects the coordinator's Service");
    let e = &sm.spec.endpoints[0];
    assert!(svc.spec.as_ref().unwrap().ports.iter().flatten().any(|p| p.name.as_deref() == Some(e.port.as_str())));
    assert_eq!((e.path.as_str(), e.scheme.as_str(), e.authorization.kind.as_str()), ("/metrics", "https", "Bearer"));
    assert!(e.interval.ends_with('s'));
    for sel in [&e.authorization.credentials, &e.tls_config.ca.secret] {
        assert!(secrets[&sel.name].contains(&sel.key), "Secret {} has no {}", sel.name, sel.key);
    }
    assert_eq!(Some(e.tls_config.server_name.as_str()), svc.metadata.name.as_deref());
}

#[test]
fn the_container_build_file_ships_the_three_binaries_slim_and_unprivileged() {
    let text = std::fs::read_to_string(workspace().join("deploy/container/Dockerfile")).unwrap();
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.starts_with('#')).collect();
    let froms: Vec<&str> = lines.iter().filter(|l| l.starts_with("FROM ")).copied().collect();
    assert!(froms.len() >= 2, "multi-stage: {froms:?}");
    assert!(froms[0].ends_with(" AS build"), "{}", froms[0]);
    assert!(froms.last().unwrap().contains("-slim"), "a slim runtime: {}", froms.last().unwrap());
    let manifest = std::fs::read_to_string(workspace().join("cli/Cargo.toml")).unwrap();
    let bins: Vec<&str> = manifest
        .split("[[bin]]")
        .skip(1)
        .filter_map(|b| b.lines().find_map(|l| l.trim().strip_prefix("name = ")))
        .map(|n| n.trim_matches('"'))
        .collect();
    assert_eq!(bins.len(), 3);
    for b in &bins {
        let copy = format!("COPY --from=build /src/target/release/{b} /usr/local/bin/{b}");
        assert!(lines.contains(&copy.as_str()), "{copy}");
        assert!(text.contains(&format!("target/release/{b}")), "{b} is built and stripped");
    }
    assert!(text.contains("cargo build --release --locked -p kestrel-cli --bins"));
    // Runs as the user the manifests run as, never root.
    let user = lines.iter().rev().find_map(|l| l.strip_prefix("USER ")).expect("a USER");
    assert_eq!(user.split(':').next(), Some("65532"));
    for (file, v) in objects() {
        if let Some(uid) = v.pointer("/spec/template/spec/securityContext/runAsUser") {
            assert_eq!(uid, 65532, "{file}");
        }
        for c in v.pointer("/spec/template/spec/containers").and_then(Value::as_array).into_iter().flatten() {
            let command = c["command"][0].as_str().unwrap();
            assert!(bins.contains(&command), "{file}: {command} is not in the image");
        }
    }
}
