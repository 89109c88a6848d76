//! Process-level tests of the `railopt` subcommands `simulate`, `frf`,
//! `sperling`, `track`, `doe`, `fit`, `predict` and `taguchi`: the real
//! binary, its exit status, its standard streams and the files it writes.
//!
//! Expected figures come from closed forms, independent computations in this
//! file, the reference facts of the project and the paper's printed tables
//! (the committed copy, `nodes/analysis/tests/data/paper-tables.json`),
//! never from the implementation's own output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// Runs `railopt` with `args` in `dir`.
fn railopt_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_railopt"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("railopt starts")
}

/// Runs `railopt` in the system temp dir (for commands that write no file).
fn railopt(args: &[&str]) -> Output {
    railopt_in(&std::env::temp_dir(), args)
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Standard output of a run that must succeed.
fn stdout_ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "railopt failed ({:?}): {}",
        out.status,
        stderr_of(out)
    );
    String::from_utf8(out.stdout.clone()).expect("UTF-8 output")
}

fn json_ok(out: &Output) -> Value {
    let text = stdout_ok(out);
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

fn ints(v: &Value) -> Vec<usize> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| {
            x.as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .unwrap_or_else(|| panic!("not an integer: {x}"))
        })
        .collect()
}

fn int_rows(v: &Value) -> Vec<Vec<usize>> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(ints)
        .collect()
}

