//! `report.html` in a real headless Chromium, driven over the DevTools
//! protocol on a pipe: the page a reduced `railopt study` writes loads,
//! shows every figure whole and at its proportions, fetches nothing but
//! itself, screenshots at the size it measures, fits an A4 page in print
//! and prints to a PDF of the whole report.
//!
//! `#[ignore]`d because it needs Chromium; run without it, it fails naming
//! what to install. `.ci/run` installs it and runs the ignored tests.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

use serde_json::{Value, json};

use crate::common::reduced_config;
use crate::process::study_to;

/// Long enough for a slow, shared machine; only a hung browser hits it.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(120);

/// The flags a closed network needs: without the background services off,
/// Chromium waits on refused connections.
const FLAGS: &[&str] = &[
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--remote-debugging-pipe",
];

/// Chromium, from `CHROMIUM` or the path.
fn chromium() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("CHROMIUM") {
        return Some(PathBuf::from(path));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| ["chromium", "chromium-browser"].map(|name| dir.join(name)))
        .find(|candidate| candidate.is_file())
}

/// A browser on the DevTools pipe: Chromium reads commands from its fd 3
/// and answers on fd 4, here two FIFOs the shell puts there.
struct Browser {
    child: Child,
    commands: File,
    messages: Receiver<Value>,
    events: Vec<Value>,
    next_id: u64,
}

impl Browser {
    fn launch(executable: &Path, dir: &Path) -> Self {
        let (to_browser, from_browser) = (dir.join("cdp-in"), dir.join("cdp-out"));
        let status = Command::new("mkfifo")
            .arg(&to_browser)
            .arg(&from_browser)
            .status()
            .expect("mkfifo runs");
        assert!(status.success(), "mkfifo failed");
        let profile = dir.join("profile");
        std::fs::create_dir(&profile).expect("an empty profile");
        let child = Command::new("sh")
            .arg("-c")
            .arg(r#"exec "$0" "$@" 3<"$CDP_IN" 4>"$CDP_OUT""#)
            .arg(executable)
            .args(FLAGS)
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .env("CDP_IN", &to_browser)
            .env("CDP_OUT", &from_browser)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromium starts");
        // Opening a FIFO waits for its other end, so the pipes are opened
        // aside: a browser that never opens them fails the test instead of
        // hanging it.
        let (opened, pipes) = channel();
        std::thread::spawn(move || {
            let commands = File::options().write(true).open(&to_browser);
            let answers = commands.and_then(|c| File::open(&from_browser).map(|a| (c, a)));
            let _ = opened.send(answers);
        });
        let (commands, answers) = match pipes.recv_timeout(ANSWER_TIMEOUT) {
            Ok(Ok(pipes)) => pipes,
            other => {
                let mut child = child;
                let _ = child.kill();
                let _ = child.wait();
                panic!("chromium did not open the DevTools pipe: {other:?}");
            }
        };
        let (sender, messages) = channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(answers);
            let mut message = Vec::new();
            // Messages are JSON texts, each closed by a NUL byte.
            while reader.read_until(0, &mut message).is_ok_and(|n| n > 0) {
                message.pop_if(|b| *b == 0);
                if let Ok(value) = serde_json::from_slice::<Value>(&message)
                    && sender.send(value).is_err()
                {
                    return;
                }
                message.clear();
            }
        });
        Self {
            child,
            commands,
            messages,
            events: Vec::new(),
            next_id: 0,
        }
    }

    fn receive(&mut self) -> Value {
        self.messages
            .recv_timeout(ANSWER_TIMEOUT)
            .expect("chromium answers")
    }

    /// Sends a command (to the page when `session` is given) and returns
    /// its result; events that arrive meanwhile are kept.
    fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut command = json!({ "id": id, "method": method, "params": params });
        if let Some(session) = session {
            command["sessionId"] = session.into();
        }
        let mut bytes = serde_json::to_vec(&command).expect("serialises");
        bytes.push(0);
        self.commands.write_all(&bytes).expect("chromium reads");
        loop {
            let message = self.receive();
            if message["id"] == id {
                assert!(
                    message.get("error").is_none(),
                    "{method} failed: {}",
                    message["error"]
                );
                return message["result"].clone();
            }
            self.events.push(message);
        }
    }

    /// Waits for the first event `method` not yet seen.
    fn wait_for(&mut self, method: &str) -> Value {
        if let Some(k) = self.events.iter().position(|e| e["method"] == method) {
            return self.events.remove(k);
        }
        loop {
            let message = self.receive();
            if message["method"] == method {
                return message;
            }
            self.events.push(message);
        }
    }

    /// Evaluates `expression` in the page and returns its value.
    fn evaluate(&mut self, session: &str, expression: &str) -> Value {
        let result = self.call(
            Some(session),
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true }),
        );
        assert!(
            result.get("exceptionDetails").is_none(),
            "{expression}: {}",
            result["exceptionDetails"]
        );
        result["result"]["value"].clone()
    }

    fn events(&self, method: &str) -> impl Iterator<Item = &Value> {
        self.events.iter().filter(move |e| e["method"] == method)
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self
            .commands
            .write_all(b"{\"id\":0,\"method\":\"Browser.close\"}\0");
        for _ in 0..100 {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Standard base64, as the protocol sends screenshots and PDFs.
fn base64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let sextets: Vec<u8> = text.bytes().map_while(value).collect();
    sextets
        .chunks(4)
        .flat_map(|chunk| {
            let bits = chunk
                .iter()
                .enumerate()
                .fold(0u32, |acc, (k, &s)| acc | u32::from(s) << (18 - 6 * k));
            let bytes = bits.to_be_bytes();
            bytes[1..chunk.len()].to_vec()
        })
        .collect()
}

/// Width and height of a PNG, from its header.
fn png_size(png: &[u8]) -> (u32, u32) {
    assert_eq!(&png[1..4], b"PNG", "a PNG");
    let word = |at: usize| u32::from_be_bytes([png[at], png[at + 1], png[at + 2], png[at + 3]]);
    (word(16), word(20))
}

/// How many of each drawing element an SVG text holds.
fn svg_elements(svg: &str) -> BTreeMap<String, u64> {
    ELEMENTS
        .iter()
        .map(|&e| (e.to_owned(), svg.matches(&format!("<{e} ")).count() as u64))
        .collect()
}

const ELEMENTS: [&str; 6] = ["path", "polyline", "polygon", "rect", "circle", "text"];

/// The figures a report's markdown shows, in order: (alt, file).
fn markdown_figures(markdown: &str) -> Vec<(String, String)> {
    markdown
        .lines()
        .filter_map(|line| line.strip_prefix("!["))
        .filter_map(|rest| {
            let (alt, file) = rest.split_once("](")?;
            Some((alt.to_owned(), file.strip_suffix(')')?.to_owned()))
        })
        .collect()
}

/// Measures, in the page, the document and every figure.
const MEASURE: &str = r#"JSON.stringify({
  title: document.title,
  width: document.documentElement.scrollWidth,
  visible: document.documentElement.clientWidth,
  height: document.documentElement.scrollHeight,
  main: document.querySelector('main').clientWidth,
  tables: [...document.querySelectorAll('table')].map(t => t.getBoundingClientRect().width),
  figures: [...document.querySelectorAll('figure > svg')].map(s => {
    const r = s.getBoundingClientRect();
    const b = s.getBBox();
    const counts = {};
    for (const e of ELEMENTS) counts[e] = s.querySelectorAll(e).length;
    return { label: s.getAttribute('aria-label'), x: r.x, y: r.y, width: r.width,
             height: r.height, viewBox: [s.viewBox.baseVal.width, s.viewBox.baseVal.height],
             drawn: [b.width, b.height], counts };
  }),
})"#;

