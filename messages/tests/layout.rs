//! The wire contract: the memory layout of every wire type, frozen under
//! its versioned type name.
//!
//! iceoryx2 connects two processes when the payload's type name, size and
//! alignment agree; it never looks at the fields. A peer built from another
//! layout under the same name would connect and read garbage, and so would
//! a tool outside railopt (the Python example's ctypes mirror, a C++
//! struct). So [`TABLE`] records, per type name, the size, the alignment
//! and every field's offset and size, and this test fails when a type's
//! layout differs from the entry of its name.
//!
//! To change a wire type:
//! 1. change the struct in `messages/src/wire.rs` and bump the version in
//!    its `#[type_name("railopt/<Type>/vN")]`, and in that of every wire
//!    type that embeds it (their layouts change too);
//! 2. name its fields in [`wire_types`] (the list must name every field:
//!    it does not compile otherwise);
//! 3. run `cargo test -p railopt-messages --test layout`: it fails and
//!    prints the new entry; put it in [`TABLE`] in place of the old one;
//! 4. update the mirrors outside Rust (`examples/watch-study/watch_study.py` for
//!    `StudyStatus`, whose layout a test here compares).
//!
//! A layout that changed under an unchanged type name fails with "changed
//! without a version bump"; no entry can be edited to match instead, since
//! the old layout is what running peers of that version still send.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use railopt_messages::*;

/// One frozen layout: a type name and where each field lies.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Layout {
    name: &'static str,
    size: usize,
    align: usize,
    /// Name, offset and size of each field, in declaration order.
    fields: Vec<(&'static str, usize, usize)>,
}

fn field_size<T, F>(_: fn(&T) -> &F) -> usize {
    core::mem::size_of::<F>()
}

/// The layout of a wire type as this build lays it out. The destructuring
/// lists every field without `..`, so a field added or removed does not
/// compile until it is named here.
macro_rules! layout {
    ($ty:ident { $($field:ident),* $(,)? }) => {{
        let _every_field_is_named = |value: $ty| {
            let $ty { $($field: _),* } = value;
        };
        Layout {
            name: type_name_of::<$ty>(),
            size: core::mem::size_of::<$ty>(),
            align: core::mem::align_of::<$ty>(),
            fields: vec![$((
                stringify!($field),
                core::mem::offset_of!($ty, $field),
                field_size(|value: &$ty| &value.$field),
            )),*],
        }
    }};
}

/// Every wire type of `messages/src/wire.rs`.
fn wire_types() -> Vec<Layout> {
    vec![
        layout!(WorkRequest {
            node_id,
            listener_id,
            pid,
            jobs_done
        }),
        layout!(WorkReply {
            kind,
            stage,
            job_id,
            case
        }),
        layout!(CaseWire {
            car_body_mass_t,
            car_body_pitch_inertia_t_m2,
            car_body_roll_inertia_t_m2,
            bogie_mass_t,
            bogie_pitch_inertia_t_m2,
            bogie_roll_inertia_t_m2,
            wheelset_mass_t,
            bogie_centre_distance_m,
            wheelbase_m,
            wheel_diameter_m,
            primary_lateral_semi_spacing_m,
            secondary_lateral_semi_spacing_m,
            contact_semi_spacing_m,
            sensor_lateral_offset_m,
            car_body_length_m,
            car_body_width_m,
            car_body_cg_height_m,
            secondary_height_m,
            mass_per_passenger_kg,
            bending_frequency_hz,
            bending_damping_ratio,
            anti_roll_bar_knm_per_rad,
            kpz_kn_per_m,
            cpz_kns_per_m,
            ksz_kn_per_m,
            csz_kns_per_m,
            speed_kmh,
            radius_m,
            min_wavelength_m,
            max_wavelength_m,
            section_length_m,
            design_speed_kmh,
            max_cant_mm,
            max_cant_rate_mm_per_s,
            tangent_length_m,
            ride_window_s,
            ride_overlap,
            ride_min_frequency_hz,
            ride_max_frequency_hz,
            sample_rate_hz,
            time_step_s,
            warmup_s,
            record_s,
            wheel_load_max_frequency_hz,
            track_quality,
            track_seed,
            passenger_capacity,
            load,
            has_radius,
            model,
            solver,
            spectrum,
            ride_method,
            ride_window,
            unbalanced_roll_moment,
            ride_statistic,
            air_spring,
            factor_count,
            factors,
        }),
        layout!(RunOutputs {
            w,
            extra_count,
            reserved,
            extra_names,
            extra_values,
        }),
        layout!(JobResult {
            worker_node_id,
            job_id,
            elapsed_ns,
            status,
            reserved,
            outputs,
            message,
        }),
        layout!(CandidateWire {
            name,
            len,
            reserved,
            control,
        }),
        layout!(DecisionWire {
            len,
            reserved,
            candidates
        }),
        layout!(ModelWire {
            ok,
            len,
            message,
            bytes
        }),
        layout!(FitTaskWire {
            len,
            reserved,
            bytes
        }),
        layout!(SimulatorWire {
            kind,
            mode,
            timeout_ms,
            retries,
            command_len,
            command,
            protocol,
            factors_len,
            factors,
        }),
        layout!(Completion {
            ok,
            reserved,
            message
        }),
        layout!(StudyStatus {
            done,
            total,
            replayed,
            requeued,
            duplicates,
            not_leased,
            incomplete,
            phase,
            state,
            stage,
            reserved,
            message,
        }),
    ]
}