/// A runtime error: non-zero exit, exactly one `railopt: error:` line on
/// stderr that contains every needle, nothing on stdout, no panic.
fn assert_clean_failure(out: &Output, needles: &[&str]) {
    let err = stderr_of(out);
    assert!(!out.status.success(), "expected a failure, stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(err.lines().count(), 1, "one-line error expected: {err:?}");
    assert!(err.starts_with("railopt: error: "), "{err}");
    for needle in needles {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    assert!(out.stdout.is_empty(), "stdout on failure: {:?}", out.stdout);
}

/// An argument error found by the parser: exit status 2 and, like every
/// other error, exactly one `railopt: error:` line containing every needle.
fn assert_usage_error(out: &Output, needles: &[&str]) {
    let err = stderr_of(out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(err.lines().count(), 1, "one-line error expected: {err:?}");
    assert!(err.starts_with("railopt: error: "), "{err}");
    for needle in needles {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    assert!(out.stdout.is_empty(), "stdout on failure: {:?}", out.stdout);
}

fn scratch() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn entries(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("dir entry").path())
        .collect()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write scratch file");
    path
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// The committed copy of the paper's tables.
fn paper_tables() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../nodes/analysis/tests/data/paper-tables.json");
    let text = std::fs::read_to_string(&path).expect("paper tables");
    serde_json::from_str(&text).expect("paper tables are JSON")
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

mod simulate {
    use super::*;

    fn simulate(extra: &[&str]) -> Value {
        let mut args = vec!["simulate", "--json"];
        args.extend_from_slice(extra);
        json_ok(&railopt(&args))
    }

    #[test]
    fn json_has_the_contract_fields_and_w_is_the_worse_bogie() {
        let v = simulate(&[]);
        for key in [
            "w",
            "w_front",
            "w_rear",
            "w_centre",
            "rms_front_m_s2",
            "rms_centre_m_s2",
            "rms_rear_m_s2",
        ] {
            let x = num(&v, key);
            assert!(x.is_finite() && x > 0.0, "{key} = {x}");
        }
        let (w, front, rear) = (num(&v, "w"), num(&v, "w_front"), num(&v, "w_rear"));
        assert_eq!(w, front.max(rear));
        // Scale check of the reference: W of this car on high-interference
        // track at 300 km/h lies roughly in 2.0–2.9; outside 1.5–3.5 is a
        // unit error.
        assert!((1.5..3.5).contains(&w), "W = {w}");
        // Defaults of the contract: Table 1 vehicle, 300 km/h, straight, empty.
        assert_eq!(num(&v, "speed_kmh"), 300.0);
        assert_eq!(v["load"], "no");
        assert!(v["radius_m"].is_null());
        // The text form carries the same W.
        let text = stdout_ok(&railopt(&["simulate"]));
        assert!(text.contains(&format!("W = {w:.4}")), "{text}");
    }

    #[test]
    fn time_and_frequency_solvers_agree_on_straight_track() {
        let time = simulate(&["--straight", "--solver", "time"]);
        let freq = simulate(&["--straight", "--solver", "freq"]);
        assert_eq!(time["solver"], "time");
        assert_eq!(freq["solver"], "freq");
        for key in ["w", "w_front", "w_rear", "w_centre"] {
            let (a, b) = (num(&time, key), num(&freq, key));
            assert!(rel(a, b) < 0.01, "{key}: time {a}, freq {b}");
        }
        for key in ["rms_front_m_s2", "rms_rear_m_s2"] {
            let (a, b) = (num(&time, key), num(&freq, key));
            assert!(rel(a, b) < 0.01, "{key}: time {a}, freq {b}");
        }
    }

    #[test]
    fn the_seed_changes_the_track_and_repeats_exactly() {
        let one = railopt(&["simulate", "--json", "--solver", "freq", "--seed", "7"]);
        let again = railopt(&["simulate", "--json", "--solver", "freq", "--seed", "7"]);
        let other = railopt(&["simulate", "--json", "--solver", "freq", "--seed", "8"]);
        assert_eq!(stdout_ok(&one), stdout_ok(&again));
        let (a, b) = (json_ok(&one), json_ok(&other));
        assert_ne!(num(&a, "w"), num(&b, "w"));
        assert_eq!(num(&a, "seed"), 7.0);
    }

    #[test]
    fn a_full_car_rides_better_than_an_empty_one() {
        // The model's documented trend at the default speed: a heavier car
        // body on the same air springs has a lower natural frequency and a
        // lower floor acceleration.
        let empty = simulate(&["--solver", "freq", "--load", "no"]);
        let half = simulate(&["--solver", "freq", "--load", "half"]);
        let full = simulate(&["--solver", "freq", "--load", "full"]);
        let (e, h, f) = (num(&empty, "w"), num(&half, "w"), num(&full, "w"));
        assert!(f < h && h < e, "W no {e}, half {h}, full {f}");
        assert_eq!(full["load"], "full");
    }

    #[test]
    fn curves_and_the_flexible_body_are_honoured() {
        let straight = simulate(&[]);
        let curve = simulate(&["--radius", "7000"]);
        assert_eq!(num(&curve, "radius_m"), 7000.0);
        assert_ne!(num(&curve, "w"), num(&straight, "w"));
        let flexible = simulate(&["--model", "flexible", "--solver", "freq"]);
        assert_eq!(flexible["model"], "flexible");
        let w = num(&flexible, "w");
        assert!(w.is_finite() && w != num(&straight, "w"), "{w}");
    }

    #[test]
    fn history_csv_matches_the_json_and_the_sperling_command() {
        let dir = scratch();
        let history = dir.path().join("history.csv");
        let v = json_ok(&railopt_in(
            dir.path(),
            &["simulate", "--json", "--write-history", "history.csv"],
        ));
        let text = std::fs::read_to_string(&history).expect("history written");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("time_s,front_m_s2,centre_m_s2,rear_m_s2")
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|x| x.parse().expect("number"))
                    .collect::<Vec<f64>>()
            })
            .collect();
        // The default record is 20 s (7 whole 5 s windows at 50 % overlap)
        // at 200 Hz, whatever the speed.
        let duration = 20.0;
        let rate = 200.0;
        assert_eq!(num(&v, "sample_rate_hz"), rate);
        assert!(rel(num(&v, "record_s"), duration) < 1e-12);
        assert_eq!(rows.len(), (duration * rate).round() as usize);
        let windows = v
            .get("window_w_front")
            .and_then(|w| w.as_array())
            .map(Vec::len);
        assert_eq!(windows, Some(7));
        assert!(rows.iter().all(|r| r.len() == 4));
        for (i, r) in rows.iter().enumerate() {
            assert!((r[0] - i as f64 / rate).abs() < 1e-9, "time of row {i}");
        }
        let rms =
            |c: usize| (rows.iter().map(|r| r[c] * r[c]).sum::<f64>() / rows.len() as f64).sqrt();
        assert!(rel(rms(1), num(&v, "rms_front_m_s2")) < 1e-9);
        assert!(rel(rms(2), num(&v, "rms_centre_m_s2")) < 1e-9);
        assert!(rel(rms(3), num(&v, "rms_rear_m_s2")) < 1e-9);
        // The recorded front signal through `railopt sperling` (same default
        // ride settings) gives the run's front W.
        let front: String = rows.iter().map(|r| format!("{}\n", r[1])).collect();
        let signal = write(dir.path(), "front.csv", &format!("front_m_s2\n{front}"));
        let s = json_ok(&railopt(&[
            "sperling",
            "--input",
            path_str(&signal),
            "--rate",
            "200",
            "--json",
        ]));
        assert!(rel(num(&s, "w"), num(&v, "w_front")) < 1e-9);
        // Only the two files: no temporary left behind.
        assert_eq!(entries(dir.path()).len(), 2);
    }

    #[test]
    fn bad_input_fails_cleanly_and_writes_no_history() {
        let cases: [(&[&str], &[&str]); 6] = [
            (&["--kpz", "-1"], &["suspension.kpz_kn_per_m", "-1"]),
            (&["--csz", "inf"], &["suspension.csz_kns_per_m"]),
            (&["--speed", "nan"], &["condition.speed_kmh", "NaN"]),
            (&["--speed", "0"], &["condition.speed_kmh"]),
            (&["--radius", "0"], &["condition.radius_m"]),
            (
                &["--solver", "freq", "--radius", "7000"],
                &["frequency-domain solver", "radius 7000"],
            ),
        ];
        for (flags, needles) in cases {
            let dir = scratch();
            let mut args = vec!["simulate", "--json", "--write-history", "h.csv"];
            args.extend_from_slice(flags);
            let out = railopt_in(dir.path(), &args);
            assert_clean_failure(&out, needles);
            assert!(entries(dir.path()).is_empty(), "{flags:?} left a file");
        }
        let usage: [(&[&str], &[&str]); 3] = [
            (&["--load", "heavy"], &["--load", "heavy"]),
            (&["--solver", "fast"], &["--solver", "fast"]),
            (
                &["--radius", "7000", "--straight"],
                &["--radius", "--straight"],
            ),
        ];
        for (flags, needles) in usage {
            let dir = scratch();
            let mut args = vec!["simulate", "--json", "--write-history", "h.csv"];
            args.extend_from_slice(flags);
            let out = railopt_in(dir.path(), &args);
            assert_usage_error(&out, needles);
            assert!(entries(dir.path()).is_empty(), "{flags:?} left a file");
        }
        // An unwritable history path: an error naming it, nothing written.
        let dir = scratch();
        let out = railopt_in(
            dir.path(),
            &[
                "simulate",
                "--solver",
                "freq",
                "--write-history",
                "no/such/h.csv",
            ],
        );
        assert_clean_failure(&out, &["no/such/h.csv"]);
        assert!(entries(dir.path()).is_empty());
    }
}

mod frf {
    use super::*;

    /// Minimal complex arithmetic for the closed form below.
    #[derive(Clone, Copy, Debug)]
    struct C(f64, f64);

    impl C {
        fn real(x: f64) -> Self {
            C(x, 0.0)
        }
        fn cis(phi: f64) -> Self {
            C(phi.cos(), phi.sin())
        }
        fn abs(self) -> f64 {
            self.0.hypot(self.1)
        }
    }
    impl std::ops::Add for C {
        type Output = C;
        fn add(self, o: C) -> C {
            C(self.0 + o.0, self.1 + o.1)
        }
    }
    impl std::ops::Sub for C {
        type Output = C;
        fn sub(self, o: C) -> C {
            C(self.0 - o.0, self.1 - o.1)
        }
    }
    impl std::ops::Mul for C {
        type Output = C;
        fn mul(self, o: C) -> C {
            C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
        }
    }
    impl std::ops::Div for C {
        type Output = C;
        fn div(self, o: C) -> C {
            let d = o.0 * o.0 + o.1 * o.1;
            C(
                (self.0 * o.0 + self.1 * o.1) / d,
                (self.1 * o.0 - self.0 * o.1) / d,
            )
        }
    }

    /// Table 1 in SI units: (M_c, J_c, M_t, l_c, l_t, Kpz, Cpz, Ksz, Csz),
    /// Kpz/Cpz per axle box, Ksz/Csz per air spring / damper.
    fn table1() -> [f64; 9] {
        let t = &paper_tables()["table1_vehicle"];
        [
            num(t, "car_body_mass_t") * 1e3,
            num(t, "car_body_pitch_inertia_t_m2") * 1e3,
            num(t, "bogie_mass_t") * 1e3,
            num(&t["bogie_centre_distance_m"], "value") / 2.0,
            num(t, "wheelbase_m") / 2.0,
            num(t, "kpz_kN_per_m") * 1e3,
            num(t, "cpz_kN_s_per_m") * 1e3,
            num(t, "ksz_kN_per_m") * 1e3,
            num(t, "csz_kN_s_per_m") * 1e3,
        ]
    }

    /// Floor acceleration per unit rail displacement (front, centre, rear on
    /// the centreline) of the rigid car under identical left/right input.
    /// A symmetric car splits exactly into a bounce subsystem (body bounce,
    /// in-phase bogie bounce) driven by the mean of the two bogies' inputs,
    /// and a pitch subsystem (body pitch, anti-phase bogie bounce) driven by
    /// half their difference; roll and bogie pitch stay out of these points.
    fn closed_form(speed_kmh: f64, f: f64) -> [f64; 3] {
        let [mc, jc, mt, lc, lt, kpz, cpz, ksz, csz] = table1();
        let v = speed_kmh / 3.6;
        let w = std::f64::consts::TAU * f;
        let ks = C(2.0 * ksz, 2.0 * w * csz); // one bogie's two air springs
        let kp = C(2.0 * kpz, 2.0 * w * cpz); // one wheelset's two axle boxes
        let u: Vec<C> = [0.0, 2.0 * lt, 2.0 * lc, 2.0 * lc + 2.0 * lt]
            .iter()
            .map(|a| C::cis(-w * a / v))
            .collect();
        let (b1, b2) = (u[0] + u[1], u[2] + u[3]);
        let half = C::real(0.5);
        let (sym, anti) = (half * (b1 + b2), half * (b1 - b2));
        let two = C::real(2.0);
        let bogie = C::real(-w * w * mt) + ks + two * kp;
        // Bounce: (−ω²M_c + 2k_s) z_c − 2k_s z_t = 0, −k_s z_c + bogie z_t = k_p S.
        let a11 = C::real(-w * w * mc) + two * ks;
        let zc = two * ks * kp * sym / (a11 * bogie - two * ks * ks);
        // Pitch: (−ω²J_c + 2l_c²k_s) θ − 2l_c k_s z_a = 0, −l_c k_s θ + bogie z_a = k_p A.
        let lcc = C::real(lc);
        let b11 = C::real(-w * w * jc) + two * lcc * lcc * ks;
        let th = two * lcc * ks * kp * anti / (b11 * bogie - two * lcc * lcc * ks * ks);
        let acc = |z: C| w * w * z.abs();
        [acc(zc + lcc * th), acc(zc), acc(zc - lcc * th)]
    }

    /// Undamped natural frequencies (Hz) of a 2-DOF subsystem
    /// `det(K − λM) = 0` with K = [[k11, k12], [k21, k22]], M = diag(m1, m2).
    fn two_dof(m1: f64, m2: f64, k11: f64, k12: f64, k21: f64, k22: f64) -> [f64; 2] {
        let a = m1 * m2;
        let b = -(m1 * k22 + m2 * k11);
        let c = k11 * k22 - k12 * k21;
        let disc = (b * b - 4.0 * a * c).sqrt();
        let hz = |l: f64| l.sqrt() / std::f64::consts::TAU;
        [hz((-b - disc) / (2.0 * a)), hz((-b + disc) / (2.0 * a))]
    }

    fn frf(args: &[&str]) -> Value {
        let mut all = vec!["frf", "--json"];
        all.extend_from_slice(args);
        json_ok(&railopt(&all))
    }

    #[test]
    fn arrays_follow_the_frequency_grid() {
        let v = frf(&["--speed", "300", "--freq", "0.5:20:0.25"]);
        let freq = nums(&v["freq_hz"]);
        // (20 − 0.5)/0.25 = 78 steps: 79 frequencies, both ends included.
        assert_eq!(freq.len(), 79);
        for (i, f) in freq.iter().enumerate() {
            assert!((f - (0.5 + 0.25 * i as f64)).abs() < 1e-12, "{i}: {f}");
        }
        for key in ["front", "centre", "rear"] {
            let a = nums(&v[key]);
            assert_eq!(a.len(), freq.len(), "{key}");
            assert!(a.iter().all(|x| x.is_finite() && *x >= 0.0), "{key}");
        }
        let one = frf(&["--freq", "2:2:0.5"]);
        assert_eq!(nums(&one["freq_hz"]), vec![2.0]);
    }

    #[test]
    fn rigid_response_matches_the_bounce_pitch_closed_form() {
        for speed in [250.0, 300.0] {
            let v = frf(&["--speed", &speed.to_string(), "--freq", "0.1:30:0.05"]);
            let freq = nums(&v["freq_hz"]);
            for (k, key) in ["front", "centre", "rear"].into_iter().enumerate() {
                let got = nums(&v[key]);
                let want: Vec<f64> = freq.iter().map(|&f| closed_form(speed, f)[k]).collect();
                // Relative to the curve's largest value: the centre has
                // geometric nulls where a pointwise relative error is meaningless.
                let scale = want.iter().copied().fold(0.0, f64::max);
                for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                    assert!(
                        (g - w).abs() < 1e-9 * scale,
                        "{speed} km/h {key} at {} Hz: {g} vs {w}",
                        freq[i]
                    );
                }
            }
        }
    }

    #[test]
    fn quasi_static_limit_and_geometric_filters() {
        // Far below every mode the car follows the rail: |a/z| → ω².
        let v = frf(&["--freq", "0.005:0.005:1"]);
        let w2 = (std::f64::consts::TAU * 0.005f64).powi(2);
        for key in ["front", "centre", "rear"] {
            let r = nums(&v[key])[0] / w2;
            assert!((r - 1.0).abs() < 1e-3, "{key}: {r}");
        }
        // At f = v/(4 l_c) the two bogies' inputs are in anti-phase, so the
        // centre (bounce only) is still — for the flexible body too, whose
        // first bending mode is symmetric.
        let [.., lc, _, _, _, _, _] = table1();
        let speed = 250.0;
        let f0 = speed / 3.6 / (4.0 * lc);
        for model in ["rigid", "flexible"] {
            let grid = format!("{}:{}:{}", f0 - 0.5, f0 + 0.5, 0.5);
            let v = frf(&["--speed", "250", "--model", model, "--freq", &grid]);
            let centre = nums(&v["centre"]);
            assert_eq!(centre.len(), 3, "{model}");
            assert!(
                centre[1] < 1e-9 * centre[0].max(centre[2]),
                "{model}: {centre:?}"
            );
        }
        // At f = v/(2 l_c) they are in phase: no pitch, front = centre = rear.
        let f1 = speed / 3.6 / (2.0 * lc);
        let v = frf(&["--speed", "250", "--freq", &format!("{f1}:{f1}:1")]);
        let (front, centre, rear) = (
            nums(&v["front"])[0],
            nums(&v["centre"])[0],
            nums(&v["rear"])[0],
        );
        assert!(rel(front, centre) < 1e-9 && rel(rear, centre) < 1e-9);
    }

    #[test]
    fn body_modes_match_the_simulators_natural_frequencies() {
        let [mc, jc, mt, lc, _, kpz, _, ksz, _] = table1();
        let (ks, kp) = (2.0 * ksz, 2.0 * kpz);
        let bounce = two_dof(mc, mt, 2.0 * ks, -2.0 * ks, -ks, ks + 2.0 * kp);
        let pitch = two_dof(
            jc,
            mt,
            2.0 * lc * lc * ks,
            -2.0 * lc * ks,
            -lc * ks,
            ks + 2.0 * kp,
        );
        // The reference's figures for this reading of Table 1.
        assert!((bounce[0] - 0.67).abs() < 0.01, "body bounce {}", bounce[0]);
        assert!((pitch[0] - 0.86).abs() < 0.01, "body pitch {}", pitch[0]);
        let checked = railopt_simulator::SimulationCase::default()
            .check()
            .expect("default case");
        let model_hz = checked.model().natural_frequencies_hz();
        for f in bounce.iter().chain(&pitch) {
            assert!(
                model_hz.iter().any(|m| rel(*m, *f) < 1e-9),
                "{f} Hz not among {model_hz:?}"
            );
        }
        // The heavily damped body (ζ ≈ 0.6 on the air-spring dampers) shows
        // its bounce in the displacement transmissibility |a/z|/ω², whose
        // peak lies below the undamped frequency, as for any damped
        // base-excited oscillator.
        let v = frf(&["--speed", "300", "--freq", "0.2:3:0.01"]);
        let freq = nums(&v["freq_hz"]);
        let centre = nums(&v["centre"]);
        let transmissibility: Vec<f64> = freq
            .iter()
            .zip(&centre)
            .map(|(f, a)| a / (std::f64::consts::TAU * f).powi(2))
            .collect();
        let peak = (0..freq.len())
            .max_by(|&i, &j| transmissibility[i].total_cmp(&transmissibility[j]))
            .map(|i| freq[i])
            .expect("non-empty");
        assert!(
            peak < bounce[0] && peak > 0.6 * bounce[0],
            "peak {peak} Hz vs bounce {} Hz",
            bounce[0]
        );
    }

    #[test]
    fn bad_frequency_ranges_fail_cleanly() {
        let cases: [(&str, &[&str]); 7] = [
            ("3:1:0.1", &["STOP", "START"]),
            ("1:3:0", &["STEP"]),
            ("1:3:-0.1", &["STEP"]),
            ("1:3", &["START:STOP:STEP"]),
            ("a:3:0.1", &["START", "not a number"]),
            ("0:3:0.1", &["START"]),
            ("0.001:1000:0.000001", &["frequencies"]),
        ];
        for (grid, needles) in cases {
            assert_clean_failure(&railopt(&["frf", "--json", "--freq", grid]), needles);
        }
        assert_clean_failure(
            &railopt(&["frf", "--speed", "-5", "--freq", "1:2:0.5"]),
            &["speed"],
        );
    }
}

