//! `ipc-layout --python`: the IPC layouts of `src/ipc/types.rs` as a Python module of
//! `ctypes.Structure` classes for iceoryx2's Python binding (docs/IPC.md, "Python controller").
//!
//! One table ([`layouts`]) names each structure's fields in declaration order; every field's
//! ctypes type, offset and size come from the Rust type itself (`offset_of!`, `size_of`), the
//! iceoryx2 type name from its `#[type_name]`. The generator refuses a table that does not
//! cover its structure without gaps (a field left out), and the generated module checks at
//! import that ctypes lays every structure out at the Rust sizes and offsets.

use std::fmt::Write as _;
use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use partdex::engine::request::{self, warning};
use partdex::engine::RefineOptions;
use partdex::ipc::admin::{self, AdminRequest, AdminResponse};
use partdex::ipc::types::{
    self, part_rule, part_rule_code, part_status, refine_mode, score, score_code, task_part,
    timing, CandidateEntry, GraspRequest, GraspResponse, Health,
};
use partdex::ipc::{ServiceNames, Status, DEFAULT_PREFIX};

/// A Rust field type as ctypes spells it.
trait CType {
    /// The ctypes expression of the type.
    fn ctype() -> String;
}

macro_rules! scalar {
    ($($t:ty => $c:literal),* $(,)?) => {
        $(impl CType for $t {
            fn ctype() -> String {
                $c.into()
            }
        })*
    };
}
scalar!(u8 => "ctypes.c_uint8", u16 => "ctypes.c_uint16", u32 => "ctypes.c_uint32",
    u64 => "ctypes.c_uint64", f32 => "ctypes.c_float", CandidateEntry => "CandidateEntry");

impl<T: CType, const N: usize> CType for [T; N] {
    fn ctype() -> String {
        format!("{} * {N}", T::ctype())
    }
}

/// One field of a layout.
struct Field {
    name: &'static str,
    ctype: String,
    offset: usize,
    size: usize,
    align: usize,
}

/// One structure: its Rust name, iceoryx2 type name, size, alignment and fields.
struct Layout {
    name: &'static str,
    type_name: &'static str,
    size: usize,
    align: usize,
    fields: Vec<Field>,
}

/// The field `name` of `S` at `offset`, typed by the accessor's return type `F`.
fn field<S, F: CType>(name: &'static str, offset: usize, _get: fn(&S) -> &F) -> Field {
    Field { name, ctype: F::ctype(), offset, size: size_of::<F>(), align: align_of::<F>() }
}

macro_rules! layout {
    ($t:ident { $($f:ident),* $(,)? }) => {
        Layout {
            name: stringify!($t),
            // SAFETY: `type_name` only returns the `#[type_name]` string of the derive; the
            // layouts it vouches for are what this module mirrors and checks.
            type_name: unsafe { <$t as ZeroCopySend>::type_name() },
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(field::<$t, _>(stringify!($f), offset_of!($t, $f), |s| &s.$f)),*],
        }
    };
}

/// Every structure the services carry, each after the structures it contains.
fn layouts() -> Vec<Layout> {
    // one entry per structure, every field by name: a table, which reads better whole
    vec![
        layout!(GraspRequest {
            schema_version,
            n_points,
            client_id,
            request_id,
            seed,
            samples_per_part,
            n_parts,
            lambda,
            min_part_points,
            refine,
            score,
            refine_iters,
            refine_top,
            steps,
            sampler,
            part_rule,
            reserved,
            eta,
            deadline_us,
            category,
            task,
            part_labels,
            points,
            part_mask,
        }),
        layout!(CandidateEntry { part, sample, e, grasp, refined, penetration, contact }),
        layout!(GraspResponse {
            schema_version,
            status,
            client_id,
            request_id,
            daemon_seq,
            queue_position,
            queue_us,
            warnings,
            refine_iters,
            refine_top,
            score,
            sampler,
            steps,
            task_part_status,
            task_part,
            part_rule,
            reserved,
            task_part_points,
            error,
            model_id,
            best_part,
            best_sample,
            best_e,
            n_candidates,
            best_grasp,
            variant,
            best_joints,
            best_vertices,
            candidates,
            n_parts,
            part_status,
            part_points,
            timings_us,
        }),
        layout!(Health {
            schema_version,
            pid,
            sent_unix_us,
            period_ms,
            max_clients,
            queue_capacity,
            queued,
            busy,
            abandoned,
            working_ms,
            uptime_ms,
            served,
            errors,
            last_error,
            model_id,
            clock_us,
            expired,
        }),
        layout!(AdminRequest { schema_version, command }),
        layout!(AdminResponse { schema_version, outcome, model_id, error }),
    ]
}

