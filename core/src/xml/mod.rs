//! Mitsuba XML: reading a scene file into a tree of [`Node`]s that remember their
//! `file:line:col`, with `<include>`, `<default>`, `$name` substitution and the
//! upgrade of pre-2.0 files (camelCase names to snake_case, `lookAt` to `lookat`).
//!
//! Plugins are built from this tree by `crate::loader`; [`props::Plugin`] tracks
//! which properties were read so that unread ones are reported, as Mitsuba does.

pub mod props;

use crate::error::{Error, Loc, Result};
use crate::resolver::Resolver;
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One XML element after includes, defaults and substitution.
#[derive(Debug, Clone)]
pub struct Node {
    pub tag: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Node>,
    pub loc: Loc,
}

impl Node {
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
    pub fn req_attr(&self, key: &str) -> Result<&str> {
        self.attr(key).ok_or_else(|| Error::at(&self.loc, format!("<{}> is missing the attribute '{key}'", self.tag)))
    }
    /// Reject attributes other than the listed ones (Mitsuba is just as strict).
    pub fn check_attrs(&self, allowed: &[&str]) -> Result<()> {
        for (k, _) in &self.attrs {
            if !allowed.contains(&k.as_str()) {
                return Err(Error::at(&self.loc, format!("<{}>: unexpected attribute '{k}'", self.tag)));
            }
        }
        Ok(())
    }
    /// `<tag type="x">` for messages.
    pub fn describe(&self) -> String {
        match (self.attr("type"), self.attr("name")) {
            (Some(t), _) => format!("<{} type=\"{t}\">", self.tag),
            (None, Some(n)) => format!("<{} name=\"{n}\">", self.tag),
            _ => format!("<{}>", self.tag),
        }
    }
}

/// Parameters given on the command line (`-D key=value`); they win over `<default>`.
pub type Params = Vec<(String, String)>;

/// Mitsuba's `string::to_snake_case`, as applied to property names of pre-2.0 files:
/// an underscore before each run of capitals that follows a lower-case letter or digit.
pub fn to_snake_case(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 4);
    let mut prev_lower = false;
    for c in s.chars() {
        if c.is_ascii_uppercase() {
            if prev_lower {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
            prev_lower = false;
        } else {
            out.push(c);
            prev_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        }
    }
    out
}

struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    fn new(text: &str) -> Self {
        let mut starts = vec![0];
        for (i, b) in text.bytes().enumerate() {
            if b == b'\n' {
                starts.push(i + 1);
            }
        }
        LineIndex { starts }
    }
    fn loc(&self, file: &Arc<PathBuf>, text: &str, pos: usize) -> Loc {
        let line = match self.starts.binary_search(&pos) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        let start = self.starts[line];
        let col = text[start..pos.min(text.len())].chars().count() + 1;
        Loc { file: file.clone(), line: line as u32 + 1, col: col as u32 }
    }
}

/// Parse a scene file; `params` are the `-D` overrides.
pub fn parse_file(path: &Path, params: &Params, resolver: &mut Resolver) -> Result<Node> {
    let bytes = resolver.read(path)?;
    let text = String::from_utf8(bytes).map_err(|_| Error::file(path, "not valid UTF-8"))?;
    parse_str(&text, path, params, resolver)
}

/// Parse scene text as if it were the file `path` (relative names resolve beside it).
pub fn parse_str(text: &str, path: &Path, params: &Params, resolver: &mut Resolver) -> Result<Node> {
    let mut state = ParseState { params: HashMap::new(), overridden: Default::default(), depth: 0 };
    for (k, v) in params {
        state.params.insert(k.clone(), v.clone());
        state.overridden.insert(k.clone());
    }
    let root = read_tree(text, path)?;
    if root.tag != "scene" {
        return Err(Error::at(&root.loc, format!("the root element must be <scene>, not <{}>", root.tag)));
    }
    let root = state.expand(root, resolver)?;
    Ok(root)
}

struct ParseState {
    params: HashMap<String, String>,
    overridden: std::collections::HashSet<String>,
    depth: u32,
}