mod sperling {
    use super::*;

    /// Sperling frequency weighting F(f), vertical (reference facts).
    fn weighting(f: f64) -> f64 {
        if f < 5.9 {
            0.325 * f * f
        } else if f < 20.0 {
            400.0 / (f * f)
        } else {
            1.0
        }
    }

    /// W of one harmonic, A in m/s²: 0.896 (A³ F(f)/f)^0.1 with A in cm/s².
    fn closed_form(a_m_s2: f64, f: f64) -> f64 {
        let a = 100.0 * a_m_s2;
        0.896 * (a.powi(3) * weighting(f) / f).powf(0.1)
    }

    /// Forstberg's filter method for one harmonic: 4.42 (B(f) A/√2)^0.3.
    fn filter_closed_form(a_m_s2: f64, f: f64) -> f64 {
        let f2 = f * f;
        let num = 1.911 * f2 + (0.25 * f2).powi(2);
        let den = (1.0 - 0.277 * f2).powi(2) + (1.563 * f - 0.0368 * f2 * f).powi(2);
        let b = 0.588 * (num / den).sqrt();
        4.42 * (b * a_m_s2 / std::f64::consts::SQRT_2).powf(0.3)
    }

    /// A sine of amplitude `a` at `f` Hz, `seconds` long at `rate`, with a header.
    fn sine_csv(dir: &Path, a: f64, f: f64, rate: f64, seconds: f64) -> PathBuf {
        let n = (seconds * rate) as usize;
        let mut text = String::from("acceleration_m_s2\n");
        for i in 0..n {
            let t = i as f64 / rate;
            text.push_str(&format!("{}\n", a * (std::f64::consts::TAU * f * t).sin()));
        }
        write(dir, "sine.csv", &text)
    }

    fn w_of(path: &Path, extra: &[&str]) -> Value {
        let mut args = vec![
            "sperling",
            "--input",
            path_str(path),
            "--rate",
            "200",
            "--json",
        ];
        args.extend_from_slice(extra);
        json_ok(&railopt(&args))
    }

    #[test]
    fn on_bin_sine_with_rectangular_window_is_the_closed_form() {
        let dir = scratch();
        // 5 s windows at 200 Hz: bins every 0.2 Hz; 2, 8 and 25 Hz sit on
        // bins and cover the three branches of F(f).
        for (a, f) in [(0.5, 2.0), (0.3, 8.0), (0.2, 25.0)] {
            let path = sine_csv(dir.path(), a, f, 200.0, 20.0);
            let v = w_of(&path, &["--window", "rect"]);
            let want = closed_form(a, f);
            assert!(
                rel(num(&v, "w"), want) < 1e-3,
                "{f} Hz: {} vs {want}",
                v["w"]
            );
            // 20 s, 5 s windows, 50 % overlap: 7 windows, all alike.
            let windows = nums(&v["window_w"]);
            assert_eq!(windows.len(), 7);
            assert!(windows.iter().all(|w| rel(*w, want) < 1e-3));
            // Hann spreads the line over neighbouring bins: about 2 % more.
            let hann = num(&w_of(&path, &[]), "w");
            assert!(
                hann > want && hann < 1.05 * want,
                "{f} Hz hann {hann} vs {want}"
            );
        }
    }

