//! The core's record and summary schemas in the command line's outputs: every channel of the
//! closed-chain record (`Record::CHANNELS`) is either in the log, at the topics and fields
//! `log::LOGGED_CHANNELS` gives, with the record's values at every logged row, or in
//! `log::UNLOGGED_CHANNELS` with a reason that docs/logs.md repeats (the contact record's
//! likewise, `contact_log::LOGGED_CONTACT_CHANNELS`); the rows the writer thread gets
//! (`DualRow`, `ContactRow`) hold each logged channel under its name, in the schema's order,
//! copied from the record; and the sweep table's
//! columns are the summary's fields (`RunSummary::FIELDS`) less the ones it leaves out, each
//! with a reason, then its own, as docs/sweeps.md lists them.

use chaindyn::sim::schema::FieldType;
use chaindyn::sim::{Record, RunSummary, Simulation};
use chaindyn::sim::schema::{ChannelInfo, Column, ColumnMut};
use chaindyn::sim::ContactRecord;
use chaindyn_cli::contact_log::{ContactRow, LOGGED_CONTACT_CHANNELS, UNLOGGED_CONTACT_CHANNELS};
use chaindyn_cli::log::{DualRow, LOGGED_CHANNELS, UNLOGGED_CHANNELS};
use chaindyn_cli::read::read_log;
use chaindyn_cli::sweep::table::{self, Kind};
use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

#[test]
fn every_record_channel_is_logged_or_listed_as_left_out_once_in_the_schemas_order() {
    let docs = std::fs::read_to_string(root().join("docs/logs.md")).unwrap();
    let docs = docs.split_whitespace().collect::<Vec<_>>().join(" ");
    for (channels, logged, unlogged) in [(Record::CHANNELS, LOGGED_CHANNELS, UNLOGGED_CHANNELS), (ContactRecord::CHANNELS, LOGGED_CONTACT_CHANNELS, UNLOGGED_CONTACT_CHANNELS)] {
        let logged: Vec<&str> = logged.iter().map(|(c, _)| *c).collect();
        let left: Vec<&str> = unlogged.iter().map(|(c, _)| *c).collect();
        let schema: Vec<&str> = channels.iter().map(|c| c.name).collect();
        assert_eq!(schema.iter().filter(|c| !left.contains(c)).copied().collect::<Vec<_>>(), logged, "the logged channels, in the schema's order");
        assert_eq!(schema.iter().filter(|c| left.contains(c)).copied().collect::<Vec<_>>(), left, "the channels left out, in the schema's order");
        for (channel, why) in unlogged {
            assert!(!why.is_empty());
            assert!(docs.contains(&format!("`{channel}` ({why})")), "docs/logs.md does not say why `{channel}` is not logged ({why})");
        }
    }
}

/// Every channel of `columns` filled with `rows` rows of distinct values (channel i, entry j:
/// 1000 i + j; bytes and flags modulo their range), each of the width `width` gives.
fn fill_distinct(columns: Vec<ColumnMut<'_>>, channels: &[ChannelInfo], rows: usize, width: impl Fn(&ChannelInfo) -> usize) {
    for (i, (c, col)) in channels.iter().zip(columns).enumerate() {
        let n = rows * width(c);
        let value = |j: usize| (1000 * i + j) as f64;
        match col {
            ColumnMut::F64(v) => v.extend((0..n).map(value)),
            ColumnMut::U8(v) => v.extend((0..n).map(|j| ((i + j) % 251) as u8)),
            ColumnMut::U32(v) => v.extend((0..n).map(|j| (1000 * i + j) as u32)),
            ColumnMut::Bool(v) => v.extend((0..n).map(|j| (i + j) % 2 == 1)),
            ColumnMut::Vec6(v) => v.extend((0..rows).map(|k| chaindyn::Vec6::from_fn(|e, _| value(6 * k + e)))),
        }
    }
}

