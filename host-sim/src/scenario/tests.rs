//! The scenario parser's own tests: a minimal file, and errors that name field and line.

use super::*;

const MINIMAL: &str = r#"
name = "two"
duration_s = 10
[[robots]]
name = "R1"
role = "independent"
body = "pioneer"
start = { x = 0, y = 0 }
[[robots]]
name = "A"
count = 3
role = "dependent"
body = "aibo"
region = { x = [0, 5], y = [0, 5] }
alpha = [-0.35, -0.25]
[[formations]]
shape = "diamond"
scale = 1.5
"#;

#[test]
fn a_minimal_scenario_parses() {
    let s = Scenario::parse(MINIMAL).unwrap();
    assert_eq!(s.robots[1].count, 3);
    assert_eq!(s.robots[1].alpha, Range::Uniform([-0.35, -0.25]));
    assert_eq!(s.protocol.epsilon, 0.25);
}

#[test]
fn errors_name_the_field_and_line() {
    let bad = MINIMAL.replace("scale = 1.5", "scale = 1.5\nscael = 2");
    let e = Scenario::parse(&bad).unwrap_err().to_string();
    assert!(e.contains("scael") && e.contains("line 19"), "{e}");
    let bad = MINIMAL.replace("alpha = [-0.35, -0.25]", "alpha = [-0.35, 1.25]");
    let e = Scenario::parse(&bad).unwrap_err().to_string();
    assert!(
        e.contains("robots[1].alpha[1]") && e.contains("line 15, column 17"),
        "{e}"
    );
    let bad = MINIMAL.replace("body = \"aibo\"", "body = \"tank\"");
    let e = Scenario::parse(&bad).unwrap_err().to_string();
    assert!(e.contains("tank") && e.contains("line 13"), "{e}");
    let bad = MINIMAL.replace("duration_s = 10", "duration_s = -1");
    let e = Scenario::parse(&bad).unwrap_err().to_string();
    assert!(e.contains("duration_s") && e.contains("line 3"), "{e}");
}
