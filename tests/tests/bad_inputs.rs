//! The bad-input corpus (`tests/bad_inputs/`): scenario files, datasets and arguments that
//! must be refused, each with its exit code and the words of its message (the field and its
//! line, or the file and its line). Every case runs through the real `host-sim` binary under a
//! 1 GB address-space limit and a time limit: none may panic, abort, hang or grow past it.
//!
//! Beside the corpus, two families of cases made here: every number of the corpus's valid
//! scenarios, one at a time, made NaN, ±∞ and ±1e300, and every column of a row of every file
//! of its valid dataset made the same. The checks they meet are general (one range mechanism
//! for every field), so a bad input not in the corpus is refused as these are.
//!
//! The corpus's scenario files say what they expect in their first lines:
//! `# expect-exit: 1`, `# expect-words: robots[0].start.x` (one line a word), and optionally
//! `# args: run {file} --output-period 0` (default `check {file}`; `{dir}` is the corpus folder,
//! `{tmp}` a fresh folder). The datasets are `datasets/cases.toml`, each a change to
//! `datasets/base/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use rayon::prelude::*;

/// The address-space limit every case runs under, KiB.
const MEMORY_LIMIT_KIB: u64 = 1 << 20;
/// The wall-clock limit of one case.
const TIME_LIMIT: Duration = Duration::from_secs(120);

fn corpus() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bad_inputs")
}

/// The `host-sim` binary of this build, built if needed: integration tests of another package
/// cannot name it, so build it with the same profile into the same target folder.
fn host_sim() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let exe = std::env::current_exe().expect("the test's path");
        // target/<profile>/deps/bad_inputs-<hash>
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>/deps");
        let target = profile_dir.parent().expect("target/");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") => "dev".to_string(),
            Some(p) => p.to_string(),
            None => "dev".to_string(),
        };
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let status = Command::new(cargo)
            .args([
                "build",
                "-p",
                "host-sim",
                "--bin",
                "host-sim",
                "--profile",
                &profile,
            ])
            .env("CARGO_TARGET_DIR", target)
            .status()
            .expect("cargo builds host-sim");
        assert!(status.success(), "building host-sim failed");
        let bin = profile_dir.join(format!("host-sim{}", std::env::consts::EXE_SUFFIX));
        assert!(bin.is_file(), "no {}", bin.display());
        bin
    })
}

/// What one run of the binary did.
#[derive(Debug)]
struct Outcome {
    /// Exit code (None: killed by a signal, an abort among them).
    code: Option<i32>,
    /// stdout and stderr together.
    text: String,
    /// It ran out of time and was killed.
    hung: bool,
}

/// Runs `host-sim ARGS` under the memory and time limits.
fn run(args: &[String]) -> Outcome {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {MEMORY_LIMIT_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(host_sim())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh runs");
    let start = Instant::now();
    let mut hung = false;
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if start.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            hung = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    Outcome {
        code: out.status.code(),
        text: format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
        hung,
    }
}

/// What a case expects.
#[derive(Debug)]
struct Expect {
    name: String,
    exit: i32,
    words: Vec<String>,
}

/// Whether `o` is what `e` expects; the failure says why not.
fn judge(e: &Expect, o: &Outcome) -> Result<(), String> {
    if o.hung {
        return Err(format!("{}: hung (killed after {TIME_LIMIT:?})", e.name));
    }
    if o.text.contains("panicked") || o.text.contains("memory allocation") {
        return Err(format!("{}: panicked or aborted:\n{}", e.name, o.text));
    }
    match o.code {
        None => return Err(format!("{}: killed by a signal:\n{}", e.name, o.text)),
        Some(c) if c != e.exit => {
            return Err(format!(
                "{}: exit {c}, expected {}:\n{}",
                e.name, e.exit, o.text
            ));
        }
        _ => {}
    }
    let missing: Vec<&String> = e
        .words
        .iter()
        .filter(|w| !o.text.contains(w.as_str()))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "{}: the message lacks {missing:?}:\n{}",
            e.name, o.text
        ));
    }
    Ok(())
}

