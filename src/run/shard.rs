//! Fleet scale: a deterministic share of the planned jobs per machine
//! (`--shard I/N`), and merging the shards' JSON results into one.
//!
//! Assignment: the job ids ([`crate::results::job_id`]) are sorted by their
//! SHA-256 (ties by id) and dealt round-robin, the job of rank `r` going to
//! shard `r mod N + 1`. So the shards partition the planned jobs whatever
//! order they were planned in, their sizes differ by at most one, and every
//! machine computes the same assignment from the same crate and filters.

use crate::results::{Results, ShardInfo};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad =
            || format!("{s:?} is not a shard: write I/N with 1 <= I <= N (e.g. `--shard 2/4`)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Which of `ids` (positions into the slice, in their original order) belong to this shard.
    pub fn select(&self, ids: &[String]) -> Vec<usize> {
        let mut ranked: Vec<(Vec<u8>, &str, usize)> = ids
            .iter()
            .enumerate()
            .map(|(i, id)| (Sha256::digest(id.as_bytes()).to_vec(), id.as_str(), i))
            .collect();
        ranked.sort();
        let mut mine: Vec<usize> = ranked
            .iter()
            .enumerate()
            .filter(|(r, _)| r % self.count == self.index - 1)
            .map(|(_, &(_, _, i))| i)
            .collect();
        mine.sort_unstable();
        mine
    }
}