    #[test]
    fn filter_method_agrees_for_a_two_hertz_sine() {
        let dir = scratch();
        let path = sine_csv(dir.path(), 0.5, 2.0, 200.0, 20.0);
        let w = num(&w_of(&path, &["--method", "filter"]), "w");
        assert!(rel(w, filter_closed_form(0.5, 2.0)) < 1e-3, "{w}");
        // The two weightings agree within a few percent at 2 Hz.
        assert!(rel(w, closed_form(0.5, 2.0)) < 0.03, "{w}");
    }

    #[test]
    fn bad_files_fail_cleanly() {
        let dir = scratch();
        let rate = ["--rate", "200"];
        let cases: [(&str, &[&str]); 5] = [
            ("1.0\n2.0\nabc\n3.0\n", &["line 3", "abc", "not a number"]),
            ("", &["too short"]),
            ("header\n", &["too short"]),
            ("1.0\nnan\n2.0\n", &["not finite"]),
            ("1.0,2.0\n", &["one column"]),
        ];
        for (i, (text, needles)) in cases.into_iter().enumerate() {
            let path = write(dir.path(), &format!("bad{i}.csv"), text);
            let mut args = vec!["sperling", "--input", path_str(&path)];
            args.extend_from_slice(&rate);
            assert_clean_failure(&railopt(&args), needles);
        }
        let missing = dir.path().join("missing.csv");
        assert_clean_failure(
            &railopt(&["sperling", "--input", path_str(&missing), "--rate", "200"]),
            &["cannot read", "missing.csv"],
        );
        let ok = sine_csv(dir.path(), 0.5, 2.0, 200.0, 10.0);
        for bad_rate in ["0", "-5", "50"] {
            assert_clean_failure(
                &railopt(&["sperling", "--input", path_str(&ok), "--rate", bad_rate]),
                &["rate_hz"],
            );
        }
    }
}

mod track {
    use super::*;
    use railopt_simulator::Spectrum;
    use railopt_simulator::track::{OMEGA_C, OMEGA_R, OMEGA_S, cross_level_psd, vertical_psd};

    struct Profile {
        header: String,
        rows: Vec<[f64; 3]>,
    }