/// Whether the words name a line (`line N,` of a scenario, `file:N:` of a dataset).
fn names_a_line(words: &[String]) -> bool {
    words.iter().any(|w| {
        (w.starts_with("line ") && w.ends_with(','))
            || w.rsplit_once(".dat:")
                .is_some_and(|(_, n)| n.ends_with(':'))
    })
}

#[test]
fn every_bad_scenario_and_argument_is_refused_as_its_file_says() {
    let dir = corpus().join("scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 80, "only {} bad scenarios", files.len());
    let tmp = std::env::temp_dir().join(format!("hetform-bad-inputs-{}", std::process::id()));
    let results: Vec<(Expect, Result<(), String>)> = files
        .par_iter()
        .map(|path| {
            let text = std::fs::read_to_string(path).unwrap();
            let header = |key: &str| -> Vec<String> {
                text.lines()
                    .take_while(|l| l.starts_with('#'))
                    .filter_map(|l| l.strip_prefix(key))
                    .map(|v| v.trim().to_string())
                    .collect()
            };
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            let exit = header("# expect-exit:")
                .first()
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("{name}: no `# expect-exit:`"));
            let words = header("# expect-words:");
            assert!(!words.is_empty(), "{name}: no `# expect-words:`");
            let out = tmp.join(&name);
            let args = header("# args:")
                .first()
                .cloned()
                .unwrap_or_else(|| "check {file}".into());
            let args: Vec<String> = args
                .split_whitespace()
                .map(|a| {
                    a.replace("{file}", &path.display().to_string())
                        .replace("{dir}", &dir.display().to_string())
                        .replace("{tmp}", &out.display().to_string())
                })
                .collect();
            let e = Expect { name, exit, words };
            let verdict = judge(&e, &run(&args));
            (e, verdict)
        })
        .collect();
    let _ = std::fs::remove_dir_all(&tmp);
    report("scenarios and arguments", &results);
}

/// Prints the corpus by outcome and fails with every case that was not as expected.
fn report(what: &str, results: &[(Expect, Result<(), String>)]) {
    let failures: Vec<&String> = results.iter().filter_map(|r| r.1.as_ref().err()).collect();
    let ok = results.iter().filter(|r| r.1.is_ok());
    let (mut lined, mut other) = (0, 0);
    for (e, _) in ok {
        if e.exit == 1 && names_a_line(&e.words) {
            lined += 1;
        } else {
            other += 1;
        }
    }
    println!(
        "bad {what}: {} cases; refused naming the field or file and its line: {lined}; refused \
         otherwise (arguments, missing files, whole-file faults): {other}; not as expected: {}",
        results.len(),
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{} of {} bad {what} were not refused as expected:\n\n{}",
        failures.len(),
        results.len(),
        failures
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n\n")
    );
}

/// A copy of `datasets/base` in `dir` with the case's change made.
fn make_dataset(case: &toml::Table, dir: &Path) {
    let base = corpus().join("datasets/base");
    std::fs::create_dir_all(dir).unwrap();
    for e in std::fs::read_dir(&base).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    let file = dir.join(case["file"].as_str().expect("a `file`"));
    let text = std::fs::read_to_string(&file).unwrap_or_default();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let line = |key: &str| {
        case.get(key)
            .and_then(|v| v.as_integer())
            .map(|n| n as usize)
    };
    if case
        .get("delete")
        .is_some_and(|v| v.as_bool() == Some(true))
    {
        std::fs::remove_file(&file).unwrap();
        return;
    }
    if case
        .get("garbage")
        .is_some_and(|v| v.as_bool() == Some(true))
    {
        std::fs::write(&file, [0xff, 0xfe, 0x00, 0x80, b'\n', 0xc3, 0x28]).unwrap();
        return;
    }
    if let Some(content) = case.get("content").and_then(|v| v.as_str()) {
        std::fs::write(&file, content).unwrap();
        return;
    }
    if let Some(n) = line("replace_line") {
        lines[n - 1] = case["text"].as_str().expect("a `text`").to_string();
    }
    if let Some(pair) = case.get("swap_lines").and_then(|v| v.as_array()) {
        let (a, b) = (
            pair[0].as_integer().unwrap() as usize,
            pair[1].as_integer().unwrap() as usize,
        );
        lines.swap(a - 1, b - 1);
    }
    if let Some(n) = line("keep_lines") {
        lines.truncate(n);
    }
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
}

