//! Markdown tables for the protocols' reports.

use std::fmt;

/// A table of text cells, written as a GitHub-flavoured markdown table by `Display`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table with these column headers.
    pub fn new(header: Vec<String>) -> Self {
        Self { header, rows: Vec::new() }
    }

    /// Append a row (missing cells are written empty, extra cells dropped).
    pub fn push(&mut self, row: Vec<String>) {
        self.rows.push(row);
    }

    /// The rows.
    pub fn rows(&self) -> &[Vec<String>] {
        &self.rows
    }

    /// The headers.
    pub fn header(&self) -> &[String] {
        &self.header
    }
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.header.len();
        let line = |cells: &[String]| -> String {
            let v: Vec<String> =
                (0..n).map(|i| cells.get(i).map_or(String::new(), |c| cell(c))).collect();
            format!("| {} |", v.join(" | "))
        };
        writeln!(f, "{}", line(&self.header))?;
        writeln!(f, "|{}", "---|".repeat(n))?;
        for r in &self.rows {
            writeln!(f, "{}", line(r))?;
        }
        Ok(())
    }
}