    fn track(args: &[&str]) -> (String, Profile) {
        let mut all = vec!["track"];
        all.extend_from_slice(args);
        let text = stdout_ok(&railopt(&all));
        let mut lines = text.lines();
        let header = lines.next().unwrap_or_default().to_owned();
        let rows = lines
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
                [v[0], v[1], v[2]]
            })
            .collect();
        (text, Profile { header, rows })
    }

    fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        let inner: f64 = (1..n)
            .map(|i| f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 })
            .sum();
        (f(a) + f(b) + inner) * h / 3.0
    }

    fn variance(x: impl Iterator<Item = f64> + Clone) -> f64 {
        let n = x.clone().count() as f64;
        let mean = x.clone().sum::<f64>() / n;
        x.map(|v| (v - mean).powi(2)).sum::<f64>() / n
    }

    #[test]
    fn csv_layout_and_row_count() {
        // The profile is periodic with the section length: positions 0, step,
        // … below the length, i.e. ceil(length/step) rows, no closing row.
        for (step, rows) in [("0.25", 400), ("0.3", 334)] {
            let (_, p) = track(&[
                "--length",
                "100",
                "--max-wavelength",
                "80",
                "--step",
                step,
                "--seed",
                "3",
            ]);
            assert_eq!(p.header, "position_m,left_m,right_m");
            assert_eq!(p.rows.len(), rows, "step {step}");
            let step: f64 = step.parse().expect("number");
            for (i, r) in p.rows.iter().enumerate() {
                assert!((r[0] - i as f64 * step).abs() < 1e-9);
                assert!(r[1].is_finite() && r[2].is_finite());
            }
            assert!(p.rows.last().map_or(0.0, |r| r[0]) < 100.0);
        }
    }

    #[test]
    fn a_quality_of_two_doubles_every_point_of_the_same_track() {
        // Doubling is exact in binary floating point, and the phases (the
        // track's shape) do not depend on the quality.
        let args = [
            "--length",
            "500",
            "--max-wavelength",
            "200",
            "--step",
            "0.5",
        ];
        let (_, given) = track(&args);
        let mut rough_args = args.to_vec();
        rough_args.extend(["--quality", "2"]);
        let (_, rough) = track(&rough_args);
        assert_eq!(rough.rows.len(), given.rows.len());
        for (r, g) in rough.rows.iter().zip(&given.rows) {
            assert_eq!(r[0], g[0]);
            assert_eq!(r[1], 2.0 * g[1]);
            assert_eq!(r[2], 2.0 * g[2]);
        }
        assert_usage_error_or_refusal(&railopt(&["track", "--quality", "0"]), "quality");
    }

    /// A bad value is refused (as a usage error or a refusal), naming `what`.
    fn assert_usage_error_or_refusal(out: &Output, what: &str) {
        assert!(!out.status.success());
        assert!(stderr_of(out).contains(what), "{}", stderr_of(out));
    }

    #[test]
    fn the_default_band_is_the_study_s() {
        // `railopt track` with no band flags draws the very profile of the
        // study's default track settings.
        let (_, p) = track(&["--step", "0.5"]);
        let settings = railopt_simulator::TrackSettings::default();
        let b = railopt_simulator::VehicleParams::default().contact_semi_spacing_m;
        let expected = railopt_simulator::track::generate(&settings, b, 0.5).expect("track");
        assert_eq!(p.rows.len(), expected.position_m.len());
        for (row, i) in p.rows.iter().zip(0..) {
            assert_eq!(row[1], expected.left_m[i]);
            assert_eq!(row[2], expected.right_m[i]);
        }
        assert_eq!(settings.max_wavelength_m, 200.0);
    }

    #[test]
    fn a_closed_output_ends_the_track_quietly() {
        // `railopt track | head -1`: the reader goes after one line.
        use std::io::Read;
        let mut child = Command::new(env!("CARGO_BIN_EXE_railopt"))
            .args(["track", "--length", "20000", "--step", "0.01"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("railopt track starts");
        let mut stdout = child.stdout.take().expect("stdout");
        let mut first = [0_u8; 64];
        stdout.read_exact(&mut first).expect("the header arrives");
        drop(stdout);
        let output = child.wait_with_output().expect("railopt track ends");
        assert!(
            output.status.success(),
            "{:?}: {}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            output.stderr.is_empty(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }

    #[test]
    fn the_seed_decides_the_track() {
        let args = |seed: &'static str| ["--length", "200", "--step", "0.5", "--seed", seed];
        let (a, _) = track(&args("11"));
        let (b, _) = track(&args("11"));
        let (c, _) = track(&args("12"));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.lines().count(), c.lines().count());
    }

    #[test]
    fn realised_variance_matches_the_spectrum_integral() {
        let (lo, hi) = (std::f64::consts::TAU / 80.0, std::f64::consts::TAU / 1.0);
        let b = 0.75;
        // The reference's spectra, written out here, against the crate's.
        let a_v = 1.080e-6;
        let s_v = |w: f64| {
            a_v * OMEGA_C.powi(2) / ((w * w + OMEGA_R.powi(2)) * (w * w + OMEGA_C.powi(2)))
        };
        let s_c = |w: f64| s_v(w) * w * w / (b * b * (w * w + OMEGA_S.powi(2)));
        for w in [0.05, 0.3, 1.0, 4.0] {
            assert!(rel(vertical_psd(Spectrum::GermanHigh, w), s_v(w)) < 1e-12);
            assert!(rel(cross_level_psd(Spectrum::GermanHigh, w, b), s_c(w)) < 1e-12);
        }
        // ∫S_v by partial fractions, and by Simpson on the crate's PSD.
        let antiderivative = |w: f64| {
            a_v * OMEGA_C.powi(2) / (OMEGA_C.powi(2) - OMEGA_R.powi(2))
                * ((w / OMEGA_R).atan() / OMEGA_R - (w / OMEGA_C).atan() / OMEGA_C)
        };
        let exact = antiderivative(hi) - antiderivative(lo);
        let sigma2_v = simpson(|w| vertical_psd(Spectrum::GermanHigh, w), lo, hi, 20_000);
        assert!(rel(sigma2_v, exact) < 1e-6, "{sigma2_v} vs {exact}");
        // The reference: σ_v ≈ 3.4 mm for high interference, 1–80 m.
        assert!((sigma2_v.sqrt() - 3.4e-3).abs() < 0.1e-3);
        let sigma2_c = simpson(
            |w| cross_level_psd(Spectrum::GermanHigh, w, b),
            lo,
            hi,
            20_000,
        );

        let (_, p) = track(&[
            "--spectrum",
            "german-high",
            "--length",
            "8000",
            "--max-wavelength",
            "80",
            "--step",
            "0.25",
            "--seed",
            "5",
        ]);
        assert_eq!(p.rows.len(), 32_000);
        let profile = variance(p.rows.iter().map(|r| (r[1] + r[2]) / 2.0));
        let cross = variance(p.rows.iter().map(|r| (r[1] - r[2]) / (2.0 * b)));
        // On a whole period the sample variance is Σ S(Ω_k) ΔΩ exactly: a
        // Riemann sum of the integral, off only by the band edges.
        assert!(rel(profile, sigma2_v) < 0.02, "{profile} vs {sigma2_v}");
        assert!(rel(cross, sigma2_c) < 0.02, "{cross} vs {sigma2_c}");
        // The low-interference spectrum scales by the ratio of A_v.
        let (_, low) = track(&[
            "--spectrum",
            "german-low",
            "--length",
            "8000",
            "--max-wavelength",
            "80",
            "--step",
            "0.25",
            "--seed",
            "5",
        ]);
        let low_profile = variance(low.rows.iter().map(|r| (r[1] + r[2]) / 2.0));
        assert!(rel(low_profile / profile, 4.032e-7 / 1.080e-6) < 1e-9);
    }

    #[test]
    fn bad_settings_fail_cleanly() {
        let cases: [(&[&str], &[&str]); 5] = [
            (&["--step", "0"], &["step_m"]),
            (&["--step", "-1"], &["step_m"]),
            (&["--length", "50"], &["section_length_m", "50"]),
            (&["--length", "nan"], &["section_length_m", "NaN"]),
            (&["--min-wavelength", "250"], &["max_wavelength_m"]),
        ];
        for (flags, needles) in cases {
            let mut args = vec!["track"];
            args.extend_from_slice(flags);
            assert_clean_failure(&railopt(&args), needles);
        }
        assert_usage_error(&railopt(&["track", "--spectrum", "usa-6"]), &["usa-6"]);
    }
}

mod doe {
    use super::*;

    fn doe(args: &[&str]) -> Value {
        let mut all = vec!["doe", "--json"];
        all.extend_from_slice(args);
        json_ok(&railopt(&all))
    }

    /// Runs, and the level of every column, read from a name like `L18(2^1 3^7)`.
    fn parse_name(name: &str) -> (usize, Vec<usize>) {
        let (runs, rest) = name[1..].split_once('(').expect("L<runs>(...)");
        let levels = rest
            .trim_end_matches(')')
            .split(' ')
            .flat_map(|term| {
                let (q, k) = term.split_once('^').expect("q^k");
                let (q, k): (usize, usize) = (q.parse().expect("q"), k.parse().expect("k"));
                std::iter::repeat_n(q, k)
            })
            .collect();
        (runs.parse().expect("runs"), levels)
    }

    /// Every pair of columns shows every level pair equally often (strength 2).
    fn assert_strength_two(name: &str, rows: &[Vec<usize>], levels: &[usize]) {
        for i in 0..levels.len() {
            for j in i + 1..levels.len() {
                let mut count = vec![0usize; levels[i] * levels[j]];
                for r in rows {
                    count[(r[i] - 1) * levels[j] + (r[j] - 1)] += 1;
                }
                let want = rows.len() / (levels[i] * levels[j]);
                assert!(
                    count.iter().all(|&c| c == want),
                    "{name}: columns {} and {} not balanced: {count:?}",
                    i + 1,
                    j + 1
                );
            }
        }
    }

    /// Proportional frequencies: n_ab · N = n_a · n_b for every pair of factors.
    fn assert_proportional(rows: &[Vec<usize>], levels: &[usize]) {
        let n = rows.len();
        for i in 0..levels.len() {
            for j in i + 1..levels.len() {
                for a in 1..=levels[i] {
                    for b in 1..=levels[j] {
                        let na = rows.iter().filter(|r| r[i] == a).count();
                        let nb = rows.iter().filter(|r| r[j] == b).count();
                        let nab = rows.iter().filter(|r| r[i] == a && r[j] == b).count();
                        assert_eq!(nab * n, na * nb, "factors {i},{j} levels {a},{b}");
                    }
                }
            }
        }
    }

    fn check_array(v: &Value) {
        let name = v["name"].as_str().expect("name");
        let (runs, levels) = parse_name(name);
        assert_eq!(ints(&v["levels"]), levels, "{name}");
        assert_eq!(num(v, "runs") as usize, runs, "{name}");
        let rows = int_rows(&v["rows"]);
        assert_eq!(rows.len(), runs, "{name}");
        for r in &rows {
            assert_eq!(r.len(), levels.len(), "{name}");
            assert!(
                r.iter().zip(&levels).all(|(c, q)| (1..=*q).contains(c)),
                "{name}: {r:?}"
            );
        }
        assert_strength_two(name, &rows, &levels);
    }

    #[test]
    fn list_holds_the_standard_arrays_with_their_sizes() {
        let text = stdout_ok(&railopt(&["doe", "--list"]));
        let v = doe(&["--list"]);
        let listed = v.as_array().expect("a list");
        for name in [
            "L4(2^3)",
            "L8(2^7)",
            "L9(3^4)",
            "L12(2^11)",
            "L16(2^15)",
            "L16(4^5)",
            "L18(2^1 3^7)",
            "L25(5^6)",
            "L27(3^13)",
            "L32(2^31)",
            "L32(2^1 4^9)",
            "L36(2^11 3^12)",
            "L64(4^21)",
            "L81(3^40)",
        ] {
            assert!(text.contains(name), "{name} missing from the text list");
            let e = listed
                .iter()
                .find(|e| e["name"] == name)
                .unwrap_or_else(|| panic!("{name} missing from the JSON list"));
            let (runs, levels) = parse_name(name);
            assert_eq!(num(e, "runs") as usize, runs, "{name}");
            assert_eq!(num(e, "columns") as usize, levels.len(), "{name}");
            assert_eq!(ints(&e["levels"]), levels, "{name}");
        }
    }

    #[test]
    fn l27_is_a_strength_two_array_of_thirteen_three_level_columns() {
        let v = doe(&["--array", "L27"]);
        assert_eq!(v["name"], "L27(3^13)");
        assert_eq!(num(&v, "runs"), 27.0);
        assert_eq!(ints(&v["levels"]), vec![3; 13]);
        let rows = int_rows(&v["rows"]);
        assert_eq!(rows.len(), 27);
        assert!(
            rows.iter()
                .all(|r| r.len() == 13 && r.iter().all(|c| (1..=3).contains(c)))
        );
        assert_strength_two("L27", &rows, &[3; 13]);
        // The paper's training design is columns 1–7 of this array (Table 3).
        let tables = paper_tables();
        let table3 = tables["table3_L27_samples"]["rows"]
            .as_array()
            .expect("Table 3 rows");
        assert_eq!(table3.len(), 27);
        for (r, t) in rows.iter().zip(table3) {
            let codes: Vec<usize> = nums(t)[..7].iter().map(|&c| c as usize).collect();
            assert_eq!(&r[..7], codes.as_slice());
        }
    }

    #[test]
    fn every_catalogue_array_is_strength_two() {
        let v = doe(&["--list"]);
        for e in v.as_array().expect("a list") {
            let name = e["name"].as_str().expect("name");
            check_array(&doe(&["--array", name]));
        }
    }

    #[test]
    fn levels_pick_the_smallest_array_with_a_dummy_level() {
        let v = doe(&["--levels", "3,4,4"]);
        // Two 4-level factors balanced against each other need a multiple
        // of 16 runs: 16 is the least possible.
        assert_eq!(num(&v, "runs"), 16.0);
        assert_eq!(v["name"], "L16(4^5)");
        check_array(&v);
        let rows = int_rows(&v["rows"]);
        let col_levels = ints(&v["levels"]);
        let assignment = v["assignment"].as_array().expect("assignment");
        assert_eq!(assignment.len(), 3);
        let mut used = Vec::new();
        for (f, a) in assignment.iter().enumerate() {
            assert_eq!(num(a, "factor") as usize, f + 1);
            let cols = ints(&a["columns"]);
            assert_eq!(cols.len(), 1, "no merge needed in L16(4^5)");
            assert!(!used.contains(&cols[0]));
            used.push(cols[0]);
            assert!(col_levels[cols[0] - 1] >= [3, 4, 4][f]);
        }
        let dummy = v["dummy"].as_array().expect("dummy");
        assert_eq!(dummy.len(), 1);
        let d = &dummy[0];
        assert_eq!(num(d, "factor"), 1.0);
        assert_eq!(
            (num(d, "factor_levels"), num(d, "column_levels")),
            (3.0, 4.0)
        );
        let map = ints(&d["map"]);
        assert_eq!(map.len(), 4);
        let mut covered = map.clone();
        covered.sort_unstable();
        covered.dedup();
        assert_eq!(covered, vec![1, 2, 3]);
        // The design rows are the array's columns with the dummy map applied.
        let design = int_rows(&v["design_rows"]);
        assert_eq!(design.len(), 16);
        for (r, d) in rows.iter().zip(&design) {
            assert_eq!(d[0], map[r[used[0] - 1] - 1]);
            assert_eq!(d[1], r[used[1] - 1]);
            assert_eq!(d[2], r[used[2] - 1]);
        }
        assert_proportional(&design, &[3, 4, 4]);
        // Three 2-level factors need 4 runs: L4.
        assert_eq!(doe(&["--levels", "2,2,2"])["name"], "L4(2^3)");
    }

    #[test]
    fn crossed_design_is_the_studys_sixteen_by_sixteen() {
        let v = doe(&["--crossed"]);
        let tables = paper_tables();
        let inner = &v["inner"];
        let outer = &v["outer"];
        assert_eq!((num(inner, "runs"), num(outer, "runs")), (16.0, 16.0));
        assert_eq!(num(&v, "runs"), 256.0);
        // Inner array: Table 5's L16(4^4), in Table 4's units.
        assert_eq!(
            int_rows(&inner["rows"]),
            int_rows(&tables["table5_crossed"]["inner_rows"])
        );
        let control = &tables["table4_robust_levels"]["control"];
        let inner_factors = inner["factors"].as_array().expect("factors");
        for (f, key) in inner_factors.iter().zip([
            "kpz_kN_per_m",
            "cpz_kN_s_per_m",
            "ksz_kN_per_m",
            "csz_kN_s_per_m",
        ]) {
            let values: Vec<f64> = f["levels"]
                .as_array()
                .expect("levels")
                .iter()
                .map(|l| num(l, "value"))
                .collect();
            assert_eq!(values, nums(&control[key]), "{key}");
        }
        // Outer array: load (3 levels by a dummy level), speed, radius; every
        // pair proportionally balanced (the paper's printed one is not).
        let outer_names: Vec<&str> = outer["factors"]
            .as_array()
            .expect("factors")
            .iter()
            .map(|f| f["name"].as_str().expect("name"))
            .collect();
        assert_eq!(outer_names, ["load", "speed", "radius"]);
        assert_proportional(&int_rows(&outer["rows"]), &[3, 4, 4]);
        // Every inner run under every outer run, once, with the values of both.
        let combos = v["combinations"].as_array().expect("combinations");
        assert_eq!(combos.len(), 256);
        let mut seen = std::collections::BTreeSet::new();
        let inner_values = inner["values"].as_array().expect("values");
        let outer_values = outer["values"].as_array().expect("values");
        let names = ["kpz", "cpz", "ksz", "csz"];
        for c in combos {
            let (i, o) = (num(c, "inner") as usize, num(c, "outer") as usize);
            assert!(seen.insert((i, o)));
            let iv = nums(&inner_values[i - 1]);
            let ov = nums(&outer_values[o - 1]);
            for (k, n) in names.iter().enumerate() {
                assert_eq!(num(&c["values"], n), iv[k]);
            }
            for (k, n) in outer_names.iter().enumerate() {
                assert_eq!(num(&c["values"], n), ov[k]);
            }
        }
    }

    #[test]
    fn impossible_requests_fail_cleanly() {
        assert_clean_failure(&railopt(&["doe", "--array", "L7"]), &["L7", "L27(3^13)"]);
        assert_clean_failure(&railopt(&["doe", "--levels", "3,0"]), &["levels", "0"]);
        assert_clean_failure(&railopt(&["doe", "--levels", "11"]), &["11"]);
        assert_usage_error(&railopt(&["doe", "--levels", "3,x"]), &["--levels"]);
        assert_usage_error(&railopt(&["doe"]), &[]);
    }
}

mod fit_predict {
    use super::*;

    /// The smooth function sampled: w = 1 + sin a + b²/4 + c²/100.
    fn truth(x: &[f64]) -> f64 {
        1.0 + x[0].sin() + x[1] * x[1] / 4.0 + x[2] * x[2] / 100.0
    }

    /// Box: a ∈ [0, 1], b ∈ [1, 3], c ∈ [0, 10].
    fn grid_point(i: usize, j: usize, k: usize) -> [f64; 3] {
        [
            i as f64 / 3.0,
            1.0 + 2.0 * j as f64 / 3.0,
            10.0 * k as f64 / 3.0,
        ]
    }

    fn csv(points: &[[f64; 3]], with_w: bool) -> String {
        let mut text = String::from(if with_w { "a,b,c,w\n" } else { "a,b,c\n" });
        for p in points {
            text.push_str(&format!("{},{},{}", p[0], p[1], p[2]));
            if with_w {
                text.push_str(&format!(",{}", truth(p)));
            }
            text.push('\n');
        }
        text
    }

    fn grid() -> Vec<[f64; 3]> {
        let mut points = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    points.push(grid_point(i, j, k));
                }
            }
        }
        points
    }

    /// Halton points (bases 2, 3, 5) inside the box, off the grid.
    fn halton(n: usize) -> Vec<[f64; 3]> {
        let radical = |mut i: usize, base: usize| {
            let (mut f, mut r) = (1.0, 0.0);
            while i > 0 {
                f /= base as f64;
                r += f * (i % base) as f64;
                i /= base;
            }
            r
        };
        (1..=n)
            .map(|i| {
                [
                    radical(i, 2),
                    1.0 + 2.0 * radical(i, 3),
                    10.0 * radical(i, 5),
                ]
            })
            .collect()
    }

    /// Parses `predict` output: (header, rows of (point, prediction, extrapolated)).
    fn predictions(text: &str) -> (String, Vec<(Vec<f64>, f64, bool)>) {
        let mut lines = text.lines();
        let header = lines.next().unwrap_or_default().to_owned();
        let rows = lines
            .map(|l| {
                let cells: Vec<&str> = l.split(',').collect();
                let x = cells[..3].iter().map(|c| c.parse().expect("x")).collect();
                let p = cells[3].parse().expect("prediction");
                let e = cells[4].parse().expect("flag");
                (x, p, e)
            })
            .collect();
        (header, rows)
    }

    #[test]
    fn fit_reports_honest_metrics_and_predict_interpolates() {
        let dir = scratch();
        let samples = write(dir.path(), "samples.csv", &csv(&grid(), true));
        let v = json_ok(&railopt_in(
            dir.path(),
            &[
                "fit",
                "--input",
                path_str(&samples),
                "--out",
                "model.json",
                "--json",
            ],
        ));
        assert_eq!(num(&v, "n"), 64.0);
        assert_eq!(v["factors"], serde_json::json!(["a", "b", "c"]));
        assert_eq!(nums(&v["lower"]), vec![0.0, 1.0, 0.0]);
        assert_eq!(nums(&v["upper"]), vec![1.0, 3.0, 10.0]);
        let m = &v["metrics"];
        let (rmse, q2) = (num(m, "loo_rmse"), num(m, "loo_q2"));
        // The function spans about 3 units over the box.
        assert!(rmse < 0.01, "LOO RMSE {rmse}");
        assert!(q2 > 0.999 && q2 <= 1.0, "LOO Q² {q2}");
        assert!(num(m, "loo_max_abs") >= rmse);
        assert_eq!(nums(&m["loo_residuals"]).len(), 64);
        assert!(num(m, "condition_number") >= 1.0);
        assert!(m["holdout"].is_null());
        // No R² on the training points anywhere.
        assert!(m.get("r2").is_none() && v.get("r2").is_none());
        let model = dir.path().join("model.json");
        assert!(model.exists());

        // On the training points (a `w` column is allowed and ignored).
        let out = railopt(&[
            "predict",
            "--model",
            path_str(&model),
            "--input",
            path_str(&samples),
        ]);
        let (header, rows) = predictions(&stdout_ok(&out));
        assert_eq!(header, "a,b,c,prediction,extrapolated");
        assert_eq!(rows.len(), 64);
        for (p, (x, pred, extrapolated)) in grid().iter().zip(&rows) {
            assert_eq!(x.as_slice(), p.as_slice());
            assert!(
                (pred - truth(p)).abs() < 1e-8,
                "{p:?}: {pred} vs {}",
                truth(p)
            );
            assert!(!extrapolated, "{p:?}");
        }
        assert!(out.stderr.is_empty(), "{}", stderr_of(&out));

        // Inside the box off the grid: close; outside: flagged.
        let points = [[0.5, 2.0, 5.0], [2.0, 2.0, 5.0], [0.5, 0.5, 5.0]];
        let input = write(dir.path(), "points.csv", &csv(&points, false));
        let out = railopt(&[
            "predict",
            "--model",
            path_str(&model),
            "--input",
            path_str(&input),
        ]);
        let (_, rows) = predictions(&stdout_ok(&out));
        assert_eq!(rows.len(), 3);
        assert!((rows[0].1 - truth(&points[0])).abs() < 0.01);
        assert_eq!(
            rows.iter().map(|r| r.2).collect::<Vec<_>>(),
            [false, true, true]
        );
        assert!(stderr_of(&out).contains("2 of 3 points lie outside the training box"));
    }

    #[test]
    fn holdout_metrics_are_computed_on_unseen_points() {
        let dir = scratch();
        let samples = write(dir.path(), "samples.csv", &csv(&grid(), true));
        let points = halton(12);
        let holdout = write(dir.path(), "holdout.csv", &csv(&points, true));
        let v = json_ok(&railopt_in(
            dir.path(),
            &[
                "fit",
                "--input",
                path_str(&samples),
                "--holdout",
                path_str(&holdout),
                "--out",
                "model.json",
                "--json",
            ],
        ));
        let h = &v["metrics"]["holdout"];
        assert_eq!(num(h, "n"), 12.0);
        assert_eq!(num(h, "extrapolated"), 0.0);
        let actual = nums(&h["actual"]);
        let predicted = nums(&h["predicted"]);
        let want: Vec<f64> = points.iter().map(|p| truth(p)).collect();
        assert_eq!(actual.len(), 12);
        for (a, w) in actual.iter().zip(&want) {
            assert!((a - w).abs() < 1e-12);
        }
        // RMSE, R² and max error recomputed from the listed predictions.
        let err: Vec<f64> = predicted.iter().zip(&want).map(|(p, w)| p - w).collect();
        let rmse = (err.iter().map(|e| e * e).sum::<f64>() / 12.0).sqrt();
        let mean = want.iter().sum::<f64>() / 12.0;
        let ss = want.iter().map(|w| (w - mean).powi(2)).sum::<f64>();
        let r2 = 1.0 - err.iter().map(|e| e * e).sum::<f64>() / ss;
        let max = err.iter().map(|e| e.abs()).fold(0.0, f64::max);
        assert!(rel(num(h, "rmse"), rmse) < 1e-9);
        assert!(rel(num(h, "r2"), r2) < 1e-9);
        assert!(rel(num(h, "max_abs"), max) < 1e-9);
        assert!(rmse < 0.01 && r2 > 0.999, "hold-out RMSE {rmse}, R² {r2}");
        // `predict` with the saved model gives the same numbers.
        let out = railopt(&[
            "predict",
            "--model",
            path_str(&dir.path().join("model.json")),
            "--input",
            path_str(&holdout),
        ]);
        let (_, rows) = predictions(&stdout_ok(&out));
        for (row, p) in rows.iter().zip(&predicted) {
            assert!((row.1 - p).abs() <= 1e-12 * p.abs(), "{} vs {p}", row.1);
        }
    }

    #[test]
    fn degenerate_samples_fail_cleanly_without_a_model_file() {
        let cases: [(&str, &[&str]); 7] = [
            (
                "a,b,w\n1,2,3\n1,2,4\n3,4,5\n5,1,2\n2,2,2\n",
                &["duplicate", "lines 2 and 3"],
            ),
            ("a,b,w\n1,2,3\n2,2,4\n3,2,5\n5,2,2\n", &["constant", "`b`"]),
            (
                "a,b,w\n1,2,3\n2,3,nan\n3,1,5\n5,2,2\n",
                &["non-finite", "line 3"],
            ),
            ("a,b,w\n1,2,3\n2,inf,1\n3,1,5\n5,2,2\n", &["non-finite"]),
            (
                "a,b,w\n1,2,3\n2,x,1\n3,1,5\n",
                &["line 3", "`b`", "not a number"],
            ),
            ("a,b,w\n1,2,3\n", &["too few"]),
            ("a,b,y\n1,2,3\n2,3,4\n", &["`w`"]),
        ];
        for (text, needles) in cases {
            let dir = scratch();
            let input = write(dir.path(), "samples.csv", text);
            let out = railopt_in(
                dir.path(),
                &[
                    "fit",
                    "--input",
                    "samples.csv",
                    "--out",
                    "model.json",
                    "--json",
                ],
            );
            assert_clean_failure(&out, needles);
            assert_eq!(entries(dir.path()), vec![input], "{text:?} left a file");
        }
        // A non-finite hold-out value, named by its line of the hold-out file.
        let dir = scratch();
        let samples = write(dir.path(), "samples.csv", &csv(&grid(), true));
        let holdout = write(
            dir.path(),
            "holdout.csv",
            "a,b,c,w\n0.5,2,5,1\n0.5,2,6,inf\n",
        );
        let out = railopt_in(
            dir.path(),
            &[
                "fit",
                "--input",
                path_str(&samples),
                "--holdout",
                path_str(&holdout),
                "--out",
                "model.json",
            ],
        );
        assert_clean_failure(&out, &["holdout.csv", "non-finite", "line 3"]);
        assert!(!dir.path().join("model.json").exists());
        let dir = scratch();
        let missing = railopt_in(
            dir.path(),
            &["fit", "--input", "none.csv", "--out", "m.json"],
        );
        assert_clean_failure(&missing, &["none.csv"]);
        assert!(entries(dir.path()).is_empty());
    }

    #[test]
    fn predict_rejects_bad_models_and_points() {
        let dir = scratch();
        let samples = write(dir.path(), "samples.csv", &csv(&grid(), true));
        stdout_ok(&railopt_in(
            dir.path(),
            &["fit", "--input", path_str(&samples), "--out", "model.json"],
        ));
        let model = dir.path().join("model.json");
        let wrong = write(dir.path(), "wrong.csv", "x,y,z\n1,2,3\n");
        let short = write(dir.path(), "short.csv", "a,b\n1,2\n");
        let nan = write(dir.path(), "nan.csv", "a,b,c\n0.5,nan,1\n");
        let text = write(dir.path(), "text.csv", "a,b,c\n0.5,two,1\n");
        let garbage = write(dir.path(), "garbage.json", "{\"kernel\": 3}");
        let cases: [(&Path, &Path, &[&str]); 6] = [
            (&model, &wrong, &["wrong.csv", "\"x\""]),
            (&model, &short, &["short.csv", "2 factor columns"]),
            (&model, &nan, &["nan.csv", "line 2"]),
            (&model, &text, &["`b`", "two"]),
            (&garbage, &samples, &["garbage.json"]),
            (&dir.path().join("none.json"), &samples, &["none.json"]),
        ];
        for (m, input, needles) in cases {
            let out = railopt(&[
                "predict",
                "--model",
                path_str(m),
                "--input",
                path_str(input),
            ]);
            let err = stderr_of(&out);
            assert!(!out.status.success(), "{needles:?}");
            assert!(!err.contains("panicked"), "{err}");
            assert_eq!(err.lines().count(), 1, "{err}");
            for n in needles {
                assert!(err.contains(n), "`{n}` missing from {err}");
            }
        }
    }
}

