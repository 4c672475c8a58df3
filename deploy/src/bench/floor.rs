//! The platform's own floors, measured in the same `sil bench` run as the loop:
//!
//! - [`raw_iceoryx2_pingpong`]: two threads on iceoryx2 publishers and subscribers
//!   of the real message types, both busy-polling, with none of the link's
//!   notifications, history delivery or sequence checks: what the zero-copy transport
//!   itself costs a round trip on this machine;
//! - [`atomic_pingpong`]: the same round trip on one shared atomic (the cache line's
//!   trip between two cores, below which no IPC can go);
//! - [`cyclictest`]: rt-tests' `cyclictest` at the loop's interval and scheduling
//!   class, the kernel's wake-up lateness that the fsw's real-time loop is held to.
//!
//! This module owns how each floor is measured and parsed; the report is `sil bench`'s.

use crate::launcher::error::{Error, Result};
use crate::launcher::instance::instance_id_with;
use runtime::ipc;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Longest wait for one answer before a floor measurement gives up.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(5);

fn failed(what: &str, e: impl std::fmt::Display) -> Error {
    Error::failed(what, e)
}

/// `n` round trips (after `n / 10` unrecorded) of a
/// [`PlantState`](interfaces::PlantState) out and a
/// [`DipoleCommand`](interfaces::DipoleCommand) back between two threads over raw
/// iceoryx2 ports, both ends busy-polling ([`runtime::ipc::raw_pingpong`], where the
/// iceoryx2 code is compiled).
/// Returns each round trip's wall time, in ns.
pub fn raw_iceoryx2_pingpong(n: usize) -> Result<Vec<f64>> {
    ipc::raw_pingpong(&instance_id_with("bench-raw"), n, ANSWER_TIMEOUT)
        .map_err(|(what, cause)| failed(&what, cause))
}

/// `n` round trips (after `n / 10` unrecorded) of a counter between two threads
/// through one atomic: each thread waits for the other's value and writes the next.
/// Returns each round trip's wall time, in ns.
pub fn atomic_pingpong(n: usize) -> Result<Vec<f64>> {
    let cell = Arc::new(AtomicU64::new(0));
    let theirs = Arc::clone(&cell);
    let warm = (n / 10).max(10) as u64;
    let total = warm + n as u64;
    let pong = std::thread::spawn(move || {
        let t0 = Instant::now();
        let mut want = 1u64;
        while want < 2 * total {
            if theirs.load(Ordering::Acquire) == want {
                theirs.store(want + 1, Ordering::Release);
                want += 2;
            } else if t0.elapsed() > Duration::from_secs(60) {
                return;
            } else {
                core::hint::spin_loop();
            }
        }
    });
    let mut out = Vec::with_capacity(n);
    for k in 0..total {
        let t0 = Instant::now();
        cell.store(2 * k + 1, Ordering::Release);
        let start = Instant::now();
        while cell.load(Ordering::Acquire) != 2 * k + 2 {
            if start.elapsed() > ANSWER_TIMEOUT {
                return Err(failed("atomic ping-pong", "no answer for 5 s"));
            }
            core::hint::spin_loop();
        }
        if k >= warm {
            out.push(t0.elapsed().as_nanos() as f64);
        }
    }
    pong.join().map_err(|_| failed("atomic pong", "panicked"))?;
    Ok(out)
}

/// What one cyclictest run reported (or several, pooled), in us.
#[derive(Debug, Clone, PartialEq)]
pub struct Cyclic {
    /// Wake-ups measured.
    pub n: u64,
    /// Median lateness, from the histogram (1 us buckets).
    pub p50_us: f64,
    /// 99th percentile lateness, from the histogram.
    pub p99_us: f64,
    /// Largest lateness (cyclictest's own "Max Latencies").
    pub max_us: f64,
    /// Wake-ups beyond the histogram's range (counted at its end for the percentiles).
    pub overflows: u64,
    /// The histogram: (lateness in us, wake-ups), increasing lateness, no empty bucket.
    pub buckets: Vec<(u64, u64)>,
}

impl Cyclic {
    fn of(mut buckets: Vec<(u64, u64)>, max_us: f64, overflows: u64) -> Result<Cyclic> {
        buckets.retain(|b| b.1 > 0);
        buckets.sort_unstable();
        let n: u64 = buckets.iter().map(|b| b.1).sum::<u64>() + overflows;
        if n == 0 {
            return Err(failed("cyclictest", "an empty histogram"));
        }
        let at = |q: f64| {
            let want = (q * n as f64).ceil().max(1.0) as u64;
            let mut seen = 0;
            for (us, c) in &buckets {
                seen += c;
                if seen >= want {
                    return *us as f64;
                }
            }
            HIST_US as f64
        };
        Ok(Cyclic {
            n,
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us,
            overflows,
            buckets,
        })
    }

