//! The schema of the records and summaries (`Record::CHANNELS`, `ContactRecord::CHANNELS`,
//! `RunSummary::FIELDS`, `ContactRunSummary::FIELDS`): each entry well formed, the per-channel
//! operations and the row size derived from it, each column the field of its name, the
//! optional channels all filled or none, and each summary value the field it describes, on a
//! real run; a record saved with its summary comes back bit for bit, and a summary that does
//! not fit the schema is refused.

use crate::common::*;
use chaindyn::sim::schema::{ChannelInfo, Column, ColumnMut, Dim, Dtype};
use chaindyn::sim::schema::{FieldType, FieldValue};
use chaindyn::sim::{ContactRunSummary, Record, RunSummary, SimOptions, Simulation};

fn lift_record() -> (chaindyn::closed_chain::DualArmModel, Record) {
    let (model, q) = two_pandas_box(0.5);
    let ctrl = chaindyn::scenarios::lift_controller(&model, &q).unwrap();
    let mut sim = Simulation::new(model.clone(), ctrl, SimOptions::default(), &q, &vec![0.0; q.len()]).unwrap();
    sim.run(0.02).unwrap();
    (model, sim.take_record())
}

fn bytes(d: Dtype) -> usize {
    match d {
        Dtype::F64 => 8,
        Dtype::U32 => 4,
        Dtype::U8 | Dtype::Bool => 1,
    }
}

#[test]
fn every_channel_is_described_once_with_a_shape_a_unit_and_one_line_of_doc() {
    let mut names: Vec<&str> = Record::CHANNELS.iter().map(|c| c.name).collect();
    assert_eq!(names.len(), 26);
    assert_eq!(names[0], "t", "the first channel is the time, which counts the rows");
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), Record::CHANNELS.len(), "a channel named twice");
    for c in Record::CHANNELS {
        assert!(!c.unit.is_empty(), "{}: no unit", c.name);
        assert!(!c.doc.is_empty() && !c.doc.contains('\n') && !c.doc.starts_with(' ') && c.doc.ends_with('.'), "{}: doc {:?}", c.name, c.doc);
        for d in c.shape {
            if let Dim::Size(s) = d {
                assert!(["N12", "k", "E"].contains(s), "{}: a size the closed chain's record does not have: {s}", c.name);
            }
        }
    }
    let find = |n: &str| -> &ChannelInfo { Record::CHANNELS.iter().find(|c| c.name == n).unwrap() };
    assert_eq!(find("object_pose").shape, &[Dim::Fixed(4), Dim::Fixed(4)]);
    assert_eq!(find("q").shape, &[Dim::Size("N12")]);
    assert_eq!(find("t").shape, &[] as &[Dim]);
    assert_eq!((find("saturated").dtype, find("limits").dtype, find("grasp_cop").dtype), (Dtype::U32, Dtype::U8, Dtype::F64));
    assert_eq!(find("energy").unit, "J");
}

#[test]
fn the_row_size_and_the_reservations_follow_the_schema() {
    for dof in [0, 1, 14] {
        let r = Record::new(dof);
        let expect: usize = Record::CHANNELS.iter().map(|c| c.width(|s| r.size(s)) * bytes(c.dtype)).sum();
        assert_eq!(Record::row_bytes(dof), expect, "dof {dof}");
        assert_eq!(r.size("N12"), dof);
    }
    let sizes = Record::new(3);
    assert_eq!((sizes.size("k"), sizes.size("E")), (2, 6));
    let mut r = Record::new(3);
    r.reserve(5);
    for (c, col) in Record::CHANNELS.iter().zip(r.columns_mut()) {
        let w = c.width(|s| sizes.size(s));
        let cap = match col {
            ColumnMut::F64(v) => v.capacity(),
            ColumnMut::U8(v) => v.capacity(),
            ColumnMut::U32(v) => v.capacity(),
            ColumnMut::Bool(v) => v.capacity(),
            ColumnMut::Vec6(v) => 6 * v.capacity(),
        };
        assert!(cap >= 5 * w, "{}: capacity {cap} for 5 rows of {w}", c.name);
    }
}

