//! A linear pre-scan of URDF text, run before the XML parser sees it.
//!
//! The parser behind urdf-rs builds the element tree with recursive functions (conversion,
//! printing, deserialising, dropping), so a deeply nested document overflows the stack. This
//! scan walks the markup once with the same tokenisation rules as that parser (start and end
//! tags, quoted attribute values, comments, CDATA, processing instructions, DOCTYPE) and keeps
//! only a stack bounded by [`MAX_URDF_DEPTH`]. It refuses, naming the line:
//! - text longer than [`MAX_URDF_BYTES`], more than [`MAX_URDF_ELEMENTS`] elements, or
//!   elements nested deeper than [`MAX_URDF_DEPTH`];
//! - malformed markup (what the parser would reject, reported before it is built);
//! - a second root element, or text outside the root element (the parser would silently
//!   drop everything after the first root);
//! - `<origin>`/`<axis>` vectors with a token that is not a number (urdf-rs skips such tokens
//!   silently), and `quat_xyzw` values that are not four finite numbers of magnitude at most
//!   [`super::MAX_MAGNITUDE`] with a largest component of at least 1e-12 (urdf-rs turns a NaN,
//!   zero or overflowing quaternion into the identity).

use crate::model::{ModelError, VectorProblem};

/// The largest URDF text accepted, in bytes (64 MiB); files are read no further than this.
pub const MAX_URDF_BYTES: u64 = 64 << 20;
/// The deepest element nesting accepted (the root element is depth 1). Real URDFs nest about
/// six deep (`robot/link/visual/geometry/mesh`); Gazebo extensions add a few levels.
pub const MAX_URDF_DEPTH: usize = 100;
/// The most elements accepted in one URDF: the parser's tree takes about 600 bytes per
/// element, so this bounds its memory near 600 MiB. A 100,000-link chain with an inertial on
/// every link takes about 1,000,000 elements.
pub const MAX_URDF_ELEMENTS: usize = 1_000_000;

fn is_ws(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | b'\n')
}

struct Open<'a> {
    name: &'a [u8],
    /// The value of its `name` attribute, if any.
    label: Option<&'a str>,
}

struct Scanner<'a> {
    s: &'a [u8],
    text: &'a str,
    i: usize,
    stack: Vec<Open<'a>>,
    elements: usize,
    root_seen: bool,
}

impl<'a> Scanner<'a> {
    fn position(&self, at: usize) -> (usize, usize) {
        let before = &self.s[..at.min(self.s.len())];
        let line = before.iter().filter(|&&c| c == b'\n').count() + 1;
        let column = before.len() - before.iter().rposition(|&c| c == b'\n').map_or(0, |p| p + 1) + 1;
        (line, column)
    }

    fn malformed(&self, at: usize, message: &str) -> ModelError {
        let (line, column) = self.position(at);
        ModelError::Parse { message: format!("line {line}, column {column}: {}", super::printable(message)) }
    }

    /// Index of the first occurrence of `pat` at or after `from`.
    fn find(&self, from: usize, pat: &[u8]) -> Option<usize> {
        if from > self.s.len() {
            return None;
        }
        self.s[from..].windows(pat.len()).position(|w| w == pat).map(|p| from + p)
    }

