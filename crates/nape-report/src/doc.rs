//! The report as a list of blocks, written out as HTML and as Markdown with the same
//! content.

use std::fmt::Write as _;

/// One block of the report.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A heading of level 1–3.
    Heading(u8, String),
    /// A paragraph of plain text.
    Paragraph(String),
    /// A table: header cells and rows.
    Table {
        /// Column headers.
        head: Vec<String>,
        /// Rows, each as long as `head`.
        rows: Vec<Vec<String>>,
    },
    /// An image file beside the report, with its alternative text.
    Image {
        /// File name, relative to the report.
        src: String,
        /// What the image shows.
        alt: String,
    },
    /// A highlighted paragraph (a failure, a missing input).
    Warning(String),
    /// A paragraph that is one link to a file beside the report.
    Link {
        /// File name, relative to the report.
        href: String,
        /// The link text.
        text: String,
    },
}

/// A report document.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Document {
    /// Title (also the first heading).
    pub title: String,
    /// The blocks in order.
    pub blocks: Vec<Block>,
}

impl Document {
    /// Appends a block.
    pub fn push(&mut self, b: Block) {
        self.blocks.push(b);
    }

    /// A heading.
    pub fn heading(&mut self, level: u8, text: impl Into<String>) {
        self.push(Block::Heading(level, text.into()));
    }

    /// A paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) {
        self.push(Block::Paragraph(text.into()));
    }

    /// A warning.
    pub fn warning(&mut self, text: impl Into<String>) {
        self.push(Block::Warning(text.into()));
    }

    /// A table.
    pub fn table(&mut self, head: &[&str], rows: Vec<Vec<String>>) {
        self.push(Block::Table {
            head: head.iter().map(|s| s.to_string()).collect(),
            rows,
        });
    }

    /// The document as a standalone HTML page.
    pub fn html(&self) -> String {
        let mut s = String::new();
        let _ = write!(
            s,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\n\
             body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }}\n\
             table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }}\n\
             th, td {{ border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; }}\n\
             th {{ background: #eee; }}\n\
             img {{ max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }}\n\
             .warning {{ background: #fde8e8; border-left: 4px solid #c0392b; padding: 0.4em 0.8em; }}\n\
             </style>\n</head>\n<body>\n<h1>{}</h1>\n",
            esc(&self.title),
            esc(&self.title)
        );
        for b in &self.blocks {
            match b {
                Block::Heading(level, t) => {
                    let l = (*level).clamp(1, 3) + 1;
                    let _ = writeln!(s, "<h{l}>{}</h{l}>", esc(t));
                }
                Block::Paragraph(t) => {
                    let _ = writeln!(s, "<p>{}</p>", esc(t));
                }
                Block::Warning(t) => {
                    let _ = writeln!(s, "<p class=\"warning\">{}</p>", esc(t));
                }
                Block::Link { href, text } => {
                    let _ = writeln!(s, "<p><a href=\"{}\">{}</a></p>", esc(href), esc(text));
                }
                Block::Image { src, alt } => {
                    let _ = writeln!(s, "<p><img src=\"{}\" alt=\"{}\"></p>", esc(src), esc(alt));
                }
                Block::Table { head, rows } => {
                    s.push_str("<table>\n<tr>");
                    for h in head {
                        let _ = write!(s, "<th>{}</th>", esc(h));
                    }
                    s.push_str("</tr>\n");
                    for r in rows {
                        s.push_str("<tr>");
                        for c in r {
                            let _ = write!(s, "<td>{}</td>", esc(c));
                        }
                        s.push_str("</tr>\n");
                    }
                    s.push_str("</table>\n");
                }
            }
        }
        s.push_str("</body>\n</html>\n");
        s
    }

    /// The document as Markdown.
    pub fn markdown(&self) -> String {
        let mut s = format!("# {}\n\n", self.title);
        for b in &self.blocks {
            match b {
                Block::Heading(level, t) => {
                    let l = usize::from((*level).clamp(1, 3)) + 1;
                    let _ = writeln!(s, "{} {t}\n", "#".repeat(l));
                }
                Block::Paragraph(t) => {
                    let _ = writeln!(s, "{t}\n");
                }
                Block::Warning(t) => {
                    let _ = writeln!(s, "> **{t}**\n");
                }
                Block::Link { href, text } => {
                    let _ = writeln!(s, "[{}]({href})\n", text.replace(['[', ']'], ""));
                }
                Block::Image { src, alt } => {
                    let _ = writeln!(s, "![{}]({src})\n", alt.replace(['[', ']'], ""));
                }
                Block::Table { head, rows } => {
                    let cell = |c: &String| c.replace('|', "\\|").replace('\n', " ");
                    let _ = writeln!(
                        s,
                        "| {} |",
                        head.iter().map(cell).collect::<Vec<_>>().join(" | ")
                    );
                    let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
                    for r in rows {
                        let _ = writeln!(
                            s,
                            "| {} |",
                            r.iter().map(cell).collect::<Vec<_>>().join(" | ")
                        );
                    }
                    s.push('\n');
                }
            }
        }
        s
    }
}

/// HTML-escapes text.
fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn html_and_markdown_carry_the_same_content() {
        let mut d = Document {
            title: "R & D".into(),
            ..Document::default()
        };
        d.heading(1, "Scenes");
        d.paragraph("a < b");
        d.warning("extension failed");
        d.table(&["scene", "steps"], vec![vec!["a|b".into(), "3".into()]]);
        d.push(Block::Image {
            src: "x.png".into(),
            alt: "frames".into(),
        });
        d.push(Block::Link {
            href: "viewer.html".into(),
            text: "open the [viewer]".into(),
        });
        let h = d.html();
        assert!(h.contains("<h1>R &amp; D</h1>") && h.contains("<h2>Scenes</h2>"));
        assert!(h.contains("<p>a &lt; b</p>") && h.contains("class=\"warning\""));
        assert!(h.contains("<td>a|b</td><td>3</td>") && h.contains("<img src=\"x.png\""));
        assert!(h.contains("<p><a href=\"viewer.html\">open the [viewer]</a></p>"));
        let m = d.markdown();
        assert!(m.starts_with("# R & D\n") && m.contains("## Scenes\n"));
        assert!(m.contains("| a\\|b | 3 |") && m.contains("|---|---|"));
        assert!(m.contains("![frames](x.png)") && m.contains("> **extension failed**"));
        assert!(m.contains("[open the viewer](viewer.html)"));
    }
}