#[test]
fn each_column_is_the_field_of_its_name_with_rows_of_its_width() {
    let (_, r) = lift_record();
    let k = r.len();
    assert!(k > 2);
    let columns = r.columns();
    let by_name = |n: &str| columns[Record::CHANNELS.iter().position(|c| c.name == n).unwrap()];
    assert_eq!(by_name("t"), Column::F64(&r.t));
    assert_eq!(by_name("eps_ref"), Column::F64(&r.eps_ref));
    assert_eq!(by_name("grasp_cop"), Column::F64(&r.grasp_cop));
    assert_eq!(by_name("saturated"), Column::U32(&r.saturated));
    assert_eq!(by_name("limits"), Column::U8(&r.limits));
    assert_eq!(by_name("force_policy"), Column::U8(&r.force_policy));
    for (c, col) in Record::CHANNELS.iter().zip(columns) {
        assert_eq!(col.len(), k * c.width(|s| r.size(s)), "{}", c.name);
        let dtype = match col {
            Column::F64(_) => Dtype::F64,
            Column::U8(_) => Dtype::U8,
            Column::U32(_) => Dtype::U32,
            Column::Bool(_) => Dtype::Bool,
            Column::Vec6(_) => panic!("{}: the closed chain's record has no channel of 6-vectors", c.name),
        };
        assert_eq!(dtype, c.dtype, "{}", c.name);
    }
    // Truncating through the schema's list keeps every channel's rows in step.
    let mut short = r.clone();
    short.truncate(2);
    assert!(short.check_rows().is_ok());
    for (c, col) in Record::CHANNELS.iter().zip(short.columns()) {
        assert_eq!(col.len(), 2 * c.width(|s| r.size(s)), "{}", c.name);
    }
    // A channel one value short is found by its index in the schema.
    let mut bad = r.clone();
    bad.grasp_normal.pop();
    let i = Record::CHANNELS.iter().position(|c| c.name == "grasp_normal").unwrap();
    assert_eq!(bad.check_rows(), Err((i, 2 * k, 2 * k - 1)));
}

fn kind(v: &FieldValue<'_>) -> FieldType {
    match v {
        FieldValue::Int(_) => FieldType::Int,
        FieldValue::Float(_) => FieldType::Float,
        FieldValue::Str(_) => FieldType::Str,
        FieldValue::OptInt(_) => FieldType::OptInt,
        FieldValue::OptFloat(_) => FieldType::OptFloat,
        FieldValue::OptStr(_) => FieldType::OptStr,
    }
}

#[test]
fn every_summary_field_is_described_once_and_valued_by_its_type() {
    for fields in [RunSummary::fields_for(2), ContactRunSummary::FIELDS] {
        let mut names: Vec<&str> = fields.iter().map(|f| f.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), fields.len(), "a field named twice");
        for f in fields {
            assert!(!f.doc.is_empty() && !f.doc.contains('\n'), "{}", f.name);
            let named = matches!(f.dtype, FieldType::Str | FieldType::OptStr) || f.name.ends_with("_joint");
            assert_eq!(f.unit.is_empty(), named, "{}: unit {:?}", f.name, f.unit);
        }
    }
    let (model, r) = lift_record();
    let s = RunSummary::of(&r, &model).unwrap();
    let values = s.values();
    assert_eq!(values.len(), RunSummary::fields_for(2).len());
    for (f, v) in RunSummary::fields_for(2).iter().zip(&values) {
        assert_eq!(kind(v), f.dtype, "{}", f.name);
    }
    let value = |n: &str| values[RunSummary::fields_for(2).iter().position(|f| f.name == n).unwrap()].clone();
    assert_eq!(value("steps"), FieldValue::Int(s.steps));
    assert_eq!(value("max_pose_error_m"), FieldValue::Float(s.max_pose_error_m));
    assert_eq!(value("max_closure_error_rad"), FieldValue::Float(s.max_closure_error_rad));
    assert_eq!(value("grasp2_contact"), FieldValue::Str(s.grasps[1].contact));
    assert_eq!(value("grasp1_first_slip_s"), FieldValue::OptFloat(s.grasps[0].first_slip_s));
    assert_eq!(value("arm2_peak_velocity_joint"), FieldValue::OptStr(s.headroom[1].velocity_pct.as_ref().map(|f| f.name.as_str())));
    assert_eq!(value("force_policy_violated_steps"), FieldValue::Int(s.policy_steps[3]));
    assert_eq!(value("position_limit_excess"), FieldValue::Float(s.position_limit.worst.as_ref().map_or(0.0, |w| w.excess)));
}


// --- the contact record ----------------------------------------------------------------------