    fn str_of(&self, a: usize, b: usize) -> &'a str {
        // Markup delimiters are ASCII, so these offsets are character boundaries of the text.
        self.text.get(a..b).unwrap_or("")
    }

    /// The innermost enclosing `<link>` or `<joint>`, for error messages.
    fn context(&self) -> String {
        for o in self.stack.iter().rev() {
            if o.name == b"link" || o.name == b"joint" {
                let kind = String::from_utf8_lossy(o.name);
                return match o.label {
                    Some(l) => format!("{kind} '{}'", super::printable(l)),
                    None => format!("a {kind} without a name"),
                };
            }
        }
        "the robot".to_string()
    }

    fn run(mut self) -> Result<(), ModelError> {
        let n = self.s.len();
        // A byte-order mark may open the text.
        if self.s.starts_with("\u{feff}".as_bytes()) {
            self.i = 3;
        }
        while self.i < n {
            let c = self.s[self.i];
            if c != b'<' {
                let start = self.i;
                let end = self.find(self.i, b"<").unwrap_or(n);
                if self.stack.is_empty() && self.s[start..end].iter().any(|&c| !is_ws(c)) {
                    let at = start + self.s[start..end].iter().position(|&c| !is_ws(c)).unwrap_or(0);
                    let where_ = if self.root_seen { "after" } else { "before" };
                    return Err(self.malformed(at, &format!("text {where_} the root element")));
                }
                self.i = end;
                continue;
            }
            let start = self.i;
            match self.s.get(self.i + 1).copied() {
                None => return Err(self.malformed(start, "unexpected end of text after '<'")),
                Some(b'?') => {
                    // Ends at the first '>' after a '?' (as the parser does).
                    let q = self.find(self.i + 2, b"?").ok_or_else(|| self.malformed(start, "unterminated processing instruction"))?;
                    let e = self.find(q + 1, b">").ok_or_else(|| self.malformed(start, "unterminated processing instruction"))?;
                    self.i = e + 1;
                }
                Some(b'!') => self.exclamation(start)?,
                Some(b'/') => self.end_tag(start)?,
                Some(_) => self.start_tag(start)?,
            }
        }
        if let Some(open) = self.stack.last() {
            let name = String::from_utf8_lossy(open.name).into_owned();
            return Err(self.malformed(n, &format!("unexpected end of text inside <{name}>")));
        }
        if !self.root_seen {
            return Err(ModelError::Parse { message: "no root element".into() });
        }
        Ok(())
    }

    fn exclamation(&mut self, start: usize) -> Result<(), ModelError> {
        let rest = &self.s[start..];
        if rest.starts_with(b"<!--") {
            // The first "--" closes the comment and must be followed by '>'.
            let d = self.find(start + 4, b"--").ok_or_else(|| self.malformed(start, "unterminated comment"))?;
            if self.s.get(d + 2) != Some(&b'>') {
                return Err(self.malformed(d, "'--' inside a comment"));
            }
            self.i = d + 3;
        } else if rest.starts_with(b"<![CDATA[") {
            let e = self.find(start + 9, b"]]>").ok_or_else(|| self.malformed(start, "unterminated CDATA section"))?;
            if self.stack.is_empty() {
                return Err(self.malformed(start, "CDATA outside the root element"));
            }
            self.i = e + 3;
        } else if rest.starts_with(b"<!DOCTYPE") && rest.get(9).is_some_and(|&c| is_ws(c)) {
            // The parser ends a DOCTYPE at its first '>' (no internal subset).
            let e = self.find(start + 10, b">").ok_or_else(|| self.malformed(start, "unterminated DOCTYPE"))?;
            self.i = e + 1;
        } else {
            return Err(self.malformed(start, "malformed markup after '<!'"));
        }
        Ok(())
    }

    fn end_tag(&mut self, start: usize) -> Result<(), ModelError> {
        let n = self.s.len();
        let mut i = start + 2;
        while i < n && !is_ws(self.s[i]) && self.s[i] != b'>' {
            i += 1;
        }
        let name = &self.s[start + 2..i.min(n)];
        while i < n && is_ws(self.s[i]) {
            i += 1;
        }
        if i >= n {
            return Err(self.malformed(start, "unterminated end tag"));
        }
        if self.s[i] != b'>' {
            return Err(self.malformed(i, "expected '>' to close an end tag"));
        }
        match self.stack.pop() {
            Some(open) if open.name == name => {}
            Some(open) => {
                let (o, c) = (String::from_utf8_lossy(open.name), String::from_utf8_lossy(name));
                return Err(self.malformed(start, &format!("</{c}> closes <{o}>")));
            }
            None => return Err(self.malformed(start, "end tag without a start tag")),
        }
        self.i = i + 1;
        Ok(())
    }

    fn start_tag(&mut self, start: usize) -> Result<(), ModelError> {
        let n = self.s.len();
        if self.stack.is_empty() && self.root_seen {
            let name_end = (start + 1..n).find(|&k| is_ws(self.s[k]) || self.s[k] == b'>' || self.s[k] == b'/').unwrap_or(n);
            let name = self.str_of(start + 1, name_end).to_string();
            return Err(self.malformed(start, &format!("a second root element <{name}> (a URDF has one <robot> element)")));
        }
        if self.stack.len() >= MAX_URDF_DEPTH {
            let (line, _) = self.position(start);
            return Err(ModelError::TooDeep { limit: MAX_URDF_DEPTH, line });
        }
        self.elements += 1;
        if self.elements > MAX_URDF_ELEMENTS {
            let (line, _) = self.position(start);
            return Err(ModelError::TooManyElements { limit: MAX_URDF_ELEMENTS, line });
        }
        // The name runs to whitespace, '/' or '>' (its first character is taken as is).
        let mut i = start + 2;
        while i < n && !is_ws(self.s[i]) && self.s[i] != b'/' && self.s[i] != b'>' {
            i += 1;
        }
        let name = &self.s[start + 1..i.min(n)];
        let mut attrs: Vec<(&'a str, &'a str)> = Vec::new();
        let self_closing;
        loop {
            while i < n && is_ws(self.s[i]) {
                i += 1;
            }
            if i >= n {
                return Err(self.malformed(start, "unterminated start tag"));
            }
            match self.s[i] {
                b'>' => {
                    self_closing = false;
                    i += 1;
                    break;
                }
                b'/' => {
                    if self.s.get(i + 1) != Some(&b'>') {
                        return Err(self.malformed(i, "expected '>' after '/' in a tag"));
                    }
                    self_closing = true;
                    i += 2;
                    break;
                }
                _ => {
                    // An attribute: a name up to '=', then a quoted value.
                    let a = i;
                    while i < n && self.s[i] != b'=' && !is_ws(self.s[i]) {
                        i += 1;
                    }
                    let attr = self.str_of(a, i);
                    while i < n && is_ws(self.s[i]) {
                        i += 1;
                    }
                    if i >= n || self.s[i] != b'=' {
                        return Err(self.malformed(a, "malformed attribute (expected name=\"value\")"));
                    }
                    i += 1;
                    while i < n && is_ws(self.s[i]) {
                        i += 1;
                    }
                    let Some(&q) = self.s.get(i).filter(|&&q| q == b'"' || q == b'\'') else {
                        return Err(self.malformed(i, "attribute value not enclosed in ' or \""));
                    };
                    let v0 = i + 1;
                    let v1 = self.s[v0..].iter().position(|&c| c == q).map(|p| v0 + p).ok_or_else(|| self.malformed(a, "unterminated attribute value"))?;
                    attrs.push((attr, self.str_of(v0, v1)));
                    i = v1 + 1;
                }
            }
        }
        let mut names: Vec<&str> = attrs.iter().map(|(k, _)| *k).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(self.malformed(start, &format!("duplicate attribute '{}'", w[0])));
        }
        let label = attrs.iter().find(|(k, _)| *k == "name").map(|(_, v)| *v);
        self.stack.push(Open { name, label });
        self.check_values(name, &attrs, start)?;
        if self_closing {
            self.stack.pop();
        }
        self.root_seen = true;
        self.i = i;
        Ok(())
    }

    /// Number syntax of the pose and axis vectors urdf-rs reads, and the quaternion rule.
    fn check_values(&self, name: &[u8], attrs: &[(&str, &str)], start: usize) -> Result<(), ModelError> {
        if name != b"origin" && name != b"axis" {
            return Ok(());
        }
        let elem = String::from_utf8_lossy(name);
        for &(k, v) in attrs {
            let count = match k {
                "xyz" | "rpy" => 3,
                "quat_xyzw" if name == b"origin" => 4,
                _ => continue,
            };
            // Values with entity references are left to the parser.
            if v.contains('&') {
                continue;
            }
            let vals: Result<Vec<f64>, _> = v.split_whitespace().map(str::parse::<f64>).collect();
            let bad = |reason: VectorProblem| ModelError::BadVector {
                element: self.context(),
                what: format!("{elem} {k}"),
                value: super::printable(v),
                reason,
                line: self.position(start).0,
            };
            let vals = match vals {
                Ok(vals) if vals.len() == count => vals,
                _ => return Err(bad(VectorProblem::Count { count })),
            };
            if count == 4 {
                if vals.iter().any(|x| !x.is_finite()) {
                    return Err(bad(VectorProblem::NotFinite));
                }
                let m = vals.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if m > super::MAX_MAGNITUDE {
                    return Err(bad(VectorProblem::TooLarge { limit: super::MAX_MAGNITUDE }));
                }
                if m < 1e-12 {
                    return Err(bad(VectorProblem::ZeroQuaternion));
                }
            }
        }
        Ok(())
    }
}