/// Whether `l`'s fields cover it as a C compiler would lay them out: each field at the
/// previous one's end rounded up to its alignment, the size the last end rounded up to the
/// structure's alignment. A field missing from the table shows as a gap or a short size.
fn check(l: &Layout) -> Result<(), String> {
    let mut end = 0usize;
    for f in &l.fields {
        let at = end.next_multiple_of(f.align);
        if f.offset != at {
            return Err(format!(
                "{}.{} is at {} but C layout puts it at {at}: a field is missing",
                l.name, f.name, f.offset
            ));
        }
        end = at + f.size;
    }
    if end.next_multiple_of(l.align) != l.size {
        return Err(format!(
            "{}: fields end at {end}, size {}: a field is missing",
            l.name, l.size
        ));
    }
    Ok(())
}

const HEADER: &str = r#"# Generated by `partdex-infer ipc-layout --python` from src/ipc/types.rs: do not edit.
# tests/ipc_layout.rs fails when this file differs from what the generator prints.
"""partdex's IPC layouts (docs/IPC.md) as ctypes structures for iceoryx2's Python binding.

Each structure's `type_name()` is the iceoryx2 type name of the Rust side's `#[type_name]`;
iceoryx2 connects ports only when type name, size and alignment all agree. At import, every
structure's size, alignment and field offsets are checked against the Rust values.
"""

import ctypes
import enum
import os
import stat
import time

"#;

/// The IPC root and the monotonic clock in Python, the same rules as `partdex::ipc::root` and
/// `partdex::ipc::clock` (docs/IPC.md, "The IPC root", "Deadlines").
const ROOT_AND_CLOCK: &str = r#"

def ipc_root(root=None):
    """The IPC root as `partdex::ipc::root::IpcRoot::resolve`: `root`, else $PARTDEX_IPC_ROOT,
    else "/tmp/partdex-<uid>"; created with mode 0700 if missing; refused
    (ValueError) unless a real directory of this user that group and others cannot write."""
    path = root or os.environ.get(IPC_ROOT_ENV) or f"/tmp/partdex-{os.getuid()}"
    path = str(path)
    if not os.path.isabs(path) or len(path.encode()) > 200:
        raise ValueError(f"IPC root {path}: must be an absolute UTF-8 path of at most 200 bytes")
    os.makedirs(path, mode=0o700, exist_ok=True)
    st = os.lstat(path)
    if not stat.S_ISDIR(st.st_mode):
        raise ValueError(f"IPC root {path}: is not a directory (symlinks are refused)")
    if st.st_uid != os.getuid():
        raise ValueError(f"IPC root {path}: owned by uid {st.st_uid}, not by this process's "
                         f"uid {os.getuid()}; refusing a directory another user controls")
    if st.st_mode & 0o022:
        raise ValueError(f"IPC root {path}: mode {st.st_mode & 0o7777:o} lets group or others "
                         "write it (chmod 700)")
    return path


def ipc_config(iox2, root=None):
    """iceoryx2's settings for partdex: its defaults, the root of `ipc_root(root)` and the
    shared-memory prefix derived from it (FNV-1a of the root with a trailing slash)."""
    path = ipc_root(root).rstrip("/") + "/"
    h = 0xcbf29ce484222325
    for b in path.encode():
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    config = iox2.config.default()
    config.global_cfg.root_path = iox2.Path.new(path)
    config.global_cfg.prefix = iox2.FileName.new(f"iox2_pd{h & 0xFFFFFFFF:08x}_")
    return config


def monotonic_us():
    """Now on the machine's monotonic clock (µs), the base of `GraspRequest.deadline_us` and
    `Health.clock_us` (`partdex::ipc::clock::now_us`)."""
    return time.monotonic_ns() // 1000
"#;

