//! The command lines of `sil campaign` and `sil campaign-merge`.

use super::exec::FlightLoop;
use super::shard::Shard;
use crate::launcher::error::{Error, Result};
use std::path::PathBuf;

/// `sil campaign` options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CampaignArgs {
    /// The campaign file.
    pub file: PathBuf,
    /// `--out DIR`.
    pub out: Option<PathBuf>,
    /// `--shard K/N`.
    pub shard: Option<Shard>,
    /// `--only INDEX`.
    pub only: Option<u64>,
    /// `--jobs N` (default: all cores).
    pub jobs: Option<usize>,
    /// `--loop in-process|ipc` (default in-process).
    pub flight: FlightLoop,
}

const AT: &str = "campaign";
const USAGE: &str =
    "usage: sil campaign CAMPAIGN.toml [--out DIR] [--shard K/N] [--only INDEX] [--jobs N] [--loop in-process|ipc]";
const MERGE: &str = "campaign-merge";
const MERGE_USAGE: &str = "usage: sil campaign-merge SHARD_DIR... --out DIR";

/// Parses the arguments of `sil campaign` (after the verb).
pub fn parse_campaign_args(rest: &[String]) -> Result<CampaignArgs> {
    let mut file = None;
    let mut a = CampaignArgs {
        file: PathBuf::new(),
        out: None,
        shard: None,
        only: None,
        jobs: None,
        flight: FlightLoop::default(),
    };
    let mut it = rest.iter();
    while let Some(x) = it.next() {
        let (flag, inline) = match x.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f, Some(v.to_string())),
            _ => (x.as_str(), None),
        };
        let mut val = |name: &str| -> Result<String> {
            inline
                .clone()
                .or_else(|| it.next().cloned())
                .filter(|v| !v.is_empty())
                .ok_or_else(|| Error::missing(AT, format!("the value of {name}"), USAGE))
        };
        match flag {
            "--out" | "-o" => a.out = Some(PathBuf::from(val("--out")?)),
            "--shard" => a.shard = Some(Shard::parse(&val("--shard")?)?),
            "--only" => {
                let v = val("--only")?;
                a.only =
                    Some(v.parse().map_err(|_| {
                        Error::value(AT, "--only", format!("{v:?}"), "a run index")
                    })?);
            }
            "--jobs" | "-j" => {
                let v = val("--jobs")?;
                let n: usize = v.parse().ok().filter(|n| *n >= 1).ok_or_else(|| {
                    Error::value(AT, "--jobs", format!("{v:?}"), "a whole number >= 1")
                })?;
                a.jobs = Some(n);
            }
            "--loop" => {
                let v = val("--loop")?;
                a.flight = FlightLoop::parse(&v).ok_or_else(|| {
                    Error::value(AT, "--loop", format!("{v:?}"), "\"in-process\" or \"ipc\"")
                })?;
            }
            s if s.starts_with('-') => {
                return Err(Error::unknown(
                    AT,
                    format!("option `{s}`"),
                    "--out, --shard, --only, --jobs, --loop; try `sil --help`",
                ))
            }
            s => {
                if file.replace(PathBuf::from(s)).is_some() {
                    return Err(Error::conflict(
                        AT,
                        format!("a second campaign file `{s}`"),
                        "given: give one CAMPAIGN.toml",
                    ));
                }
            }
        }
    }
    a.file = file.ok_or_else(|| Error::missing(AT, "CAMPAIGN.toml", USAGE))?;
    if a.shard.is_some() && a.only.is_some() {
        return Err(Error::conflict(
            AT,
            "--shard and --only",
            "exclude each other",
        ));
    }
    Ok(a)
}

/// Parses the arguments of `sil campaign-merge` (after the verb): (shard dirs, out).
pub fn parse_merge_args(rest: &[String]) -> Result<(Vec<PathBuf>, PathBuf)> {
    let mut dirs = Vec::new();
    let mut out = None;
    let mut it = rest.iter();
    while let Some(x) = it.next() {
        match x.as_str() {
            "--out" | "-o" => {
                out = Some(PathBuf::from(it.next().ok_or_else(|| {
                    Error::missing(MERGE, "the directory of --out", MERGE_USAGE)
                })?))
            }
            s if s.starts_with("--out=") => out = Some(PathBuf::from(&s[6..])),
            s if s.starts_with('-') => {
                return Err(Error::unknown(MERGE, format!("option `{s}`"), "--out"))
            }
            s => dirs.push(PathBuf::from(s)),
        }
    }
    if dirs.is_empty() {
        return Err(Error::missing(MERGE, "SHARD_DIR", MERGE_USAGE));
    }
    let out = out.ok_or_else(|| Error::missing(MERGE, "--out DIR", MERGE_USAGE))?;
    Ok((dirs, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn args() {
        let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let a =
            parse_campaign_args(&v(&["c.toml", "--shard", "0/2", "--out=o", "-j", "3"])).unwrap();
        assert_eq!(a.shard, Some(Shard { k: 0, n: 2 }));
        assert_eq!(a.out, Some(PathBuf::from("o")));
        assert_eq!(a.jobs, Some(3));
        assert_eq!(a.flight, FlightLoop::InProcess);
        let a = parse_campaign_args(&v(&["c.toml", "--loop", "ipc"])).unwrap();
        assert_eq!(a.flight, FlightLoop::Ipc);
        let e = parse_campaign_args(&v(&["c.toml", "--loop=pairs"])).unwrap_err();
        assert!(e.to_string().contains("\"pairs\""), "{e}");
        assert!(parse_campaign_args(&v(&["c.toml", "--only", "1", "--shard", "0/2"])).is_err());
        assert!(parse_campaign_args(&v(&[])).is_err());
        assert!(parse_merge_args(&v(&["a", "b"])).is_err());
        assert_eq!(
            parse_merge_args(&v(&["a", "b", "--out", "m"])).unwrap(),
            (
                vec![PathBuf::from("a"), PathBuf::from("b")],
                PathBuf::from("m")
            )
        );
    }
}