/// A frozen entry of [`TABLE`].
struct Entry {
    name: &'static str,
    size: usize,
    align: usize,
    fields: &'static [(&'static str, usize, usize)],
}

/// The contract: one entry per type name in use (see the module docs for
/// how to bump one).
const TABLE: &[Entry] = &[
    Entry {
        name: "railopt/WorkRequest/v1",
        size: 48,
        align: 16,
        fields: &[
            ("node_id", 0, 16),
            ("listener_id", 16, 16),
            ("pid", 32, 4),
            ("jobs_done", 36, 4),
        ],
    },
    Entry {
        name: "railopt/WorkReply/v5",
        size: 688,
        align: 8,
        fields: &[
            ("kind", 0, 4),
            ("stage", 4, 4),
            ("job_id", 8, 8),
            ("case", 16, 672),
        ],
    },
    Entry {
        name: "railopt/CaseWire/v6",
        size: 672,
        align: 8,
        fields: &[
            ("car_body_mass_t", 0, 8),
            ("car_body_pitch_inertia_t_m2", 8, 8),
            ("car_body_roll_inertia_t_m2", 16, 8),
            ("bogie_mass_t", 24, 8),
            ("bogie_pitch_inertia_t_m2", 32, 8),
            ("bogie_roll_inertia_t_m2", 40, 8),
            ("wheelset_mass_t", 48, 8),
            ("bogie_centre_distance_m", 56, 8),
            ("wheelbase_m", 64, 8),
            ("wheel_diameter_m", 72, 8),
            ("primary_lateral_semi_spacing_m", 80, 8),
            ("secondary_lateral_semi_spacing_m", 88, 8),
            ("contact_semi_spacing_m", 96, 8),
            ("sensor_lateral_offset_m", 104, 8),
            ("car_body_length_m", 112, 8),
            ("car_body_width_m", 120, 8),
            ("car_body_cg_height_m", 128, 8),
            ("secondary_height_m", 136, 8),
            ("mass_per_passenger_kg", 144, 8),
            ("bending_frequency_hz", 152, 8),
            ("bending_damping_ratio", 160, 8),
            ("anti_roll_bar_knm_per_rad", 168, 8),
            ("kpz_kn_per_m", 176, 8),
            ("cpz_kns_per_m", 184, 8),
            ("ksz_kn_per_m", 192, 8),
            ("csz_kns_per_m", 200, 8),
            ("speed_kmh", 208, 8),
            ("radius_m", 216, 8),
            ("min_wavelength_m", 224, 8),
            ("max_wavelength_m", 232, 8),
            ("section_length_m", 240, 8),
            ("design_speed_kmh", 248, 8),
            ("max_cant_mm", 256, 8),
            ("max_cant_rate_mm_per_s", 264, 8),
            ("tangent_length_m", 272, 8),
            ("ride_window_s", 280, 8),
            ("ride_overlap", 288, 8),
            ("ride_min_frequency_hz", 296, 8),
            ("ride_max_frequency_hz", 304, 8),
            ("sample_rate_hz", 312, 8),
            ("time_step_s", 320, 8),
            ("warmup_s", 328, 8),
            ("record_s", 336, 8),
            ("wheel_load_max_frequency_hz", 344, 8),
            ("track_quality", 352, 8),
            ("track_seed", 360, 8),
            ("passenger_capacity", 368, 4),
            ("load", 372, 4),
            ("has_radius", 376, 4),
            ("model", 380, 4),
            ("solver", 384, 4),
            ("spectrum", 388, 4),
            ("ride_method", 392, 4),
            ("ride_window", 396, 4),
            ("unbalanced_roll_moment", 400, 4),
            ("ride_statistic", 404, 4),
            ("air_spring", 408, 4),
            ("factor_count", 412, 4),
            ("factors", 416, 256),
        ],
    },
    Entry {
        name: "railopt/RunOutputs/v3",
        size: 1808,
        align: 8,
        fields: &[
            ("w", 0, 8),
            ("extra_count", 8, 4),
            ("reserved", 12, 4),
            ("extra_names", 16, 1536),
            ("extra_values", 1552, 256),
        ],
    },
    Entry {
        name: "railopt/JobResult/v3",
        size: 2896,
        align: 16,
        fields: &[
            ("worker_node_id", 0, 16),
            ("job_id", 16, 8),
            ("elapsed_ns", 24, 8),
            ("status", 32, 4),
            ("reserved", 36, 4),
            ("outputs", 40, 1808),
            ("message", 1848, 1040),
        ],
    },
    Entry {
        name: "railopt/CandidateWire/v2",
        size: 184,
        align: 8,
        fields: &[
            ("name", 0, 48),
            ("len", 48, 4),
            ("reserved", 52, 4),
            ("control", 56, 128),
        ],
    },
    Entry {
        name: "railopt/DecisionWire/v2",
        size: 744,
        align: 8,
        fields: &[("len", 0, 4), ("reserved", 4, 4), ("candidates", 8, 736)],
    },
    Entry {
        name: "railopt/ModelWire/v3",
        size: 263192,
        align: 8,
        fields: &[
            ("ok", 0, 4),
            ("len", 4, 4),
            ("message", 8, 1040),
            ("bytes", 1048, 262144),
        ],
    },
    Entry {
        name: "railopt/FitTaskWire/v2",
        size: 262152,
        align: 4,
        fields: &[("len", 0, 4), ("reserved", 4, 4), ("bytes", 8, 262144)],
    },
    Entry {
        name: "railopt/Completion/v2",
        size: 1048,
        align: 8,
        fields: &[("ok", 0, 4), ("reserved", 4, 4), ("message", 8, 1040)],
    },
    Entry {
        name: "railopt/StudyStatus/v5",
        size: 1112,
        align: 8,
        fields: &[
            ("done", 0, 8),
            ("total", 8, 8),
            ("replayed", 16, 8),
            ("requeued", 24, 8),
            ("duplicates", 32, 8),
            ("not_leased", 40, 8),
            ("incomplete", 48, 8),
            ("phase", 56, 4),
            ("state", 60, 4),
            ("stage", 64, 4),
            ("reserved", 68, 4),
            ("message", 72, 1040),
        ],
    },
    Entry {
        name: "railopt/SimulatorWire/v2",
        size: 10272,
        align: 8,
        fields: &[
            ("kind", 0, 4),
            ("mode", 4, 4),
            ("timeout_ms", 8, 8),
            ("retries", 16, 4),
            ("command_len", 20, 4),
            ("command", 24, 8192),
            ("protocol", 8216, 4),
            ("factors_len", 8220, 4),
            ("factors", 8224, 2048),
        ],
    },
];

