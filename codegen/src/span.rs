//! Source positions of fields in a RON file that has already parsed.
//!
//! `ron` reports positions for syntax and type errors, but once a file is
//! deserialized the spans are gone. Validation errors (an unknown parent, a
//! negative mass) still deserve a `line:column`, so this module re-scans the
//! text into a light tree of positions and answers "where is
//! `bodies[3].joint.limits.lower`?".

use std::collections::HashMap;

/// One step of a path into the file: a struct field or a list element.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    Field(&'static str),
    Index(usize),
}

/// A path as written in errors: `bodies[3].joint.parent`.
pub fn path_string(path: &[Step]) -> String {
    let mut s = String::new();
    for step in path {
        match step {
            Step::Field(f) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(f);
            }
            Step::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// A 1-based line and column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Position {
    pub line: usize,
    pub column: usize,
}

#[derive(Debug)]
struct Node {
    at: Position,
    /// Opening and closing bracket of a group value.
    span: Option<(Position, Position)>,
    fields: HashMap<String, Node>,
    items: Vec<Node>,
}

impl Node {
    fn leaf(at: Position) -> Node {
        Node {
            at,
            span: None,
            fields: HashMap::new(),
            items: Vec::new(),
        }
    }
}

fn within(p: Position, span: (Position, Position)) -> bool {
    let key = |p: Position| (p.line, p.column);
    key(span.0) <= key(p) && key(p) <= key(span.1)
}

/// The scanned tree of a RON document.
#[derive(Debug)]
pub struct SpanTree {
    root: Option<Node>,
}

impl SpanTree {
    pub fn scan(src: &str) -> Self {
        let tokens = tokenize(src);
        let mut parser = Parser { tokens, i: 0 };
        SpanTree {
            root: parser.value(),
        }
    }

    /// Position of the value at `path`, or of its deepest existing ancestor.
    pub fn locate(&self, path: &[Step]) -> Option<Position> {
        let mut node = self.root.as_ref()?;
        for step in path {
            let next = match step {
                Step::Field(name) => node.fields.get(*name),
                Step::Index(i) => node.items.get(*i),
            };
            match next {
                Some(n) => node = n,
                None => break,
            }
        }
        Some(node.at)
    }

    /// The path (`bodies[3].joint`) of the innermost group that contains
    /// `position`: the struct a serde error at that position is about.
    pub fn path_at(&self, position: Position) -> String {
        let mut path = String::new();
        let Some(mut node) = self.root.as_ref() else {
            return path;
        };
        'descend: loop {
            for (key, child) in &node.fields {
                if child.span.is_some_and(|s| within(position, s)) {
                    if !path.is_empty() {
                        path.push('.');
                    }
                    path.push_str(key);
                    node = child;
                    continue 'descend;
                }
            }
            for (i, child) in node.items.iter().enumerate() {
                if child.span.is_some_and(|s| within(position, s)) {
                    path.push_str(&format!("[{i}]"));
                    node = child;
                    continue 'descend;
                }
            }
            return path;
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Open(char),
    Close,
    Comma,
    Colon,
    Ident(String),
    Atom,
}

fn tokenize(src: &str) -> Vec<(Tok, Position)> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line, mut col) = (0usize, 1usize, 1usize);
    let advance = |i: &mut usize, line: &mut usize, col: &mut usize, chars: &[char]| {
        if chars[*i] == '\n' {
            *line += 1;
            *col = 1;
        } else {
            *col += 1;
        }
        *i += 1;
    };
    while i < chars.len() {
        let c = chars[i];
        let here = Position { line, column: col };
        if c.is_whitespace() {
            advance(&mut i, &mut line, &mut col, &chars);
        } else if c == '/' && chars.get(i + 1) == Some(&'/') {
            while i < chars.len() && chars[i] != '\n' {
                advance(&mut i, &mut line, &mut col, &chars);
            }
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            while i < chars.len() && !(chars[i] == '*' && chars.get(i + 1) == Some(&'/')) {
                advance(&mut i, &mut line, &mut col, &chars);
            }
            for _ in 0..2 {
                if i < chars.len() {
                    advance(&mut i, &mut line, &mut col, &chars);
                }
            }
        } else if c == '#' {
            // `#![enable(…)]` attributes carry no fields: skip them whole.
            let mut depth = 0usize;
            while i < chars.len() {
                let ch = chars[i];
                advance(&mut i, &mut line, &mut col, &chars);
                match ch {
                    '[' => depth += 1,
                    ']' => {
                        depth = depth.saturating_sub(1);
                        if depth == 0 {
                            break;
                        }
                    }
                    _ => {}
                }
            }
        } else if c == '"' {
            advance(&mut i, &mut line, &mut col, &chars);
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    advance(&mut i, &mut line, &mut col, &chars);
                }
                if i < chars.len() {
                    advance(&mut i, &mut line, &mut col, &chars);
                }
            }
            if i < chars.len() {
                advance(&mut i, &mut line, &mut col, &chars);
            }
            out.push((Tok::Atom, here));
        } else if "([{".contains(c) {
            advance(&mut i, &mut line, &mut col, &chars);
            out.push((Tok::Open(c), here));
        } else if ")]}".contains(c) {
            advance(&mut i, &mut line, &mut col, &chars);
            out.push((Tok::Close, here));
        } else if c == ',' {
            advance(&mut i, &mut line, &mut col, &chars);
            out.push((Tok::Comma, here));
        } else if c == ':' {
            advance(&mut i, &mut line, &mut col, &chars);
            out.push((Tok::Colon, here));
        } else if c.is_alphabetic() || c == '_' {
            let mut word = String::new();
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                word.push(chars[i]);
                advance(&mut i, &mut line, &mut col, &chars);
            }
            out.push((Tok::Ident(word), here));
        } else {
            while i < chars.len() && !chars[i].is_whitespace() && !"()[]{},:".contains(chars[i]) {
                advance(&mut i, &mut line, &mut col, &chars);
            }
            out.push((Tok::Atom, here));
        }
    }
    out
}

