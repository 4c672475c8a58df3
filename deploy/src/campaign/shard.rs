//! `--shard K/N`: which run indices one shard of a campaign runs (round robin).

use crate::launcher::error::{Error, Result};

/// `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub k: u64,
    /// Number of shards.
    pub n: u64,
}

impl Shard {
    /// Parses `K/N` with 0 <= K < N.
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::value(
                "campaign",
                "--shard",
                format!("{s:?}"),
                "K/N with 0 <= K < N, e.g. 0/4",
            )
        };
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let k: u64 = a.trim().parse().map_err(|_| bad())?;
        let n: u64 = b.trim().parse().map_err(|_| bad())?;
        if n == 0 || k >= n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }

    /// Whether run `index` belongs to this shard (round robin: `index % N == K`).
    pub fn owns(&self, index: u64) -> bool {
        index % self.n == self.k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_indices() {
        let s: Vec<Shard> = (0..3).map(|k| Shard { k, n: 3 }).collect();
        for i in 0..100 {
            assert_eq!(s.iter().filter(|x| x.owns(i)).count(), 1);
        }
        assert_eq!(Shard::parse("1/4").ok(), Some(Shard { k: 1, n: 4 }));
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("x").is_err());
    }
}