/// The identity of a plan: SHA-256 of its job ids, sorted (order-independent
/// like the assignment). Shards of one run carry the same digest.
pub fn plan_digest(ids: &[String]) -> String {
    let mut sorted: Vec<&str> = ids.iter().map(String::as_str).collect();
    sorted.sort_unstable();
    let mut h = Sha256::new();
    for id in sorted {
        // Length-prefixed: no two id lists hash alike.
        h.update((id.len() as u64).to_le_bytes());
        h.update(id.as_bytes());
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{0}")]
    Inconsistent(String),
}

/// One results file and what it says.
pub struct Input {
    pub path: PathBuf,
    pub results: Results,
}

/// Read a results file for merging.
pub fn read(path: &std::path::Path) -> Result<Input, MergeError> {
    let text = std::fs::read_to_string(path).map_err(|e| MergeError::File {
        path: path.into(),
        message: format!("cannot read: {e}"),
    })?;
    let results = Results::from_json(&text).map_err(|message| MergeError::File {
        path: path.into(),
        message: format!(
            "{message}; pass the JSON written by `cargo portcheck check --format json --output FILE`"
        ),
    })?;
    Ok(Input {
        path: path.into(),
        results,
    })
}

/// Combine shard results into one document, checking that they belong together.
///
/// Errors: a job in two files, shards of different splits (`N`) or of
/// different plans, a shard given twice or missing, or a shard whose jobs
/// do not add up to the planned count. Returns the merged results and
/// warnings (different tool or CBMC versions between files).
pub fn merge(inputs: &[Input]) -> Result<(Results, Vec<String>), MergeError> {
    if inputs.is_empty() {
        return Err(MergeError::Inconsistent(
            "no results file given: `cargo portcheck merge shard-1.json shard-2.json ...`".into(),
        ));
    }
    let mut warnings = Vec::new();
    let mut seen: BTreeMap<String, &PathBuf> = BTreeMap::new();
    let mut jobs = Vec::new();
    for inp in inputs {
        for r in &inp.results.jobs {
            let id = r.id();
            if let Some(first) = seen.insert(id.clone(), &inp.path) {
                return Err(MergeError::Inconsistent(format!(
                    "job {id} is in both {} and {}: each job must come from one shard (was a file passed twice?)",
                    first.display(),
                    inp.path.display()
                )));
            }
            jobs.push(r.clone());
        }
    }
    if jobs.is_empty() {
        return Err(MergeError::Inconsistent(format!(
            "{} hold(s) no job: nothing was checked, which is not SAFE; merge the results of a run that planned jobs",
            inputs
                .iter()
                .map(|i| i.path.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let shards: Vec<(&PathBuf, Option<&ShardInfo>)> = inputs
        .iter()
        .map(|i| (&i.path, i.results.shard.as_ref()))
        .collect();
    if let Some((_, Some(s0))) = shards.iter().find(|(_, s)| s.is_some()) {
        let mut have: BTreeMap<usize, &PathBuf> = BTreeMap::new();
        for (path, s) in &shards {
            let Some(s) = s else {
                return Err(MergeError::Inconsistent(format!(
                    "{} is an unsharded run, the others are shards of {}: merge only the shards of one run",
                    path.display(),
                    s0.count
                )));
            };
            if s.plan != s0.plan && s.count == s0.count && s.planned == s0.planned {
                return Err(MergeError::Inconsistent(format!(
                    "{} is shard {}/{} of another plan than the other files (other jobs: another commit, VHC \
                     files or --vhc/--class filters): merge only the shards of one run",
                    path.display(),
                    s.index,
                    s.count
                )));
            }
            if (s.count, s.planned) != (s0.count, s0.planned) {
                return Err(MergeError::Inconsistent(format!(
                    "{} is shard {}/{} of {} planned jobs, another file is of {}/{} of {} jobs: \
                     merge only the shards of one run (same --shard N, same filters)",
                    path.display(),
                    s.index,
                    s.count,
                    s.planned,
                    s0.index,
                    s0.count,
                    s0.planned
                )));
            }
            if let Some(other) = have.insert(s.index, path) {
                return Err(MergeError::Inconsistent(format!(
                    "{} and {} are both shard {}/{}",
                    other.display(),
                    path.display(),
                    s.index,
                    s.count
                )));
            }
        }
        let missing: Vec<String> = (1..=s0.count)
            .filter(|i| !have.contains_key(i))
            .map(|i| format!("{i}/{}", s0.count))
            .collect();
        if !missing.is_empty() {
            return Err(MergeError::Inconsistent(format!(
                "shard(s) {} missing: pass the results of every shard (a missing shard's jobs are unchecked, not SAFE)",
                missing.join(", ")
            )));
        }
        if jobs.len() != s0.planned {
            return Err(MergeError::Inconsistent(format!(
                "the shards hold {} jobs, {} were planned: a shard file is incomplete",
                jobs.len(),
                s0.planned
            )));
        }
        let ids: Vec<String> = jobs.iter().map(|r| r.id()).collect();
        if s0.plan.as_ref().is_some_and(|p| *p != plan_digest(&ids)) {
            return Err(MergeError::Inconsistent(
                "the shards' jobs are not the jobs that were planned (a shard file was edited, or its jobs \
                 were replaced): check the shards again"
                    .into(),
            ));
        }
    }
    let first = &inputs[0].results;
    for inp in &inputs[1..] {
        let r = &inp.results;
        if r.tool.version != first.tool.version {
            warnings.push(format!(
                "{} was written by portcheck {}, {} by {}",
                inp.path.display(),
                r.tool.version,
                inputs[0].path.display(),
                first.tool.version
            ));
        }
        if r.cbmc_version != first.cbmc_version {
            warnings.push(format!(
                "{} used CBMC {}, {} used {}",
                inp.path.display(),
                r.cbmc_version.as_deref().unwrap_or("none"),
                inputs[0].path.display(),
                first.cbmc_version.as_deref().unwrap_or("none")
            ));
        }
    }
    // The order of the unsharded run (stable: unsharded files keep their order).
    jobs.sort_by_key(|r| r.plan_index);
    let cbmc = inputs
        .iter()
        .all(|i| i.results.cbmc_version == first.cbmc_version)
        .then(|| first.cbmc_version.clone())
        .flatten();
    Ok((Results::new(jobs, cbmc), warnings))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Record;

    #[test]
    fn shards_partition_and_balance_independently_of_order() {
        let ids: Vec<String> = (0..37).map(|i| format!("c/vhc{i}/car/v_d=30")).collect();
        let mut rev = ids.clone();
        rev.reverse();
        for n in [1, 2, 3, 5, 37, 40] {
            let mut all: Vec<&str> = Vec::new();
            let mut sizes = Vec::new();
            for i in 1..=n {
                let s = Shard { index: i, count: n };
                let mine: Vec<&str> = s.select(&ids).iter().map(|&k| ids[k].as_str()).collect();
                let mut again: Vec<&str> =
                    s.select(&rev).iter().map(|&k| rev[k].as_str()).collect();
                again.reverse();
                assert_eq!(mine, again, "shard {s} depends on the planned order");
                sizes.push(mine.len());
                all.extend(mine);
            }
            all.sort();
            let mut want: Vec<&str> = ids.iter().map(String::as_str).collect();
            want.sort();
            assert_eq!(all, want, "N = {n}: not a partition");
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "N = {n}: sizes {sizes:?}");
        }
    }

    #[test]
    fn parse() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["0/4", "5/4", "4", "a/b", "1/0", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    /// The results of shard `index`/`count` of the plan with these desired speeds.
    fn shard_file(v_ds: &[f64], index: usize, count: usize) -> Input {
        use crate::results::tests::record;
        let recs: Vec<Record> = v_ds
            .iter()
            .enumerate()
            .map(|(i, &v_d)| {
                let mut r = record(&portcheck_results::verdict::Verdict::Safe);
                r.params.v_d = v_d;
                r.plan_index = i;
                r
            })
            .collect();
        let ids: Vec<String> = recs.iter().map(Record::id).collect();
        let s = Shard { index, count };
        let mine = s.select(&ids).into_iter().map(|i| recs[i].clone());
        let mut results = Results::new(mine.collect(), None);
        results.shard = Some(ShardInfo {
            index,
            count,
            planned: ids.len(),
            plan: Some(plan_digest(&ids)),
        });
        Input {
            path: format!("plan-{}-shard-{index}.json", v_ds[v_ds.len() - 1]).into(),
            results,
        }
    }

    /// Shards of two plans of the same size (one job replaced by another)
    /// that add up to the planned count: the replaced job was never checked
    /// by either, so the merge must not come out SAFE.
    #[test]
    fn shards_of_different_plans_do_not_merge() {
        let a = [10.0, 20.0, 30.0, 40.0];
        let ok = merge(&[shard_file(&a, 1, 2), shard_file(&a, 2, 2)]).unwrap();
        assert_eq!((ok.0.jobs.len(), ok.0.exit_code), (4, 0));
        let mixed = (41..200).map(f64::from).find_map(|x| {
            let b = [10.0, 20.0, 30.0, x];
            let (one, two) = (shard_file(&a, 1, 2), shard_file(&b, 2, 2));
            let n = one.results.jobs.len() + two.results.jobs.len();
            let ids: Vec<String> = one.results.jobs.iter().map(Record::id).collect();
            let disjoint = two.results.jobs.iter().all(|r| !ids.contains(&r.id()));
            (n == 4 && disjoint).then_some([one, two])
        });
        let mixed = mixed.expect("some replacement job splits disjointly");
        let e = merge(&mixed).unwrap_err().to_string();
        assert!(e.contains("another plan"), "{e}");
        // The same plan, but a job of one shard replaced in its file.
        let mut edited = [shard_file(&a, 1, 2), shard_file(&a, 2, 2)];
        edited[1].results.jobs[0].params.v_d = 99.0;
        let e = merge(&edited).unwrap_err().to_string();
        assert!(e.contains("not the jobs that were planned"), "{e}");
        // No job at all (an unsharded file without jobs): not a vacuous SAFE.
        let empty = Input {
            path: "empty.json".into(),
            results: Results::new(vec![], None),
        };
        let e = merge(&[empty]).unwrap_err().to_string();
        assert!(e.contains("no job"), "{e}");
    }
}