struct Parser {
    tokens: Vec<(Tok, Position)>,
    i: usize,
}

impl Parser {
    fn peek(&self, k: usize) -> Option<&Tok> {
        self.tokens.get(self.i + k).map(|t| &t.0)
    }

    fn value(&mut self) -> Option<Node> {
        let (tok, at) = self.tokens.get(self.i)?.clone();
        let mut node = Node::leaf(at);
        match tok {
            Tok::Ident(name) => {
                self.i += 1;
                if let Some(Tok::Open(_)) = self.peek(0) {
                    let inner = self.group(at);
                    // `Some(x)` is transparent: paths skip the option.
                    if name == "Some" && inner.fields.is_empty() && inner.items.len() == 1 {
                        return inner.items.into_iter().next();
                    }
                    // So is a newtype variant holding a struct,
                    // `Constrained((friction: 0.8))`: `solver.friction`.
                    if inner.fields.is_empty()
                        && inner.items.len() == 1
                        && !inner.items[0].fields.is_empty()
                    {
                        let mut item = inner.items.into_iter().next()?;
                        item.at = at;
                        return Some(item);
                    }
                    node = Node { at, ..inner };
                }
            }
            Tok::Open(_) => node = self.group(at),
            _ => self.i += 1,
        }
        Some(node)
    }

    /// Parses `( … )`, `[ … ]` or `{ … }` starting at an `Open` token.
    fn group(&mut self, at: Position) -> Node {
        let open = self.tokens[self.i].1;
        self.i += 1; // the opening bracket
        let mut node = Node::leaf(at);
        let mut close = open;
        loop {
            match self.peek(0) {
                None => break,
                Some(Tok::Close) => {
                    close = self.tokens[self.i].1;
                    self.i += 1;
                    break;
                }
                Some(Tok::Comma) => self.i += 1,
                Some(Tok::Ident(key)) if self.peek(1) == Some(&Tok::Colon) => {
                    let key = key.clone();
                    let key_at = self.tokens[self.i].1;
                    self.i += 2;
                    if let Some(mut v) = self.value() {
                        // Point at the key, which is what a reader looks for.
                        v.at = key_at;
                        node.fields.insert(key, v);
                    }
                }
                Some(_) => {
                    let before = self.i;
                    if let Some(v) = self.value() {
                        node.items.push(v);
                    }
                    if self.i == before {
                        self.i += 1;
                    }
                }
            }
        }
        node.span = Some((open, close));
        node
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attributes_before_the_value_are_skipped() {
        let src = "#![enable(implicit_some)]\nModel(\n  mass: 1.0,\n)";
        let tree = SpanTree::scan(src);
        let p = tree.locate(&[Step::Field("mass")]).unwrap();
        assert_eq!((p.line, p.column), (3, 3));
    }

    #[test]
    fn a_newtype_variant_of_a_struct_is_transparent() {
        let src = "(\n  solver: Constrained((\n    friction: -1.0,\n  )),\n)";
        let tree = SpanTree::scan(src);
        let p = tree
            .locate(&[Step::Field("solver"), Step::Field("friction")])
            .unwrap();
        assert_eq!((p.line, p.column), (3, 5));
        let inside = Position {
            line: 3,
            column: 16,
        };
        assert_eq!(tree.path_at(inside), "solver");
    }

    #[test]
    fn locates_nested_fields_and_items() {
        let src = "Model(\n  name: \"a\", // c\n  bodies: [\n    (name: \"b\", mass: 1.0),\n    (name: \"c\",\n     mass: -2.0, joint: Revolute(at: (0.0, 1.0))),\n  ],\n)";
        let tree = SpanTree::scan(src);
        let p = tree
            .locate(&[Step::Field("bodies"), Step::Index(1), Step::Field("mass")])
            .unwrap();
        assert_eq!((p.line, p.column), (6, 6));
        let p = tree
            .locate(&[
                Step::Field("bodies"),
                Step::Index(1),
                Step::Field("joint"),
                Step::Field("at"),
            ])
            .unwrap();
        assert_eq!((p.line, p.column), (6, 34));
        let inside = Position {
            line: 6,
            column: 45,
        };
        assert_eq!(tree.path_at(inside), "bodies[1].joint.at");
        let body = Position {
            line: 5,
            column: 12,
        };
        assert_eq!(tree.path_at(body), "bodies[1]");
    }
}