/// The `Debug` text of row `k` of the logged channels of a record, as the row struct `name`
/// holding a field per channel prints it.
fn row_text(name: &str, channels: &[ChannelInfo], columns: &[Column<'_>], logged: &[(&str, &[(&str, &str)])], k: usize, width: impl Fn(&ChannelInfo) -> usize) -> String {
    let mut fields = Vec::new();
    for (channel, _) in logged {
        let i = channels.iter().position(|c| c.name == *channel).unwrap();
        let (c, w) = (&channels[i], width(&channels[i]));
        let scalar = c.shape.is_empty();
        let text = match columns[i] {
            Column::F64(v) if scalar => format!("{:?}", v[k]),
            Column::F64(v) => format!("{:?}", &v[k * w..(k + 1) * w]),
            Column::U8(v) => format!("{:?}", &v[k * w..(k + 1) * w]),
            Column::U32(v) => format!("{:?}", v[k]),
            Column::Bool(v) => format!("{:?}", v[k]),
            // The whole 6-vector, its entries past the row's width included.
            Column::Vec6(v) => format!("{:?}", v[k].as_slice()),
        };
        fields.push(format!("{channel}: {text}"));
    }
    format!("{name} {{ {} }}", fields.join(", "))
}

#[test]
fn the_logs_row_structs_hold_each_logged_channel_in_the_schemas_order() {
    // A new channel in the schema is either left out with a reason or logged; a logged one is
    // a field of the row struct, of its name, copied from the record's row.
    let rows = 3;
    let mut r = Record::new(14);
    let width = |c: &ChannelInfo| c.width(|s| Record::new(14).size(s));
    fill_distinct(r.columns_mut().into(), Record::CHANNELS, rows, width);
    assert!(r.check_rows().is_ok());
    let mut row = DualRow::default();
    for k in 0..rows {
        row.copy_from(&r, k);
        assert_eq!(format!("{row:?}"), row_text("DualRow", Record::CHANNELS, &r.columns(), LOGGED_CHANNELS, k, width), "row {k}");
    }
    for wrist in [false, true] {
        let mut r = ContactRecord { n: 7, nqe: 7, nve: 6, d: 2, ..Default::default() };
        let shape = ContactRecord { n: 7, nqe: 7, nve: 6, d: 2, ..Default::default() };
        let width = |c: &ChannelInfo| if c.optional && !wrist { 0 } else { c.width(|s| shape.size(s)) };
        fill_distinct(r.columns_mut().into(), ContactRecord::CHANNELS, rows, width);
        assert!(r.check_rows().is_ok());
        let mut row = ContactRow::default();
        for k in 0..rows {
            row.copy_from(&r, k);
            assert_eq!(format!("{row:?}"), row_text("ContactRow", ContactRecord::CHANNELS, &r.columns(), LOGGED_CONTACT_CHANNELS, k, width), "row {k}");
        }
    }
}

/// The values of `field` of `topic` at row `k` of a log read back.
fn values<'a>(log: &'a chaindyn_cli::read::Log, topic: &str, field: &str, k: usize) -> &'a [f64] {
    let c = log.topics.get(topic).and_then(|t| t.get(field)).unwrap_or_else(|| panic!("{topic} {field} is not in the log"));
    &c.data[k * c.width..(k + 1) * c.width]
}

/// The record's channels that only a run on the frictional plant logs (the slip fields of
/// `/grasp/<arm>`).
const FRICTIONAL_ONLY: &[&str] = &["grasp_slip_distance", "grasp_slip_angle", "grasp_relative_twist", "grasp_contact_mode"];

#[test]
fn each_logged_channel_holds_the_records_values_at_every_row() {
    for plant in ["welded", "frictional"] {
        logged_channels_hold_the_records_values(plant);
    }
}

