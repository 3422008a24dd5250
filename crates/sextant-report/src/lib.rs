//! # sextant-report
//!
//! The one report module under Sextant's reports: `sextant montecarlo` (its tables and the
//! paper's figures), `sextant eval` (`report.md`, its tables and plots), campaigns (`report.md`,
//! the axis and sky plots) and `sextant solve --benchmark --rate-deg-s` (the sweep's table and
//! plot). What they share lives here once:
//! - [`Table`]: a Markdown table (the reports' files and the tables printed on stdout);
//! - [`stats`]: the figures the tables print (RMS, mean, percentiles, each with its rule);
//! - [`FONT`] and [`register_font`]: DejaVu Sans, embedded so every figure renders the same on a
//!   machine without system fonts, and [`plot_error`] for plotters' errors.
//!
//! What is scored (a solved frame, a right identification, a NEES) is not decided here but in
//! `sextant_pipeline::score`; this crate only lays figures out.

use std::fmt::Write as _;
use std::sync::Once;

/// DejaVu Sans (`assets/`, its licence beside it): the one font of Sextant's plots.
pub static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Register [`FONT`] as plotters' `sans-serif`, once per process.
pub fn register_font() {
    REGISTER.call_once(|| {
        // The embedded file is a valid TTF (checked by the tests), so this cannot fail at run
        // time; if it ever did, text would be missing but the plot would still be written.
        let _ = plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT);
    });
}

/// A plotters drawing error as an `anyhow` error (plotters' errors are generic over the backend).
pub fn plot_error<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting: {e:?}")
}

/// A Markdown table: a header row, the `|---|` rule, then the rows, every line ending in a
/// newline. Cells are written as given (format numbers before adding them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these column names.
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Table {
        Table { header: header.into_iter().map(Into::into).collect(), rows: Vec::new() }
    }

    /// Add a row. A row of fewer cells than columns is padded with empty ones.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) -> &mut Table {
        let mut cells: Vec<String> = cells.into_iter().map(Into::into).collect();
        while cells.len() < self.header.len() {
            cells.push(String::new());
        }
        self.rows.push(cells);
        self
    }

    /// Rows so far.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The rows alone, as Markdown lines (to append to a table whose header is written
    /// elsewhere).
    pub fn rows_markdown(&self) -> String {
        let mut out = String::new();
        for r in &self.rows {
            let _ = writeln!(out, "| {} |", r.join(" | "));
        }
        out
    }

    /// The whole table.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "| {} |", self.header.join(" | "));
        let _ = writeln!(out, "|{}", "---|".repeat(self.header.len()));
        out + &self.rows_markdown()
    }
}

impl std::fmt::Display for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.markdown())
    }
}

/// The statistics the reports print, each with its rule. Empty input gives NaN (a table cell
/// reads `NaN`, never a made-up 0).
pub mod stats {
    /// The arithmetic mean.
    pub fn mean(v: &[f64]) -> f64 {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    }

    /// The RMS of values given as their squares: `sqrt(mean(squares))`.
    pub fn rms_of_squares(squares: &[f64]) -> f64 {
        mean(squares).sqrt()
    }

    /// The `p` quantile (0 to 1) of sorted values by the nearest rank: the smallest value with
    /// at least `p` of the values at or below it (exact, never interpolated).
    pub fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
        if sorted.is_empty() {
            f64::NAN
        } else {
            sorted[((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
        }
    }

    /// The `p` quantile (0 to 1) of `v` (sorted here) as the value at the rounded index
    /// `round((n − 1) p)`: what timing columns print (p50, p95).
    pub fn at_rounded_index(v: &mut [f64], p: f64) -> f64 {
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return f64::NAN;
        }
        v[((v.len() - 1) as f64 * p).round() as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_is_markdown_with_its_rule() {
        let mut t = Table::new(["a", "b"]);
        t.row(["1", "2"]).row(["3"]);
        assert_eq!(t.markdown(), "| a | b |\n|---|---|\n| 1 | 2 |\n| 3 |  |\n");
        assert_eq!(t.len(), 2);
        assert_eq!(t.rows_markdown(), "| 1 | 2 |\n| 3 |  |\n");
        assert!(Table::new(["x"]).is_empty());
    }

    #[test]
    fn statistics_follow_their_rules() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(stats::nearest_rank(&v, 0.5), 5.0);
        assert_eq!(stats::nearest_rank(&v, 0.95), 10.0);
        assert_eq!(stats::nearest_rank(&v, 0.0), 1.0);
        let mut w = v.clone();
        w.reverse();
        assert_eq!(stats::at_rounded_index(&mut w, 0.5), 6.0, "round(4.5) = 5: the sixth");
        assert_eq!(stats::rms_of_squares(&[9.0, 16.0]), 12.5f64.sqrt());
        assert!(stats::mean(&[]).is_nan() && stats::nearest_rank(&[], 0.5).is_nan());
    }

    #[test]
    fn the_embedded_font_registers() {
        assert!(plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT).is_ok());
        register_font();
    }
}
