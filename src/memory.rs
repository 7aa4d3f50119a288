//! Memory is planned, not discovered: an experiment's memory is estimated
//! from its config before anything large is allocated, and a config that
//! cannot fit is refused with the estimate in the message, instead of the
//! process aborting half way through an allocation.
//!
//! The plan ([`MemoryPlan`], from
//! [`Experiment::memory_plan`](crate::experiment::Experiment::memory_plan))
//! adds
//! - per Horde: every learner's state for its demons as its spec plans it
//!   ([`LearnerSpec::state_bytes`](crate::learner::LearnerSpec::state_bytes),
//!   an upper bound of what the built runtime reports) and the Horde's own
//!   per-demon and per-policy bookkeeping;
//! - × the Hordes alive at once: one per worker thread, at most one per run
//!   to do;
//! - the evaluations kept in memory for the summary: every run's
//!   evaluations of every policy.
//!
//! The limit ([`MemoryLimit`]) is a `--max-memory` value ([`parse_bytes`]:
//! `4GiB`, `512MB`, `1.5G`, `1000000`) or, by default, the memory the
//! system reports available: `MemAvailable` of `/proc/meminfo`, or a
//! cgroup's `memory.max` less its `memory.current` if that is lower.

use crate::error::{HordeError, Result};
use std::fmt::Write as _;

/// The memory an experiment will need, term by term.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemoryPlan {
    /// Per learner (by name): its planned state for its demons, in bytes.
    pub learners: Vec<(String, u64)>,
    /// The bytes of one Horde: the learners plus the Horde's own
    /// bookkeeping (per demon and per policy).
    pub per_horde: u64,
    /// Hordes alive at once (runs in flight: [`crate::experiment::Experiment::parallelism`]).
    pub hordes: usize,
    /// The evaluations kept in memory until the summary is written.
    pub results: u64,
    /// `per_horde × hordes + results`, saturating.
    pub total: u64,
}

impl MemoryPlan {
    /// The plan's terms, for messages: `"2 Hordes x 1.2 GiB (learner 1.2
    /// GiB) + results 3.4 MiB"`.
    pub fn breakdown(&self) -> String {
        let mut s = format!(
            "{} Horde{} x {} (",
            self.hordes,
            if self.hordes == 1 { "" } else { "s" },
            format_bytes(self.per_horde)
        );
        for (i, (name, b)) in self.learners.iter().enumerate() {
            if i > 0 {
                s.push_str(", ");
            }
            let _ = write!(s, "learner `{name}` {}", format_bytes(*b));
        }
        let _ = write!(
            s,
            ", one per run in flight) + evaluations kept for the summary {}",
            format_bytes(self.results)
        );
        s
    }

    /// `Ok` if the plan fits `limit`, else
    /// [`HordeError::TooMuchMemory`] naming `origin`, the estimate, the
    /// limit and where it comes from.
    pub fn check(&self, limit: &MemoryLimit, origin: &str) -> Result<()> {
        if self.total <= limit.bytes {
            return Ok(());
        }
        Err(HordeError::TooMuchMemory {
            origin: origin.to_string(),
            needed: self.total,
            limit: limit.bytes,
            limit_source: limit.source.clone(),
            breakdown: self.breakdown(),
        })
    }
}

/// How much memory an experiment may use, and where that figure comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemoryLimit {
    /// Bytes.
    pub bytes: u64,
    /// Where it comes from, for messages (`--max-memory 4GiB`,
    /// `the available memory (/proc/meminfo MemAvailable)`).
    pub source: String,
}

impl MemoryLimit {
    /// A `--max-memory` value ([`parse_bytes`]); the error names the flag,
    /// the value and the accepted forms.
    pub fn from_flag(value: &str) -> Result<Self> {
        let bytes = parse_bytes(value).map_err(|why| {
            HordeError::Results(format!(
                "--max-memory {value:?}: {why}; expected a size such as 4GiB, 512MiB, 16GB, 1.5G or a number of bytes (units B, K/KB/KiB, M/MB/MiB, G/GB/GiB, T/TB/TiB; K, M, G and T are binary, KB, MB, GB and TB decimal)"
            ))
        })?;
        Ok(Self {
            bytes,
            source: format!("--max-memory {value}"),
        })
    }

    /// The memory the system reports available (`/proc/meminfo`'s
    /// `MemAvailable`, lowered to a cgroup v2 limit's headroom if there is
    /// one); `None` where neither can be read (then nothing is refused).
    pub fn from_system() -> Option<Self> {
        let mem = std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|t| parse_meminfo(&t))
            .map(|b| {
                (
                    b,
                    "the available memory (/proc/meminfo MemAvailable)".to_string(),
                )
            });
        let cgroup = (|| {
            let max = std::fs::read_to_string("/sys/fs/cgroup/memory.max").ok()?;
            let max: u64 = max.trim().parse().ok()?; // "max" = no limit
            let cur: u64 = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
                .ok()?
                .trim()
                .parse()
                .ok()?;
            Some((
                max.saturating_sub(cur),
                "the cgroup's memory limit (/sys/fs/cgroup/memory.max less memory.current)"
                    .to_string(),
            ))
        })();
        let (bytes, source) = match (mem, cgroup) {
            (Some(m), Some(c)) => {
                if c.0 < m.0 {
                    c
                } else {
                    m
                }
            }
            (Some(m), None) => m,
            (None, Some(c)) => c,
            (None, None) => return None,
        };
        Some(Self { bytes, source })
    }
}