#[test]
fn every_bad_dataset_is_refused_naming_its_file_and_line() {
    let manifest: toml::Table =
        toml::from_str(&std::fs::read_to_string(corpus().join("datasets/cases.toml")).unwrap())
            .unwrap();
    let cases = manifest["case"].as_array().unwrap();
    assert!(cases.len() >= 20, "only {} bad datasets", cases.len());
    let tmp = std::env::temp_dir().join(format!("hetform-bad-datasets-{}", std::process::id()));
    let results: Vec<(Expect, Result<(), String>)> = cases
        .par_iter()
        .map(|c| {
            let c = c.as_table().unwrap();
            let name = c["name"].as_str().unwrap().to_string();
            let dir = tmp.join(&name);
            make_dataset(c, &dir);
            let e = Expect {
                name,
                exit: c["exit"].as_integer().unwrap() as i32,
                words: c["words"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|w| w.as_str().unwrap().to_string())
                    .collect(),
            };
            let verdict = judge(&e, &run(&["mrclam".into(), dir.display().to_string()]));
            (e, verdict)
        })
        .collect();
    let _ = std::fs::remove_dir_all(&tmp);
    report("datasets", &results);
}

/// The bases the corpus changes are valid: each bad case fails for its own change.
#[test]
fn the_corpus_bases_are_valid() {
    for base in ["corpus.toml", "corpus_goals.toml"] {
        let path = corpus().join("base").join(base);
        let o = run(&["check".into(), path.display().to_string()]);
        assert_eq!(o.code, Some(0), "{base}: {}", o.text);
        assert!(o.text.contains(": ok ("), "{}", o.text);
    }
    let o = run(&[
        "mrclam".into(),
        "--particles".into(),
        "64".into(),
        corpus().join("datasets/base").display().to_string(),
    ]);
    assert_eq!(o.code, Some(0), "the base dataset: {}", o.text);
    assert!(o.text.contains("\"every_teammate\""), "{}", o.text);
}

/// Every numeric leaf of a parsed TOML document: its path as the scenario's errors write it,
/// and its byte span.
fn numbers(
    path: &str,
    v: &toml::Spanned<toml::de::DeValue<'_>>,
    out: &mut Vec<(String, std::ops::Range<usize>)>,
) {
    use toml::de::DeValue;
    match v.get_ref() {
        DeValue::Integer(_) | DeValue::Float(_) => out.push((path.to_string(), v.span())),
        DeValue::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                numbers(&format!("{path}[{i}]"), x, out);
            }
        }
        DeValue::Table(t) => {
            for (k, x) in t.iter() {
                let p = if path.is_empty() {
                    k.get_ref().to_string()
                } else {
                    format!("{path}.{}", k.get_ref())
                };
                numbers(&p, x, out);
            }
        }
        _ => {}
    }
}

fn line_of(text: &str, at: usize) -> usize {
    text[..at].matches('\n').count() + 1
}

