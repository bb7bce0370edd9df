//! The core's integration tests as one binary: linked once instead of once per file, which
//! was most of the release test build's time (scripts/test.sh). A file in tests/ that is not
//! a module here would never run, so `every_test_file_is_a_module_here` fails on one.

mod cell_params;
mod common;
mod flow;
mod hessian;
mod newton;
mod periodic;
mod physics;
mod state;
mod topology;

#[test]
fn every_test_file_is_a_module_here() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests");
    let listed = include_str!("main.rs");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        if path.extension().is_some_and(|e| e == "rs") && stem != "main" {
            assert!(
                listed.contains(&format!("\nmod {stem};")),
                "tests/{stem}.rs is not a module of tests/main.rs, so its tests would not run"
            );
        }
    }
}