/// `MemAvailable` (else `MemFree`) of a `/proc/meminfo` text, in bytes.
pub fn parse_meminfo(text: &str) -> Option<u64> {
    let field = |key: &str| {
        text.lines().find_map(|l| {
            let rest = l.strip_prefix(key)?.strip_prefix(':')?.trim();
            let (num, unit) = rest.split_once(' ').unwrap_or((rest, ""));
            let n: u64 = num.trim().parse().ok()?;
            match unit.trim() {
                "kB" => n.checked_mul(1024),
                "" => Some(n),
                _ => None,
            }
        })
    };
    field("MemAvailable").or_else(|| field("MemFree"))
}

/// Parses a size: a number (decimals allowed) and an optional unit, `B`,
/// `K`/`KiB` (2¹⁰), `KB` (10³), `M`/`MiB`, `MB`, `G`/`GiB`, `GB`, `T`/`TiB`,
/// `TB`, case-insensitive, spaces allowed between them. The error says
/// what is wrong.
pub fn parse_bytes(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    if num.is_empty() {
        return Err("no number".into());
    }
    let n: f64 = num
        .parse()
        .map_err(|_| format!("`{num}` is not a number"))?;
    let mult: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kib" => 1024.0,
        "kb" => 1e3,
        "m" | "mib" => 1024f64.powi(2),
        "mb" => 1e6,
        "g" | "gib" => 1024f64.powi(3),
        "gb" => 1e9,
        "t" | "tib" => 1024f64.powi(4),
        "tb" => 1e12,
        other => return Err(format!("unknown unit `{other}`")),
    };
    let bytes = n * mult;
    if !(bytes.is_finite() && bytes >= 1.0) {
        return Err("must be at least 1 byte".into());
    }
    if bytes >= u64::MAX as f64 {
        return Err("too large".into());
    }
    Ok(bytes.round() as u64)
}

/// A size in binary units with three significant digits: `512 B`,
/// `1.50 KiB`, `4.06 GiB`, `16.0 EiB`.
pub fn format_bytes(b: u64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    if b < 1024 {
        return format!("{b} B");
    }
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u < UNITS.len() - 1 {
        v /= 1024.0;
        u += 1;
    }
    let digits = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$} {}", UNITS[u])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_every_unit_and_bad_ones_say_why() {
        assert_eq!(parse_bytes("4GiB"), Ok(4 << 30));
        assert_eq!(parse_bytes("4 gib"), Ok(4 << 30));
        assert_eq!(parse_bytes("4G"), Ok(4 << 30));
        assert_eq!(parse_bytes("16GB"), Ok(16_000_000_000));
        assert_eq!(parse_bytes("1.5M"), Ok(1_572_864));
        assert_eq!(parse_bytes("512MB"), Ok(512_000_000));
        assert_eq!(parse_bytes("1000000"), Ok(1_000_000));
        assert_eq!(parse_bytes("7b"), Ok(7));
        assert_eq!(parse_bytes("2TiB"), Ok(2 << 40));
        for (bad, why) in [
            ("", "no number"),
            ("GiB", "no number"),
            ("4 parsecs", "unknown unit `parsecs`"),
            ("1.2.3G", "not a number"),
            ("0", "at least 1 byte"),
            ("99999999999999999999T", "too large"),
        ] {
            let e = parse_bytes(bad).expect_err(bad);
            assert!(e.contains(why), "{bad}: {e}");
        }
        let e = MemoryLimit::from_flag("4 parsecs").expect_err("bad unit");
        let msg = e.to_string();
        assert!(
            msg.contains("--max-memory") && msg.contains("4GiB"),
            "{msg}"
        );
    }

    #[test]
    fn meminfo_gives_mem_available_in_bytes() {
        let text = "MemTotal:       24683768 kB\nMemFree:        20000000 kB\nMemAvailable:   23669712 kB\nBuffers: 1 kB\n";
        assert_eq!(parse_meminfo(text), Some(23_669_712 * 1024));
        // an old kernel without MemAvailable: MemFree
        assert_eq!(
            parse_meminfo("MemTotal: 10 kB\nMemFree: 5 kB\n"),
            Some(5 * 1024)
        );
        assert_eq!(parse_meminfo("garbage"), None);
        assert_eq!(parse_meminfo("MemAvailable: lots kB"), None);
    }

    #[test]
    fn sizes_format_with_three_digits() {
        assert_eq!(format_bytes(512), "512 B");
        assert_eq!(format_bytes(1536), "1.50 KiB");
        assert_eq!(format_bytes(4_356_232_320), "4.06 GiB");
        assert_eq!(format_bytes(u64::MAX), "16.0 EiB");
    }

    #[test]
    fn a_plan_over_the_limit_is_refused_with_its_terms() {
        let plan = MemoryPlan {
            learners: vec![("learner".into(), 3 << 30)],
            per_horde: (3 << 30) + 1000,
            hordes: 2,
            results: 5 << 20,
            total: 2 * ((3 << 30) + 1000) + (5 << 20),
        };
        let limit = MemoryLimit {
            bytes: 4 << 30,
            source: "--max-memory 4GiB".into(),
        };
        let msg = plan
            .check(&limit, "big.toml")
            .expect_err("too big")
            .to_string();
        for part in [
            "big.toml",
            "needs about 6.00 GiB",
            "--max-memory 4GiB allows 4.00 GiB",
            "2 Hordes x 3.00 GiB",
            "learner `learner` 3.00 GiB",
            "5.00 MiB",
        ] {
            assert!(msg.contains(part), "`{part}` missing from: {msg}");
        }
        let roomy = MemoryLimit {
            bytes: 8 << 30,
            source: "x".into(),
        };
        assert!(plan.check(&roomy, "big.toml").is_ok());
    }
}