mod taguchi {
    use super::*;

    /// Table 5 as the CSV the command reads, rows in `order` (original indices).
    fn table5_csv(order: &[usize]) -> String {
        let t = &paper_tables()["table5_crossed"];
        let inner = int_rows(&t["inner_rows"]);
        let w: Vec<Vec<f64>> = t["W"].as_array().expect("W").iter().map(nums).collect();
        let mut text = String::from("kpz,cpz,ksz,csz");
        for j in 0..w[0].len() {
            text.push_str(&format!(",outer{}", j + 1));
        }
        text.push('\n');
        for &i in order {
            let cells: Vec<String> = inner[i]
                .iter()
                .map(|c| c.to_string())
                .chain(w[i].iter().map(|y| y.to_string()))
                .collect();
            text.push_str(&cells.join(","));
            text.push('\n');
        }
        text
    }

    fn analyse(dir: &Path, name: &str, csv: &str) -> Value {
        let path = write(dir, name, csv);
        json_ok(&railopt(&["taguchi", "--input", path_str(&path), "--json"]))
    }

    fn identity() -> Vec<usize> {
        (0..16).collect()
    }

    #[test]
    fn table5_gives_the_papers_best_run_and_the_main_effects_optimum() {
        let dir = scratch();
        let v = analyse(dir.path(), "t5.csv", &table5_csv(&identity()));
        let t = &paper_tables()["table5_crossed"];
        let sn = nums(&v["sn"]);
        let mean = nums(&v["mean"]);
        assert_eq!((sn.len(), mean.len()), (16, 16));
        assert_eq!(num(&v, "best_run"), 9.0);
        assert!((sn[8] - (-5.644)).abs() < 1e-3, "S/N of T9 {}", sn[8]);
        // The printed S/N and means, except T4–T6 whose printed W values
        // carry transcription damage (they do not reproduce the printed
        // mean and S/N; see the table's note).
        let (sn_printed, mean_printed) = (nums(&t["sn_printed"]), nums(&t["mean_printed"]));
        for i in (0..16).filter(|i| !(3..=5).contains(i)) {
            assert!(
                (sn[i] - sn_printed[i]).abs() < 1e-3,
                "T{}: {}",
                i + 1,
                sn[i]
            );
            assert!((mean[i] - mean_printed[i]).abs() < 1e-3, "T{}", i + 1);
        }
        // Smaller-the-better S/N recomputed here from the W values.
        let w: Vec<Vec<f64>> = t["W"].as_array().expect("W").iter().map(nums).collect();
        let own: Vec<f64> = w
            .iter()
            .map(|y| -10.0 * (y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).log10())
            .collect();
        for (a, b) in sn.iter().zip(&own) {
            assert!((a - b).abs() < 1e-9);
        }
        // Main-effects optimum: the best level average of each factor.
        let inner = int_rows(&t["inner_rows"]);
        let own_optimum: Vec<usize> = (0..4)
            .map(|f| {
                (1..=4)
                    .max_by(|&a, &b| {
                        let avg = |l: usize| {
                            (0..16)
                                .filter(|&r| inner[r][f] == l)
                                .map(|r| own[r])
                                .sum::<f64>()
                        };
                        avg(a).total_cmp(&avg(b))
                    })
                    .expect("levels")
            })
            .collect();
        assert_eq!(own_optimum, vec![4, 4, 3, 4]);
        let optimum = &v["main_effects_optimum"];
        assert_eq!(ints(&optimum["levels"]), vec![4, 4, 3, 4]);
        // Not a run of the array; in units: Kpz 1300, Cpz 32.5, Ksz 169.4, Csz 52.
        assert!(optimum["is_array_run"].is_null());
        let control = &paper_tables()["table4_robust_levels"]["control"];
        let units: Vec<f64> = [
            "kpz_kN_per_m",
            "cpz_kN_s_per_m",
            "ksz_kN_per_m",
            "csz_kN_s_per_m",
        ]
        .iter()
        .zip([4, 4, 3, 4])
        .map(|(k, l)| nums(&control[k])[l - 1])
        .collect();
        assert_eq!(units, vec![1300.0, 32.5, 169.4, 52.0]);
        // Additive prediction at the optimum beats the best run's S/N.
        assert!(num(optimum, "predicted_sn") > sn[8]);
        // The contract's other parts are present.
        for key in ["sn_table", "mean_table", "anova"] {
            assert!(v[key].is_object(), "{key}");
        }
        assert_eq!(
            v["factors"],
            serde_json::json!(["kpz", "cpz", "ksz", "csz"])
        );
    }

