//! Hosts of a cluster on one machine, as real as it gets: each "remote"
//! host is a `railopt host` process in a user and mount namespace of its
//! own with a fresh tmpfs on `/dev/shm` (`unshare --user --map-root-user
//! --mount`, which any user may run where the kernel allows unprivileged
//! user namespaces), so no shared memory crosses between it and the study;
//! only Zenoh over TCP or TLS does. A study with `--workers 0` gives the
//! local run's `runs.jsonl`, `results.json` and `report.md` byte for byte
//! with one remote host, with two, and with one killed by SIGKILL
//! mid-study (its workers end with it) and another joining, with a host
//! that reaches the study only through a Zenoh router (what `zenohd` runs,
//! here in the test's process), and with two hosts over mutual TLS; a host
//! with the wrong token or another CA's certificate is refused and leaves
//! the study alone; a host that comes after the study finished exits
//! cleanly. Without namespaces the test says so and fails rather than test
//! less.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::process::{bin_dir, journal_lines, railopt, start_study_with, wait_for_lines};

/// How a host gets a namespace of its own: a user namespace (root in it,
/// whoever runs the test) with a private mount namespace.
const UNSHARE: [&str; 5] = [
    "--user",
    "--map-root-user",
    "--mount",
    "--propagation",
    "private",
];

/// Fails (never skips) where a host cannot get a `/dev/shm` of its own.
fn require_mount_namespaces() {
    let probe = Command::new("unshare")
        .args(UNSHARE)
        .args(["sh", "-c"])
        .arg("mount -t tmpfs tmpfs /dev/shm && touch /dev/shm/railopt-probe")
        .output();
    let ok = probe.as_ref().is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "the cluster tests give each host a /dev/shm of its own in a user and mount namespace \
         (`unshare --user --map-root-user --mount`); this machine refuses them (unprivileged \
         user namespaces disabled, e.g. kernel.unprivileged_userns_clone=0 or \
         user.max_user_namespaces=0, or no `unshare`): {probe:?}"
    );
    assert!(
        !Path::new("/dev/shm/railopt-probe").exists(),
        "the namespace's /dev/shm is not private"
    );
}

/// A free local port.
fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    listener.local_addr().expect("address").port()
}

/// A TCP endpoint on a free local port.
fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

/// A Zenoh router, as `zenohd -e STUDY -l ENDPOINT` runs one (the recipe
/// of `launch/cluster.slurm` for hosts in another subnet): it listens on a
/// fresh endpoint and connects to the study's. Returns the session (the
/// router runs until it is dropped) and its endpoint.
fn zenoh_router(study_endpoint: &str) -> (zenoh::Session, String) {
    use zenoh::Wait;
    let endpoint = free_endpoint();
    let list = |e: &str| serde_json::to_string(&[e]).expect("endpoint list");
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"router\"".to_owned()),
        ("scouting/multicast/enabled", "false".to_owned()),
        ("listen/endpoints", list(&endpoint)),
        ("connect/endpoints", list(study_endpoint)),
    ] {
        config
            .insert_json5(key, &value)
            .unwrap_or_else(|e| panic!("router config {key}: {e}"));
    }
    let session = zenoh::open(config).wait().expect("the router opens");
    (session, endpoint)
}

