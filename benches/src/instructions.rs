//! Instruction counts of [`crate::replay::counted_step`], per call, from Valgrind's callgrind:
//! exact and repeatable for the same binary and inputs, whatever else the machine is doing.
//!
//! Collection is switched on only inside [`crate::replay::collected_step`]
//! (`--toggle-collect`), the frame around `counted_step`, and a profile is dumped as each
//! `counted_step` returns (`--dump-after`; callgrind dumps only while collecting, hence the
//! outer frame). Dump `n` then holds call `n`, and its call record for `counted_step` gives the
//! call's inclusive count of executed instructions (`Ir`): exactly that call, without the few
//! instructions of the frame around it. The final dump, written at exit, has no call.

use std::path::{Path, PathBuf};

use crate::Summary;
use std::process::Command;

/// The patterns callgrind matches demangled names with: the frame it collects in, the call
/// it counts.
const COLLECTED: &str = "*replay::collected_step";
const COUNTED: &str = "*replay::counted_step";

/// One phase's instruction counts: the median (nearest rank, as [`Summary`]) and the worst,
/// with the worst tick's index (the last of equal worsts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// Median instructions per call.
    pub median: u64,
    /// Most instructions of one call.
    pub max: u64,
    /// The tick of that call.
    pub max_tick: usize,
}

impl Counts {
    /// The counts of `(instructions, tick)` pairs; `None` if there are none.
    pub fn of(ticks: impl IntoIterator<Item = (u64, usize)>) -> Option<Self> {
        let ticks: Vec<(u64, usize)> = ticks.into_iter().collect();
        // Counts stay far below 2⁵³: exact as f64.
        let as_f64: Vec<f64> = ticks.iter().map(|&(n, _)| n as f64).collect();
        let median = Summary::of(&as_f64)?.median as u64;
        let &(max, max_tick) = ticks.iter().max_by_key(|&&(n, k)| (n, k))?;
        Some(Self {
            median,
            max,
            max_tick,
        })
    }
}

/// `true` if `valgrind` runs here.
pub fn valgrind_available() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Runs `exe args…` under callgrind and returns its standard output and the instructions of
/// each call of `counted_step`, in call order. `dir` receives the profiles (removed after).
pub fn count_calls(exe: &Path, args: &[String], dir: &Path) -> Result<(String, Vec<u64>), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let out_file = dir.join("callgrind.out");
    let run = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .arg(format!("--toggle-collect={COLLECTED}"))
        .arg(format!("--dump-after={COUNTED}"))
        .args(["--dump-line=no", "--dump-instr=no", "--compress-strings=no"])
        .arg(exe)
        .args(args)
        .output()
        .map_err(|e| format!("valgrind does not run: {e}"))?;
    if !run.status.success() {
        return Err(format!(
            "valgrind {}: {}",
            run.status,
            String::from_utf8_lossy(&run.stderr)
        ));
    }
    let mut dumps: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            // `callgrind.out.N` for the dumps, `callgrind.out` for the final one.
            let n = match name.strip_prefix("callgrind.out") {
                Some("") => u64::MAX,
                Some(rest) => rest.strip_prefix('.')?.parse().ok()?,
                None => return None,
            };
            Some((n, p))
        })
        .collect();
    dumps.sort();
    let mut counts = Vec::with_capacity(dumps.len());
    for (_, path) in &dumps {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        counts.push(call_cost(&text).map_err(|e| format!("{}: {e}", path.display()))?);
    }
    let _ = std::fs::remove_dir_all(dir);
    // The final dump, at exit, follows the last call.
    match counts.pop() {
        Some(None) => {}
        Some(Some(_)) => return Err("the final profile holds a call".to_owned()),
        None => return Err("callgrind wrote no profile".to_owned()),
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(n, c)| c.ok_or_else(|| format!("profile {} holds no call", n + 1)))
        .collect::<Result<Vec<u64>, String>>()
        .map(|c| (String::from_utf8_lossy(&run.stdout).into_owned(), c))
}

/// The inclusive `Ir` of the one `counted_step` call a profile holds (`None`: no call). A
/// call record is `cfn=<name>`, `calls=<n> <target>`, then `<position> <inclusive cost>`.
fn call_cost(profile: &str) -> Result<Option<u64>, String> {
    let mut lines = profile.lines();
    let mut found = None;
    while let Some(line) = lines.next() {
        let Some(name) = line.strip_prefix("cfn=") else {
            continue;
        };
        if !name.ends_with("replay::counted_step") {
            continue;
        }
        let calls = lines.next().and_then(|l| l.strip_prefix("calls="));
        let cost = lines.next().and_then(|l| l.split_whitespace().last());
        match (calls.and_then(|c| c.split_whitespace().next()), cost) {
            (Some("1"), Some(c)) if found.is_none() => {
                found = Some(c.parse().map_err(|_| format!("bad cost `{c}`"))?);
            }
            _ => return Err("not exactly one call record".to_owned()),
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::{Counts, call_cost};

    #[test]
    fn counts_give_the_nearest_rank_median_and_the_last_worst_tick() {
        let c = Counts::of([(5, 0), (9, 1), (1, 2), (9, 3)]).unwrap();
        assert_eq!((c.median, c.max, c.max_tick), (5, 9, 3));
        assert_eq!(Counts::of([]), None);
    }

    #[test]
    fn reads_the_one_call_record() {
        let profile = "fn=softcatch_benches::replay::collected_step\n0 4\n\
                       cfn=softcatch_benches::replay::counted_step\ncalls=1 0\n0 66740\n";
        assert_eq!(call_cost(profile), Ok(Some(66740)));
        assert_eq!(call_cost("fn=main\n0 4\n"), Ok(None));
        let twice = format!("{profile}{}", &profile[profile.find("cfn").unwrap()..]);
        assert!(call_cost(&twice).is_err());
    }
}