    /// Several runs as one: the percentiles of all their wake-ups together (runs
    /// alternated with the loop's, so that both sample the same minutes of the host).
    pub fn pooled(runs: &[Cyclic]) -> Result<Cyclic> {
        let mut merged = std::collections::BTreeMap::new();
        for (us, c) in runs.iter().flat_map(|r| r.buckets.iter()) {
            *merged.entry(*us).or_insert(0u64) += c;
        }
        Cyclic::of(
            merged.into_iter().collect(),
            runs.iter().map(|r| r.max_us).fold(f64::NAN, f64::max),
            runs.iter().map(|r| r.overflows).sum(),
        )
    }
}

/// Histogram range in us: anything later is an overflow.
const HIST_US: u64 = 20_000;

/// Runs `cyclictest` with one thread at `interval_us` for `loops` wake-ups under
/// `policy` (`fifo`: priority `fifo_priority`; `other`), memory locked, on `cpu` if
/// given. `Ok(None)` when cyclictest is not installed (Debian package `rt-tests`).
pub fn cyclictest(
    policy: &str,
    fifo_priority: i32,
    interval_us: u64,
    loops: u64,
    cpu: Option<usize>,
) -> Result<Option<Cyclic>> {
    let mut cmd = Command::new("cyclictest");
    cmd.args(["-q", "-m", "-t1"])
        .arg(format!("-i{interval_us}"))
        .arg(format!("-l{loops}"))
        .arg(format!("-h{HIST_US}"));
    match policy {
        "fifo" => cmd.arg("--policy=fifo").arg(format!("-p{fifo_priority}")),
        _ => cmd.arg("--policy=other").arg("-p0"),
    };
    if let Some(c) = cpu {
        cmd.arg(format!("-a{c}"));
    }
    let o = match cmd.stdin(Stdio::null()).stderr(Stdio::piped()).output() {
        Ok(o) => o,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(failed("cyclictest", e)),
    };
    let text = String::from_utf8_lossy(&o.stdout);
    if !o.status.success() {
        return Err(failed(
            "cyclictest",
            format!(
                "{}: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr).trim()
            ),
        ));
    }
    parse_histogram(&text).map(Some)
}

/// Percentiles from cyclictest's `-h` output (`USEC COUNT` lines, then `# ...` totals).
pub fn parse_histogram(text: &str) -> Result<Cyclic> {
    let mut buckets: Vec<(u64, u64)> = Vec::new();
    let (mut max_us, mut overflows) = (None, 0u64);
    for line in text.lines() {
        let mut w = line.split_whitespace();
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max_us = rest.trim().parse::<f64>().ok();
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.trim().parse().unwrap_or(0);
        } else if let (Some(a), Some(b), None) = (w.next(), w.next(), w.next()) {
            if let (Ok(us), Ok(c)) = (a.parse::<u64>(), b.parse::<u64>()) {
                buckets.push((us, c));
            }
        }
    }
    let max_us = max_us.ok_or_else(|| failed("cyclictest", "no \"# Max Latencies\" line"))?;
    Cyclic::of(buckets, max_us, overflows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_percentiles_count_every_wake_up() {
        // 100 wake-ups: 50 at 10 us, 49 at 20 us, 1 at 300 us.
        let text = "000010 000050\n000020 000049\n000300 000001\n# Total: 000000100\n# Min Latencies: 00010\n# Avg Latencies: 00018\n# Max Latencies: 00300\n# Histogram Overflows: 00000\n";
        let c = parse_histogram(text).unwrap();
        assert_eq!(c.n, 100);
        assert_eq!((c.p50_us, c.p99_us, c.max_us), (10.0, 20.0, 300.0));
        // Overflows are beyond every bucket: two of 100 move the p99 off the histogram.
        let text = "000010 000098\n# Max Latencies: 25000\n# Histogram Overflows: 00002\n";
        let c = parse_histogram(text).unwrap();
        assert_eq!((c.n, c.p99_us), (100, HIST_US as f64));
        assert!(parse_histogram("# Total: 0\n").is_err());
    }

    #[test]
    fn pooled_runs_are_one_histogram_of_all_their_wake_ups() {
        // Run a: 99 at 10 us, 1 at 900 us; run b: 90 at 20 us, 10 at 500 us. Together
        // (200 wake-ups) the 99th percentile is the 198th: 500 us, neither run's own p99.
        let a = parse_histogram(
            "000010 000099\n000900 000001\n# Max Latencies: 00900\n# Histogram Overflows: 00000\n",
        )
        .unwrap();
        let b = parse_histogram(
            "000020 000090\n000500 000010\n# Max Latencies: 00500\n# Histogram Overflows: 00001\n",
        )
        .unwrap();
        assert_eq!((a.p99_us, b.p99_us), (10.0, 500.0));
        let p = Cyclic::pooled(&[a.clone(), b]).unwrap();
        assert_eq!((p.n, p.overflows, p.max_us), (201, 1, 900.0));
        assert_eq!((p.p50_us, p.p99_us), (20.0, 500.0));
        assert_eq!(p.buckets, vec![(10, 99), (20, 90), (500, 10), (900, 1)]);
        // One run pooled is itself.
        assert_eq!(Cyclic::pooled(std::slice::from_ref(&a)).unwrap(), a);
        assert!(Cyclic::pooled(&[]).is_err());
    }
}