/// A `railopt host` in its own mount namespace, its stderr collected.
struct Host {
    child: Child,
    said: Arc<Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Host {
    fn start(endpoint: &str, token_file: &Path, workers: usize, extra: &[&str]) -> Self {
        let mut child = Command::new("unshare")
            .args(UNSHARE)
            .args(["sh", "-c"])
            .arg(r#"mount -t tmpfs tmpfs /dev/shm && exec "$@""#)
            .arg("sh")
            .arg(bin_dir().join("railopt"))
            .args(["host", "--connect", endpoint, "--token-file"])
            .arg(token_file)
            .args(["--workers", &workers.to_string()])
            .args(extra)
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("unshare starts");
        let stderr = child.stderr.take().expect("stderr");
        let said = Arc::new(Mutex::new(Vec::new()));
        let lines = Arc::clone(&said);
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                eprintln!("[host] {line}");
                lines.lock().expect("lock").push(line);
            }
        });
        Self {
            child,
            said,
            reader: Some(reader),
        }
    }

    /// Waits for the host to end: its exit status and everything it said.
    fn finish(mut self) -> (std::process::ExitStatus, String) {
        let status = self.child.wait().expect("wait");
        if let Some(reader) = self.reader.take() {
            reader.join().expect("reader");
        }
        let said = self.said.lock().expect("lock").join("\n");
        (status, said)
    }

    /// The local domain the host named when it joined.
    fn local_domain(&self) -> String {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let found = self.said.lock().expect("lock").iter().find_map(|line| {
                line.split("local domain ")
                    .nth(1)
                    .map(|rest| rest.trim().to_owned())
            });
            if let Some(domain) = found {
                return domain;
            }
            assert!(Instant::now() < deadline, "the host never joined");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Jobs a host says it ran.
fn jobs_ran(said: &str) -> usize {
    said.split("this host ran ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("the host reports its jobs: {said}"))
}

fn wait_for_file(path: &Path) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !path.is_file() {
        assert!(
            Instant::now() < deadline,
            "`{}` never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

const OUTPUTS: [&str; 3] = ["runs.jsonl", "results.json", "report.md"];

fn assert_same_outputs(reference: &Path, got: &Path, what: &str) {
    for name in OUTPUTS {
        let a = std::fs::read(reference.join(name)).expect("reference file");
        let b = std::fs::read(got.join(name)).expect("cluster file");
        assert!(a == b, "{name} differs between the local run and {what}");
    }
}

fn assert_study_succeeded(mut study: Child, id: &str) {
    let status = study.wait().expect("wait");
    assert!(status.success(), "study {id} failed: {status}");
    assert_eq!(
        railopt_messages::cleanup::count_shm_files(id).expect("count"),
        0,
        "the study left shared memory behind"
    );
}

/// A study with no local worker, listening on a fresh endpoint: its child,
/// id, endpoint and token file.
fn listening_study(out: &Path) -> (Child, String, String, PathBuf) {
    let endpoint = free_endpoint();
    let (child, id) = start_study_with(out, 0, &["--listen", &endpoint]);
    let token = out.join(railopt_messages::cluster::TOKEN_FILE);
    wait_for_file(&token);
    (child, id, endpoint, token)
}

fn run_local_reference(out: &Path) {
    let output: Output = railopt()
        .args(["study", "--workers", "2", "--out"])
        .arg(out)
        .arg("--config")
        .arg({
            let config = out.with_extension("toml");
            std::fs::write(&config, crate::common::reduced_config()).expect("config");
            config
        })
        .output()
        .expect("railopt study runs");
    assert!(
        output.status.success(),
        "the local reference failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Pids of the workers of the host whose local domain is `domain`.
fn workers_of(domain: &str) -> Vec<String> {
    let pattern = format!("railopt node worker --study {domain} ");
    let found = Command::new("pgrep")
        .args(["-f", &pattern])
        .output()
        .expect("pgrep");
    String::from_utf8_lossy(&found.stdout)
        .split_whitespace()
        .map(str::to_owned)
        .collect()
}

/// The workers of a host killed with SIGKILL end with it (their
/// parent-death signal), though their dead relay's ports still look
/// connected to them. Should any outlive it, the test fails, after ending
/// them by pid so that nothing stays behind. The dead relay's node files
/// outside the namespace are swept either way.
fn assert_workers_end_with_their_host(domain: &str) {
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut survivors = workers_of(domain);
    while !survivors.is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
        survivors = workers_of(domain);
    }
    for pid in &survivors {
        let _ = Command::new("kill").args(["-KILL", pid]).status();
    }
    let cleaned = railopt()
        .args(["clean", "--study", domain])
        .output()
        .expect("railopt clean");
    assert!(cleaned.status.success());
    assert!(
        survivors.is_empty(),
        "workers {survivors:?} of the killed host outlived it"
    );
}

#[test]
fn remote_hosts_give_the_local_results_bit_for_bit_however_many_and_whatever_dies() {
    require_mount_namespaces();
    let dir = tempfile::tempdir().expect("temp dir");
    let reference = dir.path().join("reference");
    run_local_reference(&reference);
    let total = journal_lines(&reference);
    assert!(total > 50, "the reduced study runs enough jobs to share");

    // One remote host runs everything; a host with the wrong token is
    // turned away meanwhile and changes nothing.
    let one = dir.path().join("one-host");
    let (study, id, endpoint, token) = listening_study(&one);
    let wrong = dir.path().join("wrong-token");
    std::fs::write(&wrong, "0123456789abcdef0123456789abcdef\n").expect("token");
    let intruder = Host::start(&endpoint, &wrong, 1, &[]).finish();
    assert!(!intruder.0.success(), "a wrong token must fail the host");
    assert!(
        intruder.1.contains("wrong access token"),
        "the refusal says why: {}",
        intruder.1
    );
    let host = Host::start(&endpoint, &token, 2, &[]);
    let (status, said) = host.finish();
    assert!(status.success(), "the host failed: {said}");
    assert_eq!(jobs_ran(&said), total, "one host ran every job once");
    assert_study_succeeded(study, &id);
    assert_same_outputs(&reference, &one, "one remote host");

    // Two remote hosts share the study.
    let two = dir.path().join("two-hosts");
    let (study, id, endpoint, token) = listening_study(&two);
    let a = Host::start(&endpoint, &token, 1, &[]);
    let b = Host::start(&endpoint, &token, 1, &["--batch", "2"]);
    let (a, b) = (a.finish(), b.finish());
    assert!(a.0.success() && b.0.success(), "{}\n{}", a.1, b.1);
    let (ran_a, ran_b) = (jobs_ran(&a.1), jobs_ran(&b.1));
    assert!(
        ran_a > 0 && ran_b > 0,
        "both hosts took jobs: {ran_a}, {ran_b}"
    );
    assert!(ran_a + ran_b >= total);
    assert_study_succeeded(study, &id);
    assert_same_outputs(&reference, &two, "two remote hosts");

    // A host killed with SIGKILL mid-study, then another joining.
    let killed = dir.path().join("killed-host");
    let (study, id, endpoint, token) = listening_study(&killed);
    let victim = Host::start(&endpoint, &token, 2, &[]);
    let domain = victim.local_domain();
    wait_for_lines(&killed, 10);
    let pid = victim.child.id();
    let kill = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .expect("kill");
    assert!(kill.success());
    // Its workers hold its stderr open: `finish` returns once they end.
    assert_workers_end_with_their_host(&domain);
    let (status, _) = victim.finish();
    assert!(!status.success(), "the host was killed");
    let before = journal_lines(&killed);
    assert!(before < total, "the study was not over when the host died");
    let rescuer = Host::start(&endpoint, &token, 2, &[]);
    let (status, said) = rescuer.finish();
    assert!(status.success(), "the second host failed: {said}");
    // Results the killed host delivered may still wait for a lower job id
    // before they are journaled, so `before` undercounts what it did.
    assert!(jobs_ran(&said) > 0, "the second host took over");
    assert_study_succeeded(study, &id);
    assert_same_outputs(&reference, &killed, "a killed host and another joining");

    // A host that reaches the study only through a router.
    let routed = dir.path().join("routed-host");
    let (study, id, endpoint, token) = listening_study(&routed);
    let (router, router_endpoint) = zenoh_router(&endpoint);
    let host = Host::start(&router_endpoint, &token, 2, &[]);
    let (status, said) = host.finish();
    assert!(
        status.success(),
        "the host behind the router failed: {said}"
    );
    assert_eq!(jobs_ran(&said), total, "it ran every job once");
    assert_study_succeeded(study, &id);
    assert_same_outputs(&reference, &routed, "a host behind a Zenoh router");
    drop(router);

    // The study is over and gone: a host that comes now has nothing to do.
    let late = Host::start(&endpoint, &token, 1, &["--wait-s", "2"]);
    let (status, said) = late.finish();
    assert!(status.success(), "a late host exits cleanly: {said}");
    assert!(said.contains("nothing to do"), "{said}");
}

/// Runs `railopt tls-init DIR ARGS`, expecting success.
fn tls_init(dir: &Path, args: &[&str]) {
    let out = railopt()
        .arg("tls-init")
        .arg(dir)
        .args(args)
        .output()
        .expect("railopt tls-init runs");
    assert!(
        out.status.success(),
        "tls-init failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A host's TLS directory: copies of `ca` from `ca_dir` and of the host's
/// certificate and key from `host_dir`, as an operator hands them out.
fn host_tls_dir(at: &Path, ca_dir: &Path, host_dir: &Path) -> PathBuf {
    use railopt_messages::cluster::tls_files;
    std::fs::create_dir_all(at).expect("host TLS dir");
    std::fs::copy(ca_dir.join(tls_files::CA), at.join(tls_files::CA)).expect("ca");
    for name in [tls_files::HOST_CERT, tls_files::HOST_KEY] {
        std::fs::copy(host_dir.join(name), at.join(name)).expect("host file");
    }
    at.to_owned()
}

#[test]
fn a_tls_study_takes_only_hosts_of_its_own_ca_and_gives_the_local_results() {
    use std::os::unix::fs::PermissionsExt as _;
    require_mount_namespaces();
    let dir = tempfile::tempdir().expect("temp dir");
    let reference = dir.path().join("reference");
    run_local_reference(&reference);

    let tls = dir.path().join("tls");
    tls_init(&tls, &["--study-host", "127.0.0.1,localhost"]);
    let mode = |name: &str| {
        std::fs::metadata(tls.join(name))
            .expect("written")
            .permissions()
            .mode()
            & 0o777
    };
    assert_eq!((mode("study.key"), mode("host.key")), (0o600, 0o600));
    assert_eq!(mode("ca.pem"), 0o644);
    let again = railopt().arg("tls-init").arg(&tls).output().expect("runs");
    assert!(
        !again.status.success() && String::from_utf8_lossy(&again.stderr).contains("exists"),
        "a second tls-init must not replace the CA"
    );
    let other = dir.path().join("other-ca");
    tls_init(&other, &[]);
    let good = host_tls_dir(&dir.path().join("host-good"), &tls, &tls);
    let foreign = host_tls_dir(&dir.path().join("host-foreign"), &tls, &other);

    let out = dir.path().join("tls-study");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let tls_arg = tls.display().to_string();
    let (study, id) = start_study_with(&out, 0, &["--listen", &endpoint, "--tls-dir", &tls_arg]);
    let token = out.join(railopt_messages::cluster::TOKEN_FILE);
    wait_for_file(&token);

    // A host whose certificate another CA signed: the study's TLS refuses
    // it, the host says so and fails, the study goes on.
    let foreign_arg = foreign.display().to_string();
    let (status, said) = Host::start(&endpoint, &token, 1, &["--tls-dir", &foreign_arg]).finish();
    assert!(!status.success(), "a host of another CA must fail");
    assert!(
        said.contains("TLS handshake"),
        "the refusal names the handshake: {said}"
    );

    let good_arg = good.display().to_string();
    let a = Host::start(&endpoint, &token, 1, &["--tls-dir", &good_arg]);
    let b = Host::start(
        &endpoint,
        &token,
        1,
        &["--tls-dir", &good_arg, "--batch", "2"],
    );
    let (a, b) = (a.finish(), b.finish());
    assert!(a.0.success() && b.0.success(), "{}\n{}", a.1, b.1);
    assert!(
        jobs_ran(&a.1) > 0 && jobs_ran(&b.1) > 0,
        "both hosts took jobs:\n{}\n{}",
        a.1,
        b.1
    );
    assert_study_succeeded(study, &id);
    assert_same_outputs(&reference, &out, "a TLS study with two hosts");
}

/// A client written against Zenoh alone that holds the study's token and
/// claims results (W = 99) for jobs 0–3, which nobody leased to it, pull
/// after pull until `stop`. Returns how many pulls the study answered
/// without an error: that many times the forged results reached it.
fn forge_results(endpoint: &str, token: &str, stop: &std::sync::atomic::AtomicBool) -> usize {
    use railopt_messages::cluster::{self as wire, Answer, Pull, RemoteResult};
    use std::sync::atomic::Ordering;
    use zenoh::Wait;
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"client\"".to_owned()),
        ("scouting/multicast/enabled", "false".to_owned()),
        (
            "connect/endpoints",
            serde_json::to_string(&[endpoint]).expect("endpoint list"),
        ),
    ] {
        config
            .insert_json5(key, &value)
            .unwrap_or_else(|e| panic!("forger config {key}: {e}"));
    }
    // The token file can appear a moment before the study's port accepts
    // connections (a real host retries too).
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    let session = loop {
        match zenoh::open(config.clone()).wait() {
            Ok(session) => break session,
            Err(error) if std::time::Instant::now() > deadline => {
                panic!("the forger cannot connect: {error}")
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let pull = Pull {
        schema: wire::CLUSTER_SCHEMA,
        token: token.to_owned(),
        host: format!("{:032x}", 0x0bad_cafe_u128),
        want: 0,
        hello: false,
        results: (0..4)
            .map(|job_id| RemoteResult {
                job_id,
                elapsed_ns: 1,
                status: railopt_messages::status::OK,
                w_bits: 99.0_f64.to_bits(),
                extra: Vec::new(),
                message: String::new(),
            })
            .collect(),
    };
    let bytes = wire::encode(&pull).expect("encodes");
    let mut answered = 0;
    while !stop.load(Ordering::Relaxed) {
        if let Ok(replies) = session
            .get(wire::WORK_KEY)
            .payload(bytes.clone())
            .timeout(Duration::from_secs(1))
            .wait()
            && let Ok(reply) = replies.recv()
            && let Ok(sample) = reply.result()
            && wire::decode::<Answer>(&sample.payload().to_bytes()).is_ok()
        {
            answered += 1;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    answered
}

#[test]
fn results_for_jobs_a_host_does_not_hold_change_nothing() {
    // A foreign client with the right token claims results for jobs it was
    // never leased, all through a study that a real host runs: the study's
    // outputs are the local run's bit for bit.
    require_mount_namespaces();
    let dir = tempfile::tempdir().expect("temp dir");
    let reference = dir.path().join("reference");
    run_local_reference(&reference);
    let out = dir.path().join("forged");
    let (study, id, endpoint, token_file) = listening_study(&out);
    let token = std::fs::read_to_string(&token_file).expect("token");
    let stop = std::sync::atomic::AtomicBool::new(false);
    let (answered, (status, said)) = std::thread::scope(|scope| {
        let forger = scope.spawn(|| forge_results(&endpoint, token.trim(), &stop));
        // The forger's first results arrive before any job is leased.
        std::thread::sleep(Duration::from_millis(300));
        let host = Host::start(&endpoint, &token_file, 2, &[]).finish();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        (forger.join().expect("the forger ends"), host)
    });
    assert!(status.success(), "the host failed: {said}");
    assert!(answered > 0, "the forged results never reached the study");
    assert_study_succeeded(study, &id);
    assert_same_outputs(&reference, &out, "a study sent forged results");
}

/// Runs `railopt ARGS` and expects a failure whose stderr names `reason`.
fn refused(args: &[&str], file: Option<&Path>, reason: &str) {
    let mut command = railopt();
    command.args(args);
    if let Some(file) = file {
        command.arg(file);
    }
    let out = command.output().expect("runs");
    assert!(!out.status.success(), "{args:?} succeeded");
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains(reason), "{args:?}: {said}");
}

#[test]
fn bad_host_and_listen_arguments_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    refused(
        &["study", "--workers", "0", "--out"],
        Some(&out),
        "0 only with --listen",
    );
    let garbage = dir.path().join("token");
    std::fs::write(&garbage, "not a token\n").expect("write");
    refused(
        &["host", "--connect", "tcp/127.0.0.1:1", "--token-file"],
        Some(&garbage),
        "holds no study token",
    );
    let token = dir.path().join("good-token");
    std::fs::write(&token, "0123456789abcdef0123456789abcdef\n").expect("write");
    refused(
        &["host", "--connect", "udp/127.0.0.1:1", "--token-file"],
        Some(&token),
        "neither a TCP nor a TLS endpoint",
    );
    refused(
        &["host", "--connect", "tls/127.0.0.1:1", "--token-file"],
        Some(&token),
        "needs --tls-dir",
    );
    let out_arg = out.display().to_string();
    refused(
        &[
            "study",
            "--out",
            &out_arg,
            "--listen",
            "tcp/127.0.0.1:1",
            "--tls-dir",
        ],
        Some(dir.path()),
        "use tls/",
    );
    assert!(!out.exists(), "a refused endpoint writes nothing");
}