/// Module constants: sizes, the schema version, the default prefix, the service names.
fn constants(out: &mut String) {
    let consts = [
        ("SCHEMA_VERSION", types::SCHEMA_VERSION as usize),
        ("MAX_POINTS", types::MAX_POINTS),
        ("MAX_PARTS", types::MAX_PARTS),
        ("MAX_SAMPLES", types::MAX_SAMPLES),
        ("MAX_CANDIDATES", types::MAX_CANDIDATES),
        ("N_VERTS", types::N_VERTS),
        ("LABEL_BYTES", types::LABEL_BYTES),
        ("ERROR_BYTES", types::ERROR_BYTES),
        ("MODEL_ID_BYTES", types::MODEL_ID_BYTES),
        ("REFINE_DEFAULT", refine_mode::DEFAULT as usize),
        ("REFINE_OFF", refine_mode::OFF as usize),
        ("REFINE_EXPLICIT", refine_mode::EXPLICIT as usize),
        ("SCORE_CONSISTENCY", score::CONSISTENCY as usize),
        ("SCORE_PENETRATION_AWARE", score::PENETRATION_AWARE as usize),
        ("PART_RULE_MAX_E", part_rule::MAX_E as usize),
        ("PART_RULE_VOTES", part_rule::VOTES as usize),
        ("SAMPLER_DDPM", types::sampler::DDPM as usize),
        ("SAMPLER_DDIM", types::sampler::DDIM as usize),
        ("MAX_REFINE_ITERS", request::MAX_REFINE_ITERS),
        ("DEFAULT_REFINE_ITERS", RefineOptions::DEFAULT.iters),
        ("DEFAULT_REFINE_TOP", RefineOptions::DEFAULT.top),
        ("DEFAULT_SCORE", score_code(RefineOptions::DEFAULT.score) as usize),
        ("DEFAULT_PART_RULE", part_rule_code(RefineOptions::DEFAULT.part) as usize),
        ("ADMIN_RELOAD", admin::command::RELOAD as usize),
        ("ADMIN_OK", admin::outcome::OK as usize),
        ("ADMIN_UNKNOWN_COMMAND", admin::outcome::UNKNOWN_COMMAND as usize),
        ("ADMIN_NOT_CONFIGURED", admin::outcome::NOT_CONFIGURED as usize),
        ("ADMIN_FAILED", admin::outcome::FAILED as usize),
        ("ADMIN_SCHEMA_MISMATCH", admin::outcome::SCHEMA_MISMATCH as usize),
        ("ADMIN_RATE_LIMITED", admin::outcome::RATE_LIMITED as usize),
    ];
    for (name, v) in consts {
        let _ = writeln!(out, "{name} = {v}");
    }
    let _ = writeln!(
        out,
        "# `GraspResponse.timings_us` entries (µs) by index (`partdex::ipc::types::timing`)."
    );
    let _ = writeln!(out, "TIMINGS = {:?}", timing::NAMES);
    for (i, name) in timing::NAMES.iter().enumerate() {
        let _ = writeln!(out, "TIMING_{} = {i}", name.to_uppercase());
    }
    let _ = writeln!(out, "DEFAULT_PREFIX = {DEFAULT_PREFIX:?}");
    let _ = writeln!(out, "IPC_ROOT_ENV = {:?}\n\n", partdex::ipc::root::IPC_ROOT_ENV);
    let n = ServiceNames::new("{prefix}");
    let _ = writeln!(out, "def service_names(prefix=DEFAULT_PREFIX):");
    let _ = writeln!(
        out,
        "    \"\"\"The services under `prefix` (`partdex::ipc::ServiceNames`).\"\"\""
    );
    let _ = writeln!(out, "    return {{");
    for (k, v) in [
        ("grasp", &n.grasp),
        ("results", &n.results),
        ("health", &n.health),
        ("request_event", &n.request_event),
        ("response_event", &n.response_event),
        ("admin", &n.admin),
    ] {
        let _ = writeln!(out, "        {k:?}: f{v:?},");
    }
    let _ = writeln!(out, "    }}");
    let _ = writeln!(out, "{ROOT_AND_CLOCK}\n");
}

