//! The committed Python layout module (`examples/partdex_ipc.py`, imported by
//! `examples/controller.py`) is what `partdex-infer ipc-layout --python` prints now, so it
//! cannot go stale when `src/ipc/types.rs` changes (docs/IPC.md, "Python controller").

use std::path::Path;
use std::process::Command;

#[test]
fn the_committed_python_layouts_equal_the_generators_output() {
    let out = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .args(["ipc-layout", "--python"])
        .output()
        .expect("run partdex-infer ipc-layout --python");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/partdex_ipc.py");
    let committed = std::fs::read_to_string(&path).expect("examples/partdex_ipc.py");
    let now = String::from_utf8(out.stdout).expect("UTF-8");
    assert!(
        committed == now,
        "examples/partdex_ipc.py is stale: regenerate it with \
         `cargo run --release -- ipc-layout --python > examples/partdex_ipc.py`"
    );
    // the module names every structure with its iceoryx2 type name, which ends in the schema
    // version, and checks its layout
    let v = partdex::ipc::types::SCHEMA_VERSION;
    assert!(now.contains(&format!("\nSCHEMA_VERSION = {v}\n")));
    for name in [
        "GraspRequest",
        "GraspResponse",
        "CandidateEntry",
        "Health",
        "AdminRequest",
        "AdminResponse",
    ] {
        assert!(now.contains(&format!("return \"partdex::{name}.v{v}\"")), "{name}");
        assert!(now.contains(&format!("_check({name}, ")), "{name}");
    }
    // and the refinement codes and the timing indices a controller needs (docs/IPC.md)
    for line in
        ["REFINE_OFF = 1", "REFINE_EXPLICIT = 2", "TIMING_REFINE = 6", "TIMING_ENGINE_TOTAL = 7"]
    {
        assert!(now.contains(&format!("\n{line}\n")), "{line}");
    }
}

#[test]
fn ipc_layout_needs_a_language() {
    let out = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .arg("ipc-layout")
        .output()
        .expect("run partdex-infer ipc-layout");
    assert!(!out.status.success());
}
