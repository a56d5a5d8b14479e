//! `chaindyn resolve SCENARIO.toml`: the scenario with every start configuration that the
//! loader solves by inverse kinematics written in, so that it can be frozen.
//!
//! A two-arm scenario with `object.pose` gets each arm's solved `q0`; a contact scenario with
//! `robot.start_pose` gets the robot's. The pose is kept: the loader then seeds the inverse
//! kinematics with the written `q0`, which is already a solution to the IK's tolerance, so the
//! first run converges before any step and returns it unchanged — the resolved scenario runs
//! from the same bits (a `q0` without the pose would be closed onto the chain by a Newton
//! projection instead, which may move it in the last digits). Each number is written in its
//! shortest form that reads back as the same `f64`. Everything else of the text — comments,
//! layout, key order — is kept: a `q0` already given is replaced in place, a missing one is
//! added on the line after the arm's last key. The result is loaded again and its start
//! configuration compared bit for bit with the original's before it is returned.

use crate::scenario::ScenarioError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

type SpannedTable = BTreeMap<String, Spanned<toml::Value>>;

/// The tables of a scenario that hold a `q0`, with each value's place in the text.
#[derive(Deserialize)]
struct Places {
    #[serde(default)]
    arm: Vec<SpannedTable>,
    #[serde(default)]
    robot: Option<SpannedTable>,
}

/// The outcome of [`resolve`].
#[derive(Debug, PartialEq)]
pub struct Resolved {
    /// The scenario text with the solved start configurations written in (the input as it is
    /// when nothing is solved).
    pub text: String,
    /// The tables given a solved `q0` (`arm[0]`, `arm[1]`, `robot`); empty when the scenario
    /// solves nothing.
    pub tables: Vec<String>,
}

/// The scenario `text` (named `file` in errors, relative URDF paths from `dir`) with every
/// solved `q0` written in. Errors: the scenario's own load error, or a layout where the `q0`
/// cannot be placed (then the values to add by hand are named).
pub fn resolve(text: &str, file: &str, dir: &Path) -> Result<Resolved, ScenarioError> {
    let err = |message: String| ScenarioError::new(file, message);
    // (table, path in the document, solved q0)
    let mut solved: Vec<(String, Option<usize>, Vec<f64>)> = Vec::new();
    let start_q0 = |text: &str| -> Result<Vec<f64>, ScenarioError> {
        if crate::files::is_contact_scenario(text) {
            Ok(crate::contact_scenario::load(text, file, dir)?.q0)
        } else {
            Ok(crate::scenario::load(text, file, dir)?.q0)
        }
    };
    if crate::files::is_contact_scenario(text) {
        let built = crate::contact_scenario::load(text, file, dir)?;
        if built.q0_solved {
            solved.push(("robot".into(), None, built.q0.clone()));
        }
    } else {
        let built = crate::scenario::load(text, file, dir)?;
        if built.q0_solved {
            for (i, (_, q)) in built.arm_q0().iter().enumerate() {
                solved.push((format!("arm[{i}]"), Some(i), q.to_vec()));
            }
        }
    }
    if solved.is_empty() {
        return Ok(Resolved { text: text.to_string(), tables: Vec::new() });
    }
    let before = start_q0(text)?;
    let places: Places = toml::from_str(text).map_err(|e| err(crate::scenario::toml_message(text, &e)))?;
    let newline = if text.contains("\r\n") { "\r\n" } else { "\n" };
    // The edits, applied from the end of the text so that earlier offsets stay valid.
    let mut edits: Vec<(usize, usize, String)> = Vec::new();
    for (table, index, q) in &solved {
        let keys = match index {
            Some(i) => places.arm.get(*i),
            None => places.robot.as_ref(),
        }
        .ok_or_else(|| err(format!("{table}: not found in the text")))?;
        let list = crate::files::float_list(q);
        match keys.get("q0") {
            Some(v) => edits.push((v.span().start, v.span().end, list)),
            None => edits.push(insertion(text, keys, &list, newline).ok_or_else(|| err(cannot_place(table, &list)))?),
        }
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0));
    let mut out = text.to_string();
    for (start, end, with) in &edits {
        out.replace_range(*start..*end, with);
    }
    // The result must be the input with only the q0 set, and start from the same bits.
    let expected = with_q0(text, &solved).ok_or_else(|| err("the scenario does not parse as a table".into()))?;
    let got = toml::from_str::<toml::Table>(&out).ok();
    if got.as_ref() != Some(&expected) {
        let tables = solved.iter().map(|(t, _, q)| format!("{t}.q0 = {}", crate::files::float_list(q))).collect::<Vec<_>>().join("; ");
        return Err(err(format!("cannot write the solved q0 into this layout of the tables; add them by hand: {tables}")));
    }
    let after = start_q0(&out)?;
    if before.iter().map(|x| x.to_bits()).ne(after.iter().map(|x| x.to_bits())) {
        return Err(err("the resolved scenario does not start from the same configuration (please report this)".into()));
    }
    Ok(Resolved { text: out, tables: solved.into_iter().map(|(t, _, _)| t).collect() })
}

fn cannot_place(table: &str, list: &str) -> String {
    format!("cannot place the solved q0 in the table {table}; add it by hand: q0 = {list}")
}

/// Where to add `q0 = list` to a table without one: on a new line after the line of its last
/// value given in it (a key of an `[[arm]]` or `[robot]` table), with that line's indentation;
/// or, for an inline table, `, q0 = list` after its last value.
fn insertion(text: &str, keys: &SpannedTable, list: &str, newline: &str) -> Option<(usize, usize, String)> {
    // Values written in the table's own section: not sub-tables given under their own header.
    let inline = |v: &Spanned<toml::Value>| !matches!(v.get_ref(), toml::Value::Table(_)) || text.get(v.span()).is_some_and(|s| s.starts_with('{'));
    let end = keys.values().filter(|v| inline(v)).map(|v| v.span().end).max()?;
    let line_start = text[..end].rfind('\n').map_or(0, |i| i + 1);
    let rest = &text[end..];
    // An inline table: the value is followed by `,` or `}` (after blanks) on its line.
    let after = rest.trim_start_matches([' ', '\t']);
    if after.starts_with(',') || after.starts_with('}') {
        return Some((end, end, format!(", q0 = {list}")));
    }
    let line_end = end + rest.find('\n').map_or(rest.len(), |i| if rest[..i].ends_with('\r') { i - 1 } else { i });
    let indent: String = text[line_start..].chars().take_while(|c| *c == ' ' || *c == '\t').collect();
    Some((line_end, line_end, format!("{newline}{indent}q0 = {list}")))
}

/// The document of `text` with each solved table's `q0` set (the expected result).
fn with_q0(text: &str, solved: &[(String, Option<usize>, Vec<f64>)]) -> Option<toml::Table> {
    let mut doc = toml::from_str::<toml::Table>(text).ok()?;
    for (_, index, q) in solved {
        let value = toml::Value::Array(q.iter().map(|x| toml::Value::Float(*x)).collect());
        let table = match index {
            Some(i) => doc.get_mut("arm")?.as_array_mut()?.get_mut(*i)?.as_table_mut()?,
            None => doc.get_mut("robot")?.as_table_mut()?,
        };
        table.insert("q0".into(), value);
    }
    Some(doc)
}
