//! Determinism: the same scenario and seed give byte-identical outputs, whatever the number of
//! threads the robots are stepped on; another seed gives other bytes. And the outputs of one
//! scenario are pinned (`tests/expected/golden_outputs.toml`): a change of behaviour shows as a
//! changed file, and is re-blessed on purpose with
//! `HETFORM_BLESS=1 cargo test -p tests --test sim_determinism`, the diff committed with the
//! change that explains it.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};

use host_sim::run::write_outputs;
use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

/// The outputs whose bytes are compared.
const OUTPUTS: [&str; 4] = [
    "trajectories.csv",
    "metrics.json",
    "trajectories.svg",
    "formation_error.svg",
];

/// Runs the 30 s rect_to_diamond8 scenario at `seed` on `threads` threads into `dir`.
fn write_run(seed: u64, threads: usize, dir: &Path) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/rect_to_diamond8.toml");
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.duration_s = 30.0;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let sim = pool.install(|| {
        let mut sim = Simulation::new(scenario, seed).unwrap();
        sim.run(|_| {});
        sim
    });
    write_outputs(&sim, dir).unwrap();
}

fn outputs_hash(seed: u64, threads: usize, dir: &Path) -> u64 {
    write_run(seed, threads, dir);
    let mut h = DefaultHasher::new();
    for f in OUTPUTS {
        std::fs::read(dir.join(f)).unwrap().hash(&mut h);
    }
    h.finish()
}

#[test]
fn same_scenario_and_seed_give_identical_bytes() {
    let base = std::env::temp_dir().join(format!("hetform-determinism-{}", std::process::id()));
    let one = outputs_hash(5, 1, &base.join("a"));
    let two = outputs_hash(5, 2, &base.join("b"));
    let other = outputs_hash(6, 2, &base.join("c"));
    let _ = std::fs::remove_dir_all(&base);
    println!(
        "output hashes: seed 5 on 1 thread {one:016x}, on 2 threads {two:016x}, seed 6 {other:016x}"
    );
    assert_eq!(one, two, "the thread count changed the outputs");
    assert_ne!(one, other, "the seed did not change the outputs");
}

/// FNV-1a, 64 bits: a hash whose value is fixed by its definition, unlike `DefaultHasher`'s,
/// which may change with the standard library.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The pinned file: one line a output, `"name" = { bytes = N, fnv1a64 = "hex" }`.
fn golden_text(dir: &Path) -> String {
    let mut text = String::from(
        "# The outputs of scenarios/rect_to_diamond8.toml, 30 s, seed 5, as tests/sim_determinism.rs\n\
         # writes them. Re-bless on purpose: HETFORM_BLESS=1 cargo test -p tests --test sim_determinism\n\
         [outputs]\n",
    );
    for f in OUTPUTS {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        text += &format!(
            "\"{f}\" = {{ bytes = {}, fnv1a64 = \"{:016x}\" }}\n",
            bytes.len(),
            fnv1a64(&bytes)
        );
    }
    text
}

#[test]
fn fnv1a64_is_the_published_function() {
    // The reference values of the FNV specification (draft-eastlake-fnv).
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
}

#[test]
fn one_scenario_s_outputs_are_the_blessed_bytes() {
    let dir = std::env::temp_dir().join(format!("hetform-golden-{}", std::process::id()));
    write_run(5, 2, &dir);
    let got = golden_text(&dir);
    let _ = std::fs::remove_dir_all(&dir);
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("expected/golden_outputs.toml");
    if std::env::var_os("HETFORM_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &got).unwrap();
        println!("blessed {}:\n{got}", path.display());
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (bless it with HETFORM_BLESS=1)", path.display()));
    assert_eq!(
        got,
        want,
        "the outputs changed: if the change of behaviour is meant, re-bless with \
         HETFORM_BLESS=1 cargo test -p tests --test sim_determinism and commit {}",
        path.display()
    );
}
