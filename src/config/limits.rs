//! Input limits on config text, checked before the YAML parser sees it: a size cap and a nesting
//! cap (serde_yaml's time grows badly on deeply nested flow collections: a 400 KB file of nested
//! brackets took 189 s), and a cap on how much of a parser message is repeated back (a 50 MB key
//! made a 100 MB error). The scan is one pass over the text.

/// Config text refused before parsing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LimitError {
    /// Larger than flockd reads.
    #[error("{what} is {bytes} bytes; a config may have at most {max} bytes")]
    TooLarge {
        /// The file (or "the config text").
        what: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        max: u64,
    },
    /// Nested deeper than flockd parses.
    #[error("line {line}: nesting depth {depth} exceeds {max} (lists and maps inside each other)")]
    TooDeep {
        /// 1-based line where the limit was passed.
        line: usize,
        /// The depth reached.
        depth: usize,
        /// The limit.
        max: usize,
    },
}

/// Largest config accepted, bytes.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Deepest nesting of lists and maps accepted (flow brackets plus block indentation levels).
pub const MAX_NESTING: usize = 64;

/// Longest parser message repeated in an error, characters.
pub const MAX_MESSAGE_CHARS: usize = 400;

/// `msg` cut to [`MAX_MESSAGE_CHARS`] characters (with a marker saying how much was left out).
pub fn cut(msg: &str) -> String {
    match msg.char_indices().nth(MAX_MESSAGE_CHARS) {
        None => msg.to_owned(),
        Some((at, _)) => format!(
            "{}… ({} more bytes of the parser's message left out)",
            msg.get(..at).unwrap_or(""),
            msg.len() - at
        ),
    }
}

/// Refuse text over [`MAX_CONFIG_BYTES`] or nested deeper than [`MAX_NESTING`].
pub fn check(text: &str, what: &str) -> Result<(), LimitError> {
    let bytes = u64::try_from(text.len()).unwrap_or(u64::MAX);
    if bytes > MAX_CONFIG_BYTES {
        return Err(LimitError::TooLarge {
            what: what.to_owned(),
            bytes,
            max: MAX_CONFIG_BYTES,
        });
    }
    let mut indents: Vec<usize> = Vec::new();
    let mut flow = 0usize;
    for (k, line) in text.lines().enumerate() {
        let body = line.trim_start_matches(' ');
        if flow == 0 && !body.is_empty() && !body.starts_with('#') {
            // Block structure: one level per indentation step, plus one per leading "- ".
            let indent = line.len() - body.len();
            while indents.last().is_some_and(|&t| t > indent) {
                indents.pop();
            }
            if indents.last().map_or(true, |&t| t < indent) {
                indents.push(indent);
            }
        }
        let mut dashes = 0;
        let mut rest = body;
        while let Some(r) = rest.strip_prefix("- ") {
            dashes += 1;
            rest = r.trim_start_matches(' ');
        }
        flow = scan_flow(line, flow);
        let depth = indents.len() + dashes + flow;
        if depth > MAX_NESTING {
            return Err(LimitError::TooDeep {
                line: k + 1,
                depth,
                max: MAX_NESTING,
            });
        }
        if flow > MAX_NESTING {
            return Err(LimitError::TooDeep {
                line: k + 1,
                depth: flow,
                max: MAX_NESTING,
            });
        }
    }
    Ok(())
}

/// The flow-collection depth after `line`, starting at `depth` (quotes and comments skipped;
/// stops counting once past the limit, so the caller reports it).
fn scan_flow(line: &str, mut depth: usize) -> usize {
    let mut quote: Option<char> = None;
    let mut prev = ' ';
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match quote {
            Some('"') if c == '\\' => {
                chars.next();
            }
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '#' if prev == ' ' || prev == '\t' => break,
                '"' | '\'' => quote = Some(c),
                '[' | '{' => {
                    depth += 1;
                    if depth > MAX_NESTING {
                        return depth;
                    }
                }
                ']' | '}' => depth = depth.saturating_sub(1),
                _ => {}
            },
        }
        prev = c;
    }
    depth
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_brackets_and_deep_blocks_are_refused_and_normal_configs_pass() {
        let deep = "a: ".to_owned() + &"[".repeat(200_000) + &"]".repeat(200_000);
        let t = std::time::Instant::now();
        let e = check(&deep, "x").unwrap_err();
        assert!(t.elapsed().as_secs_f64() < 1.0);
        assert_eq!(
            e.to_string(),
            "line 1: nesting depth 66 exceeds 64 (lists and maps inside each other)"
        );
        let mut block = String::new();
        for k in 0..70 {
            block += &" ".repeat(k);
            block += "k:\n";
        }
        assert!(matches!(
            check(&block, "x"),
            Err(LimitError::TooDeep { .. })
        ));
        let ok = "robots:\n  cf1: { uri: \"radio://0/80/2M\", p: [0, [1, 2]] }  # [ not counted\n";
        assert!(check(ok, "x").is_ok());
        let big = "a".repeat(2 << 20);
        assert!(matches!(check(&big, "x"), Err(LimitError::TooLarge { .. })));
    }

    #[test]
    fn long_parser_messages_are_cut() {
        let m = "x".repeat(10_000);
        let c = cut(&m);
        assert!(c.len() < 500, "{}", c.len());
        assert!(c.ends_with("(9600 more bytes of the parser's message left out)"));
        assert_eq!(cut("short"), "short");
    }
}