fn logged_channels_hold_the_records_values(plant: &str) {
    let text = std::fs::read_to_string(root().join("examples/lift_patch.toml")).unwrap();
    let text = text.replace("duration = 4.0", "duration = 0.05").replace("log_rate = 100.0", "log_rate = 1000.0");
    let text = text.replace("[simulation]\n", &format!("[simulation]\nplant = \"{plant}\"\n"));
    assert!(text.contains("duration = 0.05") && text.contains("log_rate = 1000.0") && text.contains(&format!("plant = \"{plant}\"")));
    let dir = tempfile::tempdir().unwrap();
    let (file, out) = (dir.path().join("patch.toml"), dir.path().join("patch.mcap"));
    std::fs::write(&file, &text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = read_log(&out).unwrap();

    let built = chaindyn_cli::scenario::load(&text, "patch.toml", &root().join("examples")).unwrap();
    assert_eq!(built.options.record_every, 1);
    let names = built.names.clone();
    let mut sim = Simulation::new(built.plant, built.controller, built.options, &built.q0, &vec![0.0; built.q0.len()]).unwrap();
    sim.run(built.duration).unwrap();
    if let Some(fr) = sim.frictional() {
        // The scene's object (frame-locked to `/tf`'s `object`, written with `/object/pose`
        // from the same pose) is the frictional plant's free body.
        let last = log.topics["/tf"]["log_time"].data.len() - 1;
        assert_eq!(values(&log, "/object/pose", "pose.position", last), fr.object().pose.translation.as_slice());
    }
    let r = sim.take_record();
    let rows = r.len();
    assert_eq!(log.topics["/tf"]["log_time"].data.len(), rows);
    let columns = r.columns();
    for (channel, routes) in LOGGED_CHANNELS {
        if plant == "welded" && FRICTIONAL_ONLY.contains(channel) {
            // A welded run's `/grasp/<arm>` messages are those it always wrote.
            for (topic, field) in routes.iter() {
                for name in &names {
                    assert!(log.topics[&topic.replace("<arm>", name)].get(*field).is_none(), "{channel}: {field} in a welded run's log");
                }
            }
            continue;
        }
        let i = Record::CHANNELS.iter().position(|c| c.name == *channel).unwrap();
        let width = Record::CHANNELS[i].width(|s| r.size(s));
        let col: Vec<f64> = match columns[i] {
            chaindyn::sim::schema::Column::F64(v) => v.to_vec(),
            chaindyn::sim::schema::Column::U8(v) => v.iter().map(|&x| f64::from(x)).collect(),
            chaindyn::sim::schema::Column::U32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            chaindyn::sim::schema::Column::Bool(v) => v.iter().map(|&x| f64::from(u8::from(x))).collect(),
            chaindyn::sim::schema::Column::Vec6(_) => panic!("{channel}: the closed chain's record has no channel of 6-vectors"),
        };
        for k in 0..rows {
            let row = &col[k * width..(k + 1) * width];
            // Each route once, or once per arm (`<arm>`: arm by arm, each arm's routes in order).
            let mut got = Vec::new();
            if routes.iter().any(|(topic, _)| topic.contains("<arm>")) {
                for name in &names {
                    for (topic, field) in routes.iter() {
                        got.push(values(&log, &topic.replace("<arm>", name), field, k).to_vec());
                    }
                }
            } else {
                for (topic, field) in routes.iter() {
                    got.push(values(&log, topic, field, k).to_vec());
                }
            }
            match *channel {
                "t" => assert!((got[0][0] - row[0]).abs() <= 1e-9, "t row {k}"),
                // The pose's position (the matrix's last column); its rotation as a quaternion.
                "object_pose" => {
                    assert_eq!(got[0], [row[3], row[7], row[11]], "object_pose row {k}");
                    let w = got[1][3];
                    assert!((1.0 + row[0] + row[5] + row[10] - 4.0 * w * w).abs() < 1e-12, "object_pose row {k}: orientation");
                }
                // The flags' bits, one 0/1 array each.
                "limits" => {
                    for (b, bits) in got.iter().enumerate() {
                        let want: Vec<f64> = row.iter().map(|&f| f64::from((f as u8 >> b) & 1)).collect();
                        assert_eq!(bits, &want, "limits bit {b} row {k}");
                    }
                }
                // One value or pair per arm, arm 1 first.
                _ => assert_eq!(got.concat(), row, "{channel} row {k}"),
            }
        }
    }
}

#[test]
fn the_sweep_tables_summary_columns_are_the_summary_schemas_fields() {
    let fields = RunSummary::fields_for(2);
    for (name, why) in table::LEFT_OUT {
        assert!(fields.iter().any(|f| f.name == *name), "{name} is not a summary field");
        assert!(!why.is_empty());
    }
    let columns = table::summary_columns();
    let (summary, own) = columns.split_at(columns.len() - table::RUN_COLUMNS.len());
    assert_eq!(own, table::RUN_COLUMNS);
    let kept: Vec<_> = fields.iter().filter(|f| !table::LEFT_OUT.iter().any(|(n, _)| *n == f.name)).collect();
    assert_eq!(summary.iter().map(|(n, _)| *n).collect::<Vec<_>>(), kept.iter().map(|f| f.name).collect::<Vec<_>>());
    for ((name, kind), f) in summary.iter().zip(&kept) {
        let expect = match f.dtype {
            _ if table::JOINT_LABELS.contains(name) => Kind::Str,
            FieldType::Int | FieldType::OptInt => Kind::Int,
            FieldType::Float | FieldType::OptFloat => Kind::Float,
            FieldType::Str | FieldType::OptStr => Kind::Str,
        };
        assert_eq!(*kind, expect, "{name}");
    }
    for label in table::JOINT_LABELS {
        assert_eq!(fields.iter().find(|f| f.name == *label).map(|f| f.dtype), Some(FieldType::OptInt), "{label}: the summary's column index");
    }
    // docs/sweeps.md names every column of the table, and nothing it leaves out.
    let docs = std::fs::read_to_string(root().join("docs/sweeps.md")).unwrap();
    let start = docs.find("- `results.parquet`").unwrap();
    let end = start + docs[start..].find("`status` (").unwrap();
    let text = &docs[start..end];
    let named: Vec<String> = text.split('`').skip(1).step_by(2).map(str::to_string).collect();
    for (name, _) in columns {
        assert!(named.iter().any(|n| covers(n, name)), "docs/sweeps.md does not name the column `{name}`");
    }
    for (name, _) in table::LEFT_OUT {
        assert!(!named.iter().any(|n| n == name), "docs/sweeps.md names `{name}`, which the table leaves out");
    }
}

/// Whether a name of the docs' list stands for column `name`: itself, or one of its
/// abbreviations — `max_/rms_/final_pose_error_m` (three prefixes of one rest),
/// `…_orientation_error_deg` (any prefix), `grasp2_…` (any rest), `_excess` (after the
/// previous name's prefix).
fn covers(n: &str, name: &str) -> bool {
    if n == name {
        return true;
    }
    if let Some(rest) = n.strip_prefix('…') {
        return name.ends_with(rest);
    }
    if let Some(head) = n.strip_suffix('…') {
        return name.starts_with(head);
    }
    if n.starts_with('_') {
        return name.ends_with(n);
    }
    if n.contains('/') {
        let parts: Vec<&str> = n.split('/').collect();
        let last = parts[parts.len() - 1];
        let Some((head, rest)) = last.split_once('_') else { return false };
        let heads = parts[..parts.len() - 1].iter().copied().chain([&last[..head.len() + 1]]);
        return heads.map(|h| format!("{h}{rest}")).any(|c| c == name);
    }
    false
}