fn entry_text(layout: &Layout) -> String {
    let fields: Vec<String> = layout
        .fields
        .iter()
        .map(|(name, offset, size)| format!("(\"{name}\", {offset}, {size})"))
        .collect();
    format!(
        "Entry {{ name: \"{}\", size: {}, align: {}, fields: &[{}] }},",
        layout.name,
        layout.size,
        layout.align,
        fields.join(", ")
    )
}

#[test]
fn every_wire_type_keeps_the_layout_of_its_type_name() {
    let mut failures = Vec::new();
    for layout in wire_types() {
        match TABLE.iter().find(|entry| entry.name == layout.name) {
            None => failures.push(format!(
                "{} has no entry in TABLE; if you bumped its version, replace the old entry with\n    {}",
                layout.name,
                entry_text(&layout)
            )),
            Some(entry) => {
                let frozen = Layout {
                    name: entry.name,
                    size: entry.size,
                    align: entry.align,
                    fields: entry.fields.to_vec(),
                };
                if frozen != layout {
                    failures.push(format!(
                        "the layout of {} changed without a version bump: bump the version in its \
                         #[type_name], then record the new layout\n    {}",
                        layout.name,
                        entry_text(&layout)
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_table_holds_exactly_the_type_names_in_use() {
    let in_use: BTreeSet<&str> = wire_types().iter().map(|layout| layout.name).collect();
    let frozen: BTreeSet<&str> = TABLE.iter().map(|entry| entry.name).collect();
    assert_eq!(
        frozen.len(),
        TABLE.len(),
        "a type name appears twice in TABLE"
    );
    assert_eq!(
        frozen, in_use,
        "TABLE holds the layouts of the type names in use, and no retired one"
    );
}

/// Every `#[type_name("…")]` in the crate's sources.
fn declared_type_names() -> BTreeSet<String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut names = BTreeSet::new();
    let entries = std::fs::read_dir(&src).expect("the crate's sources");
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        if path.extension().is_none_or(|ext| ext != "rs") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("a source file");
        let mut rest = text.as_str();
        while let Some(start) = rest.find("#[type_name(\"") {
            rest = &rest[start + "#[type_name(\"".len()..];
            let end = rest.find('"').expect("a closing quote");
            names.insert(rest[..end].to_owned());
            rest = &rest[end..];
        }
    }
    names
}

#[test]
fn every_declared_wire_type_is_in_the_contract() {
    let declared = declared_type_names();
    assert!(
        declared.contains(type_name_of::<StudyStatus>()),
        "the scan finds the type names: {declared:?}"
    );
    let listed: BTreeSet<String> = wire_types()
        .iter()
        .map(|layout| layout.name.to_owned())
        .collect();
    assert_eq!(
        declared, listed,
        "every #[type_name] of messages/src is listed in wire_types() and frozen in TABLE"
    );
}

/// The Python example's mirror of `StudyStatus` as it reports itself with
/// `--layout`: one fact a line.
fn python_layout() -> Vec<String> {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/watch-study/watch_study.py");
    // python3 is a prerequisite of the tests (docs/testing.md): the
    // examples' models are Python.
    let output = Command::new("python3")
        .arg(&script)
        .arg("--layout")
        .output()
        .unwrap_or_else(|error| panic!("python3 cannot be run ({error}); the tests need it"));
    assert!(
        output.status.success(),
        "{} --layout failed: {}",
        script.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    let text = String::from_utf8_lossy(&output.stdout);
    text.lines().map(|line| line.trim().to_owned()).collect()
}

#[test]
fn the_python_example_mirrors_study_status_and_its_stages() {
    let python = python_layout();
    let rust = wire_types()
        .into_iter()
        .find(|layout| layout.name == type_name_of::<StudyStatus>())
        .expect("StudyStatus is a wire type");
    let mut expected = vec![
        format!("type_name {}", rust.name),
        format!("size {}", rust.size),
        format!("align {}", rust.align),
    ];
    for (name, offset, size) in &rust.fields {
        expected.push(format!("field {name} {offset} {size}"));
    }
    for (code, name) in study_stage::NAMES.iter().enumerate() {
        expected.push(format!("stage {code} {name}"));
    }
    assert_eq!(python, expected);
}