impl ParseState {
    /// Defaults, substitution and includes, in document order, like Mitsuba.
    fn expand(&mut self, mut root: Node, resolver: &mut Resolver) -> Result<Node> {
        let version = parse_version(&root)?;
        if version.0 < 2 {
            upgrade_v1(&mut root);
        }
        self.substitute(&mut root)?;
        let children = std::mem::take(&mut root.children);
        let mut out = Vec::with_capacity(children.len());
        for child in children {
            self.expand_child(child, resolver, &mut out)?;
        }
        root.children = out;
        Ok(root)
    }

    fn expand_child(&mut self, mut node: Node, resolver: &mut Resolver, out: &mut Vec<Node>) -> Result<()> {
        match node.tag.as_str() {
            "default" => {
                node.check_attrs(&["name", "value"])?;
                let name = node.req_attr("name")?.to_string();
                let value = node.req_attr("value")?.to_string();
                if name.is_empty() {
                    return Err(Error::at(&node.loc, "<default> with an empty name"));
                }
                if !self.overridden.contains(&name) {
                    self.params.insert(name, value);
                }
                Ok(())
            }
            "include" => {
                self.substitute(&mut node)?;
                node.check_attrs(&["filename"])?;
                let name = node.req_attr("filename")?;
                let path = resolver.resolve(name).map_err(|e| e.within(&node.loc))?;
                self.depth += 1;
                if self.depth > 32 {
                    return Err(Error::at(&node.loc, "includes nested more than 32 deep (a cycle?)"));
                }
                let bytes = resolver.read(&path).map_err(|e| e.within(&node.loc))?;
                let text = String::from_utf8(bytes)
                    .map_err(|_| Error::at(&node.loc, format!("{}: not valid UTF-8", path.display())))?;
                let included = read_tree(&text, &path)?;
                if included.tag != "scene" {
                    return Err(Error::at(&included.loc, "an included file must have <scene> as its root"));
                }
                if let Some(dir) = path.parent() {
                    resolver.append(dir.to_path_buf());
                }
                let included = self.expand(included, resolver)?;
                self.depth -= 1;
                out.extend(included.children);
                Ok(())
            }
            "spectrum" if node.attr("filename").is_some() => {
                // Read here, as includes are, so the file is on the scene's search path
                // and in its list of files (farm bundles ship it).
                self.substitute(&mut node)?;
                let name = node.req_attr("filename")?.to_string();
                let path = resolver.resolve(&name).map_err(|e| e.within(&node.loc))?;
                let bytes = resolver.read(&path).map_err(|e| e.within(&node.loc))?;
                let list = crate::spectrum::parse_spd(&bytes, &path).map_err(|e| e.within(&node.loc))?;
                node.attrs.retain(|(k, _)| k != "filename");
                node.attrs.push(("value".into(), list));
                out.push(node);
                Ok(())
            }
            "path" => {
                self.substitute(&mut node)?;
                node.check_attrs(&["value"])?;
                let value = node.req_attr("value")?;
                let dir = resolver.resolve_dir(value).map_err(|e| e.within(&node.loc))?;
                resolver.prepend(dir);
                Ok(())
            }
            _ => {
                self.substitute(&mut node)?;
                let children = std::mem::take(&mut node.children);
                let mut kids = Vec::with_capacity(children.len());
                for c in children {
                    self.expand_child(c, resolver, &mut kids)?;
                }
                node.children = kids;
                out.push(node);
                Ok(())
            }
        }
    }

    /// Replace `$name` in this node's attribute values (children are done as they are reached).
    fn substitute(&self, node: &mut Node) -> Result<()> {
        for (_, value) in node.attrs.iter_mut() {
            if !value.contains('$') {
                continue;
            }
            let mut out = String::with_capacity(value.len());
            let mut rest = value.as_str();
            while let Some(i) = rest.find('$') {
                out.push_str(&rest[..i]);
                let after = &rest[i + 1..];
                let len = after
                    .char_indices()
                    .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_'))
                    .map(|(j, _)| j)
                    .unwrap_or(after.len());
                let key = &after[..len];
                if key.is_empty() {
                    out.push('$');
                } else {
                    match self.params.get(key) {
                        Some(v) => out.push_str(v),
                        None => {
                            return Err(Error::at(
                                &node.loc,
                                format!(
                                    "${key} is not defined: add <default name=\"{key}\" .../> or pass -D {key}=..."
                                ),
                            ))
                        }
                    }
                }
                rest = &after[len..];
            }
            out.push_str(rest);
            *value = out;
        }
        Ok(())
    }
}