/// Check URDF text before it is parsed (see the module documentation).
pub(crate) fn prescan(text: &str) -> Result<(), ModelError> {
    if text.len() as u64 > MAX_URDF_BYTES {
        return Err(ModelError::TooLarge { bytes: text.len() as u64, limit: MAX_URDF_BYTES });
    }
    Scanner { s: text.as_bytes(), text, i: 0, stack: Vec::new(), elements: 0, root_seen: false }.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_counts_leaves_and_skips_markup_in_comments_and_values() {
        let deep = |d: usize| format!("{}{}", "<a>".repeat(d - 1) + "<b/>", "</a>".repeat(d - 1));
        prescan(&deep(MAX_URDF_DEPTH)).unwrap();
        assert!(matches!(prescan(&deep(MAX_URDF_DEPTH + 1)), Err(ModelError::TooDeep { .. })));
        // Closing tags inside comments, CDATA and attribute values close nothing.
        let hidden = format!("<r><!-- {} --><x v=\"{}\">{}<![CDATA[{}]]></x></r>", "</a>".repeat(5), "</a>".repeat(5), "", "</a>");
        prescan(&hidden).unwrap();
        let sneaky = format!("<r>{}<!-- {} -->{}</r>", "<a>".repeat(60), "</a>".repeat(60), "<a>".repeat(60));
        assert!(matches!(prescan(&sneaky), Err(ModelError::TooDeep { .. })));
    }

    #[test]
    fn structure_errors_name_the_line() {
        let e = prescan("<robot name=\"a\"/>\n<robot name=\"b\"/>").unwrap_err();
        assert!(e.to_string().contains("line 2") && e.to_string().contains("second root"), "{e}");
        assert!(prescan("<?xml version=\"1.0\"?>\n<!-- c -->\n<robot/>\n").is_ok());
        assert!(prescan("<r><a></r>").is_err());
        assert!(prescan("<r a=\"1\" a=\"2\"/>").is_err());
        assert!(prescan("<r>").is_err());
        assert!(prescan("").is_err());
        assert!(prescan("<r/>junk").is_err());
    }

    #[test]
    fn quaternions_and_vectors() {
        let o = |attr: &str| format!("<robot><joint name=\"j\"><origin {attr}/></joint></robot>");
        prescan(&o("quat_xyzw=\"0 0 0 1\"")).unwrap();
        for bad in ["nan 0 0 1", "0 0 0 0", "1e300 0 0 1", "inf 0 0 1", "0 0 1", "1e-13 0 0 0"] {
            let e = prescan(&o(&format!("quat_xyzw=\"{bad}\""))).unwrap_err();
            assert!(matches!(&e, ModelError::BadVector { element, .. } if element == "joint 'j'"), "{bad}: {e}");
        }
        assert!(prescan(&o("xyz=\"1 x 2 3\"")).is_err());
        prescan(&o("xyz=\" 1  2 3 \" rpy=\"0 0 0\"")).unwrap();
    }
}
