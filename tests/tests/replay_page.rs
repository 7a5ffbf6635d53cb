//! The replay page in a real browser: headless Chromium opens a run's `replay.html` from disk at
//! t = 0 and at the end, with no console output (the page logs nothing, so any line is an error
//! or a warning), the page's own count of robots drawn, and screenshots whose pixels differ.
//!
//! Skips, saying so, where no Chromium is installed; `.ci/run` installs Debian's and sets
//! `HETFORM_REQUIRE_BROWSER=1`, which turns a missing browser into a failure.

use std::path::{Path, PathBuf};
use std::process::Command;

use host_sim::paper::{CIRCLE50, CORRIDOR};
use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

/// The browser: `$HETFORM_CHROMIUM`, else the first of the usual names on `PATH`.
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HETFORM_CHROMIUM") {
        return Some(p.into());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| {
            ["chromium", "chromium-browser", "google-chrome"].map(|name| dir.join(name))
        })
        .find(|p| p.is_file())
}

/// The browser, or `None` after saying why the test is skipped.
fn browser_or_skip() -> Option<PathBuf> {
    let found = chromium();
    if found.is_none() {
        assert!(
            std::env::var_os("HETFORM_REQUIRE_BROWSER").is_none(),
            "HETFORM_REQUIRE_BROWSER is set, but no chromium is on PATH (nor $HETFORM_CHROMIUM)"
        );
        eprintln!(
            "skipped: no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)"
        );
    }
    found
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hetform-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// What the browser showed of `page` opened at `#fragment`.
struct Shot {
    /// The pixels, the width, and samples a pixel (RGB or RGBA, 8 bits each).
    pixels: Vec<u8>,
    width: u32,
    channels: usize,
    /// The `<body>` tag after the page's script ran.
    body: String,
    /// The page's console output, as Chromium logs it.
    console: Vec<String>,
}

fn open(browser: &Path, page: &Path, fragment: &str, dir: &Path, name: &str) -> Shot {
    let png = dir.join(format!("{name}.png"));
    let profile = dir.join(format!("profile-{name}"));
    let url = format!("file://{}#{fragment}", page.display());
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1280,900",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", png.display()))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(out.status.success(), "chromium failed on {url}: {out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let console = stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .map(str::to_string)
        .collect();
    let dom = String::from_utf8_lossy(&out.stdout);
    let body = dom
        .find("<body")
        .and_then(|a| dom[a..].find('>').map(|b| dom[a..a + b + 1].to_string()))
        .unwrap_or_default();
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png).expect("the screenshot was written"),
    ));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut pixels = vec![0; reader.output_buffer_size().expect("a size")];
    let info = reader.next_frame(&mut pixels).expect("a frame");
    pixels.truncate(info.buffer_size());
    Shot {
        pixels,
        width: info.width,
        channels: info.color_type.samples(),
        body,
        console,
    }
}

fn attribute<'a>(body: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("{name}=\"");
    let at = body.find(&key)? + key.len();
    body[at..].split('"').next()
}

#[test]
fn the_corridor_replay_renders_its_robots_at_the_start_and_the_end() {
    let Some(browser) = browser_or_skip() else {
        return;
    };
    // The corridor's first 40 s: four robots with filters, lasers and radio leave A and B.
    let mut scenario = Scenario::parse(CORRIDOR).unwrap();
    scenario.duration_s = 40.0;
    let mut sim = Simulation::new(scenario, 10).unwrap();
    sim.run(|_| {});
    let dir = scratch("replay-browser");
    let page = dir.join("replay.html");
    host_sim::replay::write(&sim, &page).unwrap();
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("src=\"http") && !html.contains("href=\"http"),
        "the page loads nothing from the network"
    );

    let layers = "particles=1&lasers=1&links=1";
    let start = open(&browser, &page, &format!("t=0&{layers}"), &dir, "start");
    let end = open(&browser, &page, &format!("t=end&{layers}"), &dir, "end");
    for (name, shot) in [("t = 0", &start), ("the end", &end)] {
        assert!(
            shot.console.is_empty(),
            "console output at {name}: {:#?}",
            shot.console
        );
        assert_eq!(
            attribute(&shot.body, "data-ready"),
            Some("1"),
            "the page's script ran to the end at {name}: {}",
            shot.body
        );
        assert_eq!(
            attribute(&shot.body, "data-robots-drawn"),
            Some("4"),
            "every robot drawn at {name}: {}",
            shot.body
        );
    }
    assert_eq!(attribute(&start.body, "data-frame"), Some("0"));
    let last = (sim.recording.frames.len() - 1).to_string();
    assert_eq!(
        attribute(&end.body, "data-frame"),
        Some(last.as_str()),
        "opened at the last frame"
    );
    assert_eq!(
        (start.width, start.channels, start.pixels.len()),
        (end.width, end.channels, end.pixels.len())
    );
    let differ = start
        .pixels
        .chunks_exact(start.channels)
        .zip(end.pixels.chunks_exact(end.channels))
        .filter(|(a, b)| a != b)
        .count();
    let total = start.pixels.len() / start.channels;
    eprintln!(
        "replay in {}: {differ} of {total} pixels differ between t = 0 and the end",
        browser.display()
    );
    // The robots have moved several metres and the plots' playhead has crossed the page: far
    // more than the clock's few digits.
    assert!(
        differ * 100 > total,
        "{differ} of {total} pixels differ between t = 0 and the end"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_fifty_robot_hundred_second_page_is_under_five_megabytes() {
    let mut scenario = Scenario::parse(CIRCLE50).unwrap();
    scenario.duration_s = 100.0;
    scenario.stop.on_converged = false;
    let mut sim = Simulation::new(scenario, 50).unwrap();
    sim.run(|_| {});
    assert_eq!(sim.robots.len(), 50);
    let page = host_sim::replay::page(&sim).unwrap();
    eprintln!(
        "circle50, 100 s: {} bytes, {} frames recorded",
        page.len(),
        sim.recording.frames.len()
    );
    assert!(page.len() < 5_000_000, "{} bytes", page.len());
    // Thinned in time only: every robot in every kept frame.
    let data = host_sim::replay::data(&sim);
    let frames = data["track"]["t"].as_array().unwrap().len();
    let flags = data["track"]["flags"].as_str().unwrap();
    let bytes = flags.len() / 4 * 3 - flags.chars().rev().take_while(|&c| c == '=').count();
    assert_eq!(bytes, frames * 50);
}
