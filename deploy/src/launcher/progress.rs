//! The progress display on stderr: one line updated in place (carriage
//! return) on a terminal; otherwise about ten milestone lines per run.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Progress of one run.
pub struct Progress {
    label: String,
    tty: bool,
    started: Instant,
    last_draw: Option<Instant>,
    next_milestone_pct: u32,
    drew_line: bool,
}

impl Progress {
    /// Starts the clock for the run called `label`.
    pub fn new(label: &str) -> Self {
        Self {
            label: label.to_string(),
            tty: std::io::stderr().is_terminal(),
            started: Instant::now(),
            last_draw: None,
            next_milestone_pct: 10,
            drew_line: false,
        }
    }

    /// A `progress t_s=.. duration_s=..` report from plant-sim.
    pub fn update(&mut self, t_s: f64, duration_s: f64) {
        let pct = if duration_s > 0.0 {
            (100.0 * t_s / duration_s).clamp(0.0, 100.0)
        } else {
            0.0
        };
        let wall = self.started.elapsed().as_secs_f64();
        let speed = if wall > 0.0 { t_s / wall } else { 0.0 };
        let line = format!(
            "{}: {pct:5.1}%  t = {t_s:.1} / {duration_s:.1} s  {speed:.1}x real time",
            self.label
        );
        let mut err = std::io::stderr().lock();
        if self.tty {
            let now = Instant::now();
            if self
                .last_draw
                .is_some_and(|t| now - t < Duration::from_millis(100))
                && pct < 100.0
            {
                return;
            }
            self.last_draw = Some(now);
            let _ = write!(err, "\r{line}\x1b[K");
            let _ = err.flush();
            self.drew_line = true;
        } else {
            if (pct as u32) < self.next_milestone_pct {
                return;
            }
            while self.next_milestone_pct <= pct as u32 {
                self.next_milestone_pct += 10;
            }
            let _ = writeln!(err, "{line}");
        }
    }

    /// Ends the in-place line so that what follows starts on a new one.
    pub fn finish(&mut self) {
        if self.tty && self.drew_line {
            let _ = writeln!(std::io::stderr());
            self.drew_line = false;
        }
    }
}

/// Parses `progress t_s=<f64> duration_s=<f64>`; `None` for any other line.
pub fn parse_line(line: &str) -> Option<(f64, f64)> {
    let mut words = line.split_whitespace();
    if words.next()? != "progress" {
        return None;
    }
    let (mut t, mut d) = (None, None);
    for w in words {
        if let Some(v) = w.strip_prefix("t_s=") {
            t = v.parse().ok();
        } else if let Some(v) = w.strip_prefix("duration_s=") {
            d = v.parse().ok();
        }
    }
    Some((t?, d?))
}

#[cfg(test)]
mod tests {
    use super::parse_line;

    #[test]
    fn progress_lines() {
        assert_eq!(
            parse_line("progress t_s=12.5 duration_s=100"),
            Some((12.5, 100.0))
        );
        assert_eq!(
            parse_line("progress duration_s=100 t_s=1 seq=3"),
            Some((1.0, 100.0))
        );
        assert_eq!(parse_line("hello"), None);
        assert_eq!(parse_line("progress t_s=x duration_s=1"), None);
    }
}