fn measure(browser: &mut Browser, session: &str) -> Value {
    let elements = serde_json::to_string(&ELEMENTS).expect("serialises");
    let script = MEASURE.replace("ELEMENTS", &elements);
    let text = browser.evaluate(session, &script);
    serde_json::from_str(text.as_str().expect("a JSON text")).expect("measurements")
}

fn f(value: &Value) -> f64 {
    value.as_f64().expect("a number")
}

#[test]
#[ignore = "needs Chromium on PATH (.ci/run installs it and runs the ignored tests)"]
fn the_html_report_loads_offline_in_chromium_with_every_figure_and_prints() {
    let executable = chromium()
        .expect("no chromium on PATH: install it (apt-get install chromium) to run this test");
    let dir = tempfile::tempdir().expect("scratch dir");
    let out = dir.path().join("out");
    let config = dir.path().join("study.toml");
    std::fs::write(&config, reduced_config()).expect("write config");
    study_to(&out, Some(&config));
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).expect("report.html");
    let markdown = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    // Nothing outside the page is named: no address, link, script or file.
    for outside in [
        "http:", "https:", "<link", "<script", "src=", "url(", "@import",
    ] {
        assert!(!html.contains(outside), "report.html contains {outside}");
    }
    let figures = markdown_figures(&markdown);
    let mut svg_files: Vec<String> = std::fs::read_dir(&out)
        .expect("lists the report")
        .map(|e| {
            e.expect("an entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|name| name.ends_with(".svg"))
        .collect();
    svg_files.sort_unstable();
    let mut shown: Vec<String> = figures.iter().map(|(_, file)| file.clone()).collect();
    shown.sort_unstable();
    assert_eq!(shown, svg_files, "report.md shows every figure file");

    let mut browser = Browser::launch(&executable, dir.path());
    let target = browser.call(None, "Target.createTarget", json!({ "url": "about:blank" }));
    let attached = browser.call(
        None,
        "Target.attachToTarget",
        json!({ "targetId": target["targetId"], "flatten": true }),
    );
    let session = attached["sessionId"]
        .as_str()
        .expect("a session")
        .to_owned();
    let session = session.as_str();
    for domain in ["Page", "Network", "Runtime"] {
        browser.call(Some(session), &format!("{domain}.enable"), json!({}));
    }
    let viewport = 1200;
    browser.call(
        Some(session),
        "Emulation.setDeviceMetricsOverride",
        json!({ "width": viewport, "height": 900, "deviceScaleFactor": 1, "mobile": false }),
    );
    let url = format!("file://{}", page.display());
    let navigated = browser.call(Some(session), "Page.navigate", json!({ "url": url }));
    assert!(navigated.get("errorText").is_none(), "{navigated}");
    browser.wait_for("Page.loadEventFired");

    let screen = measure(&mut browser, session);
    let title = markdown.lines().next().expect("a title");
    assert_eq!(screen["title"], title.trim_start_matches("# "));
    let measured = screen["figures"].as_array().expect("figures");
    assert_eq!(measured.len(), figures.len(), "every figure is in the page");
    let main = f(&screen["main"]);
    let mut sizes = Vec::new();
    for (figure, (alt, file)) in measured.iter().zip(&figures) {
        assert_eq!(figure["label"], alt.as_str(), "{file}");
        let svg = std::fs::read_to_string(out.join(file)).expect("the SVG file");
        let counts: BTreeMap<String, u64> =
            serde_json::from_value(figure["counts"].clone()).expect("counts");
        assert_eq!(counts, svg_elements(&svg), "{file} is whole in the page");
        let (width, height) = (f(&figure["width"]), f(&figure["height"]));
        let (view_w, view_h) = (f(&figure["viewBox"][0]), f(&figure["viewBox"][1]));
        // Drawn at its own size, or narrowed to the column, never stretched.
        assert!(
            width > 0.0 && width <= main + 0.5,
            "{file}: {width} px wide"
        );
        assert!((width - view_w.min(main)).abs() < 0.5, "{file}: {width} px");
        assert!(
            (height / width - view_h / view_w).abs() < 0.01,
            "{file}: {width} × {height} px"
        );
        let drawn = (f(&figure["drawn"][0]), f(&figure["drawn"][1]));
        assert!(drawn.0 > 0.5 * view_w && drawn.1 > 0.5 * view_h, "{file}");
        sizes.push(format!("{file} {width:.0}×{height:.0}"));
    }
    for table in screen["tables"].as_array().expect("tables") {
        assert!(f(table) > 0.0);
    }
    let (width, height) = (f(&screen["width"]), f(&screen["height"]));
    assert_eq!(width, f(&screen["visible"]), "no horizontal scrolling");
    let width = f64::from(viewport);
    let last = measured.last().expect("a figure");
    assert!(height >= f(&last["y"]) + f(&last["height"]));

    // The screenshot is the whole page at the measured size.
    let shot = browser.call(
        Some(session),
        "Page.captureScreenshot",
        json!({ "format": "png", "captureBeyondViewport": true,
                "clip": { "x": 0, "y": 0, "width": width, "height": height, "scale": 1 } }),
    );
    let png = base64(shot["data"].as_str().expect("PNG data"));
    assert_eq!(png_size(&png), (viewport, height as u32));
    println!(
        "report.html: {width:.0} × {height:.0} px, {} figures: {}",
        figures.len(),
        sizes.join(", ")
    );

    // Only the page itself was requested.
    let requested: Vec<&str> = browser
        .events("Network.requestWillBeSent")
        .filter_map(|e| e["params"]["request"]["url"].as_str())
        .collect();
    assert_eq!(requested, [url.as_str()], "requests");
    assert_eq!(browser.events("Network.loadingFailed").count(), 0);

    // In print, on A4 less its margins, every table and figure fits the width.
    let a4_px = |mm: f64| (mm / 25.4 * 96.0).floor();
    let (page_w, page_h) = (a4_px(210.0 - 24.0), a4_px(297.0 - 28.0));
    browser.call(
        Some(session),
        "Emulation.setEmulatedMedia",
        json!({ "media": "print" }),
    );
    browser.call(
        Some(session),
        "Emulation.setDeviceMetricsOverride",
        json!({ "width": page_w, "height": page_h, "deviceScaleFactor": 1, "mobile": false }),
    );
    let print = measure(&mut browser, session);
    let column = f(&print["main"]);
    assert!(column <= page_w);
    for (k, table) in print["tables"]
        .as_array()
        .expect("tables")
        .iter()
        .enumerate()
    {
        assert!(
            f(table) <= column + 0.5,
            "table {k} is {table} px wide in print"
        );
    }
    for figure in print["figures"].as_array().expect("figures") {
        assert!(f(&figure["width"]) <= column + 0.5, "{}", figure["label"]);
    }
    let pdf = browser.call(
        Some(session),
        "Page.printToPDF",
        json!({ "preferCSSPageSize": true, "printBackground": true }),
    );
    let pdf = base64(pdf["data"].as_str().expect("PDF data"));
    assert!(pdf.starts_with(b"%PDF-"));
    let text = String::from_utf8_lossy(&pdf);
    let pages = text.matches("/Type /Page\n").count() + text.matches("/Type /Page ").count();
    let at_least = (f(&print["height"]) / page_h).ceil() as usize;
    assert!(
        pages >= at_least,
        "{pages} PDF pages for {} px of print",
        print["height"]
    );
    println!("report.html prints to {pages} A4 pages");
}