fn contact_record(wrist: bool) -> (chaindyn::Model, chaindyn::sim::ContactRecord) {
    use chaindyn::contact::ContactKind;
    let make = if wrist { crate::common::task::wrist_simulation } else { crate::common::task::simulation };
    let mut sim = make(1.0, 1.0, ContactKind::Point, 1e-3, true);
    sim.run(0.01).unwrap();
    (sim.robot().clone(), sim.take_record())
}

#[test]
fn every_contact_channel_is_described_once_and_only_the_end_effectors_are_optional() {
    use chaindyn::sim::ContactRecord;
    let mut names: Vec<&str> = ContactRecord::CHANNELS.iter().map(|c| c.name).collect();
    assert_eq!(names.len(), 17);
    assert_eq!(names[0], "t", "the first channel is the time, which counts the rows");
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), ContactRecord::CHANNELS.len(), "a channel named twice");
    for c in ContactRecord::CHANNELS {
        assert!(!c.unit.is_empty(), "{}: no unit", c.name);
        assert!(!c.doc.is_empty() && !c.doc.contains('\n') && !c.doc.starts_with(' ') && c.doc.ends_with('.'), "{}: doc {:?}", c.name, c.doc);
        for d in c.shape {
            match d {
                Dim::Size(s) | Dim::Less(_, s) => assert!(["n", "nq_e", "nv_e", "d"].contains(s), "{}: a size the contact record does not have", c.name),
                Dim::Fixed(k) => assert!(*k > 0, "{}", c.name),
            }
        }
        assert_eq!(c.optional, ["ee_q", "ee_v"].contains(&c.name), "{}", c.name);
    }
    assert!(Record::CHANNELS.iter().all(|c| !c.optional), "the closed chain's channels are all filled");
    let find = |n: &str| -> &ChannelInfo { ContactRecord::CHANNELS.iter().find(|c| c.name == n).unwrap() };
    assert_eq!(find("motion_error").shape, &[Dim::Less(6, "d")]);
    assert_eq!(find("f2c").shape, &[Dim::Size("d")]);
    assert_eq!(find("env_q").shape, &[Dim::Size("nq_e")]);
    assert_eq!(find("ee_q").shape, &[Dim::Fixed(7)]);
    assert_eq!((find("separated").dtype, find("tipped").dtype, find("limits").dtype, find("fc").dtype), (Dtype::Bool, Dtype::Bool, Dtype::U8, Dtype::F64));
    let r = ContactRecord { n: 7, nqe: 7, nve: 6, d: 2, ..Default::default() };
    assert_eq!((r.size("n"), r.size("nq_e"), r.size("nv_e"), r.size("d"), r.size("N12")), (7, 7, 6, 2, 0));
    assert_eq!(find("motion_error").width(|s| r.size(s)), 4);
    assert_eq!(find("q").width(|s| r.size(s)), 7);
}

#[test]
fn each_contact_column_is_the_field_of_its_name_and_the_optional_ones_are_filled_together() {
    use chaindyn::sim::ContactRecord;
    for wrist in [false, true] {
        let (_, mut r) = contact_record(wrist);
        let k = r.len();
        assert!(k > 5);
        assert_eq!(r.has_optional(), wrist);
        {
            let columns = r.columns();
            let by_name = |n: &str| columns[ContactRecord::CHANNELS.iter().position(|c| c.name == n).unwrap()];
            assert_eq!(by_name("t"), Column::F64(&r.t));
            assert_eq!(by_name("env_v"), Column::F64(&r.env_v));
            assert_eq!(by_name("ee_q"), Column::F64(&r.ee_q));
            assert_eq!(by_name("fc"), Column::Vec6(&r.fc));
            assert_eq!(by_name("motion_error"), Column::Vec6(&r.motion_error));
            assert_eq!(by_name("force_error"), Column::Vec6(&r.force_error));
            assert_eq!(by_name("separated"), Column::Bool(&r.separated));
            assert_eq!(by_name("limits"), Column::U8(&r.limits));
            for (c, col) in ContactRecord::CHANNELS.iter().zip(columns) {
                // A row of 6-vectors is one of them; an optional channel of a rigid arm has none.
                let w = match col {
                    Column::Vec6(_) => 1,
                    _ => c.width(|s| r.size(s)),
                };
                let rows = if r.has(c) { k } else { 0 };
                assert_eq!(col.len(), rows * w, "{} (wrist {wrist})", c.name);
                assert_eq!(r.has(c), !c.optional || wrist, "{}", c.name);
            }
        }
        assert!(r.check_rows().is_ok());
        // One optional channel filled without the other, or a row short: found by its index.
        let index = |n: &str| ContactRecord::CHANNELS.iter().position(|c| c.name == n).unwrap();
        let mut bad = r.clone();
        if wrist {
            bad.ee_v.clear();
            assert_eq!(bad.check_rows(), Err((index("ee_v"), 6 * k, 0)));
        } else {
            bad.ee_q.extend_from_slice(&[0.0; 7]);
            assert_eq!(bad.check_rows(), Err((index("ee_q"), 7 * k, 7)));
        }
        let mut bad = r.clone();
        bad.f2c.pop();
        assert_eq!(bad.check_rows(), Err((index("f2c"), k, k - 1)));
        let mut bad = r.clone();
        bad.tipped.push(false);
        assert_eq!(bad.check_rows(), Err((index("tipped"), k, k + 1)));
    }
}

