//! The equation map of `firmware-core/README.md` stays true: it has one row for each of the
//! paper's eqs. 1-21, Definitions 1-4 and Theorem 1, in order; every test it names exists; and
//! each of those is cited by its own number somewhere in `firmware-core/src`, so that
//! `grep -rn 'eq\. 13' firmware-core/src` finds it. (That the implementing paths resolve is the
//! doc build's job: the README is the crate doc.)

use std::fs;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The paper's labels, in the order of the table.
fn labels() -> Vec<String> {
    (1..=21)
        .map(|n| format!("eq. {n}"))
        .chain((1..=4).map(|n| format!("Definition {n}")))
        .chain(["Theorem 1".to_string()])
        .collect()
}

/// The rows of the table under `## Equation map`, split into cells.
fn rows(readme: &str) -> Vec<Vec<String>> {
    let section = readme
        .split("\n## Equation map\n")
        .nth(1)
        .expect("firmware-core/README.md has a section \"## Equation map\"");
    let section = section.split("\n## ").next().unwrap_or(section);
    section
        .lines()
        .filter(|l| l.starts_with('|'))
        .skip(2) // header and separator
        .map(|l| {
            // Split on pipes that are not escaped (`\|` is a pipe inside a cell).
            let mut cells = Vec::new();
            let mut cell = String::new();
            let mut prev = ' ';
            for c in l.trim().trim_matches('|').chars() {
                if c == '|' && prev != '\\' {
                    cells.push(cell.trim().to_string());
                    cell.clear();
                } else {
                    cell.push(c);
                }
                prev = c;
            }
            cells.push(cell.trim().to_string());
            cells
        })
        .collect()
}

/// The code spans of a cell.
fn spans(cell: &str) -> Vec<&str> {
    cell.split('`').skip(1).step_by(2).collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Whether `text` contains `label` not followed by a digit ("eq. 1" is not found in "eq. 12").
fn cites(text: &str, label: &str) -> bool {
    text.match_indices(label).any(|(at, _)| {
        !text[at + label.len()..]
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit())
    })
}

#[test]
fn the_equation_map_has_every_row_and_every_test_it_names_exists() {
    let readme = fs::read_to_string(repo().join("firmware-core/README.md")).unwrap();
    let rows = rows(&readme);
    let found: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(found, labels(), "the rows of the equation map");
    for row in &rows {
        assert_eq!(row.len(), 4, "{}: four cells", row[0]);
        assert!(!row[2].is_empty(), "{}: says what implements it", row[0]);
        let tests = spans(&row[3]);
        assert!(!tests.is_empty(), "{}: names a test", row[0]);
        for test in tests {
            let (file, name) = test
                .rsplit_once("::")
                .unwrap_or_else(|| panic!("{}: `{test}` is not file::name", row[0]));
            let path = match file.strip_prefix("src/") {
                Some(inner) => repo().join("firmware-core/src").join(inner),
                None => repo().join("tests/tests").join(file),
            };
            let source = fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {}: {e}", row[0], path.display()));
            assert!(
                source.contains(&format!("fn {name}(")),
                "{}: no test {name} in {}",
                row[0],
                path.display()
            );
        }
    }
}

#[test]
fn each_equation_is_cited_by_its_own_number_in_the_firmware() {
    let mut files = Vec::new();
    rust_files(&repo().join("firmware-core/src"), &mut files);
    let sources: Vec<String> = files
        .iter()
        .map(|f| fs::read_to_string(f).unwrap())
        .collect();
    for label in labels() {
        assert!(
            sources.iter().any(|s| cites(s, &label)),
            "nothing in firmware-core/src cites \"{label}\""
        );
    }
    // The check itself: "eq. 1" is not a citation of eq. 1 inside "eq. 12".
    assert!(!cites("see eq. 12 and eq. 13", "eq. 1"));
    assert!(cites("see eq. 1, and eq. 13", "eq. 1"));
}