/// Status codes, part status codes and warning bits.
fn codes(out: &mut String) {
    let _ = writeln!(out, "class Status(enum.IntEnum):");
    let _ = writeln!(out, "    \"\"\"`GraspResponse.status` (`partdex::ipc::Status`).\"\"\"\n");
    for c in (0..64).filter(|&c| Status::from_code(c).code() == c) {
        let _ = writeln!(out, "    {:?} = {c}", Status::from_code(c));
    }
    let _ = writeln!(out, "\n\nclass PartStatus(enum.IntEnum):");
    let _ = writeln!(out, "    \"\"\"`GraspResponse.part_status` codes.\"\"\"\n");
    for (name, c) in [
        ("UNLISTED", part_status::UNLISTED),
        ("USED", part_status::USED),
        ("TOO_FEW_POINTS", part_status::TOO_FEW_POINTS),
        ("UNKNOWN_LABEL", part_status::UNKNOWN_LABEL),
    ] {
        let _ = writeln!(out, "    {name} = {c}");
    }
    let _ = writeln!(out, "\n\nclass TaskPart(enum.IntEnum):");
    let _ = writeln!(
        out,
        "    \"\"\"`GraspResponse.task_part_status` codes (docs/IPC.md, \"Task part\").\"\"\"\n"
    );
    for (name, c) in [
        ("UNCHECKED", task_part::UNCHECKED),
        ("VISIBLE", task_part::VISIBLE),
        ("TOO_FEW_POINTS", task_part::TOO_FEW_POINTS),
        ("NOT_LISTED", task_part::NOT_LISTED),
    ] {
        let _ = writeln!(out, "    {name} = {c}");
    }
    let _ = writeln!(out, "\n\n# `GraspResponse.task_part` when no target part is listed.");
    let _ = writeln!(out, "TASK_PART_NONE = {}", task_part::NONE);
    let _ = writeln!(
        out,
        "\n\n# `GraspResponse.warnings` bits (docs/ENGINE.md, \"Plausibility warnings\")."
    );
    let _ = writeln!(out, "WARNINGS = {{");
    for bit in (0..32).map(|b| 1u32 << b) {
        if let Some(name) = warning::names(bit).next() {
            let _ = writeln!(out, "    {bit}: {name:?},");
        }
    }
    let _ = writeln!(out, "}}\n\n");
    let _ = writeln!(out, "def _check(cls, size, align, offsets):");
    let _ =
        writeln!(out, "    \"\"\"Raise unless ctypes lays `cls` out as the Rust side does.\"\"\"");
    let _ = writeln!(
        out,
        "    got = (ctypes.sizeof(cls), ctypes.alignment(cls), \
         [(n, getattr(cls, n).offset) for n, _ in cls._fields_])"
    );
    let _ = writeln!(out, "    if got != (size, align, offsets):");
    let _ = writeln!(
        out,
        "        raise AssertionError(f\"{{cls.__name__}}: ctypes {{got}}, Rust {{(size, align, offsets)}}\")"
    );
}

/// One `ctypes.Structure` class and its layout check.
fn structure(out: &mut String, l: &Layout) {
    let _ = writeln!(out, "\n\nclass {}(ctypes.Structure):", l.name);
    let _ = writeln!(
        out,
        "    \"\"\"`{}`: {} bytes, alignment {}.\"\"\"\n",
        l.type_name, l.size, l.align
    );
    let _ = writeln!(out, "    _fields_ = [");
    for f in &l.fields {
        let _ = writeln!(out, "        ({:?}, {}),  # offset {}", f.name, f.ctype, f.offset);
    }
    let _ = writeln!(out, "    ]\n");
    let _ = writeln!(out, "    @classmethod");
    let _ = writeln!(out, "    def type_name(cls):");
    let _ = writeln!(out, "        \"\"\"The iceoryx2 type name.\"\"\"");
    let _ = writeln!(out, "        return {:?}\n\n", l.type_name);
    let offsets: Vec<String> =
        l.fields.iter().map(|f| format!("({:?}, {})", f.name, f.offset)).collect();
    let _ = writeln!(out, "_check({}, {}, {}, [", l.name, l.size, l.align);
    for o in offsets {
        let _ = writeln!(out, "    {o},");
    }
    let _ = writeln!(out, "])");
}

/// The Python module (`examples/partdex_ipc.py`); an error if the table misses a field.
pub fn python() -> Result<String, String> {
    let mut out = String::from(HEADER);
    constants(&mut out);
    codes(&mut out);
    for l in layouts() {
        check(&l)?;
        structure(&mut out, &l);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_check_finds_a_missing_field() {
        let mut ls = layouts();
        assert!(ls.iter().all(|l| check(l).is_ok()));
        ls[0].fields.remove(3);
        assert!(check(&ls[0]).unwrap_err().contains("missing"));
        ls[1].fields.pop();
        assert!(check(&ls[1]).unwrap_err().contains("missing"));
    }
}