#[test]
fn records_saved_with_their_summaries_come_back_bit_for_bit_and_misfits_are_refused() {
    use chaindyn::sim::schema::OwnedFieldValue;
    use chaindyn::sim::ContactRecord;
    use chaindyn::state::{encode, RecordWithSummary, Saved, StateError, StateKind};
    let (model, r) = lift_record();
    let summary: Vec<OwnedFieldValue> = RunSummary::of(&r, &model).unwrap().values().iter().map(FieldValue::to_owned_value).collect();
    let saved = RecordWithSummary { record: r.clone(), summary: summary.clone() };
    let bytes = saved.to_bytes();
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), StateKind::RecordWithSummary.code());
    let back = RecordWithSummary::<Record>::from_bytes(&bytes).unwrap();
    assert_eq!(back, saved);
    assert_eq!(back.to_bytes(), bytes);
    let values: Vec<FieldValue<'_>> = back.summary.iter().map(OwnedFieldValue::as_value).collect();
    assert_eq!(values, RunSummary::of(&r, &model).unwrap().values().to_vec());
    // A summary of the wrong length or with a value of another type; a record that does not fit.
    let again = |s: &RecordWithSummary<Record>| RecordWithSummary::<Record>::from_bytes(&encode(StateKind::RecordWithSummary, s));
    let mut s = saved.clone();
    s.summary.pop();
    assert!(matches!(again(&s), Err(StateError::Length { what, expected, .. }) if what == "summary" && expected == RunSummary::fields_for(2).len()));
    let mut s = saved.clone();
    s.summary[0] = OwnedFieldValue::Str("many".into());
    assert!(matches!(again(&s), Err(StateError::Payload { reason, .. }) if reason.contains("'steps'")));
    let mut s = saved.clone();
    s.record.energy.pop();
    assert!(matches!(again(&s), Err(StateError::Length { .. })));
    // A contact record's summary is not a closed chain's.
    assert!(matches!(RecordWithSummary::<ContactRecord>::from_bytes(&bytes), Err(StateError::Kind { .. })));
    for wrist in [false, true] {
        let (robot, r) = contact_record(wrist);
        let summary: Vec<OwnedFieldValue> = ContactRunSummary::of(&r, &robot).unwrap().values().iter().map(FieldValue::to_owned_value).collect();
        let saved = RecordWithSummary { record: r.clone(), summary };
        let bytes = saved.to_bytes();
        let back = RecordWithSummary::<ContactRecord>::from_bytes(&bytes).unwrap();
        assert_eq!(back.to_bytes(), bytes);
        assert_eq!(format!("{:?}", back.record), format!("{r:?}"));
        let mut s = saved.clone();
        s.record.ee_v.extend_from_slice(&[0.0; 6]);
        let what = if wrist { "record ee_v" } else { "record ee_q" };
        assert!(matches!(RecordWithSummary::<ContactRecord>::from_bytes(&encode(StateKind::ContactRecordWithSummary, &s)), Err(StateError::Length { what: w, .. }) if w == what), "wrist {wrist}");
        let mut s = saved.clone();
        s.summary.push(OwnedFieldValue::Int(1));
        assert!(matches!(RecordWithSummary::<ContactRecord>::from_bytes(&encode(StateKind::ContactRecordWithSummary, &s)), Err(StateError::Length { .. })));
    }
}