    #[test]
    fn reordering_rows_moves_the_sn_with_them() {
        let dir = scratch();
        let base = analyse(dir.path(), "t5.csv", &table5_csv(&identity()));
        // 5 is coprime to 16: a permutation of the runs.
        let order: Vec<usize> = (0..16).map(|j| (5 * j + 3) % 16).collect();
        let moved = analyse(dir.path(), "moved.csv", &table5_csv(&order));
        let (a, b) = (nums(&base["sn"]), nums(&moved["sn"]));
        for (j, &i) in order.iter().enumerate() {
            assert!((b[j] - a[i]).abs() < 1e-12, "row {j} (run {})", i + 1);
        }
        let new_best = order.iter().position(|&i| i == 8).expect("T9 present") + 1;
        assert_eq!(num(&moved, "best_run") as usize, new_best);
        assert_eq!(
            ints(&moved["main_effects_optimum"]["levels"]),
            vec![4, 4, 3, 4]
        );
    }

    #[test]
    fn malformed_tables_fail_cleanly() {
        let dir = scratch();
        let good = table5_csv(&identity());
        let first_row = good.lines().nth(1).expect("row").to_owned();
        let swap =
            |from: &str, to: &str| good.replacen(&first_row, &first_row.replacen(from, to, 1), 1);
        let cases: Vec<(String, Vec<&str>)> = vec![
            (
                swap("1,1,1,1,", "0,1,1,1,"),
                vec!["line 2", "`kpz`", "1-based"],
            ),
            (swap("1,1,1,1,", "1.5,1,1,1,"), vec!["line 2", "`kpz`"]),
            (
                swap("1,1,1,1,1.9", "1,1,1,1,abc"),
                vec!["line 2", "`outer1`", "abc"],
            ),
            (swap("1,1,1,1,1.9", "1,1,1,1,nan"), vec!["non-finite"]),
            (swap("1,1,1,1,1.9,", "1,1,1,1,"), vec!["line 2", "fields"]),
            (
                "kpz,cpz,ksz,csz\n1,1,1,1\n".to_owned(),
                vec!["outer condition"],
            ),
        ];
        for (i, (text, needles)) in cases.iter().enumerate() {
            let path = write(dir.path(), &format!("bad{i}.csv"), text);
            assert_clean_failure(&railopt(&["taguchi", "--input", path_str(&path)]), needles);
        }
        assert_clean_failure(
            &railopt(&["taguchi", "--input", path_str(&dir.path().join("none.csv"))]),
            &["none.csv"],
        );
    }
}