fn parse_version(root: &Node) -> Result<(u32, u32, u32)> {
    let v = root
        .attr("version")
        .ok_or_else(|| Error::at(&root.loc, "<scene> is missing the attribute 'version' (e.g. version=\"3.0.0\")"))?;
    let mut parts = [0u32; 3];
    let pieces: Vec<&str> = v.trim().split('.').collect();
    if pieces.is_empty() || pieces.len() > 3 {
        return Err(Error::at(&root.loc, format!("invalid scene version '{v}'")));
    }
    for (i, p) in pieces.iter().enumerate() {
        parts[i] = p.parse().map_err(|_| Error::at(&root.loc, format!("invalid scene version '{v}'")))?;
    }
    if parts[0] > 3 {
        return Err(Error::at(&root.loc, format!("scene version {v} is newer than kestrel understands (3.x)")));
    }
    Ok((parts[0], parts[1], parts[2]))
}

/// Mitsuba 3's upgrade of 0.x files: property names to snake_case, `lookAt` to `lookat`.
fn upgrade_v1(node: &mut Node) {
    if node.tag.eq_ignore_ascii_case("lookat") {
        node.tag = "lookat".into();
    }
    if node.tag != "default" {
        for (k, v) in node.attrs.iter_mut() {
            if k == "name" {
                *v = to_snake_case(v);
            }
        }
    }
    for c in node.children.iter_mut() {
        upgrade_v1(c);
    }
}

/// Read XML text into a raw tree (no substitution yet).
fn read_tree(text: &str, path: &Path) -> Result<Node> {
    let file = Arc::new(path.to_path_buf());
    let index = LineIndex::new(text);
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut stack: Vec<Node> = Vec::new();
    let mut root: Option<Node> = None;
    loop {
        let pos = reader.buffer_position() as usize;
        let loc = || index.loc(&file, text, pos);
        let event = reader.read_event().map_err(|e| {
            let at = reader.error_position() as usize;
            Error::at(&index.loc(&file, text, at), format!("malformed XML: {e}"))
        })?;
        match event {
            Event::Start(e) => {
                let node = element(&e, loc())?;
                stack.push(node);
            }
            Event::Empty(e) => {
                let node = element(&e, loc())?;
                attach(&mut stack, &mut root, node)?;
            }
            Event::End(_) => {
                let node = stack.pop().expect("quick-xml checks end names");
                attach(&mut stack, &mut root, node)?;
            }
            Event::Text(t) => {
                let raw: &str = t.as_ref();
                if !raw.trim().is_empty() {
                    return Err(Error::at(&loc(), format!("unexpected text '{}'", raw.trim())));
                }
            }
            Event::CData(_) => return Err(Error::at(&loc(), "unexpected CDATA section")),
            Event::Eof => break,
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err(Error::at(&open.loc, format!("<{}> is never closed", open.tag)));
    }
    root.ok_or_else(|| Error::at(&index.loc(&file, text, 0), "no root element"))
}

fn attach(stack: &mut [Node], root: &mut Option<Node>, node: Node) -> Result<()> {
    if let Some(parent) = stack.last_mut() {
        parent.children.push(node);
    } else if root.is_some() {
        return Err(Error::at(&node.loc, "more than one root element"));
    } else {
        *root = Some(node);
    }
    Ok(())
}

fn element(e: &BytesStart, loc: Loc) -> Result<Node> {
    let tag = e.name().into_inner().to_string();
    let mut attrs = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| Error::at(&loc, format!("malformed attribute: {err}")))?;
        let key = a.key.into_inner().to_string();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| Error::at(&loc, format!("attribute '{key}': {err}")))?
            .into_owned();
        if attrs.iter().any(|(k, _): &(String, String)| *k == key) {
            return Err(Error::at(&loc, format!("attribute '{key}' given twice")));
        }
        attrs.push((key, value));
    }
    Ok(Node { tag, attrs, children: Vec::new(), loc })
}