#[test]
fn every_number_of_a_scenario_refuses_nan_and_infinity_naming_its_line() {
    let mut checked = 0;
    let mut sources = Vec::new();
    for base in ["corpus.toml", "corpus_goals.toml"] {
        let text = std::fs::read_to_string(corpus().join("base").join(base)).unwrap();
        // Written back by serde, the scenario states every field, defaults included: a field
        // added to the types is changed here without anyone listing it.
        let scenario = host_sim::scenario::Scenario::parse(&text).unwrap();
        let full = toml::to_string(&scenario).unwrap();
        sources.push((base.to_string(), text));
        sources.push((format!("{base} (every field)"), full));
    }
    for (base, text) in &sources {
        let text = text.as_str();
        let doc = toml::de::DeTable::parse(text).unwrap();
        let mut leaves = Vec::new();
        for (k, v) in doc.get_ref().iter() {
            numbers(k.get_ref(), v, &mut leaves);
        }
        assert!(leaves.len() >= 30, "{base}: only {} numbers", leaves.len());
        for (path, span) in &leaves {
            let line = line_of(text, span.start);
            for bad in ["nan", "inf", "-inf", "1e300", "-1e300"] {
                let mutated = format!("{}{bad}{}", &text[..span.start], &text[span.end..]);
                let result = host_sim::scenario::Scenario::parse(&mutated).and_then(|s| {
                    host_sim::run::check_memory(&s, None)?;
                    let seed = s.seed;
                    host_sim::sim::Simulation::new(s, seed).map(|_| ())
                });
                let nonfinite = !bad.contains("1e300");
                match result {
                    Err(e) => {
                        let e = format!("{e:#}");
                        assert!(
                            e.contains(&format!("line {line},")),
                            "{base} {path} = {bad}: the error does not name line {line}:\n{e}"
                        );
                        // A range check and a type error (a float for an integer) alike
                        // name the field.
                        assert!(
                            e.contains(&format!("{path}: ")),
                            "{base} {path} = {bad}: the error does not name the field:\n{e}"
                        );
                    }
                    Ok(()) => assert!(!nonfinite, "{base} {path} = {bad} was accepted"),
                }
                checked += 1;
            }
        }
    }
    println!(
        "{checked} single-number changes of the corpus's valid scenarios, none accepted non-finite"
    );
}

#[test]
fn every_column_of_a_dataset_row_refuses_nan_infinity_and_huge_values_naming_its_line() {
    let base = corpus().join("datasets/base");
    let tmp = std::env::temp_dir().join(format!("hetform-bad-columns-{}", std::process::id()));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&base)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let mut checked = 0;
    for file in &files {
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(file).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // The last data row (the first row of a sorted file says less: only it can move the
        // recording's start).
        let n = lines.len();
        let columns = lines[n - 1].split_whitespace().count();
        for k in 0..columns {
            for bad in ["nan", "inf", "-inf", "1e300", "-1e300"] {
                let dir = tmp.join(format!("{name}-{k}-{bad}"));
                std::fs::create_dir_all(&dir).unwrap();
                for f in &files {
                    std::fs::copy(f, dir.join(f.file_name().unwrap())).unwrap();
                }
                let mut row: Vec<&str> = lines[n - 1].split_whitespace().collect();
                row[k] = bad;
                let mut changed: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
                changed[n - 1] = row.join(" ");
                std::fs::write(dir.join(&name), changed.join("\n") + "\n").unwrap();
                let e = match host_sim::mrclam::load(&dir) {
                    Ok(_) => panic!("{name} line {n} column {k} = {bad} was accepted"),
                    Err(e) => format!("{e:#}"),
                };
                assert!(
                    e.contains(&format!("{name}:{n}:")),
                    "{name} line {n} column {k} = {bad}: the error does not name the line:\n{e}"
                );
                std::fs::remove_dir_all(&dir).unwrap();
                checked += 1;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    println!(
        "{checked} single-value changes of the corpus's valid dataset, all refused by file and line"
    );
}

/// `host-sim ... | head`: a reader that closes stdout early ends the run quietly, with the status
/// of SIGPIPE, as for any Unix tool; not with a panic and its backtrace.
#[test]
fn a_closed_stdout_ends_the_run_quietly() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/circle50.toml");
    // The reader is gone before the run starts (closed here, not after the spawn: a run that
    // wrote first would fill the pipe's buffer and end well, and the test would race it).
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let out = Command::new(host_sim())
        .arg("check")
        .arg(&scene)
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .expect("host-sim runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}