mod print_config {
    use super::*;
    use railopt_study::study::StudyConfig;

    #[test]
    fn the_default_config_prints_the_limits_in_force_and_runs_with_them() {
        let printed = stdout_ok(&railopt(&["study", "--print-config"]));
        assert!(printed.starts_with(StudyConfig::default_toml()));
        assert!(printed.contains("\n[constraints.limits]\n"), "{printed}");
        // The printed config is one a study runs with the same limits as
        // the default, and printing it again adds nothing.
        let default = StudyConfig::from_toml(StudyConfig::default_toml())
            .and_then(|config| config.check())
            .expect("the default checks");
        let again = StudyConfig::from_toml(&printed)
            .and_then(|config| config.check())
            .expect("the printed config checks");
        assert_eq!(
            again.constraints().limits.len(),
            railopt_study::constraints::BUILTIN_LIMITS.len()
        );
        for (a, b) in again
            .constraints()
            .limits
            .iter()
            .zip(&default.constraints().limits)
        {
            assert_eq!((&a.output, a.max), (&b.output, b.max));
        }
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("printed.toml");
        std::fs::write(&file, &printed).expect("write");
        let file = file.to_str().expect("path");
        let reprinted = stdout_ok(&railopt(&["study", "--print-config", "--config", file]));
        assert_eq!(reprinted, printed);
    }

    #[test]
    fn an_external_model_prints_that_no_limit_holds() {
        let config =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/python-model/study.toml");
        let config = config.to_str().expect("path");
        let printed = stdout_ok(&railopt(&["study", "--print-config", "--config", config]));
        assert!(
            printed.contains("# The limits in force for this config: none."),
            "{printed}"
        );
        assert!(!printed.contains("\n[constraints.limits]\n"));
    }
}
